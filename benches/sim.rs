//! Simulator speed: one physics tick, one control step, and a whole 40-second game on board A
//! played by the built-in path follower. Target: the game in ≤ 20 ms on one core (≥ 2000× real
//! time). Figures and the machine they were measured on are in the README.
//!
//! Run: `cargo bench --bench sim`.

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use marblemaze::control::PathFollower;
use mazesim::maze::Maze;
use mazesim::physics::BoardPhysics;
use mazesim::sim::{SimConfig, Simulator};
use mazesim::{BoardAngles, Point2};
use std::hint::black_box;

/// Simulated seconds in the game benchmark.
const GAME_SECONDS: f64 = 40.0;

fn board_a() -> (Maze, SimConfig) {
    let maze = Maze::builtin("A").expect("board A is built in");
    let config = SimConfig::for_maze(&maze);
    (maze, config)
}

/// A slowly turning tilt that keeps the marble rolling into walls and corners.
fn wobble(k: usize) -> BoardAngles {
    let t = k as f64 / 240.0;
    BoardAngles::new(0.12 * (0.9 * t).sin(), 0.12 * (0.61 * t).cos())
}

fn physics_tick(c: &mut Criterion) {
    let (maze, config) = board_a();
    let mut group = c.benchmark_group("physics");
    group.throughput(Throughput::Elements(1));
    let dt = 1.0 / config.physics_hz;
    let mut physics =
        BoardPhysics::new(&maze, config.marble, dt, maze.start).expect("board A's physics");
    let mut k = 0usize;
    group.bench_function("tick_board_A", |b| {
        b.iter(|| {
            k += 1;
            physics.step(black_box(wobble(k)));
            if !(physics.position().x > 0.0 && physics.position().x < maze.width) {
                physics
                    .place(Point2::new(0.05, 0.05), mazesim::Vec2::zeros())
                    .expect("a finite point");
            }
        })
    });
    group.finish();
}

fn control_step(c: &mut Criterion) {
    let (maze, config) = board_a();
    let mut group = c.benchmark_group("sim");
    group.throughput(Throughput::Elements(1));
    let mut sim = Simulator::new(maze, config, 1).expect("valid simulator");
    sim.set_recording(false);
    let mut k = 0usize;
    group.bench_function("control_step_board_A", |b| {
        b.iter(|| {
            k += 1;
            if sim.is_done() {
                sim.reset(k as u64);
            }
            black_box(sim.step(black_box(wobble(4 * k))));
        })
    });
    group.finish();
}

fn whole_game(c: &mut Criterion) {
    let (maze, config) = board_a();
    let player = PathFollower::default();
    let steps = (GAME_SECONDS * config.control_hz).round() as usize;
    let mut group = c.benchmark_group("game");
    group.sample_size(20);
    group.bench_function("40s_board_A_path_follower", |b| {
        b.iter_batched(
            || {
                let mut sim = Simulator::new(maze.clone(), config, 1).expect("valid simulator");
                sim.set_recording(false);
                sim
            },
            |mut sim| {
                // 40 simulated seconds; a game that ends sooner is followed by a new one.
                let mut seed = 1;
                for _ in 0..steps {
                    if sim.is_done() {
                        seed += 1;
                        sim.reset(seed);
                    }
                    let command = player.command(&sim.observation(), sim.distance_table());
                    sim.step(command);
                }
                black_box(sim.result().time_s)
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group! {
    name = benches;
    // No plots: they need a system font, and the figures are what matter.
    config = Criterion::default().without_plots();
    targets = physics_tick, control_step, whole_game
}
criterion_main!(benches);
