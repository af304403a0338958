//! The loop's watchdog on the simulated rig: a servo link closed mid-game and a loop that runs
//! late both stop the rig with the board commanded level, the error reported and the MCAP log
//! readable up to the stop.

use marblemaze::control::PathFollower;
use marblemaze::env::{EnvError, Environment};
use marblemaze::hil::{HilError, Pacing, SimRigOptions, SimulatedRig, Trip, simulated_rig};
use marblemaze::record::read_recording;
use mazesim::geometry::BoardAngles;
use mazesim::maze::Maze;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn options(pacing: Pacing) -> SimRigOptions {
    SimRigOptions {
        seed: 3,
        pacing,
        width: 320,
        height: 180,
        ..SimRigOptions::default()
    }
}

/// A simulated rig on board A that stops when the flag is set, recording to `log`, its game
/// started.
fn interruptible_recorded_game(log: &Path) -> (SimulatedRig, Arc<AtomicBool>) {
    let maze = Maze::builtin("A").unwrap();
    let mut rig = simulated_rig(maze, options(Pacing::AsFastAsDevices)).unwrap();
    let interrupt = Arc::new(AtomicBool::new(false));
    rig.env.stop_when(interrupt.clone());
    rig.env.record_to(log, "follow", 3, "interrupted").unwrap();
    rig.env.new_game(3).unwrap();
    (rig, interrupt)
}

fn watchdog_trip(err: EnvError) -> Trip {
    match err {
        EnvError::Device(source) => match source.downcast::<HilError>() {
            Ok(e) => match *e {
                HilError::Watchdog { trip, .. } => trip,
                other => panic!("expected a watchdog stop, got {other}"),
            },
            Err(other) => panic!("expected a rig error, got {other}"),
        },
        other => panic!("expected a device error, got {other}"),
    }
}

#[test]
fn port_closed_mid_game_stops_at_the_next_step_level_and_logged() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("closed.mcap");
    let maze = Maze::builtin("A").unwrap();
    let mut rig = simulated_rig(maze, options(Pacing::AsFastAsDevices)).unwrap();
    rig.env
        .record_to(&log, "follow", 3, "port closed mid-game")
        .unwrap();
    rig.env.new_game(3).unwrap();
    let follower = PathFollower::default();
    let mut tilted = false;
    for _ in 0..120 {
        let command = follower.command(&rig.env.observe(), rig.env.distance_table());
        rig.env.step(command).unwrap();
        tilted |= rig.env.last_sent().angles != BoardAngles::LEVEL;
    }
    assert!(
        tilted,
        "the player must have tilted the board before the cut"
    );
    let steps_before = rig.env.stats().steps;
    let time_before = rig.env.observe().time;

    rig.device.close_port();
    let cut = Instant::now();
    // The first step after the cut stops the rig: it is the one whose command finds the link
    // gone, so the rig is made safe within one control period of game time (the issue's
    // 100 ms are six of them) and without waiting out any timeout.
    let err = match rig
        .env
        .step(follower.command(&rig.env.observe(), rig.env.distance_table()))
    {
        Ok(_) => panic!("a step after the link was closed went on"),
        Err(e) => e,
    };
    let returned = Instant::now();
    // Stopped by the command it could not send, before a new frame was even taken.
    let (_, stopped_at) = rig.env.stopped().cloned().expect("a stopped rig says why");
    assert_eq!(stopped_at, time_before);
    let made_safe = rig.env.made_safe_at().expect("a stopped rig was made safe");
    assert!(cut <= made_safe && made_safe <= returned);
    // What it took here, for the record (a busy machine stretches it; behaviour is above).
    eprintln!(
        "port closed: safe after {:?}, the step returned after {:?}: {err}",
        made_safe.duration_since(cut),
        returned.duration_since(cut)
    );
    let message = err.to_string();
    let trip = watchdog_trip(err);
    // The simulated link reports a closed port at once: never three timeouts in a row.
    assert!(matches!(trip, Trip::LinkClosed { .. }), "{trip:?}");
    assert!(message.contains("servo"), "{message}");
    // The last command sent is level, and the rig refuses to go on.
    assert_eq!(rig.env.last_sent().angles, BoardAngles::LEVEL);
    assert!(rig.env.is_done());
    assert!(rig.env.step(BoardAngles::LEVEL).is_err());

    // The log holds every step up to the stop, and nothing after it.
    let rec = read_recording(&log).unwrap();
    let steps = rec.steps.len() as u64;
    assert!(steps >= steps_before, "{steps} < {steps_before}");
    assert!(steps <= rig.env.stats().steps);
    let last = rec.steps.last().unwrap().observation.time;
    assert!(last >= time_before - 1e-9 && last <= rig.env.observe().time + 1e-9);
    assert!(rec.result.is_none(), "a stopped game has no result");
}

