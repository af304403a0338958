//! Feeds arbitrary bytes, split at arbitrary points, to the stream decoder and the one-shot
//! decoder. Nothing may panic; every packet the decoder accepts must encode back to bytes that
//! decode to the same packet, and its parameters must parse (or be refused) without a panic.

#![no_main]

use libfuzzer_sys::fuzz_target;
use rig::packet::{Decoder, Request, Status, decode};

fuzz_target!(|data: &[u8]| {
    let _ = decode(data);
    // The first byte chooses the chunk size, so that splits are explored too.
    let Some((&split, bytes)) = data.split_first() else {
        return;
    };
    let chunk = usize::from(split % 32) + 1;
    let mut decoder = Decoder::new();
    for piece in bytes.chunks(chunk) {
        decoder.push(piece);
        while let Some(item) = decoder.next_packet() {
            let Ok(packet) = item else { continue };
            let encoded = packet.encode().expect("a decoded packet re-encodes");
            let (again, used) = decode(&encoded).expect("a re-encoded packet decodes");
            assert_eq!(used, encoded.len());
            assert_eq!(again, packet);
            let _ = Request::from_packet(&packet).map(|r| r.to_packet(packet.id));
            let _ = Status::from_packet(&packet).map(|s| s.ping_info());
        }
        assert!(decoder.buffered() <= 2 * 1100 + 32);
    }
});
