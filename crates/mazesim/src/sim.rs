//! The simulator: a maze, the marble's physics, the servos, the sensor and the referee, stepped
//! at the control rate.
//!
//! One [`Simulator::step`] is one control period (1/[`SimConfig::control_hz`], 60 Hz by default):
//! the command is clamped to ±[`SimConfig::max_tilt`] (NaN: level), then the servos, the physics
//! and the rules advance [`SimConfig::physics_hz`]/`control_hz` ticks (240 Hz by default, 4 ticks),
//! then the sensor takes one frame. The physics rate must be a whole multiple of the control rate.
//!
//! The random stream (the sensor's noise) is seeded by the `seed` given to [`Simulator::new`] /
//! [`Simulator::reset`], and the physics is deterministic, so one seed and one sequence of
//! commands give a bit-identical game.

use crate::distance::{DEFAULT_CELL, DistanceTable};
use crate::error::SimError;
use crate::game::{GameEvent, GameResult, GameRules, Referee, TrajectorySample, Verdict};
use crate::geometry::{BoardAngles, Point2, Vec2};
use crate::maze::Maze;
use crate::physics::{BoardPhysics, MarbleParams, check_finite, hole_crossed};
use crate::sensor::{Sensor, SensorParams};
use crate::servo::{Servo, ServoParams};
use serde::{Deserialize, Serialize};

/// Everything configurable about a simulated board.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimConfig {
    /// Physics ticks per second (default 240; a whole multiple of `control_hz`).
    pub physics_hz: f64,
    /// Control and observation periods per second (default 60, the camera's frame rate).
    pub control_hz: f64,
    /// Largest board angle on each axis, radians (default 10°).
    pub max_tilt: f64,
    /// The marble and its contacts.
    pub marble: MarbleParams,
    /// The servos.
    pub servo: ServoParams,
    /// The vision-like sensor.
    pub sensor: SensorParams,
    /// The game's rules.
    pub rules: GameRules,
}

/// Most physics ticks per simulated second [`SimConfig::validate`] accepts: beyond it one
/// control step would hold the caller (the Python one too) for an unbounded time.
pub const MAX_PHYSICS_HZ: f64 = 100_000.0;

/// Densities of the marble [`SimConfig::validate`] accepts, kg/m³ (below a table-tennis ball's
/// to beyond tungsten's).
pub const MARBLE_DENSITY: (f64, f64) = (10.0, 50_000.0);

/// Largest sensor position noise [`SimConfig::validate`] accepts, m: noise of the board's size
/// would make every observation meaningless (and, large enough, NaN).
pub const MAX_POSITION_NOISE: f64 = 0.05;

/// Farthest from the board's origin [`Simulator::place_marble`] puts the marble, m (off the
/// board is allowed: a camera then sees an empty board; rapier's f32 is not, past 1e38).
pub const MAX_PLACEMENT: f64 = 100.0;

/// Fastest speed [`Simulator::place_marble`] gives the marble, m/s (a tilted board reaches
/// about 1 m/s).
pub const MAX_PLACED_SPEED: f64 = 100.0;

/// Fewest control steps per second [`SimConfig::validate`] accepts.
pub const MIN_CONTROL_HZ: f64 = 1.0;

/// Longest game [`SimConfig::validate`] accepts, s (a day): a game runs to its time limit, and
/// its trajectory grows with it.
pub const MAX_GAME_TIME: f64 = 86_400.0;

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            physics_hz: 240.0,
            control_hz: 60.0,
            max_tilt: 10f64.to_radians(),
            marble: MarbleParams::default(),
            servo: ServoParams::default(),
            sensor: SensorParams::default(),
            rules: GameRules::default(),
        }
    }
}

impl SimConfig {
    /// The defaults, with the marble radius the maze is laid out for.
    pub fn for_maze(maze: &Maze) -> SimConfig {
        let mut c = SimConfig::default();
        c.marble.radius = maze.marble_radius;
        c
    }

    /// Physics ticks per control period.
    pub fn substeps(&self) -> usize {
        (self.physics_hz / self.control_hz).round().max(1.0) as usize
    }

