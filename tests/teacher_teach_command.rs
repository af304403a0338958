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
        // The performances the recording holds are the teacher's own, field for field.
        assert!(!rec.performed.is_empty());
        assert_eq!(
            serde_json::to_value(&rec.performed).unwrap(),
            g["performances"]
        );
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
        let periods = (end * 60.0).round() as usize;
        assert!(
            rec.steps.len().abs_diff(periods) <= 1,
            "{} steps for {periods} control periods",
            rec.steps.len()
        );
        // Every step one control period after the one before; the last ends with the game,
        // which can be a physics tick into its period.
        let times: Vec<f64> = rec.steps.iter().map(|s| s.observation.time).collect();
        let pairs: Vec<&[f64]> = times.windows(2).collect();
        let (last, whole) = pairs.split_last().unwrap();
        for w in whole {
            let dt = w[1] - w[0];
            assert!((dt - 1.0 / 60.0).abs() < 1e-9, "a step of {dt} s");
        }
        let dt = last[1] - last[0];
        assert!(
            dt > 0.0 && dt <= 1.0 / 60.0 + 1e-9,
            "the last step took {dt} s"
        );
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
