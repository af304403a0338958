//! A process killed in the middle of recording leaves a file from which everything but at most
//! the last second reads back, and leaves an earlier recording at the same path whole.
//!
//! The test runs itself as the recording child: `recording_child`, started with
//! `MARBLEMAZE_RECORD_CHILD` naming a file, records a slow game there, printing each step's game
//! time, until the parent kills it.

mod record_support;

use marblemaze::record::{Recorder, read_recording, read_recovering};
use record_support::{info, play, simulator};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CHILD_ENV: &str = "MARBLEMAZE_RECORD_CHILD";
const SEED: u64 = 33;

/// Record a game into `path`, printing "recorded <t>" after every step.
fn record(path: &Path, steps: usize, pause: Duration) -> usize {
    let mut rec = Recorder::create(path, &info(&simulator(SEED), SEED)).unwrap();
    let (sim, game) = play(SEED, steps, Some(&mut rec), |t| {
        println!("recorded {t:.6}");
        std::thread::sleep(pause);
    });
    rec.finish(Some(&sim.result())).unwrap();
    game.steps.len()
}

/// The child's body. Run alone (no `MARBLEMAZE_RECORD_CHILD`), it records a short game to the
/// end and checks that it reads back whole.
#[test]
fn recording_child() {
    match std::env::var_os(CHILD_ENV) {
        // Long enough that the parent always kills it first.
        Some(path) => {
            record(Path::new(&path), 60 * 300, Duration::from_millis(3));
        }
        None => {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("whole.mcap");
            let n = record(&path, 90, Duration::ZERO);
            assert_eq!(read_recording(&path).unwrap().steps.len(), n);
            assert!(!Recorder::partial_path(&path).exists());
        }
    }
}

#[test]
fn a_killed_recorder_leaves_a_file_that_reads_back_but_for_the_last_second() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    // A finished recording from an earlier run, which the killed one must not destroy.
    let earlier = record(&path, 30, Duration::ZERO);
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "recording_child",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut last_reported = 0.0f64;
    let started = Instant::now();
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(t) = line.strip_prefix("recorded ") {
            last_reported = t.trim().parse().unwrap();
        }
        // Kill it a few seconds into the game, at whatever point of a chunk it is.
        if last_reported >= 4.0 {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the child is too slow"
        );
    }
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the child finished before it was killed");
    assert!(
        last_reported >= 4.0,
        "the child stopped early, at {last_reported} s"
    );

    // The earlier recording is untouched.
    assert_eq!(read_recording(&path).unwrap().steps.len(), earlier);

    // The killed game's log is unfinished, and says so.
    let partial = Recorder::partial_path(&path);
    let err = read_recording(&partial).unwrap_err();
    assert!(err.is_truncated(), "{err}");
    assert!(err.to_string().contains("truncated"), "{err}");

    // Everything but the last second is there, and it is the game that was played.
    let got = read_recovering(&partial).unwrap();
    assert!(got.damage.as_ref().is_some_and(|d| d.is_truncated()));
    let got_until = got.recording.duration();
    assert!(
        got_until >= last_reported - 1.0,
        "read back until {got_until} s, the child had recorded until {last_reported} s"
    );
    let n = got.recording.steps.len();
    let (_, replay) = play::<std::io::Cursor<Vec<u8>>>(SEED, n, None, |_| {});
    assert_eq!(got.recording.steps, replay.steps);
    assert_eq!(got.recording.info.seed, SEED);
}