    /// Check every field; the error names the field and the fault.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |field: &str, fault: String| {
            Err(SimError::Config {
                field: field.to_string(),
                fault,
            })
        };
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(field, format!("{v} must be a positive number"))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                bad(field, format!("{v} must be a number ≥ 0"))
            }
        };
        let gain = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= 1.0 {
                Ok(())
            } else {
                bad(field, format!("{v} must be in (0, 1]"))
            }
        };
        positive("physics_hz", self.physics_hz)?;
        positive("control_hz", self.control_hz)?;
        if self.physics_hz > MAX_PHYSICS_HZ {
            return bad(
                "physics_hz",
                format!("{} Hz is above {MAX_PHYSICS_HZ} Hz", self.physics_hz),
            );
        }
        if self.control_hz < MIN_CONTROL_HZ {
            return bad(
                "control_hz",
                format!("{} Hz is below {MIN_CONTROL_HZ} Hz", self.control_hz),
            );
        }
        let ratio = self.physics_hz / self.control_hz;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return bad(
                "physics_hz",
                format!(
                    "{} Hz must be a whole multiple of control_hz ({} Hz)",
                    self.physics_hz, self.control_hz
                ),
            );
        }
        positive("max_tilt", self.max_tilt)?;
        if self.max_tilt > std::f64::consts::FRAC_PI_4 {
            return bad(
                "max_tilt",
                format!("{} rad is steeper than 45°", self.max_tilt),
            );
        }
        let m = &self.marble;
        positive("marble.radius", m.radius)?;
        // Far outside this range the solver's contacts fail (at 1e30 or 1e-40 kg/m³ the marble
        // went through the walls).
        if !(MARBLE_DENSITY.0..=MARBLE_DENSITY.1).contains(&m.density) {
            return bad(
                "marble.density",
                format!(
                    "{} kg/m³ must be in [{}, {}]",
                    m.density, MARBLE_DENSITY.0, MARBLE_DENSITY.1
                ),
            );
        }
        non_negative("marble.rolling_resistance", m.rolling_resistance)?;
        non_negative("marble.static_threshold", m.static_threshold)?;
        non_negative("marble.rest_speed", m.rest_speed)?;
        non_negative("marble.wall_friction", m.wall_friction)?;
        if !(0.0..=1.0).contains(&m.wall_restitution) {
            return bad(
                "marble.wall_restitution",
                format!("{} must be in [0, 1]", m.wall_restitution),
            );
        }
        if !(1..=64).contains(&m.solver_iterations) {
            return bad(
                "marble.solver_iterations",
                format!("{} must be in 1..=64", m.solver_iterations),
            );
        }
        positive("servo.max_rate", self.servo.max_rate)?;
        non_negative("servo.time_constant", self.servo.time_constant)?;
        non_negative("sensor.position_noise", self.sensor.position_noise)?;
        if self.sensor.position_noise > MAX_POSITION_NOISE {
            return bad(
                "sensor.position_noise",
                format!(
                    "{} m is not small beside the board (at most {MAX_POSITION_NOISE} m)",
                    self.sensor.position_noise
                ),
            );
        }
        gain("sensor.position_gain", self.sensor.position_gain)?;
        gain("sensor.velocity_gain", self.sensor.velocity_gain)?;
        non_negative("sensor.angle_resolution", self.sensor.angle_resolution)?;
        let r = &self.rules;
        non_negative("rules.penalty", r.penalty)?;
        positive("rules.stall_time", r.stall_time)?;
        positive("rules.progress_step", r.progress_step)?;
        non_negative("rules.replace_ahead", r.replace_ahead)?;
        positive("rules.max_game_time", r.max_game_time)?;
        if r.max_game_time > MAX_GAME_TIME {
            return bad(
                "rules.max_game_time",
                format!("{} s is longer than {MAX_GAME_TIME} s", r.max_game_time),
            );
        }
        // The stall rule is checked once per control step; a shorter stall time would count a
        // failure (and its penalty) on every step.
        if r.stall_time < 1.0 / self.control_hz {
            return bad(
                "rules.stall_time",
                format!(
                    "{} s is shorter than one control period (1/{} Hz)",
                    r.stall_time, self.control_hz
                ),
            );
        }
        Ok(())
    }
}

/// What the robot sees at the end of a control period.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Simulated time since the game started (no penalties), s.
    pub time: f64,
    /// The filtered noisy marble position, m.
    pub position: Point2,
    /// The velocity from the filtered position, m/s.
    pub velocity: Vec2,
    /// The measured board angles, rad.
    pub angles: BoardAngles,
}

/// The simulator's true state, for tests and logs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrueState {
    /// Simulated time since the game started (no penalties), s.
    pub time: f64,
    /// The marble's centre, m.
    pub position: Point2,
    /// The marble's velocity, m/s.
    pub velocity: Vec2,
    /// The actual board angles, rad.
    pub angles: BoardAngles,
    /// The last command (clamped), rad.
    pub command: BoardAngles,
}

/// What happened during one [`Simulator::step`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The rules' events, in order.
    pub events: Vec<GameEvent>,
}

