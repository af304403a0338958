//! The board's two tilt axes in radians, over a [`Bus`].
//!
//! Calibration maps an angle to servo ticks (4096 per turn): `ticks = offset + direction · θ ·
//! 4096 / 2π`. Every command is checked against the axis limits first; a NaN, infinite or
//! out-of-range angle is clamped (NaN and infinities to level) and the clamp is reported in the
//! [`CommandReport`], so nothing outside the limits ever reaches a servo.

use std::f64::consts::TAU;
use std::time::{Duration, Instant};

use crate::bus::Bus;
use crate::device::TICKS_PER_TURN;
use crate::error::{Error, Result};

/// How close to level [`Board::close`] waits for both axes to come, rad (half a degree, about six
/// ticks of a directly driven axis: more than a position controller's steady error under the
/// board's weight).
pub const CLOSE_LEVEL_TOLERANCE: f64 = 0.5 * std::f64::consts::PI / 180.0;
/// How long [`Board::close`] waits for the board to come level.
pub const CLOSE_LEVEL_TIMEOUT: Duration = Duration::from_secs(1);
/// How often [`Board::level_and_settle`] reads the present positions.
const SETTLE_POLL: Duration = Duration::from_millis(5);

/// Which way an axis turns for a positive angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Direction {
    /// Ticks grow with the angle.
    Forward,
    /// Ticks shrink as the angle grows (servo mounted the other way round).
    Reverse,
}

impl Direction {
    fn sign(self) -> f64 {
        match self {
            Direction::Forward => 1.0,
            Direction::Reverse => -1.0,
        }
    }
}

/// Calibration of one tilt axis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AxisCalibration {
    /// Servo ID.
    pub id: u8,
    /// Ticks at which the board is level about this axis.
    pub offset_ticks: i32,
    /// Sense of rotation.
    pub direction: Direction,
    /// Smallest allowed angle, rad.
    pub min_rad: f64,
    /// Largest allowed angle, rad.
    pub max_rad: f64,
}

/// Why a commanded angle was changed before it was sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Clamp {
    /// The angle was NaN or infinite; the axis was commanded level instead.
    NotFinite,
    /// The angle was below the limit and was raised to it.
    BelowMin {
        /// The angle asked for, rad.
        requested: f64,
    },
    /// The angle was above the limit and was lowered to it.
    AboveMax {
        /// The angle asked for, rad.
        requested: f64,
    },
}

impl AxisCalibration {
    /// An axis level at `offset_ticks`, limited to ±`limit_rad`.
    pub fn symmetric(id: u8, offset_ticks: i32, direction: Direction, limit_rad: f64) -> Self {
        AxisCalibration {
            id,
            offset_ticks,
            direction,
            min_rad: -limit_rad,
            max_rad: limit_rad,
        }
    }

    /// Checks that the limits make sense and that every allowed angle has ticks in 0–4095.
    pub fn validate(&self) -> Result<()> {
        let ok = self.min_rad.is_finite()
            && self.max_rad.is_finite()
            && self.min_rad <= 0.0
            && self.max_rad >= 0.0
            && self.max_rad - self.min_rad < TAU;
        if !ok {
            return Err(Error::Config(format!(
                "axis of servo {}: limits [{}, {}] rad must be finite, hold 0 and span less than a turn",
                self.id, self.min_rad, self.max_rad
            )));
        }
        for angle in [self.min_rad, self.max_rad] {
            let ticks = self.raw_ticks(angle);
            if !(0.0..=4095.0).contains(&ticks) {
                return Err(Error::Config(format!(
                    "axis of servo {}: {angle} rad is {ticks:.0} ticks, outside 0-4095",
                    self.id
                )));
            }
        }
        Ok(())
    }

    fn raw_ticks(&self, angle: f64) -> f64 {
        f64::from(self.offset_ticks) + self.direction.sign() * angle * TICKS_PER_TURN / TAU
    }

    /// The angle actually sent for `angle`, and why it differs if it does.
    pub fn clamp(&self, angle: f64) -> (f64, Option<Clamp>) {
        if !angle.is_finite() {
            (0.0, Some(Clamp::NotFinite))
        } else if angle < self.min_rad {
            (self.min_rad, Some(Clamp::BelowMin { requested: angle }))
        } else if angle > self.max_rad {
            (self.max_rad, Some(Clamp::AboveMax { requested: angle }))
        } else {
            (angle, None)
        }
    }

    /// Ticks for an angle within the limits (clamped first, so always within them).
    pub fn to_ticks(&self, angle: f64) -> i32 {
        let (angle, _) = self.clamp(angle);
        self.raw_ticks(angle).round() as i32
    }

    /// Angle of a tick count, rad, for any `ticks` (see [`AxisCalibration::reading_to_radians`]
    /// for a position a servo reported).
    pub fn to_radians(&self, ticks: i32) -> f64 {
        // In f64: the difference of two i32 can overflow i32.
        (f64::from(ticks) - f64::from(self.offset_ticks)) * self.direction.sign() * TAU
            / TICKS_PER_TURN
    }

