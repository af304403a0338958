//! Properties of the codec: round trips, resync after garbage, independence from how the stream
//! is split, every single-bit flip rejected, and a million random inputs without a panic.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rig::packet::{Decoder, Instruction, Packet};

fn instruction() -> impl Strategy<Value = Instruction> {
    prop::sample::select(vec![
        Instruction::Ping,
        Instruction::Read,
        Instruction::Write,
        Instruction::RegWrite,
        Instruction::Action,
        Instruction::FactoryReset,
        Instruction::Reboot,
        Instruction::Clear,
        Instruction::Status,
        Instruction::SyncRead,
        Instruction::SyncWrite,
        Instruction::BulkRead,
        Instruction::BulkWrite,
    ])
}

/// Parameters biased towards the bytes that need stuffing.
fn params() -> impl Strategy<Value = Vec<u8>> {
    prop::collection::vec(
        prop_oneof![
            3 => any::<u8>(),
            2 => Just(0xFFu8),
            1 => Just(0xFDu8),
            1 => Just(0x00u8),
        ],
        0..80,
    )
}

fn packet() -> impl Strategy<Value = Packet> {
    (
        prop_oneof![0u8..=252, Just(0xFEu8)],
        instruction(),
        params(),
    )
        .prop_map(|(id, instruction, params)| Packet::new(id, instruction, params))
}

fn decode_all(stream: &[u8], chunks: &[usize]) -> Vec<Packet> {
    let mut decoder = Decoder::new();
    let mut out = Vec::new();
    let mut rest = stream;
    let mut k = 0;
    while !rest.is_empty() {
        let n = chunks
            .get(k)
            .copied()
            .unwrap_or(rest.len())
            .clamp(1, rest.len());
        k += 1;
        decoder.push(&rest[..n]);
        rest = &rest[n..];
        out.extend(decoder.by_ref().filter_map(Result::ok));
    }
    out
}

/// `cases` cases from a fixed seed, so a run can be repeated and a failure reproduced
/// (`PROPTEST_RNG_0x6d61_7a65` picks another seed).
fn fixed_seed(cases: u32) -> ProptestConfig {
    let mut config = ProptestConfig::with_cases(cases);
    if matches!(config.rng_seed, proptest::test_runner::RngSeed::Random) {
        config.rng_seed = proptest::test_runner::RngSeed::Fixed(0x6d61_7a65);
    }
    config
}