/// A simulated marble maze. See the module docs.
pub struct Simulator {
    maze: Maze,
    config: SimConfig,
    table: DistanceTable,
    physics: BoardPhysics,
    servo: Servo,
    sensor: Sensor,
    referee: Referee,
    command: BoardAngles,
    substeps: usize,
    physics_dt: f64,
    control_dt: f64,
    distance_travelled: f64,
    recording: bool,
    trajectory: Vec<TrajectorySample>,
}

impl Simulator {
    /// A simulator for `maze`, the marble at the start at rest, the board level.
    pub fn new(maze: Maze, config: SimConfig, seed: u64) -> Result<Simulator, SimError> {
        config.validate()?;
        maze.validate()?;
        if (config.marble.radius - maze.marble_radius).abs() > 1e-9 {
            return Err(SimError::Config {
                field: "marble.radius".to_string(),
                fault: format!(
                    "{} m differs from the radius maze `{}` is laid out for ({} m); use SimConfig::for_maze",
                    config.marble.radius, maze.name, maze.marble_radius
                ),
            });
        }
        let table = DistanceTable::new(&maze, DEFAULT_CELL)?;
        let substeps = config.substeps();
        let control_dt = 1.0 / config.control_hz;
        let physics_dt = control_dt / substeps as f64;
        let physics = BoardPhysics::new(&maze, config.marble, physics_dt, maze.start)?;
        let referee = Referee::new(config.rules, physics_dt, table.distance(maze.start));
        Ok(Simulator {
            servo: Servo::new(config.servo, BoardAngles::LEVEL),
            sensor: Sensor::new(config.sensor, seed, maze.start),
            physics,
            referee,
            table,
            maze,
            config,
            command: BoardAngles::LEVEL,
            substeps,
            physics_dt,
            control_dt,
            distance_travelled: 0.0,
            recording: true,
            trajectory: Vec::new(),
        })
    }

    /// A new game: the marble at the start at rest, the board level, the clock at 0, the random
    /// stream seeded by `seed`.
    pub fn reset(&mut self, seed: u64) {
        let start = self.maze.start;
        self.physics.reset_unchecked(start);
        self.servo = Servo::new(self.config.servo, BoardAngles::LEVEL);
        self.sensor = Sensor::new(self.config.sensor, seed, start);
        self.referee = Referee::new(
            self.config.rules,
            self.physics_dt,
            self.table.distance(start),
        );
        self.command = BoardAngles::LEVEL;
        self.distance_travelled = 0.0;
        self.trajectory.clear();
    }

    /// Advance one control period with the board commanded to `command` (clamped to the tilt
    /// limit; a NaN angle means level). Does nothing once the game is over.
    pub fn step(&mut self, command: BoardAngles) -> StepReport {
        let mut report = StepReport::default();
        if self.referee.is_over() {
            return report;
        }
        let command = command.clamped(self.config.max_tilt);
        self.command = command;
        let dt = self.physics_dt;
        for _ in 0..self.substeps {
            self.servo.step(command, dt);
            let before = self.physics.position();
            self.physics.step(self.servo.actual());
            let mut at = self.physics.position();
            self.distance_travelled += self.physics.velocity().norm() * dt;
            if let Some((hole, cross)) = hole_crossed(&self.maze.holes, before, at) {
                // Forward from where the marble was: a hole's centre can take its table value
                // from another stretch of the path, behind the rim the marble came from.
                let replaced_at = self.replace(before);
                report.events.push(GameEvent::FellInHole {
                    hole,
                    at: cross,
                    replaced_at,
                });
                at = replaced_at;
                if let Some(end) = self.referee.failure(self.table.distance(replaced_at)) {
                    report.events.push(end);
                    break;
                }
            }
            let in_goal = (at - self.maze.goal.center).norm() <= self.maze.goal.radius;
            match self.referee.tick(self.table.distance(at), in_goal) {
                Verdict::Continue => {}
                Verdict::Over(event) => {
                    report.events.push(event);
                    break;
                }
                Verdict::Stalled => {
                    let replaced_at = self.replace(at);
                    report
                        .events
                        .push(GameEvent::NoProgress { at, replaced_at });
                    if let Some(end) = self.referee.failure(self.table.distance(replaced_at)) {
                        report.events.push(end);
                        break;
                    }
                }
            }
        }
        self.sensor
            .measure(self.physics.position(), self.control_dt);
        if self.recording {
            self.trajectory.push(TrajectorySample {
                time: self.referee.elapsed(),
                true_position: self.physics.position(),
                observed_position: self.sensor.position(),
                velocity: self.physics.velocity(),
                angles: self.servo.actual(),
                command,
            });
        }
        report
    }

