//! A vision-like sensor: what the robot sees of the marble and the board.
//!
//! Once per control period (the camera's frame) the true marble centre is measured with
//! independent Gaussian noise of σ = [`SensorParams::position_noise`] per axis, then filtered:
//!
//! - position: a predictive exponential filter, `p̂ ← p̂ + v̂·dt + α·(z − (p̂ + v̂·dt))`; predicting
//!   with the velocity keeps the filter from lagging a rolling marble;
//! - velocity: the difference of successive filtered positions divided by `dt`, smoothed,
//!   `v̂ ← v̂ + β·((p̂ − p̂_prev)/dt − v̂)`.
//!
//! Differencing divides the position noise by `dt`, so the velocity is much noisier than the
//! position, as the paper observes of its vision system. The board angles are the servos' present
//! positions, quantised to 4096 ticks per turn.
//!
//! Noise is drawn from a `ChaCha8Rng` seeded by the simulator, so a seed fixes every draw.

use crate::geometry::{BoardAngles, Point2, Vec2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Parameters of the sensor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Standard deviation of the position noise per axis, metres (default 0.5 mm).
    pub position_noise: f64,
    /// Position filter gain α in (0, 1] (1: no filtering; default 0.5).
    pub position_gain: f64,
    /// Velocity smoothing gain β in (0, 1] (1: raw differences; default 0.4).
    pub velocity_gain: f64,
    /// Resolution of the measured board angles, radians (default one Dynamixel tick, 2π/4096;
    /// 0 disables quantisation).
    pub angle_resolution: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams {
            position_noise: 0.0005,
            position_gain: 0.5,
            velocity_gain: 0.4,
            angle_resolution: std::f64::consts::TAU / 4096.0,
        }
    }
}

/// The sensor's filter state and its random stream.
#[derive(Clone, Debug)]
pub struct Sensor {
    params: SensorParams,
    rng: ChaCha8Rng,
    position: Point2,
    velocity: Vec2,
}

impl Sensor {
    /// A sensor whose filter starts locked on `position` at rest.
    pub fn new(params: SensorParams, seed: u64, position: Point2) -> Self {
        Sensor {
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
            position,
            velocity: Vec2::zeros(),
        }
    }

    /// Re-acquire the marble at `position`, at rest (after the marble was placed by hand): the
    /// filter forgets its history so the jump does not show as a velocity. The random stream
    /// continues.
    pub fn reacquire(&mut self, position: Point2) {
        self.position = position;
        self.velocity = Vec2::zeros();
    }

    /// Take one frame, `dt` seconds after the previous one, of a marble truly at `true_position`.
    pub fn measure(&mut self, true_position: Point2, dt: f64) {
        let sigma = self.params.position_noise;
        let nx: f64 = StandardNormal.sample(&mut self.rng);
        let ny: f64 = StandardNormal.sample(&mut self.rng);
        let z = true_position + Vec2::new(nx, ny) * sigma;
        let predicted = self.position + self.velocity * dt;
        let filtered = predicted + (z - predicted) * self.params.position_gain;
        if dt > 0.0 {
            let raw = (filtered - self.position) / dt;
            self.velocity += (raw - self.velocity) * self.params.velocity_gain;
        }
        self.position = filtered;
    }

    /// The filtered position, metres.
    pub fn position(&self) -> Point2 {
        self.position
    }

    /// The velocity from the filtered position, m/s.
    pub fn velocity(&self) -> Vec2 {
        self.velocity
    }

    /// The board angles as the servos report them.
    pub fn measured_angles(&self, actual: BoardAngles) -> BoardAngles {
        let q = self.params.angle_resolution;
        if q > 0.0 {
            BoardAngles::new((actual.x / q).round() * q, (actual.y / q).round() * q)
        } else {
            actual
        }
    }
}