    /// Angle of a Present Position the servo reported, rad; fails on a position outside the
    /// servo's 0–4095 range, which no turn of the board can produce: the packet passed its CRC
    /// but its value is wrong (or the servo is not in position control mode).
    pub fn reading_to_radians(&self, ticks: i32) -> Result<f64> {
        if !(0..=4095).contains(&ticks) {
            return Err(Error::UnexpectedStatus {
                id: self.id,
                what: format!("present position {ticks} ticks is outside 0-4095"),
            });
        }
        Ok(self.to_radians(ticks))
    }
}

/// Calibration of both axes: axis 0 sets the slope along the board's x axis (a positive angle
/// lowers the +x edge, so the marble rolls toward +x: a rotation about the y axis), axis 1 the
/// slope along y. Choose each axis's [`Direction`] so that a positive angle does that.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Calibration {
    /// The two axes.
    pub axes: [AxisCalibration; 2],
}

impl Default for Calibration {
    /// IDs 1 and 2, level at the middle of the range (2048 ticks), ±10° (the board's stops).
    fn default() -> Self {
        let limit = 10f64.to_radians();
        Calibration {
            axes: [
                AxisCalibration::symmetric(1, 2048, Direction::Forward, limit),
                AxisCalibration::symmetric(2, 2048, Direction::Forward, limit),
            ],
        }
    }
}

impl Calibration {
    /// Validates both axes and checks that their IDs differ.
    pub fn validate(&self) -> Result<()> {
        for axis in &self.axes {
            axis.validate()?;
        }
        if self.axes[0].id == self.axes[1].id {
            return Err(Error::Config(format!(
                "both axes use servo ID {}",
                self.axes[0].id
            )));
        }
        Ok(())
    }

    /// The two servo IDs.
    pub fn ids(&self) -> [u8; 2] {
        [self.axes[0].id, self.axes[1].id]
    }
}

/// What a command sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandReport {
    /// Angles sent, rad (after clamping).
    pub sent_rad: [f64; 2],
    /// Goal positions sent, ticks.
    pub ticks: [i32; 2],
    /// Per axis, why the angle was changed, if it was.
    pub clamped: [Option<Clamp>; 2],
}

impl CommandReport {
    /// True when any axis was clamped.
    pub fn was_clamped(&self) -> bool {
        self.clamped.iter().any(Option::is_some)
    }
}

/// Checks the settings a servo keeps across power cycles against what the board needs, since
/// goal positions go out as a sync write that no servo answers, a servo that ignores them says
/// nothing: the operating mode must be a position mode (3, 4 or 5), the position limits must
/// hold every tick the axis's calibration can send, and the status return level must be 2
/// (the bus expects an answer to every write).
pub fn check_servo_settings(bus: &mut Bus, axis: &AxisCalibration) -> Result<()> {
    use crate::device::control_table as ct;
    let id = axis.id;
    let byte = |bus: &mut Bus, address: u16| -> Result<u8> {
        let data = bus.read(id, address, 1)?;
        data.first().copied().ok_or_else(|| {
            Error::Config(format!(
                "servo {id}: empty answer reading address {address}"
            ))
        })
    };
    let word = |bus: &mut Bus, address: u16| -> Result<i64> {
        let data = bus.read(id, address, 4)?;
        let bytes: [u8; 4] = data.as_slice().try_into().map_err(|_| {
            Error::Config(format!(
                "servo {id}: {} bytes reading address {address}, 4 expected",
                data.len()
            ))
        })?;
        Ok(i64::from(u32::from_le_bytes(bytes)))
    };
    // The ping just answered: a read that is not answered is a servo that answers pings only.
    let mode = byte(bus, ct::OPERATING_MODE).map_err(|e| match e {
        Error::NoStatus { .. } => Error::Config(format!(
            "servo {id} answers a ping but not a read: status return level 0? (2 needed)"
        )),
        other => other,
    })?;
    if !matches!(mode, 3..=5) {
        return Err(Error::Config(format!(
            "servo {id}: operating mode {mode} ignores goal positions (3, 4 or 5 needed: \
             position, extended position or current-based position)"
        )));
    }
    let level = byte(bus, ct::STATUS_RETURN_LEVEL)?;
    if level != 2 {
        return Err(Error::Config(format!(
            "servo {id}: status return level {level}, 2 needed (the bus expects an answer to \
             every write)"
        )));
    }
    if mode == 3 {
        // Extended and current-based position modes do not apply the limits.
        let (max, min) = (
            word(bus, ct::MAX_POSITION_LIMIT)?,
            word(bus, ct::MIN_POSITION_LIMIT)?,
        );
        let ends = [axis.to_ticks(axis.min_rad), axis.to_ticks(axis.max_rad)];
        let (low, high) = (
            i64::from(ends[0].min(ends[1])),
            i64::from(ends[0].max(ends[1])),
        );
        if low < min || high > max {
            return Err(Error::Config(format!(
                "servo {id}: position limits {min}-{max} ticks refuse part of the calibrated \
                 range {low}-{high} (the servo would ignore those goals)"
            )));
        }
    }
    Ok(())
}

