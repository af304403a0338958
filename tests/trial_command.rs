//! The main job, `marblemaze trial`: one learning trial on the built-in default maze, headless —
//! the teacher's games observed, then games without and with practice — repeats exactly for a
//! seed, summarises the right windows, and refuses a condition it does not know by name.

use std::process::{Command, Output};

fn trial(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_marblemaze"))
        .arg("trial")
        .args(args)
        .output()
        .unwrap()
}

fn trial_json(args: &[&str]) -> serde_json::Value {
    let out = trial(&[args, &["--json"]].concat());
    assert!(
        out.status.success(),
        "trial {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_short_trial_observes_then_practises_and_repeats_exactly() {
    let args = ["--games", "24", "--practice-from", "13", "--window", "12"];
    let first = trial_json(&args);
    assert_eq!(first["maze"], "A");
    assert_eq!(first["condition"], "LG");
    assert_eq!(first["teacher_games"], 20, "{first}");
    let rows = first["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 24);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r["game"], i + 1);
        assert_eq!(r["practice"], i + 1 >= 13, "{r}");
        assert!(r["time_s"].as_f64().unwrap() > 0.0, "{r}");
    }
    let windows = first["windows"].as_array().unwrap();
    let spans: Vec<(u64, u64)> = windows
        .iter()
        .map(|w| {
            (
                w["first_game"].as_u64().unwrap(),
                w["last_game"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(spans, [(1, 12), (13, 24)]);
    // Each window's mean is the mean of its games.
    let mean: f64 = rows[..12]
        .iter()
        .map(|r| r["time_s"].as_f64().unwrap())
        .sum::<f64>()
        / 12.0;
    let reported = windows[0]["time_mean_s"].as_f64().unwrap();
    assert!((reported - mean).abs() < 1e-9, "{reported} vs {mean}");
    assert_eq!(
        trial_json(&args),
        first,
        "the same seed plays the same trial"
    );

    let text = trial(&args);
    assert!(text.status.success());
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(text.contains("trial on A: LG, 24 games"), "{text}");
    let row = |span: &str| {
        text.lines()
            .find(|l| l.trim_start().starts_with(span))
            .unwrap_or_else(|| panic!("no row {span} in {text}"))
    };
    assert!(row("1-12").ends_with("observation only"), "{text}");
    assert!(row("13-24").ends_with("practice"), "{text}");
}

#[test]
fn an_unknown_condition_or_an_empty_window_is_refused_by_name() {
    let out = trial(&["--condition", "XY"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown condition `XY`"), "{err}");
    let out = trial(&["--window", "0"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--window"), "{err}");
}
