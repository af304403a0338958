//! The loop's watchdog: decides, frame by frame, when the rig must stop.
//!
//! It is pure bookkeeping (no devices), so each rule can be tested on its own: the marble lost
//! for too many frames, servo exchanges failing beyond a budget, a dead link, a loop too late.

use std::fmt;
use std::time::Duration;

/// The watchdog's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WatchdogConfig {
    /// Consecutive frames without a marble detection after which the rig stops (30 frames: half
    /// a second at 60 Hz, three times the tracker's own "lost" threshold).
    pub max_lost_frames: u32,
    /// Consecutive failed servo exchanges (each after the bus's own retries) after which the rig
    /// stops. A closed or failed port stops it at once, whatever the budget.
    pub servo_error_budget: u32,
    /// A loop iteration (frame to frame, wall time) longer than this is late.
    pub late_after: Duration,
    /// Consecutive late iterations after which the rig stops.
    pub max_late_iterations: u32,
    /// Check lateness at all (on for real-time loops; off for the "as fast as the devices
    /// answer" mode, which has no deadline).
    pub check_lateness: bool,
}

impl WatchdogConfig {
    /// Limits for a loop at `control_hz`: lost after 30 frames, 3 failed servo exchanges in a
    /// row, an iteration late past 1.5 periods, 3 late iterations in a row.
    pub fn for_rate(control_hz: f64) -> WatchdogConfig {
        let period = 1.0 / control_hz.max(1e-3);
        WatchdogConfig {
            max_lost_frames: 30,
            servo_error_budget: 3,
            late_after: Duration::from_secs_f64(1.5 * period),
            max_late_iterations: 3,
            check_lateness: true,
        }
    }
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        WatchdogConfig::for_rate(60.0)
    }
}

/// Why the watchdog stopped the rig.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Trip {
    /// The tracker has not seen the marble for `frames` frames.
    MarbleLost {
        /// Consecutive frames without a detection.
        frames: u32,
    },
    /// Servo exchanges kept failing.
    ServoErrors {
        /// Consecutive failures.
        errors: u32,
        /// The last failure, as the bus reported it.
        last: String,
    },
    /// The servo link is gone (port closed or failed).
    LinkClosed {
        /// What the bus reported.
        error: String,
    },
    /// The camera failed or its stream ended.
    Camera {
        /// What the camera (or the tracker) reported.
        error: String,
    },
    /// The loop ran late for too many iterations in a row.
    LoopLate {
        /// Consecutive late iterations.
        iterations: u32,
        /// The last iteration's wall time.
        last: Duration,
        /// The limit it broke.
        limit: Duration,
    },
    /// The operator asked the rig to stop (Ctrl-C, SIGTERM: [`super::RigEnv::stop_when`]).
    Interrupted,
}

impl fmt::Display for Trip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Trip::MarbleLost { frames } => {
                write!(f, "marble lost: not seen for {frames} frames")
            }
            Trip::ServoErrors { errors, last } => {
                write!(f, "{errors} servo exchanges failed in a row (last: {last})")
            }
            Trip::LinkClosed { error } => write!(f, "servo link lost: {error}"),
            Trip::Camera { error } => write!(f, "camera failed: {error}"),
            Trip::LoopLate {
                iterations,
                last,
                limit,
            } => write!(
                f,
                "loop too late: {iterations} iterations in a row over {:.1} ms (last {:.1} ms)",
                limit.as_secs_f64() * 1e3,
                last.as_secs_f64() * 1e3
            ),
            Trip::Interrupted => write!(f, "interrupted by the operator"),
        }
    }
}

/// The watchdog's counters; feed it every frame's outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct Watchdog {
    config: WatchdogConfig,
    servo_errors: u32,
    late: u32,
}

impl Watchdog {
    /// A watchdog with `config`, all counters at zero.
    pub fn new(config: WatchdogConfig) -> Watchdog {
        Watchdog {
            config,
            servo_errors: 0,
            late: 0,
        }
    }

