//! Same seed, same commands: bit-identical games. And the sensor: noisy position, noisier velocity.

use mazesim::maze::Maze;
use mazesim::sim::{SimConfig, Simulator};
use mazesim::units::deg_to_rad;
use mazesim::{BoardAngles, Point2};

/// A command that depends on what the robot sees, so the sensor's noise feeds back into the game.
fn command(s: &Simulator, k: usize) -> BoardAngles {
    let o = s.observation();
    let t = k as f64 / 60.0;
    let a = deg_to_rad(6.0);
    BoardAngles::new(
        a * (1.3 * t).sin() - 2.0 * o.velocity.x,
        a * (0.9 * t).cos() - 2.0 * o.velocity.y,
    )
}

fn bits(p: Point2) -> (u64, u64) {
    (p.x.to_bits(), p.y.to_bits())
}

fn run(seed: u64, reuse: Option<&mut Simulator>) -> Vec<((u64, u64), (u64, u64))> {
    let maze = Maze::builtin("A").unwrap();
    let mut fresh;
    let s = match reuse {
        Some(s) => {
            s.reset(seed);
            s
        }
        None => {
            let config = SimConfig::for_maze(&maze);
            fresh = Simulator::new(maze, config, seed).unwrap();
            &mut fresh
        }
    };
    let mut out = vec![];
    for k in 0..1200 {
        let c = command(s, k);
        s.step(c);
        out.push((
            bits(s.true_state().position),
            bits(s.observation().position),
        ));
    }
    out
}

#[test]
fn one_seed_gives_a_bit_identical_trajectory() {
    let a = run(11, None);
    let b = run(11, None);
    assert_eq!(a, b);
    // reset() replays the same game too.
    let maze = Maze::builtin("A").unwrap();
    let config = SimConfig::for_maze(&maze);
    let mut s = Simulator::new(maze, config, 99).unwrap();
    for _ in 0..100 {
        s.step(BoardAngles::new(0.1, 0.1));
    }
    let c = run(11, Some(&mut s));
    assert_eq!(a, c);
    // Another seed: other noise, another game.
    let d = run(12, None);
    assert_ne!(a, d);
}

#[test]
fn velocity_is_noisier_than_position() {
    let maze = Maze::builtin("A").unwrap();
    let config = SimConfig::for_maze(&maze);
    let sigma = config.sensor.position_noise;
    let mut s = Simulator::new(maze, config, 5).unwrap();
    // A marble at rest on the level board: everything the sensor reports is noise.
    let (mut sp, mut sv, n) = (0.0, 0.0, 600);
    for _ in 0..n {
        s.step(BoardAngles::LEVEL);
        let o = s.observation();
        let t = s.true_state();
        sp += (o.position - t.position).norm_squared() / 2.0;
        sv += o.velocity.norm_squared() / 2.0;
    }
    let pos_rms = (sp / n as f64).sqrt();
    let vel_rms = (sv / n as f64).sqrt();
    // The filter removes some of the 0.5 mm noise; differencing at 60 Hz makes the velocity noise,
    // in cm/s, more than ten times the position noise in cm (the paper's query units).
    assert!(
        pos_rms < sigma && pos_rms > 0.3 * sigma,
        "position rms {pos_rms}"
    );
    assert!(
        vel_rms > 10.0 * pos_rms,
        "velocity rms {vel_rms} vs position rms {pos_rms}"
    );
    assert!(
        vel_rms > 0.003 && vel_rms < 0.02,
        "velocity rms {vel_rms} m/s"
    );
}
