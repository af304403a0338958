//! The board API: radians to ticks and back, clamping that is reported and never sent, torque off.

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use rig::board::{AxisCalibration, Board, Calibration, Clamp, Direction};
use rig::bus::BusConfig;
use rig::device::{DeviceConfig, DeviceHandle, FirstOrderServos, simulated_bus};

/// A bus to two simulated servos at tick 2048.
fn bus_to_two_servos() -> (rig::Bus, DeviceHandle<FirstOrderServos>) {
    simulated_bus(
        FirstOrderServos::new(2, 2048),
        DeviceConfig::default(),
        // About 22 ms timeouts: a loaded test machine must not add timeouts of its own.
        BusConfig {
            latency: Duration::from_millis(10),
            ..BusConfig::default()
        },
    )
    .unwrap()
}

/// A board of two simulated servos at tick 2048, with the default calibration.
fn two_servos_at_centre() -> (Board, DeviceHandle<FirstOrderServos>) {
    let (bus, device) = bus_to_two_servos();
    (Board::connect(bus, Calibration::default()).unwrap(), device)
}

#[test]
fn ticks_and_radians_convert_both_ways() {
    let fwd = AxisCalibration::symmetric(1, 2048, Direction::Forward, 0.2);
    let rev = AxisCalibration::symmetric(2, 2000, Direction::Reverse, 0.2);
    // A quarter turn would be 1024 ticks; 0.1 rad is 65.19.
    assert_eq!(fwd.to_ticks(0.1), 2048 + 65);
    assert_eq!(rev.to_ticks(0.1), 2000 - 65);
    assert!((fwd.to_radians(2048 + 1024) - PI / 2.0).abs() < 1e-12);
    assert!((rev.to_radians(2000 - 512) - PI / 4.0).abs() < 1e-12);
    for k in -100..=100 {
        let angle = f64::from(k) * 0.002;
        assert!((fwd.to_radians(fwd.to_ticks(angle)) - angle).abs() <= PI / 4096.0);
    }
}

#[test]
fn nan_and_out_of_range_angles_are_clamped_and_reported() {
    let axis = AxisCalibration::symmetric(1, 2048, Direction::Forward, 0.17);
    assert_eq!(axis.clamp(f64::NAN), (0.0, Some(Clamp::NotFinite)));
    assert_eq!(axis.clamp(f64::INFINITY), (0.0, Some(Clamp::NotFinite)));
    assert_eq!(
        axis.clamp(0.5),
        (0.17, Some(Clamp::AboveMax { requested: 0.5 }))
    );
    assert_eq!(
        axis.clamp(-0.3),
        (-0.17, Some(Clamp::BelowMin { requested: -0.3 }))
    );
    assert_eq!(axis.clamp(0.1), (0.1, None));
    assert_eq!(axis.to_ticks(f64::NAN), 2048);
}

#[test]
fn bad_calibrations_are_refused() {
    let refused = |c: Calibration| match c.validate() {
        Err(rig::Error::Config(message)) => message,
        other => panic!("expected a configuration error, got {other:?}"),
    };
    let mut c = Calibration::default();
    c.axes[1].id = c.axes[0].id;
    assert!(refused(c).contains("both axes use servo ID"));
    let mut c = Calibration::default();
    c.axes[0].max_rad = f64::NAN;
    assert!(refused(c).contains("must be finite"));
    let mut c = Calibration::default();
    c.axes[0].offset_ticks = 20; // -10° would be below tick 0
    assert!(refused(c).contains("outside 0-4095"));
    assert!(Calibration::default().validate().is_ok());
}

