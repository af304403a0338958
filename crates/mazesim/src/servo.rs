//! The servo model between the commanded and the actual board angles.
//!
//! Each axis is a rate limit followed by a first-order lag, the behaviour of a position-controlled
//! hobby servo (Dynamixel XL330) driving the board through a linkage:
//!
//! - a *reference* moves toward the command at no more than [`ServoParams::max_rate`] rad/s
//!   (the motor's speed limit);
//! - the *actual* angle follows the reference with time constant [`ServoParams::time_constant`]
//!   (the position loop and the linkage's compliance), discretised exactly
//!   (`actual += (reference − actual)·(1 − e^(−dt/τ))`), so the response does not depend on the
//!   physics rate.
//!
//! With the defaults (100 °/s, τ = 30 ms) a 10° step reaches 90 % in about 0.132 s
//! ([`ServoParams::rise_time_90`]).

use crate::geometry::BoardAngles;
use serde::{Deserialize, Serialize};

/// Parameters of the servo model (both axes alike).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ServoParams {
    /// Fastest change of the reference angle, rad/s (default 100 °/s).
    pub max_rate: f64,
    /// Time constant of the lag between reference and actual angle, s (default 0.03 s).
    pub time_constant: f64,
}

impl Default for ServoParams {
    fn default() -> Self {
        ServoParams {
            max_rate: 100f64.to_radians(),
            time_constant: 0.03,
        }
    }
}

impl ServoParams {
    /// Time for the actual angle to cover 90 % of a step of `step` radians from rest, seconds
    /// (the closed form of this model: a ramp at `max_rate` seen through the lag).
    pub fn rise_time_90(&self, step: f64) -> f64 {
        let s = step.abs();
        if s == 0.0 {
            return 0.0;
        }
        let (r, tau) = (self.max_rate, self.time_constant);
        let target = 0.9 * s;
        let ramp_end = s / r;
        // During the ramp: θ(t) = r·(t − τ·(1 − e^(−t/τ))).
        let ramp = |t: f64| {
            if tau > 0.0 {
                r * (t - tau * (1.0 - (-t / tau).exp()))
            } else {
                r * t
            }
        };
        let at_end = ramp(ramp_end);
        if at_end >= target {
            // Bisection: ramp() is increasing.
            let (mut lo, mut hi) = (0.0, ramp_end);
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if ramp(mid) < target {
                    lo = mid
                } else {
                    hi = mid
                }
            }
            return hi;
        }
        // After the ramp the reference holds at s and the remainder decays with τ.
        ramp_end + tau * ((s - at_end) / (s - target)).ln()
    }
}

/// The state of the two servos.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Servo {
    params: ServoParams,
    reference: BoardAngles,
    actual: BoardAngles,
}

impl Servo {
    /// Servos at rest at `angles`.
    pub fn new(params: ServoParams, angles: BoardAngles) -> Self {
        Servo {
            params,
            reference: angles,
            actual: angles,
        }
    }

    /// The actual board angles.
    pub fn actual(&self) -> BoardAngles {
        self.actual
    }

    /// Put both servos at rest at `angles` at once.
    pub fn set(&mut self, angles: BoardAngles) {
        self.reference = angles;
        self.actual = angles;
    }

    /// Advance by `dt` seconds toward `command` (already clamped by the caller).
    pub fn step(&mut self, command: BoardAngles, dt: f64) {
        let max_move = self.params.max_rate * dt;
        let lag = if self.params.time_constant > 0.0 {
            1.0 - (-dt / self.params.time_constant).exp()
        } else {
            1.0
        };
        let axis = |reference: &mut f64, actual: &mut f64, cmd: f64| {
            *reference += (cmd - *reference).clamp(-max_move, max_move);
            *actual += (*reference - *actual) * lag;
        };
        axis(&mut self.reference.x, &mut self.actual.x, command.x);
        axis(&mut self.reference.y, &mut self.actual.y, command.y);
    }
}
