//! `marblemaze play`: a headless game of the path follower on the built-in default maze reaches the
//! goal, prints the same result for the same seed, and stops at its time cap.

use std::process::Command;

fn play(args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_marblemaze"))
        .arg("play")
        .args(args)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "play {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn the_default_game_reaches_the_goal_and_repeats_exactly() {
    let first = play(&["--seed", "1"]);
    assert_eq!(first["maze"], "A");
    assert_eq!(first["reached_goal"], true, "{first}");
    assert_eq!(first["failures"], 0, "{first}");
    let time = first["time_s"].as_f64().unwrap();
    // The path follower's pace: about 3 cm/s along the 93 cm path.
    assert!((15.0..60.0).contains(&time), "{first}");
    assert_eq!(play(&["--seed", "1"]), first);
    // Every built-in board is playable by the follower.
    for maze in ["B", "tutorial"] {
        let r = play(&["--maze", maze, "--seed", "1"]);
        assert_eq!(r["reached_goal"], true, "{r}");
    }
}

#[test]
fn a_capped_game_ends_at_its_cap_without_the_goal() {
    let r = play(&["--seed", "1", "--max-time", "5"]);
    assert_eq!(r["reached_goal"], false, "{r}");
    let time = r["time_s"].as_f64().unwrap();
    assert!((5.0..5.1).contains(&time), "{r}");
}
