//! Fault injection on the simulated servos: corruption with retries, stalls, dropped answers and
//! a closed port.

use std::time::{Duration, Instant};

use rig::Error;
use rig::bus::{BusConfig, RetryPolicy};
use rig::device::{DeviceConfig, Faults, FirstOrderServos, control_table as ct, simulated_bus};

fn with_faults(
    faults: Faults,
    retry: RetryPolicy,
) -> (rig::bus::Bus, rig::device::DeviceHandle<FirstOrderServos>) {
    simulated_bus(
        FirstOrderServos::new(2, 2048),
        DeviceConfig {
            faults,
            ..DeviceConfig::default()
        },
        BusConfig {
            retry,
            // About 22 ms timeouts: a loaded test machine must not add timeouts of its own.
            latency: Duration::from_millis(10),
            ..BusConfig::default()
        },
    )
    .unwrap()
}

#[test]
fn corrupted_answers_are_retried_and_reads_stay_correct() {
    // 0.5 % of bytes flipped each way: about one exchange in eight has a damaged packet.
    let faults = Faults {
        corrupt_tx: 0.005,
        corrupt_rx: 0.005,
        seed: 7,
        ..Faults::default()
    };
    let retry = RetryPolicy {
        attempts: 5,
        ..RetryPolicy::default()
    };
    let (mut bus, device) = with_faults(faults, retry);
    bus.write(1, ct::GOAL_POSITION, &777i32.to_le_bytes())
        .unwrap();
    for _ in 0..300 {
        assert_eq!(bus.read_i32(1, ct::GOAL_POSITION).unwrap(), 777);
    }
    let stats = bus.stats();
    assert!(device.stats().corrupted_bytes > 20, "{:?}", device.stats());
    assert!(stats.retries > 10, "{stats:?}");
    assert!(
        stats.corrupt > 0 || device.stats().rejected > 0,
        "{stats:?}"
    );
}

#[test]
fn corruption_without_retries_is_reported_as_corrupt_or_missing() {
    let faults = Faults {
        corrupt_tx: 0.05,
        seed: 3,
        ..Faults::default()
    };
    let retry = RetryPolicy {
        attempts: 1,
        on_timeout: false,
        on_corrupt: false,
    };
    let (mut bus, _device) = with_faults(faults, retry);
    let mut corrupt = 0;
    for _ in 0..100 {
        match bus.read_i32(1, ct::PRESENT_POSITION) {
            Ok(v) => assert_eq!(v, 2048),
            Err(Error::Corrupt { id: 1, .. }) => corrupt += 1,
            // A flipped ID or header byte looks like silence.
            Err(Error::NoStatus { id: 1, .. }) => {}
            Err(e) => panic!("{e}"),
        }
    }
    // 15-byte answers at 5 % per byte: over half of them are damaged.
    assert!(corrupt > 20, "{corrupt}");
}

#[test]
fn a_stall_gives_timeouts_then_service_resumes() {
    let (mut bus, device) = with_faults(Faults::default(), RetryPolicy::default());
    device.stall_for(Duration::from_millis(400));
    assert!(matches!(bus.ping(1), Err(Error::NoStatus { id: 1, .. })));
    // Each of the three tries waited out its timeout, no more.
    assert_eq!((bus.stats().timeouts, bus.stats().retries), (3, 2));
    std::thread::sleep(Duration::from_millis(450));
    assert_eq!(bus.ping(1).unwrap().model, 1200);
    assert!(device.stats().withheld >= 3);
}

#[test]
fn one_dropped_answer_costs_one_retry() {
    let (mut bus, device) = with_faults(Faults::default(), RetryPolicy::default());
    device.drop_replies(1);
    assert_eq!(bus.present_positions(&[1, 2]).unwrap(), [2048, 2048]);
    assert_eq!(bus.stats().retries, 1);
    assert_eq!(device.stats().withheld, 2);
}

#[test]
fn a_closed_port_is_a_clear_error_at_once() {
    let (mut bus, device) = with_faults(Faults::default(), RetryPolicy::default());
    bus.ping(1).unwrap();
    device.close_port();
    let started = Instant::now();
    while !device.is_finished() && started.elapsed() < Duration::from_secs(1) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let before = bus.stats();
    let error = bus.ping(1).unwrap_err();
    assert!(matches!(error, Error::Closed { .. }), "{error:?}");
    // At once: no timeout waited out, no retry.
    assert_eq!(bus.stats().timeouts, before.timeouts);
    assert_eq!(bus.stats().retries, before.retries);
    assert!(error.to_string().contains("link closed"));
}

#[test]
fn the_bus_watchdog_stops_a_servo_whose_host_went_quiet() {
    let (mut bus, device) = with_faults(Faults::default(), RetryPolicy::default());
    bus.set_torque(1, true).unwrap();
    bus.write(1, ct::BUS_WATCHDOG, &[2]).unwrap();
    std::thread::sleep(Duration::from_millis(80));
    assert_eq!(bus.read_u8(1, ct::BUS_WATCHDOG).unwrap(), 0xFF);
    let refused = bus.write(1, ct::GOAL_POSITION, &100i32.to_le_bytes());
    assert!(matches!(refused, Err(Error::Status { .. })), "{refused:?}");
    bus.write(1, ct::BUS_WATCHDOG, &[0]).unwrap();
    bus.write(1, ct::GOAL_POSITION, &100i32.to_le_bytes())
        .unwrap();
    drop(device);
}

#[test]
fn one_percent_of_packets_corrupted_costs_retries_not_failures() {
    let faults = Faults {
        corrupt_packets: 0.01,
        seed: 11,
        ..Faults::default()
    };
    let (mut bus, device) = with_faults(faults, RetryPolicy::default());
    for _ in 0..500 {
        assert_eq!(bus.present_positions(&[1, 2]).unwrap(), [2048, 2048]);
    }
    // 1 000 answers at 1 %: about 10 damaged, each costing one retry of the sync read.
    let retries = bus.stats().retries;
    assert!(
        (3..=25).contains(&retries),
        "{retries} retries, {:?}",
        device.stats()
    );
    assert!(device.stats().corrupted_bytes >= 3);
}

#[test]
fn a_servo_whose_torque_on_answer_is_lost_is_still_turned_off_on_drop() {
    let (mut bus, device) = with_faults(Faults::default(), RetryPolicy::default());
    // Every attempt's answer is lost, yet the servo applies each write.
    device.drop_replies(RetryPolicy::default().attempts);
    let err = bus.set_torque(1, true).unwrap_err();
    assert!(matches!(err, Error::NoStatus { id: 1, .. }), "{err:?}");
    assert_eq!(device.table(1).unwrap()[usize::from(ct::TORQUE_ENABLE)], 1);
    drop(bus);
    assert_eq!(device.table(1).unwrap()[usize::from(ct::TORQUE_ENABLE)], 0);
}

/// An Action whose status is lost was applied all the same: a blind retry would be refused (no
/// write is registered any more) and report the applied write as failed.
#[test]
fn an_action_whose_answer_is_lost_is_not_repeated() {
    use rig::device::control_table as ct;
    let (mut bus, device) = with_faults(Faults::default(), RetryPolicy::default());
    bus.reg_write(1, ct::TORQUE_ENABLE, &[1]).unwrap();
    device.drop_replies(1);
    bus.action(1).unwrap();
    assert_eq!(device.table(1).unwrap()[usize::from(ct::TORQUE_ENABLE)], 1);
    assert_eq!(
        device.table(1).unwrap()[usize::from(ct::REGISTERED_INSTRUCTION)],
        0
    );
    assert_eq!(device.stats().withheld, 1);
}
