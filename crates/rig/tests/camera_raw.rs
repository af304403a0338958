//! Raw frame links: frames written by `RawFrameWriter` read back through files, pipes and
//! sockets, and every way a stream can be damaged gives its own error.

use rig::camera::{Frame, FrameSource, RAW_HEADER_LEN, RawFrameReader, RawFrameWriter};
use rig::error::{CameraError, Error};
use std::io::{Cursor, Write};

fn frame(seq: u64, t: f64, w: u32, h: u32) -> Frame {
    let mut f = Frame::new(w, h);
    for (i, b) in f.data.iter_mut().enumerate() {
        *b = (i as u64 * 7 + seq) as u8;
    }
    f.seq = seq;
    f.timestamp = t;
    f
}

fn stream(frames: &[Frame]) -> Vec<u8> {
    let mut w = RawFrameWriter::new(Vec::new());
    for f in frames {
        w.write_frame(f).unwrap();
    }
    w.into_inner()
}

fn camera_error(e: Error) -> CameraError {
    match e {
        Error::Camera(c) => c,
        other => panic!("not a camera error: {other}"),
    }
}

#[test]
fn frames_round_trip_and_the_stream_ends_cleanly() {
    let frames = [
        frame(0, 0.0, 4, 3),
        frame(1, 1.0 / 60.0, 4, 3),
        frame(5, 0.1, 2, 2),
    ];
    let bytes = stream(&frames);
    assert_eq!(bytes.len(), 3 * RAW_HEADER_LEN + 2 * 36 + 12);
    let mut r = RawFrameReader::new(Cursor::new(bytes));
    for f in &frames {
        let got = r.next_frame().unwrap();
        assert_eq!(got.data, f.data);
        assert_eq!((got.width, got.height, got.seq), (f.width, f.height, f.seq));
        assert!((got.timestamp - f.timestamp).abs() < 1e-9);
    }
    match camera_error(r.next_frame().unwrap_err()) {
        CameraError::EndOfStream { frames } => assert_eq!(frames, 3),
        other => panic!("{other}"),
    }
}

#[test]
fn header_layout_is_the_documented_one() {
    let bytes = stream(&[frame(0x0102, 1.5, 3, 2)]);
    assert_eq!(&bytes[0..4], b"MMFR");
    assert_eq!(&bytes[4..8], &[1, 0, 1, 0]);
    assert_eq!(&bytes[8..16], &[3, 0, 0, 0, 2, 0, 0, 0]);
    assert_eq!(&bytes[16..24], &0x0102u64.to_le_bytes());
    assert_eq!(&bytes[24..32], &1_500_000_000u64.to_le_bytes());
    assert_eq!(bytes.len(), 32 + 18);
}

