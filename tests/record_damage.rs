//! A truncated or damaged recording gives an error that says which, never a panic; what a
//! truncated one holds up to its last whole chunk can still be recovered.

mod record_support;

use marblemaze::record::{
    GameRecording, RecordError, read_recording, read_recording_bytes, read_recovering_bytes,
};
use record_support::play;

fn game(seconds: usize) -> GameRecording {
    play::<std::io::Cursor<Vec<u8>>>(21, 60 * seconds, None, |_| {}).1
}

#[test]
fn every_truncation_is_reported_as_truncated_and_recovers_a_prefix() {
    let game = game(6);
    let bytes = game.to_mcap_bytes().unwrap();
    let mut last_steps = 0;
    let mut recovered_some = 0;
    for cut in (0..bytes.len()).step_by(53) {
        let err = read_recording_bytes(&bytes[..cut], "cut.mcap").unwrap_err();
        assert!(err.is_truncated(), "cut at {cut} of {}: {err}", bytes.len());
        let text = err.to_string();
        assert!(
            text.contains("cut.mcap") && text.contains("truncated"),
            "{text}"
        );
        match read_recovering_bytes(&bytes[..cut], "cut.mcap") {
            Ok(r) => {
                let n = r.recording.steps.len();
                assert!(r.damage.as_ref().is_some_and(RecordError::is_truncated));
                assert_eq!(r.recording.steps[..], game.steps[..n], "cut at {cut}");
                assert_eq!(r.recording.info, game.info);
                assert!(
                    n >= last_steps,
                    "cut at {cut}: {n} steps after {last_steps}"
                );
                last_steps = n;
                recovered_some += 1;
            }
            // Only a file cut before its header's chunk has nothing to give.
            Err(e) => assert!(e.is_truncated() && last_steps == 0, "cut at {cut}: {e}"),
        }
    }
    assert!(recovered_some > 0);
    // Cut anywhere in the data, everything but the last flush period (0.25 s) is there.
    let r = read_recovering_bytes(&bytes[..bytes.len() * 9 / 10], "x").unwrap();
    assert!(r.recording.duration() > 4.0, "{}", r.recording.duration());
    // The whole file is sound.
    assert_eq!(read_recording_bytes(&bytes, "whole").unwrap(), game);
}

#[test]
fn damaged_bytes_are_reported_as_corrupt() {
    let game = game(4);
    let bytes = game.to_mcap_bytes().unwrap();
    // Past the start magic every byte is covered by a checksum (a chunk's, the data section's
    // or the summary's) or by the step numbering, so any flip is found.
    let mut corrupt = 0;
    let mut tried = 0;
    for at in (8..bytes.len()).step_by(bytes.len() / 400) {
        let mut b = bytes.clone();
        b[at] ^= 0x5a;
        tried += 1;
        match read_recording_bytes(&b, "bad.mcap") {
            Err(e) if e.is_corrupt() => {
                assert!(e.to_string().contains("bad.mcap"), "{e}");
                corrupt += 1;
            }
            // A damaged length field can read as a record running past the end of the file.
            Err(e) if e.is_truncated() => {}
            Err(e) => panic!("flip at {at}: unexpected {e}"),
            Ok(_) => panic!("flip at {at} went unnoticed"),
        }
    }
    assert!(
        corrupt * 10 >= tried * 9,
        "only {corrupt} of {tried} flips were reported corrupt"
    );
}

#[test]
fn any_damage_anywhere_never_panics() {
    let game = game(2);
    let bytes = game.to_mcap_bytes().unwrap();
    for at in (0..bytes.len()).step_by((bytes.len() / 600).max(1)) {
        for mask in [0x01u8, 0x80, 0xff] {
            let mut b = bytes.clone();
            b[at] ^= mask;
            let strict = read_recording_bytes(&b, "x");
            assert!(strict.is_err(), "flip {mask:#x} at {at} went unnoticed");
            // What can be recovered is a prefix of the game.
            if let Ok(r) = read_recovering_bytes(&b, "x") {
                let n = r.recording.steps.len();
                assert_eq!(
                    r.recording.steps[..],
                    game.steps[..n],
                    "flip {mask:#x} at {at}"
                );
            }
        }
    }
}

#[test]
fn other_files_are_told_apart() {
    let dir = tempfile::tempdir().unwrap();
    let text = dir.path().join("notes.txt");
    std::fs::write(&text, "this is not a recording\n").unwrap();
    let e = read_recording(&text).unwrap_err();
    assert!(matches!(e, RecordError::NotMcap { .. }), "{e}");
    assert!(e.to_string().contains("notes.txt"));

    let missing = dir.path().join("missing.mcap");
    let e = read_recording(&missing).unwrap_err();
    assert!(
        matches!(e, RecordError::Io { .. }) && e.to_string().contains("missing.mcap"),
        "{e}"
    );

    // An MCAP file that is not a game: no header message.
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut buf).unwrap();
        let s = w.add_schema("x", "jsonschema", b"{}").unwrap();
        let c = w
            .add_channel(s, "/other", "json", &Default::default())
            .unwrap();
        let h = mcap::records::MessageHeader {
            channel_id: c,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        w.write_to_known_channel(&h, b"{}").unwrap();
        w.finish().unwrap();
    }
    let e = read_recording_bytes(buf.get_ref(), "other.mcap").unwrap_err();
    assert!(matches!(e, RecordError::NotAGame { .. }), "{e}");
}
