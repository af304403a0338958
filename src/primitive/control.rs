//! The five primitives as controllers: each commands the board angles at the control rate to
//! bring the marble to its [`Subgoal`], and ends exactly as the paper says (Section IV): the
//! subgoal is reached, the marble falls into a hole, it leaves a bounding box holding the start
//! and the end location, three seconds elapse, or the final goal is reached.
//!
//! # How they steer
//!
//! The marble accelerates at (5/7)·g·sin θ down the slope, so every controller decides an
//! acceleration and [`angles_for`] turns it into board angles. Servo and sensor lag together about
//! [`ControlParams::latency`] seconds, so the controllers act on the position predicted that far
//! ahead. Along the direction of travel a speed profile ([`speed_profile`]) asks for the cruise
//! speed, then the fastest speed from which the marble can still be brought to the subgoal's end
//! speed with [`ControlParams::brake_accel`]. Across it:
//!
//! - **Guide** holds the marble on the straight line from its start to the subgoal with a
//!   spring-damper, never relying on a wall;
//! - the three **wall** primitives press the marble against the wall with a small constant tilt
//!   ([`ControlParams::wall_press`]), so the wall does the steering, as a person does it;
//! - **Corner** presses the marble into both walls of the corner and then brings the board back
//!   almost level at [`ControlParams::level_rate`].

use super::{EndReason, MarbleState, Performance, Primitive, Subgoal};
use crate::env::{EnvError, Environment};
use mazesim::distance::DistanceTable;
use mazesim::game::GameEvent;
use mazesim::geometry::{BoardAngles, Direction4, Point2, Vec2};
use mazesim::sim::Observation;
use mazesim::units::G;
use serde::{Deserialize, Serialize};

/// Acceleration of a marble rolling without slipping per unit of sin θ, m/s² (solid sphere).
pub const ROLLING_ACCEL: f64 = 5.0 / 7.0 * G;

/// The numbers every primitive controller uses (SI). The teacher varies some of them from game to
/// game, the way people play differently.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControlParams {
    /// A primitive ends after this long, seconds (the paper's 3 s).
    pub timeout: f64,
    /// The bounding box holding the start and the subgoal is widened by this on every side,
    /// metres (default 2 cm: a marble diameter plus what a wall bounce or a curl round a wall end
    /// carries it beyond the straight line).
    pub box_margin: f64,
    /// A subgoal where the marble should stop is reached within this distance, metres.
    pub position_tolerance: f64,
    /// A subgoal the marble should pass through is reached when it passes within this distance
    /// across the line of travel, metres.
    pub pass_tolerance: f64,
    /// Below this speed the marble counts as stopped, m/s.
    pub rest_speed: f64,
    /// Largest acceleration a controller asks for, m/s².
    pub max_accel: f64,
    /// Deceleration the speed profiles plan with, m/s² (below `max_accel`: the lag eats some).
    pub brake_accel: f64,
    /// Top speed along a line or a wall, m/s.
    pub cruise_speed: f64,
    /// Speed gain: acceleration per m/s of speed error, 1/s.
    pub speed_gain: f64,
    /// Close to a stop the profile asks for no more than this speed per metre left, 1/s.
    pub approach_gain: f64,
    /// Guide's pull back to its line, (m/s²)/m.
    pub lateral_stiffness: f64,
    /// Guide's damping across its line, (m/s²)/(m/s).
    pub lateral_damping: f64,
    /// Tilt pressing the marble against the wall it rolls along, radians.
    pub wall_press: f64,
    /// Servo and sensor lag the controllers predict over, seconds.
    pub latency: f64,
    /// How fast Corner levels the board, rad/s.
    pub level_rate: f64,
    /// Board angles count as reached within this, radians.
    pub angle_tolerance: f64,
    /// A hesitation at the start: the board is held level this long before the controller acts,
    /// seconds (0 by default; the teacher draws it).
    pub reaction_delay: f64,
}

