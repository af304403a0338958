//! `marblemaze teach` writes one MCAP recording per game that reads back into the same games:
//! every control period, the teacher's own primitive labels and the result.

use marblemaze::record::read_recording;
use std::process::Command;

#[test]
fn teach_writes_recorded_games_that_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_marblemaze"))
        .args([
            "teach", "--maze", "tutorial", "--games", "2", "--seed", "3", "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("teacher.json")).unwrap())
            .unwrap();
    let games = summary["games"].as_array().unwrap();
    assert_eq!(games.len(), 2);
    for g in games {
        let file = dir.path().join(g["file"].as_str().unwrap());
        let rec = read_recording(&file).unwrap();
        assert_eq!(rec.info.player, "teacher");
        assert_eq!(rec.info.seed, g["seed"].as_u64().unwrap());
        let labels = g["performances"].as_array().unwrap();
        assert_eq!(rec.performed.len(), labels.len());
        assert!(!rec.performed.is_empty());
        let result = rec.result.clone().unwrap();
        assert!(result.reached_goal);
        assert_eq!(result.reached_goal, g["reached_goal"].as_bool().unwrap());
        // One step per control period of the game, the last one at the game's end.
        let end = rec.performed.last().unwrap().end_time;
        assert!(
            (rec.duration() - end).abs() < 0.02,
            "{} vs {end}",
            rec.duration()
        );
        assert!(rec.steps.len() as f64 >= end * 60.0 - 1.0);
    }
}

#[test]
fn teach_names_a_missing_maze_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_marblemaze"))
        .args([
            "teach",
            "--maze",
            "no-such-maze.toml",
            "--games",
            "1",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such-maze.toml"), "{err}");
}
