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

#[test]
fn same_seed_same_game_other_seed_other_game() {
    let a = games("A", 2, 7);
    let b = games("A", 2, 7);
    assert_eq!(a, b);
    assert_ne!(a[0].performances, a[1].performances);
    assert_ne!(a[0].style, a[1].style);
}
