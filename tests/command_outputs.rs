//! The commands replace their output files only with complete new ones, and a maze's name from a
//! user's file cannot steer a file out of `--out`.
//!
//! A file replaced by rename keeps its old bytes under a second (hard) link; one truncated and
//! rewritten in place changes under both names. So each test links the previous run's files
//! to other names first and checks those still hold the old bytes.

use mazesim::maze::Maze;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Puts an "earlier run" file at each of `names` in `dir`, each also linked as `<name>.earlier`.
fn earlier_outputs(dir: &Path, names: &[String]) -> Vec<(PathBuf, PathBuf)> {
    names
        .iter()
        .map(|name| {
            let path = dir.join(name);
            let link = dir.join(format!("{name}.earlier"));
            std::fs::write(&path, format!("earlier {name}")).unwrap();
            std::fs::hard_link(&path, &link).unwrap();
            (path, link)
        })
        .collect()
}

fn assert_replaced_by_rename(outputs: &[(PathBuf, PathBuf)]) {
    for (path, link) in outputs {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let old = format!("earlier {name}").into_bytes();
        assert_eq!(
            std::fs::read(link).unwrap(),
            old,
            "{name} was rewritten in place"
        );
        assert_ne!(std::fs::read(path).unwrap(), old, "{name} was not written");
    }
}

/// No temporary or partial file is left behind.
fn assert_only_outputs(dir: &Path) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            !name.starts_with('.') && !name.contains(".tmp") && !name.ends_with(".partial"),
            "left behind: {name}"
        );
    }
}

fn run(args: &[&str], out: &Path) {
    let output = Command::new(env!("CARGO_BIN_EXE_marblemaze"))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn experiment_replaces_its_outputs_by_rename() {
    let dir = tempfile::tempdir().unwrap();
    let names: Vec<String> = [
        "fig8-games.csv",
        "fig8-summary.txt",
        "fig8-summary.json",
        "fig8.png",
        "fig8-LG-trial0-game1.mcap",
    ]
    .map(String::from)
    .to_vec();
    let outputs = earlier_outputs(dir.path(), &names);
    run(
        &[
            "experiment",
            "fig8",
            "--trials",
            "1",
            "--games",
            "1",
            "--teacher-games",
            "3",
            "--conditions",
            "LG",
            "--threads",
            "1",
        ],
        dir.path(),
    );
    assert_replaced_by_rename(&outputs);
    marblemaze::record::read_recording(&dir.path().join("fig8-LG-trial0-game1.mcap")).unwrap();
    assert_only_outputs(dir.path());
}

#[test]
fn teach_replaces_its_outputs_by_rename_and_keeps_them_in_out() {
    let dir = tempfile::tempdir().unwrap();
    let mut maze = Maze::builtin("tutorial").unwrap();
    // Used unchanged, the name put the recording in `<out>/teacher-../../`, which does not exist.
    maze.name = "../../x".to_string();
    let maze_file = dir.path().join("maze.toml");
    std::fs::write(&maze_file, maze.to_toml_string()).unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let recording = "teacher-.._.._x-001.mcap".to_string();
    let outputs = earlier_outputs(&out, &["teacher.json".to_string(), recording.clone()]);
    run(
        &[
            "teach",
            "--maze",
            maze_file.to_str().unwrap(),
            "--games",
            "1",
        ],
        &out,
    );
    assert_replaced_by_rename(&outputs);
    let rec = marblemaze::record::read_recording(&out.join(&recording)).unwrap();
    assert_eq!(rec.info.maze.name, "../../x");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("teacher.json")).unwrap()).unwrap();
    assert_eq!(summary["games"][0]["file"], recording.as_str());
    assert_only_outputs(&out);
    // Nothing was written outside `--out`.
    let mut outside: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    outside.sort();
    assert_eq!(outside, ["maze.toml", "out"]);
}