#[test]
fn a_late_real_time_loop_is_stopped_with_the_board_level() {
    let maze = Maze::builtin("A").unwrap();
    let mut rig = simulated_rig(maze, options(Pacing::RealTime)).unwrap();
    rig.env.new_game(4).unwrap();
    // One step to start the loop's clock (one late iteration alone, as a busy machine may give,
    // does not trip the rule; that frames on time pass it is the watchdog's unit test).
    rig.env.step(BoardAngles::new(0.02, 0.0)).unwrap();
    // Then a player that thinks for 40 ms per decision (over 1.5 periods of 16.7 ms).
    let started = Instant::now();
    let err = loop {
        std::thread::sleep(Duration::from_millis(40));
        if let Err(e) = rig.env.step(BoardAngles::new(0.02, 0.0)) {
            break e;
        }
        assert!(started.elapsed() < Duration::from_secs(2), "never stopped");
    };
    match watchdog_trip(err) {
        Trip::LoopLate {
            iterations, limit, ..
        } => {
            assert_eq!(iterations, 3);
            assert_eq!(limit, Duration::from_secs_f64(1.5 / 60.0));
        }
        other => panic!("expected a lateness stop, got {other:?}"),
    }
    assert_eq!(rig.env.last_sent().angles, BoardAngles::LEVEL);
    assert!(rig.env.last_sent().delivered);
    // Torque is off on both servos.
    for id in [1, 2] {
        let table = rig.device.table(id).unwrap();
        assert_eq!(
            table[usize::from(rig::device::control_table::TORQUE_ENABLE)],
            0
        );
    }
}

#[test]
fn a_marble_out_of_sight_stops_the_rig() {
    let maze = Maze::builtin("A").unwrap();
    let mut rig = simulated_rig(maze, options(Pacing::AsFastAsDevices)).unwrap();
    rig.env.new_game(5).unwrap();
    rig.env.step(BoardAngles::LEVEL).unwrap();
    // Lift the marble off the board: the camera sees an empty board from now on.
    rig.world.with_sim(|s| {
        s.place_marble(
            mazesim::geometry::Point2::new(-1.0, -1.0),
            mazesim::geometry::Vec2::zeros(),
        )
        .unwrap()
    });
    let mut frames = 0;
    let err = loop {
        frames += 1;
        if let Err(e) = rig.env.step(BoardAngles::LEVEL) {
            break e;
        }
        assert!(frames < 100, "never stopped");
    };
    assert_eq!(watchdog_trip(err), Trip::MarbleLost { frames: 30 });
    assert_eq!(frames, 30);
    assert_eq!(rig.env.last_sent().angles, BoardAngles::LEVEL);
}

#[test]
fn an_interrupt_stops_the_rig_level_with_torque_off_and_the_log_finished() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("interrupted.mcap");
    let (mut rig, interrupt) = interruptible_recorded_game(&log);
    let follower = PathFollower::default();
    for _ in 0..60 {
        let command = follower.command(&rig.env.observe(), rig.env.distance_table());
        rig.env.step(command).unwrap();
    }
    assert_eq!(
        rig.device.table(1).unwrap()[64],
        1,
        "torque on while playing"
    );
    interrupt.store(true, Ordering::Relaxed);
    let command = follower.command(&rig.env.observe(), rig.env.distance_table());
    let err = rig.env.step(command).unwrap_err();
    assert!(err.to_string().contains("interrupted"), "{err}");
    assert_eq!(watchdog_trip(err), Trip::Interrupted);
    assert_eq!(rig.env.last_sent().angles, BoardAngles::LEVEL);
    for id in [1, 2] {
        assert_eq!(
            rig.device.table(id).unwrap()[64],
            0,
            "servo {id} torque off"
        );
    }
    assert!(rig.env.step(BoardAngles::LEVEL).is_err());
    assert!(rig.env.new_game(4).is_err());
    assert_eq!(read_recording(&log).unwrap().steps.len(), 60);
}

