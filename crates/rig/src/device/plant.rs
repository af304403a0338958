//! What the simulated servos move: a [`ServoPlant`]. The root package plugs the simulated board in
//! here; [`FirstOrderServos`] is a plain servo model for tests and stand-alone use.

use std::time::Duration;

/// Servo ticks per turn of the XL330 / XM430.
pub const TICKS_PER_TURN: f64 = 4096.0;

/// Present Velocity unit: 0.229 rev/min, in ticks per second.
pub const VELOCITY_UNIT_TICKS_PER_S: f64 = 0.229 / 60.0 * TICKS_PER_TURN;

/// The mechanics behind the simulated servos, one axis per servo ID (in the device's ID order).
pub trait ServoPlant: Send {
    /// Torque Enable was written.
    fn set_torque(&mut self, axis: usize, on: bool);
    /// A new Goal Position (ticks) was accepted.
    fn set_goal(&mut self, axis: usize, ticks: i32);
    /// Present Position in ticks.
    fn present_position(&self, axis: usize) -> i32;
    /// Present Velocity in units of 0.229 rev/min.
    fn present_velocity(&self, _axis: usize) -> i32 {
        0
    }
    /// Hardware Error Status bits of the axis (0 when healthy).
    fn hardware_error(&self, _axis: usize) -> u8 {
        0
    }
    /// Wall-clock time has passed.
    fn advance(&mut self, dt: Duration);
}

/// Servos that follow their goal with a first-order lag, limited in speed.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrderServos {
    /// Position of each axis in ticks (kept fractional between steps).
    pub position: Vec<f64>,
    /// Goal of each axis in ticks.
    pub goal: Vec<f64>,
    /// Torque of each axis.
    pub torque: Vec<bool>,
    /// Time constant of the lag, s.
    pub time_constant: f64,
    /// Speed limit, ticks/s.
    pub max_speed: f64,
    velocity: Vec<f64>,
}

impl FirstOrderServos {
    /// `axes` servos at `start` ticks, torque off; 20 ms lag and the XL330's no-load speed
    /// (about 100 rev/min, 6 800 ticks/s).
    pub fn new(axes: usize, start: i32) -> Self {
        FirstOrderServos {
            position: vec![f64::from(start); axes],
            goal: vec![f64::from(start); axes],
            torque: vec![false; axes],
            time_constant: 0.02,
            max_speed: 100.0 / 60.0 * TICKS_PER_TURN,
            velocity: vec![0.0; axes],
        }
    }
}

impl ServoPlant for FirstOrderServos {
    fn set_torque(&mut self, axis: usize, on: bool) {
        if let Some(t) = self.torque.get_mut(axis) {
            *t = on;
        }
    }

    fn set_goal(&mut self, axis: usize, ticks: i32) {
        if let Some(g) = self.goal.get_mut(axis) {
            *g = f64::from(ticks);
        }
    }

    fn present_position(&self, axis: usize) -> i32 {
        self.position.get(axis).map_or(0, |p| p.round() as i32)
    }

    fn present_velocity(&self, axis: usize) -> i32 {
        self.velocity
            .get(axis)
            .map_or(0, |v| (v / VELOCITY_UNIT_TICKS_PER_S).round() as i32)
    }

    fn advance(&mut self, dt: Duration) {
        let dt = dt.as_secs_f64();
        for axis in 0..self.position.len() {
            if !self.torque[axis] {
                self.velocity[axis] = 0.0;
                continue;
            }
            let error = self.goal[axis] - self.position[axis];
            // Exact step of the lag, then the speed limit: stable for any dt.
            let lag_step = error * (1.0 - (-dt / self.time_constant.max(1e-6)).exp());
            let step = lag_step.clamp(-self.max_speed * dt, self.max_speed * dt);
            self.position[axis] += step;
            self.velocity[axis] = if dt > 0.0 { step / dt } else { 0.0 };
        }
    }
}
