//! The maze file format: one test per kind of fault the validation must name, the built-in boards,
//! and the round trip through `to_toml_string`.

use std::path::Path;

use mazesim::error::MazeError;
use mazesim::maze::{FORMAT_VERSION, MAX_ELEMENTS, MAX_MAZE_FILE_BYTES, MAX_OBSTACLES, Maze};

/// A small valid maze; each fault test edits one line of it.
const GOOD: &str = r#"
version = 1
name = "small"
width = 0.2
height = 0.1
start = [0.02, 0.05]
path = [[0.02, 0.05], [0.18, 0.05]]
goal = { center = [0.18, 0.05], radius = 0.01 }

[[walls]]
a = [0.1, 0.0]
b = [0.1, 0.03]
thickness = 0.005

[[holes]]
center = [0.1, 0.085]
radius = 0.0075
"#;

fn with(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "test edit `{from}` not found");
    GOOD.replacen(from, to, 1)
}

fn invalid(text: &str) -> (String, String, String) {
    match Maze::from_toml_str(text, "small.toml") {
        Err(MazeError::Invalid {
            origin,
            field,
            fault,
        }) => (origin, field, fault),
        other => panic!("expected an Invalid error, got {other:?}"),
    }
}

#[test]
fn good_file_loads_with_default_marble_radius() {
    let m = Maze::from_toml_str(GOOD, "small.toml").unwrap();
    assert_eq!(m.marble_radius, 0.006);
    assert_eq!(m.walls.len(), 1);
    assert_eq!(m.holes.len(), 1);
    assert!((m.path_length() - 0.16).abs() < 1e-12);
    assert_eq!(m.all_walls().len(), 5);
}

#[test]
fn wall_off_the_board() {
    let (origin, field, fault) = invalid(&with("b = [0.1, 0.03]", "b = [0.1, -0.03]"));
    assert_eq!(origin, "small.toml");
    assert_eq!(field, "walls[0]");
    assert!(fault.contains("off the board"), "{fault}");
}

#[test]
fn path_crossing_a_wall() {
    // The wall reaches up to y = 0.045, within a marble radius of the path at y = 0.05.
    let (_, field, fault) = invalid(&with("b = [0.1, 0.03]", "b = [0.1, 0.045]"));
    assert_eq!(field, "path[0]..path[1]");
    assert!(fault.contains("crosses walls[0]"), "{fault}");
}

#[test]
fn path_crossing_a_wall_at_an_angle() {
    let (_, field, fault) = invalid(&with(
        "a = [0.1, 0.0]\nb = [0.1, 0.03]",
        "a = [0.08, 0.01]\nb = [0.12, 0.09]",
    ));
    assert_eq!(field, "path[0]..path[1]");
    assert!(fault.contains("crosses walls[0]"), "{fault}");
}

#[test]
fn path_passing_over_a_hole() {
    let (_, field, fault) = invalid(&with("center = [0.1, 0.085]", "center = [0.1, 0.055]"));
    assert_eq!(field, "path[0]..path[1]");
    assert!(fault.contains("over holes[0]"), "{fault}");
}

#[test]
fn path_along_the_border() {
    let (_, field, fault) = invalid(&with(
        "path = [[0.02, 0.05], [0.18, 0.05]]",
        "path = [[0.02, 0.05], [0.02, 0.097], [0.18, 0.05]]",
    ));
    assert_eq!(field, "path[0]..path[1]");
    assert!(fault.contains("top edge"), "{fault}");
}

#[test]
fn start_inside_a_wall() {
    let text = with("start = [0.02, 0.05]", "start = [0.1, 0.02]")
        .replace("path = [[0.02, 0.05]", "path = [[0.1, 0.02]");
    let (_, field, fault) = invalid(&text);
    assert_eq!(field, "start");
    assert!(fault.contains("inside walls[0]"), "{fault}");
}

#[test]
fn start_inside_the_goal() {
    let text = with(
        "goal = { center = [0.18, 0.05], radius = 0.01 }",
        "goal = { center = [0.025, 0.05], radius = 0.01 }",
    )
    .replace("[0.18, 0.05]]", "[0.025, 0.05]]");
    let (_, field, fault) = invalid(&text);
    assert_eq!(field, "start");
    assert!(fault.contains("inside the goal region"), "{fault}");
}

#[test]
fn start_over_a_hole() {
    let text = with("center = [0.1, 0.085]", "center = [0.025, 0.05]");
    let (_, field, fault) = invalid(&text);
    assert_eq!(field, "start");
    assert!(fault.contains("over holes[0]"), "{fault}");
}

#[test]
fn nan_size() {
    let (_, field, fault) = invalid(&with("width = 0.2", "width = nan"));
    assert_eq!(field, "width");
    assert!(fault.contains("NaN"), "{fault}");
}

#[test]
fn a_board_of_a_kilometre_is_refused_by_its_side() {
    let (_, field, fault) = invalid(&with("width = 0.2", "width = 1000.0"));
    assert_eq!(field, "width");
    assert!(fault.contains("larger than a board"), "{fault}");
}