/// A servo that shuts itself down on overload answers every read with its Alert bit set. The
/// goal positions still leave the port (a sync write has no answer), and that must not count
/// as the servo being well: the failed reads alone exhaust the budget.
#[test]
fn a_servo_in_overload_shutdown_stops_the_rig_within_the_error_budget() {
    let maze = Maze::builtin("A").unwrap();
    let mut rig = simulated_rig(maze, options(Pacing::AsFastAsDevices)).unwrap();
    rig.env.new_game(6).unwrap();
    rig.env.step(BoardAngles::new(0.02, 0.0)).unwrap();
    rig.device
        .set_hardware_error(1, rig::error::HardwareError::OVERLOAD);
    let mut steps = 0;
    let err = loop {
        steps += 1;
        if let Err(e) = rig.env.step(BoardAngles::new(0.02, 0.0)) {
            break e;
        }
        assert!(steps < 10, "the rig played on with a servo in shutdown");
    };
    match watchdog_trip(err) {
        Trip::ServoErrors { errors, last } => {
            assert_eq!(errors, 3);
            assert!(last.contains("overload"), "{last}");
        }
        other => panic!("expected a servo-error stop, got {other:?}"),
    }
    assert_eq!(steps, 3);
    assert_eq!(rig.env.last_sent().angles, BoardAngles::LEVEL);
}

/// A servo that no longer answers at all: the reads time out, the budget is spent.
#[test]
fn a_servo_that_stops_answering_stops_the_rig_within_the_error_budget() {
    let maze = Maze::builtin("A").unwrap();
    let mut rig = simulated_rig(maze, options(Pacing::AsFastAsDevices)).unwrap();
    rig.env.new_game(7).unwrap();
    rig.env.step(BoardAngles::new(0.02, 0.0)).unwrap();
    rig.device.drop_replies(u32::MAX);
    let mut steps = 0;
    let err = loop {
        steps += 1;
        if let Err(e) = rig.env.step(BoardAngles::new(0.02, 0.0)) {
            break e;
        }
        assert!(
            steps < 10,
            "the rig played on with servos that do not answer"
        );
    };
    assert!(
        matches!(watchdog_trip(err), Trip::ServoErrors { errors: 3, .. }),
        "expected a servo-error stop"
    );
    assert_eq!(steps, 3);
}

/// A stopped game's log explains the stop, but it must not cost an earlier recording at the
/// same name: it stays, closed and readable, at the `.partial` name, and the stop says where.
#[test]
fn a_stopped_game_keeps_an_earlier_recording_at_its_name() {
    use marblemaze::record::Recorder;
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("game.mcap");
    std::fs::write(&log, b"an earlier run's recording").unwrap();
    let (mut rig, interrupt) = interruptible_recorded_game(&log);
    for _ in 0..30 {
        rig.env.step(BoardAngles::new(0.01, 0.0)).unwrap();
    }
    interrupt.store(true, Ordering::Relaxed);
    let err = rig.env.step(BoardAngles::LEVEL).unwrap_err();
    let partial = Recorder::partial_path(&log);
    assert!(
        err.to_string()
            .contains(&format!("the log is at {}", partial.display())),
        "{err}"
    );
    assert_eq!(std::fs::read(&log).unwrap(), b"an earlier run's recording");
    let stopped = read_recording(&partial).unwrap();
    assert_eq!(stopped.steps.len(), 30);
    assert!(stopped.result.is_none());
}