impl Default for ControlParams {
    fn default() -> Self {
        ControlParams {
            timeout: 3.0,
            box_margin: 0.02,
            position_tolerance: 0.003,
            pass_tolerance: 0.006,
            rest_speed: 0.015,
            max_accel: 0.9,
            brake_accel: 0.35,
            cruise_speed: 0.12,
            speed_gain: 7.0,
            approach_gain: 3.0,
            lateral_stiffness: 30.0,
            lateral_damping: 9.0,
            wall_press: 2.5f64.to_radians(),
            latency: 0.06,
            level_rate: 20f64.to_radians(),
            angle_tolerance: 0.3f64.to_radians(),
            reaction_delay: 0.0,
        }
    }
}

/// One primitive to perform: which, toward what subgoal, and the frame it works in.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The primitive.
    pub primitive: Primitive,
    /// Its subgoal.
    pub subgoal: Subgoal,
    /// The direction of travel along the wall (wall primitives) or into the corner with `wall`
    /// (Corner). Guide ignores it.
    pub forward: Direction4,
    /// The direction from the marble toward the wall it rolls along (wall primitives) or the
    /// corner's second wall (Corner). Guide ignores it.
    pub wall: Option<Direction4>,
}

impl Plan {
    /// A Guide to `subgoal`.
    pub fn guide(subgoal: Subgoal) -> Plan {
        let forward = Direction4::nearest(subgoal.velocity).unwrap_or(Direction4::PosX);
        Plan {
            primitive: Primitive::Guide,
            subgoal,
            forward,
            wall: None,
        }
    }
}

/// A finished primitive: its record and the game's events while it ran.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The performance.
    pub performance: Performance,
    /// The game's events during it, in order.
    pub events: Vec<GameEvent>,
}

/// The board angles that give the marble the in-plane acceleration `accel` (m/s²), each within
/// `max_tilt`.
pub fn angles_for(accel: Vec2, max_tilt: f64) -> BoardAngles {
    let angle = |a: f64| {
        (a / ROLLING_ACCEL)
            .clamp(-1.0, 1.0)
            .asin()
            .clamp(-max_tilt, max_tilt)
    };
    BoardAngles::new(angle(accel.x), angle(accel.y))
}

/// The in-plane acceleration (m/s²) the board angles give a rolling marble.
pub fn accel_of(angles: BoardAngles) -> Vec2 {
    Vec2::new(angles.x.sin(), angles.y.sin()) * ROLLING_ACCEL
}

/// The speed to ask for with `remaining` metres to go (negative once passed) to arrive at
/// `end_speed`: the cruise speed, capped by what the braking deceleration can still shed and,
/// close to a stop, by `approach_gain` per metre. Past a stop it asks to come back.
pub fn speed_profile(remaining: f64, end_speed: f64, params: &ControlParams) -> f64 {
    let end_speed = end_speed.max(0.0);
    let e = remaining;
    if e <= 0.0 {
        if end_speed > params.rest_speed {
            return end_speed;
        }
        return -(params.approach_gain * -e).min((2.0 * params.brake_accel * -e).sqrt());
    }
    let brake = (end_speed * end_speed + 2.0 * params.brake_accel * e).sqrt();
    let approach = end_speed + params.approach_gain * e;
    params.cruise_speed.max(end_speed).min(brake).min(approach)
}

/// What a performance is doing now.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// The first part: along the wall, along the line, into the corner.
    Main,
    /// Roll From Wall: off the wall along the line from `from` to the subgoal.
    OffWall { from: Point2 },
    /// Corner: levelling the board from the command `from`, started at time `since`.
    Levelling { from: BoardAngles, since: f64 },
}

/// A primitive in progress: feed it one observation per control period and send the board the
/// command it returns. [`perform`] runs one to its end in an [`Environment`].
#[derive(Clone, Debug)]
pub struct Performer {
    plan: Plan,
    params: ControlParams,
    max_tilt: f64,
    start: MarbleState,
    start_time: f64,
    start_distance: f64,
    box_min: Point2,
    box_max: Point2,
    phase: Phase,
    last_command: BoardAngles,
}

impl Performer {
    /// Start `plan` from the observation `obs`; `start_distance` is the distance to goal there.
    pub fn new(
        plan: Plan,
        params: ControlParams,
        max_tilt: f64,
        obs: &Observation,
        start_distance: f64,
    ) -> Self {
        let a = obs.position;
        let b = plan.subgoal.position;
        let m = Vec2::new(params.box_margin, params.box_margin);
        Performer {
            plan,
            params,
            max_tilt,
            start: MarbleState {
                position: a,
                velocity: obs.velocity,
                angles: obs.angles,
            },
            start_time: obs.time,
            start_distance,
            box_min: Point2::new(a.x.min(b.x), a.y.min(b.y)) - m,
            box_max: Point2::new(a.x.max(b.x), a.y.max(b.y)) + m,
            phase: Phase::Main,
            last_command: obs.angles,
        }
    }