#[test]
fn truncated_header_is_reported_with_its_offset() {
    let mut bytes = stream(&[frame(0, 0.0, 4, 3), frame(1, 0.1, 4, 3)]);
    let first = RAW_HEADER_LEN + 36;
    bytes.truncate(first + 10);
    let mut r = RawFrameReader::new(Cursor::new(bytes));
    r.next_frame().unwrap();
    let e = camera_error(r.next_frame().unwrap_err());
    match &e {
        CameraError::Truncated {
            frame,
            offset,
            part,
            wanted,
            got,
        } => {
            assert_eq!((*frame, *offset, *part), (1, first as u64, "header"));
            assert_eq!((*wanted, *got), (RAW_HEADER_LEN, 10));
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("header"), "{e}");
}

#[test]
fn truncated_pixels_are_reported() {
    let mut bytes = stream(&[frame(0, 0.0, 4, 3)]);
    bytes.truncate(RAW_HEADER_LEN + 20);
    let mut r = RawFrameReader::new(Cursor::new(bytes));
    match camera_error(r.next_frame().unwrap_err()) {
        CameraError::Truncated {
            part, wanted, got, ..
        } => assert_eq!((part, wanted, got), ("pixels", 36, 20)),
        other => panic!("{other}"),
    }
}

#[test]
fn a_frame_cut_short_leaves_the_last_whole_frame_as_it_was() {
    let first = frame(0, 0.0, 4, 3);
    let mut bytes = stream(&[first.clone(), frame(1, 0.1, 5, 2)]);
    bytes.truncate(bytes.len() - 7);
    let mut r = RawFrameReader::new(Cursor::new(bytes));
    let mut f = Frame::default();
    r.read_frame(&mut f).unwrap();
    assert_eq!(f, first);
    let err = camera_error(r.read_frame(&mut f).unwrap_err());
    assert!(
        matches!(err, CameraError::Truncated { part: "pixels", .. }),
        "{err}"
    );
    assert_eq!(f, first);
}

#[test]
fn a_damaged_size_on_a_short_stream_allocates_only_what_arrives() {
    // A header claiming the largest image (805 MB of pixels) followed by 10 bytes.
    let mut bytes = stream(&[frame(0, 0.0, 1, 1)]);
    bytes.truncate(RAW_HEADER_LEN);
    bytes[8..12].copy_from_slice(&16384u32.to_le_bytes());
    bytes[12..16].copy_from_slice(&16384u32.to_le_bytes());
    bytes.extend_from_slice(&[0; 10]);
    let mut r = RawFrameReader::new(Cursor::new(bytes));
    let mut f = Frame::default();
    match camera_error(r.read_frame(&mut f).unwrap_err()) {
        CameraError::Truncated { wanted, got, .. } => {
            assert_eq!((wanted, got), (16384 * 16384 * 3, 10))
        }
        other => panic!("{other}"),
    }
    assert!(f.data.capacity() < 1 << 20, "{}", f.data.capacity());
    assert_eq!((f.width, f.height), (0, 0));
}

#[test]
fn corrupt_headers_name_the_fault() {
    let good = stream(&[frame(0, 0.0, 4, 3)]);
    let cases: [(usize, &[u8], &str); 5] = [
        (0, b"XX", "magic"),
        (4, &[2, 0], "version"),
        (6, &[3, 0], "pixel format"),
        (8, &[0, 0, 0, 0], "size"),
        (12, &[0xff, 0xff, 0, 0], "size"),
    ];
    for (at, patch, needle) in cases {
        let mut bytes = good.clone();
        bytes[at..at + patch.len()].copy_from_slice(patch);
        let mut r = RawFrameReader::new(Cursor::new(bytes));
        let e = camera_error(r.next_frame().unwrap_err());
        assert!(
            matches!(
                e,
                CameraError::CorruptHeader {
                    frame: 0,
                    offset: 0,
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string().contains(needle),
            "{e} should mention {needle}"
        );
    }
}

#[test]
fn frames_through_a_file_and_a_socket() {
    let frames = [frame(0, 0.0, 8, 8), frame(1, 0.0167, 8, 8)];
    let bytes = stream(&frames);

    let mut file = tempfile::NamedTempFile::new().unwrap();
    file.write_all(&bytes).unwrap();
    file.flush().unwrap();
    let mut r = RawFrameReader::open(file.path()).unwrap();
    assert_eq!(r.next_frame().unwrap(), frames[0]);
    assert_eq!(r.next_frame().unwrap().seq, 1);
    assert!(matches!(
        camera_error(r.next_frame().unwrap_err()),
        CameraError::EndOfStream { frames: 2 }
    ));

    // A socket delivers the bytes in small, arbitrary pieces.
    let (mut tx, rx) = std::os::unix::net::UnixStream::pair().unwrap();
    let writer = std::thread::spawn(move || {
        for chunk in bytes.chunks(13) {
            tx.write_all(chunk).unwrap();
        }
    });
    let mut r = RawFrameReader::new(rx);
    let mut f = Frame::default();
    r.read_frame(&mut f).unwrap();
    assert_eq!(f, frames[0]);
    r.read_frame(&mut f).unwrap();
    assert_eq!(f.data, frames[1].data);
    writer.join().unwrap();
    assert!(matches!(
        camera_error(r.next_frame().unwrap_err()),
        CameraError::EndOfStream { .. }
    ));
}

#[test]
fn a_missing_file_and_a_malformed_frame_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let e = camera_error(
        RawFrameReader::open(dir.path().join("none.raw"))
            .err()
            .unwrap(),
    );
    assert!(matches!(e, CameraError::Open { .. }), "{e}");

    let mut bad = frame(0, 0.0, 4, 3);
    bad.data.pop();
    let mut w = RawFrameWriter::new(Vec::new());
    assert!(matches!(
        camera_error(w.write_frame(&bad).unwrap_err()),
        CameraError::BadFrame(_)
    ));
    let mut neg = frame(0, -1.0, 4, 3);
    neg.timestamp = -1.0;
    assert!(w.write_frame(&neg).is_err());
    assert!(
        w.into_inner().is_empty(),
        "nothing written for a rejected frame"
    );
}

/// A producer that keeps its end open and sends nothing (a hung camera) makes the read fail as
/// timed out, where it used to block the loop for ever.
#[cfg(unix)]
#[test]
fn a_stalled_stream_fails_the_read_instead_of_blocking() {
    use rig::camera::TimedReader;
    use std::os::unix::net::UnixStream;
    use std::time::Duration;
    let (mut producer, consumer) = UnixStream::pair().unwrap();
    let mut r = RawFrameReader::new(TimedReader::new(consumer, Duration::from_millis(50)));
    // One whole frame arrives and is read; then nothing more, with the producer still there.
    let f = frame(0, 0.0, 4, 2);
    let mut w = RawFrameWriter::new(&mut producer);
    w.write_frame(&f).unwrap();
    w.flush().unwrap();
    let mut got = Frame::default();
    r.read_frame(&mut got).unwrap();
    assert_eq!(got.data, f.data);
    match r.read_frame(&mut got) {
        Err(rig::Error::Camera(rig::error::CameraError::Read { frame, source })) => {
            assert_eq!(frame, 1);
            assert_eq!(source.kind(), std::io::ErrorKind::TimedOut);
        }
        other => panic!("expected a timed-out read, got {other:?}"),
    }
    // The frame read before the stall is intact, and a closed producer is a clean end.
    assert_eq!(got.data, f.data);
    drop(producer);
    let mut r = RawFrameReader::new(TimedReader::new(
        r.into_inner().into_inner(),
        Duration::from_millis(50),
    ));
    assert!(matches!(
        r.read_frame(&mut got),
        Err(rig::Error::Camera(
            rig::error::CameraError::EndOfStream { .. }
        ))
    ));
}