/// Two tilt servos on a bus, commanded in radians.
///
/// Dropping the board drops the bus, which turns torque off on the servos it turned on.
#[derive(Debug)]
pub struct Board {
    bus: Bus,
    calibration: Calibration,
}

impl Board {
    /// A board on `bus`; checks the calibration, pings both servos and checks the settings
    /// kept in their memory ([`check_servo_settings`]).
    pub fn connect(mut bus: Bus, calibration: Calibration) -> Result<Board> {
        calibration.validate()?;
        for id in calibration.ids() {
            bus.ping(id)?;
        }
        for axis in &calibration.axes {
            check_servo_settings(&mut bus, axis)?;
        }
        Ok(Board { bus, calibration })
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// The bus, for anything the board API does not cover.
    pub fn bus_mut(&mut self) -> &mut Bus {
        &mut self.bus
    }

    /// Torque on or off on both servos.
    pub fn set_torque(&mut self, on: bool) -> Result<()> {
        let [a, b] = self.calibration.ids();
        let first = self.bus.set_torque(a, on);
        let second = self.bus.set_torque(b, on);
        first.and(second)
    }

    /// The report of what commanding `angles` would send, without sending it.
    pub fn plan(&self, angles: [f64; 2]) -> CommandReport {
        let mut report = CommandReport {
            sent_rad: [0.0; 2],
            ticks: [0; 2],
            clamped: [None; 2],
        };
        for (k, axis) in self.calibration.axes.iter().enumerate() {
            let (angle, clamp) = axis.clamp(angles[k]);
            report.sent_rad[k] = angle;
            report.ticks[k] = axis.to_ticks(angle);
            report.clamped[k] = clamp;
        }
        report
    }

    /// Commands both axes in one sync write; clamps are in the report, never sent.
    pub fn command(&mut self, angles: [f64; 2]) -> Result<CommandReport> {
        let report = self.plan(angles);
        let [a, b] = self.calibration.ids();
        self.bus
            .set_goal_positions(&[(a, report.ticks[0]), (b, report.ticks[1])])?;
        Ok(report)
    }

    /// Commands the board level.
    pub fn level(&mut self) -> Result<CommandReport> {
        self.command([0.0, 0.0])
    }

    /// Commands the board level and waits until both axes read within `tolerance` (rad) of
    /// level, polling their present positions; returns the angles read last. Fails with
    /// [`Error::NotLevel`] when `timeout` passes first (a jammed or overloaded axis).
    pub fn level_and_settle(&mut self, tolerance: f64, timeout: Duration) -> Result<[f64; 2]> {
        self.level()?;
        let started = Instant::now();
        loop {
            let angles = self.angles()?;
            if angles.iter().all(|a| a.abs() <= tolerance) {
                return Ok(angles);
            }
            if started.elapsed() >= timeout {
                return Err(Error::NotLevel { angles, timeout });
            }
            std::thread::sleep(SETTLE_POLL);
        }
    }

    /// Present angles of both axes, rad, by one sync read; a position outside 0–4095 is an
    /// [`Error::UnexpectedStatus`] naming the servo, as the rest of a bad status is.
    pub fn angles(&mut self) -> Result<[f64; 2]> {
        let ids = self.calibration.ids();
        let ticks = self.bus.present_positions(&ids)?;
        match ticks.as_slice() {
            [a, b] => Ok([
                self.calibration.axes[0].reading_to_radians(*a)?,
                self.calibration.axes[1].reading_to_radians(*b)?,
            ]),
            other => Err(Error::UnexpectedStatus {
                id: ids[0],
                what: format!("sync read gave {} positions for 2 servos", other.len()),
            }),
        }
    }

    /// Levels the board, waits until it is level ([`CLOSE_LEVEL_TOLERANCE`], at most
    /// [`CLOSE_LEVEL_TIMEOUT`]; a sync write returns once it is on the wire, long before the
    /// servos arrive), turns torque off and hands the bus back; reports the first failure.
    /// Torque goes off even when the board did not settle.
    pub fn close(mut self) -> Result<Bus> {
        let level = self
            .level_and_settle(CLOSE_LEVEL_TOLERANCE, CLOSE_LEVEL_TIMEOUT)
            .map(|_| ());
        let torque = self.set_torque(false);
        level.and(torque)?;
        // Moving the bus out needs the Board not to run its own drop logic: it has none but the bus's.
        let Board { bus, .. } = self;
        Ok(bus)
    }
}