    /// The plan being performed.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// Why the performance ends at `obs` (before commanding this period), if it does: subgoal
    /// reached, outside the bounding box, or the time is up. Game events (hole, goal) are the
    /// environment's and are handled by [`Performer::end_for_events`].
    pub fn end_at(&self, obs: &Observation) -> Option<EndReason> {
        if self.reached(obs) {
            return Some(EndReason::SubgoalReached);
        }
        let p = obs.position;
        if p.x < self.box_min.x
            || p.y < self.box_min.y
            || p.x > self.box_max.x
            || p.y > self.box_max.y
        {
            return Some(EndReason::OutOfBounds);
        }
        if obs.time - self.start_time >= self.params.timeout - 1e-9 {
            return Some(EndReason::Timeout);
        }
        None
    }

    /// Why the game's `events` end the performance, if they do (the first that does).
    pub fn end_for_events(events: &[GameEvent]) -> Option<EndReason> {
        events.first().map(|e| match e {
            GameEvent::FellInHole { .. } => EndReason::Hole,
            GameEvent::NoProgress { .. } => EndReason::NoProgress,
            GameEvent::ReachedGoal => EndReason::Goal,
            GameEvent::TimeLimit => EndReason::GameOver,
        })
    }

    /// The record of the performance, ended at `end` for `reason`; `end_distance` is the
    /// distance to goal at `end.position`.
    pub fn finish(
        &self,
        end: MarbleState,
        end_time: f64,
        reason: EndReason,
        end_distance: f64,
    ) -> Performance {
        Performance {
            primitive: self.plan.primitive,
            subgoal: Some(self.plan.subgoal),
            start_time: self.start_time,
            end_time,
            start: self.start,
            end,
            end_reason: reason,
            progress: self.start_distance - end_distance,
        }
    }

    fn reached(&self, obs: &Observation) -> bool {
        let sg = &self.plan.subgoal;
        let p = obs.position;
        let speed = obs.velocity.norm();
        let stop = sg.velocity.norm() <= self.params.rest_speed;
        let near = (p - sg.position).norm() <= self.params.position_tolerance;
        match (self.plan.primitive, self.phase) {
            (Primitive::Corner, Phase::Levelling { .. }) => {
                let da = (obs.angles.as_vec() - sg.angles.as_vec()).abs().max();
                near && speed <= self.params.rest_speed && da <= self.params.angle_tolerance
            }
            (Primitive::Corner, _) => false,
            _ if stop => near && speed <= self.params.rest_speed,
            (Primitive::RollToCorner | Primitive::RollOffWall, _) => self.remaining_along(p) <= 0.0,
            (Primitive::RollFromWall, Phase::Main) => false,
            (_, Phase::OffWall { from }) => self.passed_line(from, p),
            _ => self.passed_line(self.start.position, p),
        }
    }

    /// Along the wall: metres still to go to the subgoal along the direction of travel.
    fn remaining_along(&self, p: Point2) -> f64 {
        (self.plan.subgoal.position - p).dot(&self.plan.forward.unit())
    }

    /// Past the subgoal on the line from `from` to it, and within the pass tolerance across it.
    fn passed_line(&self, from: Point2, p: Point2) -> bool {
        let (u, n) = line_frame(from, &self.plan.subgoal);
        let d = p - self.plan.subgoal.position;
        d.dot(&u) >= 0.0 && d.dot(&n).abs() <= self.params.pass_tolerance
    }