#[test]
fn too_many_walls_or_path_points_are_refused_by_count() {
    let wall = "[[walls]]\na = [0.1, 0.0]\nb = [0.1, 0.03]\nthickness = 0.005\n";
    // GOOD has one wall already.
    let (_, field, fault) = invalid(&format!("{GOOD}{}", wall.repeat(MAX_OBSTACLES)));
    assert_eq!(field, "walls");
    assert!(
        fault.contains(&format!("{} entries", MAX_OBSTACLES + 1)),
        "{fault}"
    );
    let points: Vec<String> = (0..=MAX_ELEMENTS)
        .map(|i| format!("[{}, 0.05]", 0.02 + 0.16 * i as f64 / MAX_ELEMENTS as f64))
        .collect();
    let text = with(
        "path = [[0.02, 0.05], [0.18, 0.05]]",
        &format!("path = [{}]", points.join(", ")),
    );
    let (_, field, _) = invalid(&text);
    assert_eq!(field, "path");
}

#[test]
fn negative_size() {
    let (_, field, fault) = invalid(&with("radius = 0.0075", "radius = -0.0075"));
    assert_eq!(field, "holes[0].radius");
    assert!(fault.contains("positive"), "{fault}");
    let (_, field, _) = invalid(&with("thickness = 0.005", "thickness = 0.0"));
    assert_eq!(field, "walls[0].thickness");
    let (_, field, _) = invalid(&with("height = 0.1", "height = -inf"));
    assert_eq!(field, "height");
}

#[test]
fn missing_key() {
    match Maze::from_toml_str(&with("start = [0.02, 0.05]\n", ""), "small.toml") {
        Err(e @ MazeError::Parse { .. }) => {
            let msg = e.to_string();
            assert!(msg.starts_with("small.toml: "), "{msg}");
            assert!(msg.contains("missing field `start`"), "{msg}");
        }
        other => panic!("expected a Parse error, got {other:?}"),
    }
}

#[test]
fn unknown_key() {
    match Maze::from_toml_str(
        &with("thickness = 0.005", "thickness = 0.005\ncolour = \"red\""),
        "small.toml",
    ) {
        Err(e @ MazeError::Parse { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("unknown field `colour`"), "{msg}");
            assert!(
                msg.contains("line"),
                "the message should point at the line: {msg}"
            );
        }
        other => panic!("expected a Parse error, got {other:?}"),
    }
}

#[test]
fn wrong_version() {
    match Maze::from_toml_str(
        &with("version = 1", "version = 2\nnew_key = 3"),
        "small.toml",
    ) {
        Err(MazeError::Version {
            origin,
            found,
            supported,
        }) => {
            assert_eq!(origin, "small.toml");
            assert_eq!(found, "2");
            assert_eq!(supported, FORMAT_VERSION);
        }
        other => panic!("expected a Version error, got {other:?}"),
    }
    assert!(matches!(
        Maze::from_toml_str(&with("version = 1\n", ""), "small.toml"),
        Err(MazeError::Parse { message, .. }) if message.contains("version")
    ));
}

#[test]
fn not_toml_at_all() {
    assert!(matches!(
        Maze::from_toml_str("width = [", "x.toml"),
        Err(MazeError::Parse { .. })
    ));
    assert!(matches!(
        Maze::from_toml_str("", "x.toml"),
        Err(MazeError::Parse { .. })
    ));
}

#[test]
fn path_must_join_start_and_goal() {
    let (_, field, _) = invalid(&with(
        "path = [[0.02, 0.05], [0.18, 0.05]]",
        "path = [[0.02, 0.05], [0.15, 0.05]]",
    ));
    assert_eq!(field, "path[1]");
    let (_, field, _) = invalid(&with(
        "path = [[0.02, 0.05], [0.18, 0.05]]",
        "path = [[0.05, 0.05], [0.18, 0.05]]",
    ));
    assert_eq!(field, "path[0]");
    let (_, field, _) = invalid(&with(
        "path = [[0.02, 0.05], [0.18, 0.05]]",
        "path = [[0.02, 0.05]]",
    ));
    assert_eq!(field, "path");
}

#[test]
fn missing_file_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nope.toml");
    match Maze::load(&p) {
        Err(e @ MazeError::Io { .. }) => assert!(e.to_string().contains("nope.toml")),
        other => panic!("expected an Io error, got {other:?}"),
    }
    std::fs::write(&p, GOOD).unwrap();
    assert_eq!(Maze::resolve(p.to_str().unwrap()).unwrap().name, "small");
}

#[test]
fn only_a_regular_file_of_bounded_size_is_read() {
    let dir = tempfile::tempdir().unwrap();
    // A directory, and a device that never ends.
    for p in [dir.path(), Path::new("/dev/zero")] {
        if !p.exists() {
            continue;
        }
        match Maze::load(p) {
            Err(e @ MazeError::Io { .. }) => {
                assert!(e.to_string().contains("not a regular file"), "{e}")
            }
            other => panic!("{}: expected an Io error, got {other:?}", p.display()),
        }
    }
    let big = dir.path().join("big.toml");
    let mut text = String::from(GOOD);
    text.push('\n');
    text.push_str(&"#".repeat(MAX_MAZE_FILE_BYTES as usize));
    std::fs::write(&big, text).unwrap();
    match Maze::load(&big) {
        Err(e @ MazeError::Io { .. }) => assert!(e.to_string().contains("larger than"), "{e}"),
        other => panic!("expected an Io error, got {other:?}"),
    }
}