#[test]
fn the_board_commands_in_radians_and_never_sends_a_clamped_value() {
    let (mut board, device) = two_servos_at_centre();
    board.set_torque(true).unwrap();
    let before = device.stats().requests;
    let report = board.command([f64::NAN, 1.0]).unwrap();
    // No servo answers the sync write: wait until the device has taken it off the line.
    let guard = Instant::now();
    while device.stats().requests == before {
        assert!(
            guard.elapsed() < Duration::from_secs(10),
            "the sync write never arrived"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(report.was_clamped());
    assert_eq!(report.clamped[0], Some(Clamp::NotFinite));
    let limit = 10f64.to_radians();
    assert_eq!(report.sent_rad, [0.0, limit]);
    // 10° is 113.78 ticks.
    assert_eq!(report.ticks, [2048, 2048 + 114]);
    device.with_plant(|p| assert_eq!(p.goal, [2048.0, 2162.0]));

    let target = [0.05, -0.08];
    let report = board.command(target).unwrap();
    assert!(!report.was_clamped());
    let started = Instant::now();
    let mut angles = [1.0, 1.0];
    while started.elapsed() < Duration::from_secs(2) {
        angles = board.angles().unwrap();
        if (angles[0] - target[0]).abs() < 2e-3 && (angles[1] - target[1]).abs() < 2e-3 {
            break;
        }
    }
    assert!((angles[0] - target[0]).abs() < 2e-3, "{angles:?}");
    assert!((angles[1] - target[1]).abs() < 2e-3, "{angles:?}");

    drop(board);
    assert_eq!(device.table(1).unwrap()[64], 0, "torque off on drop");
    assert_eq!(device.table(2).unwrap()[64], 0, "torque off on drop");
}

/// Commands `tilted` and waits (at most 2 s) until both axes read it.
fn tilt_and_wait(board: &mut Board, tilted: [f64; 2]) {
    board.command(tilted).unwrap();
    let started = Instant::now();
    let mut angles = board.angles().unwrap();
    while (0..2).any(|k| (angles[k] - tilted[k]).abs() > 2e-3) {
        assert!(started.elapsed() < Duration::from_secs(2), "{angles:?}");
        angles = board.angles().unwrap();
    }
}

#[test]
fn close_levels_the_board_and_turns_torque_off() {
    let (mut board, device) = two_servos_at_centre();
    board.set_torque(true).unwrap();
    tilt_and_wait(&mut board, [0.1, -0.1]);
    let _bus = board.close().unwrap();
    assert_eq!(device.table(1).unwrap()[64], 0);
    assert_eq!(device.table(2).unwrap()[64], 0);
    device.with_plant(|p| {
        assert_eq!(p.goal, [2048.0, 2048.0]);
        // Torque went off once the servos had arrived, not while they were on the way.
        for x in &p.position {
            assert!((x - 2048.0).abs() <= 6.0, "{:?}", p.position);
        }
    });
}

#[test]
fn close_reports_a_board_that_does_not_come_level_and_still_turns_torque_off() {
    let (mut board, device) = two_servos_at_centre();
    board.set_torque(true).unwrap();
    tilt_and_wait(&mut board, [0.1, 0.1]);
    // A jammed axis: it no longer moves toward its goal.
    device.with_plant(|p| p.max_speed = 0.0);
    let err = board.close().unwrap_err();
    assert!(matches!(err, rig::Error::NotLevel { .. }), "{err}");
    assert!(err.to_string().contains("did not come level"), "{err}");
    assert_eq!(device.table(1).unwrap()[64], 0);
    assert_eq!(device.table(2).unwrap()[64], 0);
}

#[test]
fn connect_fails_clearly_when_a_servo_is_missing() {
    let (bus, _device) = simulated_bus(
        FirstOrderServos::new(1, 2048),
        DeviceConfig {
            ids: vec![1],
            ..DeviceConfig::default()
        },
        BusConfig::default(),
    )
    .unwrap();
    let error = Board::connect(bus, Calibration::default()).unwrap_err();
    assert!(
        matches!(error, rig::Error::NoStatus { id: 2, .. }),
        "{error}"
    );
}

#[test]
fn tick_counts_far_from_the_offset_convert_without_overflow() {
    let axis = AxisCalibration::symmetric(1, 2048, Direction::Forward, 0.17);
    let turns = axis.to_radians(i32::MIN) / (2.0 * PI);
    assert!((turns - (f64::from(i32::MIN) - 2048.0) / 4096.0).abs() < 1e-9);
    assert!(axis.reading_to_radians(0).is_ok());
    assert!(axis.reading_to_radians(4095).is_ok());
    for bad in [i32::MIN, -1, 4096, i32::MAX] {
        let error = axis.reading_to_radians(bad).unwrap_err();
        assert!(
            matches!(&error, rig::Error::UnexpectedStatus { id: 1, what } if what.contains(&bad.to_string())),
            "{error}"
        );
    }
}

#[test]
fn a_present_position_outside_the_servo_range_is_an_error_naming_the_servo() {
    let (mut board, device) = two_servos_at_centre();
    assert!(board.angles().is_ok());
    // Torque stays off, so the plant keeps reporting this position.
    device.with_plant(|p| p.position[1] = f64::from(i32::MIN));
    // The device copies the plant into its control table on its own clock.
    let started = Instant::now();
    let error = loop {
        match board.angles() {
            Err(e) => break e,
            Ok(_) if started.elapsed() < Duration::from_secs(2) => {}
            Ok(a) => panic!("still reading {a:?}"),
        }
    };
    assert!(
        matches!(error, rig::Error::UnexpectedStatus { id: 2, .. }),
        "{error}"
    );
    assert!(error.to_string().contains("-2147483648"), "{error}");
    device.with_plant(|p| p.position[1] = 2048.0);
    let started = Instant::now();
    while board.angles().is_err() {
        assert!(
            started.elapsed() < Duration::from_secs(2),
            "a good reading after a bad one"
        );
    }
}

/// Settings kept in a servo's memory that would make it ignore the board's goals, or leave the
/// bus waiting for answers, are refused at connect, by name.
#[test]
fn connect_refuses_servo_settings_that_would_ignore_the_goals() {
    use rig::device::control_table as ct;
    let cases: [(u16, Vec<u8>, &str); 4] = [
        (ct::OPERATING_MODE, vec![1], "operating mode 1"),
        (ct::STATUS_RETURN_LEVEL, vec![0], "status return level 0"),
        (
            ct::MAX_POSITION_LIMIT,
            2100u32.to_le_bytes().to_vec(),
            "position limits 0-2100",
        ),
        (ct::STATUS_RETURN_LEVEL, vec![1], "status return level 1"),
    ];
    for (address, value, expected) in cases {
        let (mut bus, _device) = bus_to_two_servos();
        // A level-1 servo no longer answers writes: the write is its last answered one.
        let _ = bus.write(2, address, &value);
        match Board::connect(bus, Calibration::default()) {
            Err(rig::Error::Config(message)) => {
                assert!(message.contains("servo 2"), "{message}");
                assert!(message.contains(expected), "{message}");
            }
            other => panic!("{expected}: expected a configuration error, got {other:?}"),
        }
    }
}