    /// The board command for this control period.
    pub fn command(&mut self, obs: &Observation) -> BoardAngles {
        let p = obs.position + obs.velocity * self.params.latency;
        let v = obs.velocity;
        let sg = self.plan.subgoal;
        let pr = &self.params;
        if obs.time - self.start_time < pr.reaction_delay {
            self.last_command = BoardAngles::LEVEL;
            return BoardAngles::LEVEL;
        }
        let cmd = match self.plan.primitive {
            Primitive::Guide => {
                angles_for(self.track_line(self.start.position, p, v), self.max_tilt)
            }
            Primitive::RollToCorner | Primitive::RollOffWall => {
                angles_for(self.along_wall(p, v, sg.velocity.norm()), self.max_tilt)
            }
            Primitive::RollFromWall => {
                if let Phase::Main = self.phase {
                    let w = self
                        .plan
                        .wall
                        .map(Direction4::unit)
                        .unwrap_or_else(Vec2::zeros);
                    let off = (sg.position - obs.position).dot(&-w).abs();
                    let release = off.max(0.01);
                    if self.remaining_along(p) <= release {
                        self.phase = Phase::OffWall { from: obs.position };
                    }
                }
                match self.phase {
                    Phase::OffWall { from } => {
                        angles_for(self.track_line(from, p, v), self.max_tilt)
                    }
                    _ => {
                        let end_speed = sg.velocity.norm().max(pr.cruise_speed * 0.5);
                        angles_for(self.along_wall(p, v, end_speed), self.max_tilt)
                    }
                }
            }
            Primitive::Corner => self.corner(obs, p, v),
        };
        self.last_command = cmd;
        cmd
    }

    /// Guide's law: along the line from `from` to the subgoal by the speed profile, across it a
    /// spring-damper onto the line.
    fn track_line(&self, from: Point2, p: Point2, v: Vec2) -> Vec2 {
        let sg = &self.plan.subgoal;
        let pr = &self.params;
        let (u, n) = line_frame(from, sg);
        let remaining = (sg.position - p).dot(&u);
        let end_speed = sg.velocity.dot(&u).max(0.0);
        let stop = sg.velocity.norm() <= pr.rest_speed;
        let along = if stop || remaining > 0.0 {
            speed_profile(remaining, end_speed, pr)
        } else {
            end_speed
        };
        let a_along = pr.speed_gain * (along - v.dot(&u));
        let lateral = (p - sg.position).dot(&n);
        let a_lat = -pr.lateral_stiffness * lateral - pr.lateral_damping * v.dot(&n);
        clamp_norm(u * a_along + n * a_lat, pr.max_accel)
    }

    /// The wall primitives' law: along the wall by the speed profile toward the subgoal, pressed
    /// against the wall; an approach to the wall faster than 2 cm/s is damped so the marble
    /// lands on it instead of bouncing off.
    fn along_wall(&self, p: Point2, v: Vec2, end_speed: f64) -> Vec2 {
        let pr = &self.params;
        let f = self.plan.forward.unit();
        let w = self
            .plan
            .wall
            .map(Direction4::unit)
            .unwrap_or_else(Vec2::zeros);
        let remaining = self.remaining_along(p);
        let mut a_along = pr.speed_gain * (speed_profile(remaining, end_speed, pr) - v.dot(&f));
        if self.plan.primitive == Primitive::RollToCorner && remaining < 0.003 {
            // At the corner: lean into it so the marble settles there.
            a_along = a_along.max(ROLLING_ACCEL * pr.wall_press.sin());
        }
        let press = ROLLING_ACCEL * pr.wall_press.sin();
        let a_wall = press - pr.lateral_damping * (v.dot(&w) - 0.02).max(0.0);
        clamp_norm(f * a_along + w * a_wall, pr.max_accel)
    }

