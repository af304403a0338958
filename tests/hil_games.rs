//! Whole games through the simulated rig: the pty servo link, rendered frames, the tracker and
//! the watchdog, with the teacher playing board A.

use marblemaze::hil::{Pacing, Player, SimRigOptions, play_game, simulated_rig};
use mazesim::maze::Maze;
use rig::device::Faults;
use std::time::Instant;

#[test]
fn teacher_reaches_the_goal_on_board_a_through_the_rig() {
    let maze = Maze::builtin("A").unwrap();
    let mut rig = simulated_rig(maze, SimRigOptions::default()).unwrap();
    let t0 = Instant::now();
    let result = play_game(&mut rig.env, Player::Teacher, 1).unwrap();
    let wall = t0.elapsed();
    let stats = rig.env.stats();
    eprintln!(
        "board A through the rig: goal {}, {:.2} s game, {} failures, {} steps in {:.2} s wall ({:.0} Hz), {} servo errors, {} missing frames",
        result.reached_goal,
        result.time_s,
        result.failures,
        stats.steps,
        wall.as_secs_f64(),
        stats.rate_hz(),
        stats.servo_errors,
        stats.missing_frames
    );
    assert!(result.reached_goal, "{result:?}");
    assert!(rig.env.stopped().is_none());
    // Every step went through the pty: one sync write and one sync read each.
    let device = rig.device.stats();
    assert!(
        device.requests >= 2 * stats.steps,
        "{device:?} vs {stats:?}"
    );
    assert_eq!(stats.servo_errors, 0);
}

#[test]
fn teacher_reaches_the_goal_with_one_percent_of_packets_corrupted() {
    let maze = Maze::builtin("A").unwrap();
    let options = SimRigOptions {
        seed: 2,
        faults: Faults {
            corrupt_packets: 0.01,
            ..Faults::default()
        },
        pacing: Pacing::AsFastAsDevices,
        ..SimRigOptions::default()
    };
    let mut rig = simulated_rig(maze, options).unwrap();
    let result = play_game(&mut rig.env, Player::Teacher, 2).unwrap();
    let bus = rig.env.stats();
    let device = rig.device.stats();
    eprintln!("1 % corrupted: {result:?} ... {bus:?} {device:?}");
    assert!(result.reached_goal);
    // Faults were really injected and survived by the bus's retries.
    assert!(device.corrupted_bytes > 0, "{device:?}");
}