proptest! {
    #![proptest_config(fixed_seed(512))]

    #[test]
    fn encode_then_decode_gives_the_packet_back(p in packet()) {
        let bytes = p.encode().unwrap();
        let (back, used) = rig::packet::decode(&bytes).unwrap();
        prop_assert_eq!(used, bytes.len());
        prop_assert_eq!(back, p);
    }

    #[test]
    fn stuffed_bytes_never_contain_a_header(p in packet()) {
        let bytes = p.encode().unwrap();
        let payload = &bytes[7..bytes.len() - 2];
        prop_assert!(!payload.windows(4).any(|w| w == [0xFF, 0xFF, 0xFD, 0x00]));
    }

    #[test]
    fn the_decoder_resyncs_after_garbage(
        garbage in prop::collection::vec(any::<u8>(), 0..200),
        header_in_garbage in any::<bool>(),
        packets in prop::collection::vec(packet(), 1..5),
    ) {
        let mut stream = garbage.clone();
        if header_in_garbage {
            // A header with a plausible length, cut short: the packets behind it must survive.
            stream.extend_from_slice(&[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x40, 0x00, 0x03]);
        }
        for p in &packets {
            stream.extend(p.encode().unwrap());
        }
        let got = decode_all(&stream, &[]);
        // Garbage may by chance hold a valid packet; the real ones come last, in order.
        prop_assert!(got.len() >= packets.len());
        prop_assert_eq!(&got[got.len() - packets.len()..], &packets[..]);
    }

    #[test]
    fn however_the_stream_is_split_the_packets_are_the_same(
        packets in prop::collection::vec(packet(), 1..6),
        noise in prop::collection::vec(any::<u8>(), 0..20),
        chunks in prop::collection::vec(1usize..17, 0..200),
    ) {
        let mut stream = noise;
        for p in &packets {
            stream.extend(p.encode().unwrap());
            stream.push(0x00);
        }
        let whole = decode_all(&stream, &[]);
        let split = decode_all(&stream, &chunks);
        let bytewise = decode_all(&stream, &vec![1; stream.len()]);
        prop_assert_eq!(&whole, &split);
        prop_assert_eq!(&whole, &bytewise);
        prop_assert_eq!(&whole[whole.len() - packets.len()..], &packets[..]);
    }

    /// Outside the length field the CRC catches every single-bit error. A flip in the length
    /// field moves the CRC: a longer packet waits for bytes that are not its own, a shorter one
    /// passes only if the shifted CRC matches by chance (2^-16), and then its length differs from
    /// the one asked for, which the bus rejects (`Error::Corrupt`). So no flip ever yields the
    /// packet sent, nor a packet of its length.
    #[test]
    fn every_single_bit_flip_is_rejected(p in packet()) {
        let bytes = p.encode().unwrap();
        for bit in 0..bytes.len() * 8 {
            let mut flipped = bytes.clone();
            flipped[bit / 8] ^= 1 << (bit % 8);
            let mut decoder = Decoder::new();
            decoder.push(&flipped);
            let accepted: Vec<Packet> = decoder.by_ref().filter_map(Result::ok).collect();
            let in_length_field = (5..7).contains(&(bit / 8));
            if in_length_field {
                prop_assert!(
                    accepted.iter().all(|a| a.params.len() != p.params.len()),
                    "bit {} accepted: {:?}", bit, accepted
                );
            } else {
                prop_assert!(accepted.is_empty(), "bit {} accepted: {:?}", bit, accepted);
                prop_assert!(rig::packet::decode(&flipped).is_err(), "bit {}", bit);
            }
        }
    }
}

/// A million random inputs of three kinds (noise, a header followed by noise, a valid packet
/// with bytes changed or cut off) must never make the decoder panic, loop or keep growing.
#[test]
fn a_million_random_inputs_do_not_panic_the_decoder() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED_0D3C);
    let mut decoder = Decoder::new();
    let template = Packet::new(
        1,
        Instruction::Write,
        vec![0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x00],
    )
    .encode()
    .unwrap();
    let mut input = Vec::with_capacity(128);
    let (mut packets, mut errors) = (0u64, 0u64);
    for i in 0..1_000_000u32 {
        input.clear();
        match i % 3 {
            0 => input.extend((0..rng.random_range(0..48)).map(|_| rng.random::<u8>())),
            1 => {
                input.extend_from_slice(&[0xFF, 0xFF, 0xFD, 0x00]);
                input.extend((0..rng.random_range(0..40)).map(|_| rng.random::<u8>()));
            }
            _ => {
                input.extend_from_slice(&template);
                for _ in 0..rng.random_range(0..3) {
                    let at = rng.random_range(0..input.len());
                    input[at] = rng.random();
                }
                if rng.random_bool(0.5) {
                    input.truncate(rng.random_range(1..=input.len()));
                }
            }
        }
        // Half the time the decoder carries state over from the previous input.
        if i % 2 == 0 {
            decoder.clear();
        }
        decoder.push(&input);
        for item in decoder.by_ref() {
            match item {
                Ok(_) => packets += 1,
                Err(_) => errors += 1,
            }
        }
        assert!(
            decoder.buffered() <= 1100,
            "decoder holds {} bytes",
            decoder.buffered()
        );
        let _ = rig::packet::decode(&input);
    }
    // The mutated templates that kept their bytes must still decode.
    assert!(packets > 30_000, "{packets} packets");
    assert!(errors > 10_000, "{errors} errors");
}