    /// Corner's law: into the corner (along `forward`, pressed toward `wall`), then the board
    /// brought from its command toward the subgoal's almost-level angles.
    fn corner(&mut self, obs: &Observation, p: Point2, v: Vec2) -> BoardAngles {
        let pr = self.params;
        let sg = self.plan.subgoal;
        if let Phase::Main = self.phase {
            let settled = (obs.position - sg.position).norm() <= pr.position_tolerance.max(0.004)
                && obs.velocity.norm() <= pr.rest_speed;
            if settled {
                self.phase = Phase::Levelling {
                    from: self.last_command,
                    since: obs.time,
                };
            }
        }
        match self.phase {
            Phase::Levelling { from, since } => {
                let t = obs.time - since;
                let step = |a: f64, b: f64| {
                    let span = b - a;
                    let k = pr.level_rate * t;
                    if span.abs() <= k {
                        b
                    } else {
                        a + span.signum() * k
                    }
                };
                BoardAngles::new(step(from.x, sg.angles.x), step(from.y, sg.angles.y))
                    .clamped(self.max_tilt)
            }
            _ => {
                let f = self.plan.forward.unit();
                let remaining = self.remaining_along(p);
                let press = ROLLING_ACCEL * pr.wall_press.sin();
                let mut a_along = pr.speed_gain * (speed_profile(remaining, 0.03, &pr) - v.dot(&f));
                if remaining < 0.003 {
                    a_along = a_along.max(press);
                }
                let w = self
                    .plan
                    .wall
                    .map(Direction4::unit)
                    .unwrap_or_else(Vec2::zeros);
                let a_wall = press - pr.lateral_damping * (v.dot(&w) - 0.02).max(0.0);
                angles_for(
                    clamp_norm(f * a_along + w * a_wall, pr.max_accel),
                    self.max_tilt,
                )
            }
        }
    }
}

/// Unit vector from `from` toward the subgoal (or along its velocity when they coincide) and the
/// unit normal to its left.
fn line_frame(from: Point2, sg: &Subgoal) -> (Vec2, Vec2) {
    let d = sg.position - from;
    let u = if d.norm() > 1e-6 {
        d.normalize()
    } else if sg.velocity.norm() > 1e-9 {
        sg.velocity.normalize()
    } else {
        Vec2::new(1.0, 0.0)
    };
    (u, Vec2::new(-u.y, u.x))
}

fn clamp_norm(a: Vec2, max: f64) -> Vec2 {
    let n = a.norm();
    if n > max && n > 0.0 { a * (max / n) } else { a }
}

fn marble_state(obs: &Observation) -> MarbleState {
    MarbleState {
        position: obs.position,
        velocity: obs.velocity,
        angles: obs.angles,
    }
}

/// Perform `plan` in `env` until it ends; returns its record and the game's events meanwhile.
///
/// Each control period: observe; end if the subgoal is reached, the marble is outside the
/// bounding box or the time is up (from the second period on); else command and step, and end on
/// a hole, the goal, a no-progress re-placement or the game's time limit. After a hole the end
/// position is where the marble fell, not where the game put it back.
pub fn perform(
    env: &mut dyn Environment,
    plan: &Plan,
    params: &ControlParams,
) -> Result<Outcome, EnvError> {
    let table: &DistanceTable = env.distance_table();
    let obs = env.observe();
    let start_distance = table.distance(obs.position);
    let mut performer = Performer::new(*plan, *params, env.max_tilt(), &obs, start_distance);
    let mut events = Vec::new();
    let mut periods = 0usize;
    loop {
        let obs = env.observe();
        if env.is_done() {
            let d = env.distance_table().distance(obs.position);
            let reason = if env.result().reached_goal {
                EndReason::Goal
            } else {
                EndReason::GameOver
            };
            return Ok(Outcome {
                performance: performer.finish(marble_state(&obs), obs.time, reason, d),
                events,
            });
        }
        // Every performance lasts at least one control period, so a player that keeps choosing
        // a subgoal it already stands on still moves the game clock on.
        if let Some(reason) = performer.end_at(&obs).filter(|_| periods > 0) {
            let d = env.distance_table().distance(obs.position);
            return Ok(Outcome {
                performance: performer.finish(marble_state(&obs), obs.time, reason, d),
                events,
            });
        }
        let cmd = performer.command(&obs);
        let step_events = env.step(cmd)?;
        periods += 1;
        let reason = Performer::end_for_events(&step_events);
        let fell_at = step_events.iter().find_map(|e| match e {
            GameEvent::FellInHole { at, .. } => Some(*at),
            GameEvent::NoProgress { at, .. } => Some(*at),
            _ => None,
        });
        events.extend(step_events);
        if let Some(reason) = reason {
            let after = env.observe();
            let mut end = marble_state(&after);
            if let Some(at) = fell_at {
                end = MarbleState {
                    position: at,
                    ..marble_state(&obs)
                };
            }
            let d = env.distance_table().distance(end.position);
            return Ok(Outcome {
                performance: performer.finish(end, after.time, reason, d),
                events,
            });
        }
    }
}