    /// The limits.
    pub fn config(&self) -> &WatchdogConfig {
        &self.config
    }

    /// Counters back to zero (a new game).
    pub fn reset(&mut self) {
        self.servo_errors = 0;
        self.late = 0;
    }

    /// A servo exchange was answered (a write no servo answers, such as a sync write, is not one).
    pub fn servo_ok(&mut self) {
        self.servo_errors = 0;
    }

    /// A servo exchange failed with `error`; `fatal` when the link itself is gone.
    pub fn servo_failed(&mut self, error: &str, fatal: bool) -> Result<(), Trip> {
        if fatal {
            return Err(Trip::LinkClosed {
                error: error.to_string(),
            });
        }
        self.servo_errors += 1;
        if self.servo_errors >= self.config.servo_error_budget {
            return Err(Trip::ServoErrors {
                errors: self.servo_errors,
                last: error.to_string(),
            });
        }
        Ok(())
    }

    /// The tracker has gone `missing_frames` frames without a detection.
    pub fn marble(&self, missing_frames: u32) -> Result<(), Trip> {
        if missing_frames >= self.config.max_lost_frames {
            return Err(Trip::MarbleLost {
                frames: missing_frames,
            });
        }
        Ok(())
    }

    /// One loop iteration took `iteration` of wall time.
    pub fn iteration(&mut self, iteration: Duration) -> Result<(), Trip> {
        if !self.config.check_lateness {
            return Ok(());
        }
        if iteration > self.config.late_after {
            self.late += 1;
            if self.late >= self.config.max_late_iterations {
                return Err(Trip::LoopLate {
                    iterations: self.late,
                    last: iteration,
                    limit: self.config.late_after,
                });
            }
        } else {
            self.late = 0;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateness_trips_only_after_consecutive_late_iterations() {
        let mut w = Watchdog::new(WatchdogConfig::for_rate(60.0));
        let ms = Duration::from_millis;
        // Two late iterations, then one on time: the count starts over.
        assert!(w.iteration(ms(40)).is_ok());
        assert!(w.iteration(ms(40)).is_ok());
        assert!(w.iteration(ms(17)).is_ok());
        assert!(w.iteration(ms(26)).is_ok());
        assert!(w.iteration(ms(26)).is_ok());
        match w.iteration(ms(30)) {
            Err(Trip::LoopLate {
                iterations, limit, ..
            }) => {
                assert_eq!(iterations, 3);
                assert_eq!(limit, Duration::from_secs_f64(1.5 / 60.0));
            }
            other => panic!("expected a lateness trip, got {other:?}"),
        }
    }

    #[test]
    fn lateness_is_ignored_without_a_deadline() {
        let mut w = Watchdog::new(WatchdogConfig {
            check_lateness: false,
            ..WatchdogConfig::default()
        });
        for _ in 0..10 {
            assert!(w.iteration(Duration::from_secs(1)).is_ok());
        }
    }

    #[test]
    fn servo_budget_counts_consecutive_failures_and_a_dead_link_trips_at_once() {
        let mut w = Watchdog::new(WatchdogConfig::default());
        assert!(w.servo_failed("timeout", false).is_ok());
        assert!(w.servo_failed("timeout", false).is_ok());
        w.servo_ok();
        assert!(w.servo_failed("timeout", false).is_ok());
        assert!(w.servo_failed("timeout", false).is_ok());
        assert!(matches!(
            w.servo_failed("corrupt", false),
            Err(Trip::ServoErrors { errors: 3, .. })
        ));
        let mut w = Watchdog::new(WatchdogConfig::default());
        assert!(matches!(
            w.servo_failed("port closed", true),
            Err(Trip::LinkClosed { .. })
        ));
    }

    #[test]
    fn marble_lost_after_the_limit() {
        let w = Watchdog::new(WatchdogConfig::default());
        assert!(w.marble(29).is_ok());
        assert_eq!(w.marble(30), Err(Trip::MarbleLost { frames: 30 }));
    }
}
