//! The teacher plays whole games from start to goal: without a failure in at least 95 % of seeded
//! games on boards A and B (and on the tutorial board), at an average marble velocity of at
//! least 5 cm/s, and the same seed plays the same game.

use marblemaze::primitive::Primitive;
use marblemaze::teacher::{TeacherGame, TeacherParams, play_games};
use mazesim::maze::Maze;
use mazesim::sim::{SimConfig, Simulator};

fn games(maze: &str, n: usize, seed: u64) -> Vec<TeacherGame> {
    let maze = Maze::builtin(maze).unwrap();
    let mut sim = Simulator::new(maze.clone(), SimConfig::for_maze(&maze), 0).unwrap();
    sim.set_recording(false);
    play_games(&mut sim, TeacherParams::default(), n, seed).unwrap()
}

fn report(name: &str, games: &[TeacherGame]) -> (f64, f64) {
    let mut counts = [0usize; 5];
    for g in games {
        for (c, k) in counts.iter_mut().zip(g.counts()) {
            *c += k;
        }
        let reasons: Vec<String> = g
            .performances
            .iter()
            .filter(|p| p.end_reason.is_failure())
            .map(|p| {
                format!(
                    "{} {} at ({:.3}, {:.3}) t={:.1}",
                    p.primitive, p.end_reason, p.end.position.x, p.end.position.y, p.end_time
                )
            })
            .collect();
        println!(
            "{name} seed {:>20}: goal {} failures {} time {:5.1} s  v {:4.1} cm/s  {:?} {}",
            g.seed,
            g.result.reached_goal,
            g.result.failures,
            g.result.time_s,
            g.result.avg_velocity_cm_s(),
            g.counts(),
            reasons.join("; ")
        );
    }
    let ok = games.iter().filter(|g| g.flawless()).count() as f64 / games.len() as f64;
    let v = games
        .iter()
        .map(|g| g.result.avg_velocity_cm_s())
        .sum::<f64>()
        / games.len() as f64;
    let names: Vec<String> = Primitive::ALL
        .iter()
        .zip(counts)
        .map(|(p, c)| format!("{p}: {c}"))
        .collect();
    println!(
        "{name}: {:.0} % without failure, mean velocity {v:.2} cm/s, {}",
        ok * 100.0,
        names.join(", ")
    );
    (ok, v)
}

#[test]
fn board_a_twenty_games_without_failure_at_five_cm_per_s() {
    let g = games("A", 20, 1);
    let (ok, v) = report("A", &g);
    assert!(
        ok >= 0.95,
        "only {:.0} % of games on A without failure",
        ok * 100.0
    );
    assert!(v >= 5.0, "mean velocity on A {v:.2} cm/s < 5");
}

#[test]
fn board_b_twenty_games_without_failure_at_five_cm_per_s() {
    let g = games("B", 20, 2);
    let (ok, v) = report("B", &g);
    assert!(
        ok >= 0.95,
        "only {:.0} % of games on B without failure",
        ok * 100.0
    );
    assert!(v >= 5.0, "mean velocity on B {v:.2} cm/s < 5");
}

#[test]
fn tutorial_board_games_without_failure() {
    let g = games("tutorial", 10, 3);
    let (ok, _) = report("tutorial", &g);
    assert!(
        ok >= 0.9,
        "only {:.0} % of games on the tutorial board without failure",
        ok * 100.0
    );
}

/// A layout none of the code was written for, loaded from a file as a user would give it.
const USER_MAZE: &str = r#"
version = 1
name = "user"
width = 0.22
height = 0.18
marble_radius = 0.006
start = [0.02, 0.15]
path = [[0.02, 0.15], [0.19, 0.15], [0.19, 0.095], [0.10, 0.095], [0.10, 0.03], [0.17, 0.03]]
goal = { center = [0.17, 0.03], radius = 0.012 }
[[walls]]
a = [0.0, 0.12]
b = [0.15, 0.12]
thickness = 0.005
[[walls]]
a = [0.07, 0.0]
b = [0.07, 0.07]
thickness = 0.005
[[holes]]
center = [0.10, 0.168]
radius = 0.0075
[[holes]]
center = [0.05, 0.095]
radius = 0.0075
"#;

#[test]
fn a_users_maze_file_twenty_games_without_failure() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("user.toml");
    std::fs::write(&file, USER_MAZE).unwrap();
    let maze = Maze::load(&file).unwrap();
    let mut sim = Simulator::new(maze.clone(), SimConfig::for_maze(&maze), 0).unwrap();
    sim.set_recording(false);
    let g = play_games(&mut sim, TeacherParams::default(), 20, 4).unwrap();
    let (ok, _) = report("user", &g);
    assert!(
        ok >= 0.95,
        "only {:.0} % of games on the user's maze without failure",
        ok * 100.0
    );
}

#[test]
fn same_seed_same_game_other_seed_other_game() {
    let a = games("A", 2, 7);
    let b = games("A", 2, 7);
    assert_eq!(a, b);
    assert_ne!(a[0].performances, a[1].performances);
    assert_ne!(a[0].style, a[1].style);
}
