//! A constant-velocity Kalman filter for the marble on the board plane.
//!
//! State `[x, y, vx, vy]` in board metres and m/s. The motion model is constant velocity driven
//! by white-noise acceleration (the tilt accelerates the marble by at most (5/7)·g·sin 10° ≈
//! 1.2 m/s², which the process noise must cover). A frame without a marble only predicts: the
//! paper filters the vision system's positions and derives the velocity from the filter, since
//! differencing noisy positions would make the velocity far noisier than the position.

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Point2, Vector2, Vector4};

/// Noise levels of the filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KalmanConfig {
    /// Standard deviation of the white-noise acceleration, m/s².
    pub acceleration_std: f64,
    /// Standard deviation of one position measurement, metres.
    pub measurement_std: f64,
    /// Standard deviation of the velocity when the filter starts from a first measurement, m/s.
    pub initial_velocity_std: f64,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        KalmanConfig {
            acceleration_std: 1.5,
            measurement_std: 0.0003,
            initial_velocity_std: 0.3,
        }
    }
}

/// Constant-velocity Kalman filter, see the module docs.
#[derive(Clone, Debug)]
pub struct ConstantVelocityKalman {
    config: KalmanConfig,
    state: Vector4<f64>,
    covariance: Matrix4<f64>,
}

impl ConstantVelocityKalman {
    /// A filter started at a first measured position, velocity zero (uncertain).
    pub fn new(config: KalmanConfig, position: Point2<f64>) -> Self {
        let pv = config.measurement_std.powi(2);
        let vv = config.initial_velocity_std.powi(2);
        ConstantVelocityKalman {
            config,
            state: Vector4::new(position.x, position.y, 0.0, 0.0),
            covariance: Matrix4::from_diagonal(&Vector4::new(pv, pv, vv, vv)),
        }
    }

    /// Advances the state by `dt` seconds (no-op for `dt <= 0` or a non-finite `dt`).
    pub fn predict(&mut self, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        let mut f = Matrix4::identity();
        f[(0, 2)] = dt;
        f[(1, 3)] = dt;
        // Discrete white-noise acceleration: Q = q·[dt⁴/4, dt³/2; dt³/2, dt²] per axis.
        let q = self.config.acceleration_std.powi(2);
        let (a, b, c) = (dt.powi(4) / 4.0 * q, dt.powi(3) / 2.0 * q, dt * dt * q);
        let mut qm = Matrix4::zeros();
        qm[(0, 0)] = a;
        qm[(1, 1)] = a;
        qm[(0, 2)] = b;
        qm[(2, 0)] = b;
        qm[(1, 3)] = b;
        qm[(3, 1)] = b;
        qm[(2, 2)] = c;
        qm[(3, 3)] = c;
        self.state = f * self.state;
        self.covariance = f * self.covariance * f.transpose() + qm;
    }

    /// Corrects the state with a measured position (board metres).
    pub fn update(&mut self, measured: Point2<f64>) {
        let h = Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let r = Matrix2::identity() * self.config.measurement_std.powi(2);
        let innovation = Vector2::new(measured.x, measured.y) - h * self.state;
        let s = h * self.covariance * h.transpose() + r;
        // S is symmetric positive definite by construction (R > 0); if a config made it singular
        // the update is skipped rather than corrupting the state.
        let Some(s_inv) = s.try_inverse() else {
            return;
        };
        let gain: Matrix4x2<f64> = self.covariance * h.transpose() * s_inv;
        self.state += gain * innovation;
        // Joseph form keeps the covariance symmetric positive definite under rounding.
        let i_kh = Matrix4::identity() - gain * h;
        self.covariance = i_kh * self.covariance * i_kh.transpose() + gain * r * gain.transpose();
    }

    /// Estimated position, board metres.
    pub fn position(&self) -> Point2<f64> {
        Point2::new(self.state[0], self.state[1])
    }

    /// Estimated velocity, m/s.
    pub fn velocity(&self) -> Vector2<f64> {
        Vector2::new(self.state[2], self.state[3])
    }

    /// Standard deviation of the position estimate (root of the mean of the two variances), metres.
    pub fn position_std(&self) -> f64 {
        (0.5 * (self.covariance[(0, 0)] + self.covariance[(1, 1)]))
            .max(0.0)
            .sqrt()
    }

    /// The noise levels in use.
    pub fn config(&self) -> &KalmanConfig {
        &self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prediction_without_updates_grows_uncertainty_and_keeps_velocity() {
        let mut k = ConstantVelocityKalman::new(KalmanConfig::default(), Point2::new(0.1, 0.1));
        for i in 0..30 {
            k.predict(1.0 / 60.0);
            k.update(Point2::new(0.1 + 0.05 * (i + 1) as f64 / 60.0, 0.1));
        }
        let v = k.velocity();
        let before = k.position_std();
        for _ in 0..10 {
            k.predict(1.0 / 60.0);
        }
        assert!(k.position_std() > 2.0 * before);
        assert!((k.velocity() - v).norm() < 1e-12);
        assert!((v.x - 0.05).abs() < 0.005, "vx {}", v.x);
    }
}