#[test]
fn builtins_load_and_round_trip() {
    assert_eq!(Maze::builtin_names()[0], "A");
    for name in Maze::builtin_names() {
        let m = Maze::builtin(name).unwrap();
        assert_eq!(&m.name, name);
        let back = Maze::from_toml_str(&m.to_toml_string(), "round-trip").unwrap();
        assert_eq!(back, m);
        assert!(m.validate().is_ok());
    }
    assert_eq!(Maze::builtin("a").unwrap().name, "A");
    assert_eq!(Maze::resolve("Tutorial").unwrap().name, "tutorial");
    assert!(matches!(
        Maze::builtin("Z"),
        Err(MazeError::UnknownBuiltin { .. })
    ));
}

#[test]
fn builtin_boards_are_brio_size_and_playable() {
    for name in ["A", "B"] {
        let m = Maze::builtin(name).unwrap();
        assert_eq!((m.width, m.height), (0.276, 0.231));
        assert_eq!(m.marble_radius, 0.006);
        assert!(
            (8..=10).contains(&m.holes.len()),
            "{name}: {} holes",
            m.holes.len()
        );
        assert!(m.walls.iter().all(|w| w.thickness == 0.005));
        assert!(m.holes.iter().all(|h| h.radius == 0.0075));
        assert!(m.path_length() > 0.6, "{name}: path {} m", m.path_length());
    }
    for name in Maze::builtin_names() {
        let m = Maze::builtin(name).unwrap();
        // The path keeps a marble radius plus 2 mm from every hole's rim, and 2 mm more than a
        // marble radius from every wall: a controller following it has room to spare.
        for s in m.path.windows(2) {
            for h in &m.holes {
                let d = mazesim::maze::point_segment_distance(h.center, s[0], s[1]);
                assert!(
                    d >= h.radius + m.marble_radius + 0.002,
                    "{name}: path {d} m from a hole centre"
                );
            }
            for w in m.all_walls() {
                let d = w.distance_to_segment(s[0], s[1]);
                assert!(
                    d >= m.marble_radius + 0.002,
                    "{name}: path {d} m from a wall"
                );
            }
        }
    }
}

mod never_panics {
    use super::GOOD;
    use mazesim::maze::Maze;
    use proptest::prelude::*;

    /// Numbers a hand-edited file may hold, good and bad.
    fn number() -> impl Strategy<Value = String> {
        prop_oneof![
            (-1.0f64..1.0).prop_map(|v| format!("{v}")),
            Just("nan".to_string()),
            Just("-inf".to_string()),
            Just("0".to_string()),
            Just("1e308".to_string()),
            Just("\"text\"".to_string()),
            Just("[]".to_string()),
        ]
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
        #![proptest_config(fixed_seed(256))]

        /// Any number of the example file replaced by any value: an error or a maze, no panic.
        #[test]
        fn mutated_numbers(which in 0usize..40, value in number()) {
            let mut count = 0;
            let mut out = String::new();
            let mut chars = GOOD.chars().peekable();
            while let Some(c) = chars.next() {
                let starts_number = c.is_ascii_digit() && !out.ends_with(|p: char| p.is_ascii_alphanumeric() || p == '.');
                if starts_number {
                    let mut lit = c.to_string();
                    while let Some(&n) = chars.peek() {
                        if n.is_ascii_digit() || n == '.' { lit.push(n); chars.next(); } else { break; }
                    }
                    out += if count == which { &value } else { &lit };
                    count += 1;
                } else {
                    out.push(c);
                }
            }
            // `which` picks among the file's numbers: every case replaces one.
            prop_assume!(which < count);
            if let Ok(m) = Maze::from_toml_str(&out, "fuzz.toml") {
                prop_assert!(m.validate().is_ok());
            }
        }

        /// Every prefix of the example file: an error or a maze, no panic.
        #[test]
        fn truncated(len in 0usize..400) {
            // Every length from empty to whole, none past the end (the file is shorter than 400).
            let len = len % (GOOD.chars().count() + 1);
            let cut: String = GOOD.chars().take(len).collect();
            let _ = Maze::from_toml_str(&cut, "cut.toml");
        }
    }
}

#[test]
fn a_maze_read_with_serde_is_checked_as_a_file_is() {
    let maze = Maze::builtin("A").unwrap();
    let json = serde_json::to_string(&maze).unwrap();
    assert_eq!(serde_json::from_str::<Maze>(&json).unwrap(), maze);
    let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
    value["path"] = serde_json::json!([[0.02, 0.02]]);
    let err = serde_json::from_value::<Maze>(value).unwrap_err();
    assert!(err.to_string().contains("path"), "{err}");
}