    /// Put the marble at rest `replace_ahead` along the path from `from`; the sensor re-acquires it.
    fn replace(&mut self, from: Point2) -> Point2 {
        let p = self
            .table
            .replacement_point(from, self.config.rules.replace_ahead);
        self.physics.place_unchecked(p, Vec2::zeros());
        self.sensor.reacquire(p);
        p
    }

    /// What the robot sees now.
    pub fn observation(&self) -> Observation {
        Observation {
            time: self.referee.elapsed(),
            position: self.sensor.position(),
            velocity: self.sensor.velocity(),
            angles: self.sensor.measured_angles(self.servo.actual()),
        }
    }

    /// The true state now.
    pub fn true_state(&self) -> TrueState {
        TrueState {
            time: self.referee.elapsed(),
            position: self.physics.position(),
            velocity: self.physics.velocity(),
            angles: self.servo.actual(),
            command: self.command,
        }
    }

    /// The maze.
    pub fn maze(&self) -> &Maze {
        &self.maze
    }

    /// The maze's distance-to-goal table.
    pub fn distance_table(&self) -> &DistanceTable {
        &self.table
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// One control period, s.
    pub fn control_dt(&self) -> f64 {
        self.control_dt
    }

    /// One physics tick, s.
    pub fn physics_dt(&self) -> f64 {
        self.physics_dt
    }

    /// Simulated time since the game started (no penalties), s.
    pub fn time(&self) -> f64 {
        self.referee.elapsed()
    }

    /// The game clock, penalties included, s.
    pub fn clock(&self) -> f64 {
        self.referee.clock()
    }

    /// Failures so far.
    pub fn failures(&self) -> u32 {
        self.referee.failures()
    }

    /// True when the game is over (goal or time limit).
    pub fn is_done(&self) -> bool {
        self.referee.is_over()
    }

    /// The game's result so far (final once [`Simulator::is_done`]).
    pub fn result(&self) -> GameResult {
        let elapsed = self.referee.elapsed();
        GameResult {
            reached_goal: self.referee.reached_goal(),
            time_s: self.referee.clock(),
            failures: self.referee.failures(),
            path_length_m: self.maze.path_length(),
            avg_velocity_m_s: if elapsed > 0.0 {
                self.distance_travelled / elapsed
            } else {
                0.0
            },
            trajectory: self.trajectory.clone(),
        }
    }

    /// Put the marble at `position` with `velocity` at once (tests and what-ifs); the sensor
    /// re-acquires it there. A NaN or infinite coordinate is refused with
    /// [`SimError::NotFinite`], a position beyond [`MAX_PLACEMENT`] or a speed beyond
    /// [`MAX_PLACED_SPEED`] with [`SimError::OutOfRange`]; either leaves the marble where it
    /// was.
    pub fn place_marble(&mut self, position: Point2, velocity: Vec2) -> Result<(), SimError> {
        // The physics engine would take a NaN and make every later step NaN; it computes in
        // f32, where 1e39 is infinite.
        check_finite("place_marble", "position", position.coords)?;
        check_finite("place_marble", "velocity", velocity)?;
        check_bounded("place_marble", "position", position.coords, MAX_PLACEMENT)?;
        check_bounded("place_marble", "velocity", velocity, MAX_PLACED_SPEED)?;
        self.physics.place_unchecked(position, velocity);
        self.sensor.reacquire(position);
        Ok(())
    }

    /// Set the actual board angles at once (clamped to the tilt limit), the servos at rest there.
    pub fn set_board_angles(&mut self, a: BoardAngles) {
        let a = a.clamped(self.config.max_tilt);
        self.servo.set(a);
        self.command = a;
    }

    /// Record the trajectory (on by default; off makes long runs cheaper).
    pub fn set_recording(&mut self, on: bool) {
        self.recording = on;
    }

    /// True when the marble touches a wall now.
    pub fn touching_wall(&self) -> bool {
        self.physics.touching_wall()
    }
}

/// [`SimError::OutOfRange`] unless `v` has both coordinates (a position) or its length (a
/// velocity) within `limit`.
fn check_bounded(
    call: &'static str,
    argument: &'static str,
    v: Vec2,
    limit: f64,
) -> Result<(), SimError> {
    let (size, unit) = if argument == "velocity" {
        (v.norm(), "m/s")
    } else {
        (v.x.abs().max(v.y.abs()), "m")
    };
    if size <= limit {
        Ok(())
    } else {
        Err(SimError::OutOfRange {
            call,
            argument,
            value: format!("({}, {})", v.x, v.y),
            limit: format!("{limit} {unit}"),
        })
    }
}
