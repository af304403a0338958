//! Hardware in the loop: the real-time loop that plays a real board (two servos on a Dynamixel
//! bus, a camera above it) and the glue that lets mazesim stand in for that hardware.
//!
//! [`RigEnv`] is an [`Environment`] over rig's board API (a servo bus over a serial port), a
//! [`FrameSource`] and rig's [`Tracker`]. One [`Environment::step`] is one loop iteration:
//! command the board (one sync write), wait for the next frame, track the marble, read the
//! board's angles (one sync read), apply the game's rules, log everything to MCAP. A
//! [`Watchdog`] stops the game when the marble is lost for too long, the servos keep failing, the
//! link or the camera dies (its frame sequence breaks, too), or the loop runs late: the board is
//! commanded level, torque is turned off, the recording is closed and the step fails with
//! [`HilError::Watchdog`].
//!
//! The rules: a simulated rig plays by the simulator's own rules (it knows when the marble
//! falls, and puts it back); a real board, which has no referee of its own, is refereed by
//! mazesim's [`Referee`] on the tracked positions (a marble vanishing over a hole fell in; the
//! operator puts it back where the rules say).
//!
//! [`sim`] holds the simulated devices: the servo plant and camera over the simulator, and
//! [`sim::simulated_rig`] wiring them to a `RigEnv` through a pty.
//!
//! # Pacing
//!
//! On hardware the camera paces the loop at 60 Hz and the watchdog checks every iteration's wall
//! time ([`Pacing::RealTime`]). A simulated rig can instead run [`Pacing::AsFastAsDevices`]:
//! each frame is one control period of simulated time, delivered as soon as it is rendered, and
//! lateness is not checked (there is no deadline); everything else — the pty servo link with its
//! wire times, the rendering, the tracking, the watchdog's other rules — is the same.

pub mod sim;
pub mod watchdog;

pub use sim::{SimBoardPlant, SimCamera, SimRigOptions, SimWorld, SimulatedRig, simulated_rig};
pub use watchdog::{Trip, Watchdog, WatchdogConfig};

use crate::control::PathFollower;
use crate::env::{EnvError, Environment};
use crate::primitive::Performance;
use crate::record::{GameInfo, RecordError, Recorder, RecorderOptions};
use crate::teacher::{Teacher, TeacherParams};
use mazesim::distance::{DEFAULT_CELL, DistanceTable};
use mazesim::game::{GameEvent, GameResult, GameRules, Referee, TrajectorySample, Verdict};
use mazesim::geometry::{BoardAngles, Point2, Vec2};
use mazesim::maze::Maze;
use mazesim::sim::{Observation, SimConfig, TrueState};
use rig::board::Board;
use rig::camera::{Frame, FrameSource};
use rig::tracker::{TrackStatus, Tracker, TrackerConfig};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};
use thiserror::Error;

/// What can go wrong in the loop.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum HilError {
    /// The watchdog stopped the rig at game time `time`; the board was commanded level and torque
    /// turned off (`shutdown` says whether that got through).
    #[error("rig stopped at {time:.3} s: {trip}; {shutdown}")]
    Watchdog {
        /// Why.
        trip: Trip,
        /// Game time, seconds.
        time: f64,
        /// How the shutdown went.
        shutdown: String,
    },
    /// Setting up the rig failed (a device, the simulator, a file).
    #[error("setting up the rig: {0}")]
    Setup(String),
    /// A device failed outside the loop.
    #[error("{0}")]
    Device(#[from] rig::Error),
    /// The MCAP log failed.
    #[error("rig log: {0}")]
    Record(#[from] RecordError),
}

/// How the loop is paced.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pacing {
    /// Frames on the wall clock (a real camera; a simulated one sleeps to its frame times); the
    /// watchdog checks lateness.
    RealTime,
    /// Frames as fast as the devices deliver them (simulated rigs only); no lateness check.
    AsFastAsDevices,
}

/// The loop's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigConfig {
    /// Loop (and camera) rate, Hz.
    pub control_hz: f64,
    /// Largest board angle the player may command, rad (commands beyond are clamped).
    pub max_tilt: f64,
    /// The watchdog's limits.
    pub watchdog: WatchdogConfig,
    /// The rules the tracked-position referee applies on a board without its own.
    pub rules: GameRules,
    /// Frames allowed for finding the marble when a game starts.
    pub acquire_frames: u32,
    /// Seconds the operator has to put a marble that fell into a hole back (real board only).
    pub replace_timeout: f64,
    /// How long the loop waits for a simulated servo to take a goal before the frame (simulated
    /// rigs only; a packet corrupted on its way in is never taken, and waits this out). As fast
    /// as the devices go it is long against any scheduler delay, so that a game is the same for
    /// the same seed however loaded the machine is; in real time it must fit a frame.
    pub goal_wait: Duration,
}

impl RigConfig {
    /// Defaults at `control_hz` with `pacing` (lateness checked only in real time).
    pub fn for_pacing(control_hz: f64, pacing: Pacing) -> RigConfig {
        let mut watchdog = WatchdogConfig::for_rate(control_hz);
        watchdog.check_lateness = pacing == Pacing::RealTime;
        RigConfig {
            control_hz,
            max_tilt: 10f64.to_radians(),
            watchdog,
            rules: GameRules::default(),
            acquire_frames: 120,
            replace_timeout: 20.0,
            goal_wait: match pacing {
                Pacing::RealTime => Duration::from_millis(5),
                Pacing::AsFastAsDevices => Duration::from_millis(500),
            },
        }
    }
}

impl Default for RigConfig {
    fn default() -> Self {
        RigConfig::for_pacing(60.0, Pacing::RealTime)
    }
}

/// Counters of the loop, for logs and reports.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LoopStats {
    /// Iterations (steps) played.
    pub steps: u64,
    /// Servo exchanges that failed (after the bus's retries).
    pub servo_errors: u64,
    /// Commands clamped by the board's limits.
    pub clamped: u64,
    /// Frames without a marble detection.
    pub missing_frames: u64,
    /// Frames the camera dropped.
    pub dropped_frames: u64,
    /// Iterations over the watchdog's lateness limit.
    pub late_iterations: u64,
    /// Longest iteration, wall time.
    pub max_iteration: Duration,
    /// Wall time spent in the loop's own work (send, wait for the frame, track, read the
    /// angles), without the player's decisions between steps.
    pub wall_time: Duration,
}

impl LoopStats {
    /// Iterations per second of the loop's own work ([`LoopStats::wall_time`]): the rate the
    /// devices allow.
    pub fn rate_hz(&self) -> f64 {
        let t = self.wall_time.as_secs_f64();
        if t > 0.0 { self.steps as f64 / t } else { 0.0 }
    }
}

/// The last command the loop sent to the servos.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SentCommand {
    /// The board angles sent (after clamping), rad.
    pub angles: BoardAngles,
    /// The bus accepted the write.
    pub delivered: bool,
}

/// A game on the tracked positions, refereed by mazesim's rules (a board without a simulator).
struct TrackedGame {
    referee: Referee,
    travelled: f64,
    last_position: Option<Point2>,
    /// A hole the marble vanished over, and the game time it did.
    in_hole: Option<(usize, f64)>,
    trajectory: Vec<TrajectorySample>,
}

/// The loop as an [`Environment`]: see the module docs.
pub struct RigEnv {
    board: Board,
    camera: Box<dyn FrameSource>,
    frame: Frame,
    tracker: Tracker,
    maze: Maze,
    table: DistanceTable,
    config: RigConfig,
    world: Option<SimWorld>,
    /// The simulator's rules decide the game (else the referee on the tracked positions).
    sim_rules: bool,
    game: TrackedGame,
    watchdog: Watchdog,
    recorder: Option<Recorder<BufWriter<File>>>,
    obs: Observation,
    last_sent: SentCommand,
    game_start: f64,
    stopped: Option<(Trip, f64)>,
    /// When the watchdog had sent level and torque off (before it closed the log).
    made_safe_at: Option<Instant>,
    stats: LoopStats,
    last_frame_at: Option<Instant>,
    /// Raised from outside (a signal handler) to stop the rig at the next frame.
    interrupt: Option<Arc<AtomicBool>>,
}

fn board_angles(a: [f64; 2]) -> BoardAngles {
    BoardAngles::new(a[0], a[1])
}

/// A bus error after which the link cannot recover.
fn link_gone(e: &rig::Error) -> bool {
    matches!(
        e,
        rig::Error::Io { .. } | rig::Error::Closed { .. } | rig::Error::Port { .. }
    )
}

impl RigEnv {
    /// A loop over `board`, `camera` and a tracker made from `tracker`, playing `maze`. With
    /// `world` (a simulated rig) the simulator's rules and true state are used. Turns torque on
    /// and levels the board.
    pub fn new(
        mut board: Board,
        camera: Box<dyn FrameSource>,
        tracker: TrackerConfig,
        maze: Maze,
        config: RigConfig,
        world: Option<SimWorld>,
    ) -> Result<RigEnv, HilError> {
        if !(config.control_hz > 0.0 && config.control_hz.is_finite()) {
            return Err(HilError::Setup(format!(
                "control rate {} Hz must be positive",
                config.control_hz
            )));
        }
        // The simulator's own check of the rules; its other fields are its defaults, which pass.
        SimConfig {
            rules: config.rules,
            ..SimConfig::default()
        }
        .validate()
        .map_err(|e| HilError::Setup(format!("game rules: {e}")))?;
        let table = DistanceTable::new(&maze, DEFAULT_CELL)
            .map_err(|e| HilError::Setup(format!("distance table of maze `{}`: {e}", maze.name)))?;
        let tracker = Tracker::new(tracker)?;
        board.set_torque(true)?;
        board.level()?;
        let dt = 1.0 / config.control_hz;
        let start = maze.start;
        Ok(RigEnv {
            board,
            camera,
            frame: Frame::default(),
            tracker,
            game: TrackedGame {
                referee: Referee::new(config.rules, dt, table.distance(start)),
                travelled: 0.0,
                last_position: None,
                in_hole: None,
                trajectory: Vec::new(),
            },
            table,
            maze,
            watchdog: Watchdog::new(config.watchdog),
            config,
            sim_rules: world.is_some(),
            world,
            recorder: None,
            obs: Observation {
                time: 0.0,
                position: start,
                velocity: Vec2::zeros(),
                angles: BoardAngles::LEVEL,
            },
            last_sent: SentCommand {
                angles: BoardAngles::LEVEL,
                delivered: true,
            },
            game_start: 0.0,
            stopped: None,
            made_safe_at: None,
            stats: LoopStats::default(),
            last_frame_at: None,
            interrupt: None,
        })
    }

    /// Log the game to an MCAP file at `path`, from the next step on. The log is written to
    /// `path` with `.partial` appended and replaces `path` when the game ends
    /// ([`RigEnv::finish_recording`]), so an earlier log there survives a process killed
    /// mid-game, whose own log stays at the `.partial` name. A stopped game's log (the
    /// watchdog's stop, or an error) takes the name only when nothing is there, and otherwise
    /// stays, closed, at the `.partial` name.
    pub fn record_to(
        &mut self,
        path: &Path,
        player: &str,
        seed: u64,
        note: &str,
    ) -> Result<(), HilError> {
        let info = GameInfo {
            player: player.to_string(),
            maze: self.maze.clone(),
            seed,
            control_hz: self.config.control_hz,
            note: note.to_string(),
        };
        // Short flush periods: a stopped rig's log must reach the disk up to the stop.
        let options = RecorderOptions {
            flush_every: 0.1,
            ..RecorderOptions::default()
        };
        self.recorder = Some(Recorder::create_with(path, &info, options)?);
        Ok(())
    }

    /// Write the game's result and close the MCAP log (if any); returns where the log is. The
    /// log of a game stopped before its end takes its name only when no earlier recording is
    /// there ([`Recorder::finish_stopped`]).
    pub fn finish_recording(&mut self) -> Result<Option<PathBuf>, HilError> {
        let Some(rec) = self.recorder.take() else {
            return Ok(None);
        };
        if self.is_done() && self.stopped.is_none() {
            let at = rec.target().to_path_buf();
            rec.finish(Some(&self.result()))?;
            Ok(Some(at))
        } else {
            Ok(Some(rec.finish_stopped()?))
        }
    }

    /// Referee the game on the tracked positions, as on a real board, even over a simulated one
    /// (whose own rules still move the marble underneath: a fall puts it back).
    pub fn referee_tracked_positions(&mut self) {
        self.sim_rules = false;
    }

    /// The simulated world whose rules decide the game, if any.
    fn rules_world(&self) -> Option<&SimWorld> {
        self.world.as_ref().filter(|_| self.sim_rules)
    }

    /// The loop's counters.
    pub fn stats(&self) -> LoopStats {
        self.stats
    }

    /// The last command sent to the servos.
    pub fn last_sent(&self) -> SentCommand {
        self.last_sent
    }

    /// Why the watchdog stopped the rig, and when (game time), if it did.
    pub fn stopped(&self) -> Option<&(Trip, f64)> {
        self.stopped.as_ref()
    }

    /// The moment the watchdog, stopping the rig, had commanded the board level and the
    /// torque off (attempted both, whatever the link answered). The step that stopped returns
    /// later, once the log is closed and synced to disk, which a busy disk can make take
    /// longer than the rig's safety needs.
    pub fn made_safe_at(&self) -> Option<Instant> {
        self.made_safe_at
    }

    /// The tracker (its counters).
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The loop's settings.
    pub fn config(&self) -> &RigConfig {
        &self.config
    }

    fn watchdog_error(&self, trip: &Trip, time: f64, shutdown: String) -> EnvError {
        EnvError::Device(Box::new(HilError::Watchdog {
            trip: trip.clone(),
            time,
            shutdown,
        }))
    }

    /// Stop the rig: level, torque off, close the log, remember why.
    fn trip(&mut self, trip: Trip) -> EnvError {
        let level = if self.world.is_none() {
            // A real board: torque must not go off while the servos are still on their way to
            // level (a dead link fails at once here, and torque off is tried all the same).
            self.board
                .level_and_settle(
                    rig::board::CLOSE_LEVEL_TOLERANCE,
                    rig::board::CLOSE_LEVEL_TIMEOUT,
                )
                .map(|_| ())
        } else {
            // The simulated board moves only as frames advance: there is nothing to wait for.
            self.board.level().map(|_| ())
        };
        self.last_sent = SentCommand {
            angles: BoardAngles::LEVEL,
            // A board that did not settle was told all the same.
            delivered: level
                .as_ref()
                .map_or_else(|e| matches!(e, rig::Error::NotLevel { .. }), |_| true),
        };
        let torque = self.board.set_torque(false);
        self.made_safe_at = Some(Instant::now());
        let mut shutdown = match (&level, &torque) {
            (Ok(_), Ok(())) => "board commanded level, torque off".to_string(),
            (Err(e), Ok(())) => format!("levelling failed ({e}); torque off"),
            (Ok(_), Err(e)) => format!("board commanded level; torque off failed ({e})"),
            (Err(a), Err(b)) => format!("levelling failed ({a}); torque off failed ({b})"),
        };
        if let Some(rec) = self.recorder.take() {
            match rec.finish_stopped() {
                Ok(at) => shutdown.push_str(&format!("; the log is at {}", at.display())),
                Err(e) => shutdown.push_str(&format!("; closing the log failed ({e})")),
            }
        }
        let time = self.obs.time;
        let err = self.watchdog_error(&trip, time, shutdown);
        self.stopped = Some((trip, time));
        err
    }

    /// Send `angles`, feeding the watchdog.
    fn send(&mut self, angles: BoardAngles) -> Result<(), Trip> {
        let plan = self.board.plan([angles.x, angles.y]);
        let before = self.world.as_ref().map(SimWorld::goal_writes);
        match self.board.command([angles.x, angles.y]) {
            Ok(report) => {
                self.last_sent = SentCommand {
                    angles: board_angles(report.sent_rad),
                    delivered: true,
                };
                if report.was_clamped() {
                    self.stats.clamped += 1;
                }
                // Not `servo_ok`: the goal positions go out as one sync write, which no servo
                // answers, so its success says only that the bytes left the port. Only an
                // answered read may reset the count of failures (a servo in shutdown still
                // takes the bytes, and would otherwise never exhaust the budget).
                if let (Some(world), Some(before)) = (&self.world, before) {
                    world.wait_goal_writes(before + 2, self.config.goal_wait);
                }
                Ok(())
            }
            Err(e) => {
                self.last_sent = SentCommand {
                    angles: board_angles(plan.sent_rad),
                    delivered: false,
                };
                self.stats.servo_errors += 1;
                self.watchdog.servo_failed(&e.to_string(), link_gone(&e))
            }
        }
    }

    /// Read the board's angles, feeding the watchdog; `None` when the read failed.
    fn read_angles(&mut self) -> Result<Option<BoardAngles>, Trip> {
        match self.board.angles() {
            Ok(a) => {
                self.watchdog.servo_ok();
                Ok(Some(board_angles(a)))
            }
            Err(e) => {
                self.stats.servo_errors += 1;
                self.watchdog
                    .servo_failed(&e.to_string(), link_gone(&e))
                    .map(|()| None)
            }
        }
    }

    /// The next frame, tracked.
    fn next_estimate(&mut self) -> Result<rig::tracker::TrackEstimate, Trip> {
        let camera_error = |e: rig::Error| Trip::Camera {
            error: e.to_string(),
        };
        self.camera
            .read_frame(&mut self.frame)
            .map_err(camera_error)?;
        self.tracker.process(&self.frame).map_err(camera_error)
    }

    /// Stop the rig as its watchdog does (board level, torque off, log closed, later steps
    /// refused) at the next frame after `flag` is raised: `marblemaze rig` raises it on Ctrl-C
    /// and SIGTERM, which would otherwise end the process with the board tilted and powered.
    pub fn stop_when(&mut self, flag: Arc<AtomicBool>) {
        self.interrupt = Some(flag);
    }

    fn check_interrupt(&self) -> Result<(), Trip> {
        match &self.interrupt {
            Some(flag) if flag.load(Ordering::Relaxed) => Err(Trip::Interrupted),
            _ => Ok(()),
        }
    }

    /// Frames until the tracker has the marble; the game clock starts at that frame.
    fn acquire(&mut self) -> Result<(), Trip> {
        for _ in 0..self.config.acquire_frames.max(1) {
            self.check_interrupt()?;
            let est = self.next_estimate()?;
            if est.status == TrackStatus::Tracking
                && let Some(p) = est.position
            {
                self.game_start = est.timestamp;
                let angles = self.read_angles()?.unwrap_or(BoardAngles::LEVEL);
                self.obs = Observation {
                    time: 0.0,
                    position: p,
                    velocity: Vec2::zeros(),
                    angles,
                };
                self.last_frame_at = Some(Instant::now());
                return Ok(());
            }
        }
        Err(Trip::MarbleLost {
            frames: self.config.acquire_frames,
        })
    }

    /// The referee's events on the tracked marble for one frame (a board without a simulator).
    fn referee_frame(&mut self, est: &rig::tracker::TrackEstimate, ticks: u64) -> Vec<GameEvent> {
        let mut events = Vec::new();
        let g = &mut self.game;
        let now = self.obs.time;
        let seen = est.measured.is_some();
        if g.in_hole.is_some() {
            if seen {
                g.in_hole = None;
            } else {
                // The operator is putting the marble back: the clock waits (the penalty counts).
                return events;
            }
        } else if !seen && est.status == TrackStatus::Lost {
            // Vanished over a hole: it fell in.
            if let Some(last) = g.last_position {
                let r = self.maze.marble_radius;
                if let Some(i) = self
                    .maze
                    .holes
                    .iter()
                    .position(|h| (last - h.center).norm() <= h.radius + r)
                {
                    // Forward from where the marble was last seen, as the simulator's rule
                    // (a hole's centre can take its value from another stretch of the path).
                    let replaced_at = self
                        .table
                        .replacement_point(last, self.config.rules.replace_ahead);
                    events.push(GameEvent::FellInHole {
                        hole: i,
                        at: last,
                        replaced_at,
                    });
                    g.in_hole = Some((i, now));
                    if let Some(end) = g.referee.failure(self.table.distance(replaced_at)) {
                        events.push(end);
                        return events;
                    }
                }
            }
        }
        let p = self.obs.position;
        if let Some(last) = g.last_position
            && seen
        {
            g.travelled += (p - last).norm();
        }
        if seen {
            g.last_position = Some(p);
        }
        let in_goal = (p - self.maze.goal.center).norm() <= self.maze.goal.radius;
        for _ in 0..ticks.max(1) {
            match g.referee.tick(self.table.distance(p), in_goal) {
                Verdict::Continue => {}
                Verdict::Over(e) => {
                    events.push(e);
                    break;
                }
                Verdict::Stalled => {
                    // The rig cannot move the marble: the operator puts it where the rules say.
                    let replaced_at = self
                        .table
                        .replacement_point(p, self.config.rules.replace_ahead);
                    events.push(GameEvent::NoProgress { at: p, replaced_at });
                    if let Some(end) = g.referee.failure(self.table.distance(replaced_at)) {
                        events.push(end);
                        break;
                    }
                }
            }
        }
        g.trajectory.push(TrajectorySample {
            time: g.referee.elapsed(),
            true_position: p,
            observed_position: p,
            velocity: self.obs.velocity,
            angles: self.obs.angles,
            command: self.last_sent.angles,
        });
        events
    }

    fn record(&mut self, events: &[GameEvent]) -> Result<(), EnvError> {
        let truth = self.true_state().unwrap_or(TrueState {
            time: self.obs.time,
            position: self.obs.position,
            velocity: self.obs.velocity,
            angles: self.obs.angles,
            command: self.last_sent.angles,
        });
        if let Some(rec) = self.recorder.as_mut() {
            let fail = |e: RecordError| EnvError::Observer(Box::new(e));
            rec.step(&self.obs, &truth).map_err(fail)?;
            for e in events {
                rec.event(self.obs.time, e).map_err(fail)?;
            }
        }
        Ok(())
    }

    /// Stops the game on a camera stream that restarted (its sequence number went back or jumped
    /// beyond the tracker's limit, or its timestamp went back or leapt beyond the tracker's
    /// longest gap) or dropped more than a second of frames: the referee's clock
    /// ticks once per frame, so across such a gap it would either lose the time or, on a corrupt
    /// counter, run to the time limit at once; and a board tilted blind that long is not played.
    fn check_frame_gap(&self, est: &rig::tracker::TrackEstimate) -> Result<(), Trip> {
        let error = if est.timing.restarted {
            format!(
                "frame {}: the sequence number went back or jumped by more than {} frames, or \
                 the timestamp went back or leapt by more than {} s (camera restarted or \
                 corrupt frame)",
                est.seq,
                self.tracker.config().max_dropped,
                self.tracker.config().max_gap
            )
        } else if est.timing.dropped as f64 > self.config.control_hz.ceil() {
            format!(
                "frame {}: {} frames dropped, more than a second at {} Hz",
                est.seq, est.timing.dropped, self.config.control_hz
            )
        } else {
            return Ok(());
        };
        Err(Trip::Camera { error })
    }

    /// One iteration; a `Trip` stops the rig.
    fn iterate(&mut self, command: BoardAngles) -> Result<Vec<GameEvent>, Trip> {
        self.check_interrupt()?;
        let started = Instant::now();
        self.send(command)?;
        if let Some(world) = &self.world {
            world.set_running(true);
        }
        let est = self.next_estimate()?;
        self.check_frame_gap(&est)?;
        let angles = self.read_angles()?;
        let now = Instant::now();
        let iteration = self
            .last_frame_at
            .map_or(now - started, |t| now.duration_since(t));
        self.last_frame_at = Some(now);
        self.stats.steps += 1;
        self.stats.wall_time += now - started;
        self.stats.max_iteration = self.stats.max_iteration.max(iteration);
        if iteration > self.watchdog.config().late_after {
            self.stats.late_iterations += 1;
        }
        self.stats.dropped_frames = self.stats.dropped_frames.saturating_add(est.timing.dropped);
        if est.measured.is_none() {
            self.stats.missing_frames += 1;
        }
        self.obs.time = est.timestamp - self.game_start;
        if let (Some(p), Some(v)) = (est.position, est.velocity) {
            self.obs.position = p;
            self.obs.velocity = v;
        }
        if let Some(a) = angles {
            self.obs.angles = a;
        }
        let events = match self.rules_world() {
            Some(world) => world.take_events(),
            None => {
                if let Some(world) = &self.world {
                    world.take_events();
                }
                self.referee_frame(&est, est.timing.dropped.saturating_add(1))
            }
        };
        let awaiting_replacement = self.rules_world().is_none()
            && self
                .game
                .in_hole
                .is_some_and(|(_, since)| self.obs.time - since <= self.config.replace_timeout);
        if !awaiting_replacement {
            self.watchdog.marble(est.missing_frames)?;
        }
        self.watchdog.iteration(iteration)?;
        Ok(events)
    }
}

impl Environment for RigEnv {
    fn observe(&self) -> Observation {
        self.obs
    }

    fn step(&mut self, command: BoardAngles) -> Result<Vec<GameEvent>, EnvError> {
        if let Some((trip, time)) = &self.stopped {
            return Err(self.watchdog_error(trip, *time, "the rig is stopped".to_string()));
        }
        if self.is_done() {
            return Err(EnvError::GameOver);
        }
        match self.iterate(command) {
            Ok(events) => {
                self.record(&events)?;
                Ok(events)
            }
            Err(trip) => Err(self.trip(trip)),
        }
    }

    fn new_game(&mut self, seed: u64) -> Result<(), EnvError> {
        if let Some((trip, time)) = &self.stopped {
            return Err(self.watchdog_error(trip, *time, "the rig is stopped".to_string()));
        }
        if let Some(world) = &self.world {
            world.new_game(seed);
        }
        let dt = 1.0 / self.config.control_hz;
        self.game = TrackedGame {
            referee: Referee::new(self.config.rules, dt, self.table.distance(self.maze.start)),
            travelled: 0.0,
            last_position: None,
            in_hole: None,
            trajectory: Vec::new(),
        };
        self.watchdog.reset();
        self.tracker.reset();
        if let Err(trip) = self.send(BoardAngles::LEVEL).and_then(|()| self.acquire()) {
            return Err(self.trip(trip));
        }
        self.game.last_position = Some(self.obs.position);
        Ok(())
    }

    fn maze(&self) -> &Maze {
        &self.maze
    }

    fn distance_table(&self) -> &DistanceTable {
        &self.table
    }

    fn control_dt(&self) -> f64 {
        1.0 / self.config.control_hz
    }

    fn max_tilt(&self) -> f64 {
        self.config.max_tilt
    }

    fn is_done(&self) -> bool {
        self.stopped.is_some()
            || match self.rules_world() {
                Some(world) => world.with_sim(|s| s.is_done()),
                None => self.game.referee.is_over(),
            }
    }

    fn result(&self) -> GameResult {
        match self.rules_world() {
            Some(world) => world.with_sim(|s| s.result()),
            None => {
                let r = &self.game.referee;
                let elapsed = r.elapsed();
                GameResult {
                    reached_goal: r.reached_goal(),
                    time_s: r.clock(),
                    failures: r.failures(),
                    path_length_m: self.maze.path_length(),
                    avg_velocity_m_s: if elapsed > 0.0 {
                        self.game.travelled / elapsed
                    } else {
                        0.0
                    },
                    trajectory: self.game.trajectory.clone(),
                }
            }
        }
    }

    fn true_state(&self) -> Option<TrueState> {
        self.world.as_ref().map(SimWorld::true_state)
    }

    fn note_performance(&mut self, performance: &Performance) -> Result<(), EnvError> {
        if let Some(rec) = self.recorder.as_mut() {
            rec.performed(performance)
                .map_err(|e| EnvError::Observer(Box::new(e)))?;
        }
        Ok(())
    }
}

/// Who plays on the rig.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Player {
    /// The scripted teacher ([`Teacher`]), with the default style ranges.
    Teacher,
    /// The simple path follower ([`PathFollower`]).
    Follow,
}

impl Player {
    /// `teacher` or `follow`.
    pub fn parse(name: &str) -> Option<Player> {
        match name.to_ascii_lowercase().as_str() {
            "teacher" => Some(Player::Teacher),
            "follow" => Some(Player::Follow),
            _ => None,
        }
    }

    /// The name `parse` reads.
    pub fn name(self) -> &'static str {
        match self {
            Player::Teacher => "teacher",
            Player::Follow => "follow",
        }
    }
}

/// Play one whole game on `env` with `player`, seeded with `seed`.
pub fn play_game(env: &mut RigEnv, player: Player, seed: u64) -> Result<GameResult, EnvError> {
    match player {
        Player::Teacher => {
            let maze = env.maze().clone();
            let game = Teacher::new(&maze, TeacherParams::default(), seed).play(env, seed)?;
            Ok(game.result)
        }
        Player::Follow => {
            env.new_game(seed)?;
            let follower = PathFollower::default();
            while !env.is_done() {
                let command = follower.command(&env.observe(), env.distance_table());
                env.step(command)?;
            }
            Ok(env.result())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};

    fn small() -> SimRigOptions {
        SimRigOptions {
            seed: 5,
            width: 320,
            height: 180,
            ..SimRigOptions::default()
        }
    }

    #[test]
    fn game_rules_the_simulator_refuses_are_refused_on_the_rig() {
        let maze = Maze::builtin("A").unwrap();
        for max_game_time in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
            let mut config = RigConfig::for_pacing(60.0, Pacing::AsFastAsDevices);
            config.rules.max_game_time = max_game_time;
            let options = SimRigOptions {
                rig: Some(config),
                ..small()
            };
            let Err(error) = simulated_rig(maze.clone(), options) else {
                panic!("max_game_time {max_game_time} accepted");
            };
            assert!(
                matches!(&error, HilError::Setup(what) if what.contains("rules.max_game_time")),
                "{error}"
            );
        }
    }

    /// The simulated camera with every sequence number from now on shifted by `jump`.
    struct SeqJump {
        inner: Box<dyn FrameSource>,
        jump: Arc<AtomicU64>,
    }

    impl FrameSource for SeqJump {
        fn read_frame(&mut self, frame: &mut Frame) -> rig::Result<()> {
            self.inner.read_frame(frame)?;
            frame.seq = frame.seq.wrapping_add(self.jump.load(Ordering::Relaxed));
            Ok(())
        }
    }

    /// A rig over a real board's kind of servos (a lag, moving in wall time, not with the
    /// simulator's frames): a stop must not turn torque off before they have come level.
    #[test]
    fn a_stopped_board_loses_torque_only_once_level() {
        use rig::board::Calibration;
        use rig::bus::BusConfig;
        use rig::camera::SimulatedCamera;
        use rig::device::{DeviceConfig, FirstOrderServos, simulated_bus};
        use rig::render::{CameraModel, DEFAULT_CAMERA_HEIGHT, RenderStyle};
        use std::sync::atomic::AtomicBool;
        let maze = Maze::builtin("A").unwrap();
        let (bus, device) = simulated_bus(
            FirstOrderServos::new(2, 2048),
            DeviceConfig::default(),
            BusConfig {
                latency: Duration::from_millis(10),
                ..BusConfig::default()
            },
        )
        .unwrap();
        let board = Board::connect(bus, Calibration::default()).unwrap();
        let scene = sim::scene_for_maze(&maze);
        let model = CameraModel::overhead(scene.board_size, 320, 180, DEFAULT_CAMERA_HEIGHT);
        let tracker = TrackerConfig::for_scene(&scene, Some(&model));
        let camera = SimulatedCamera::new(model, RenderStyle::default(), scene, 5).unwrap();
        let config = RigConfig::for_pacing(60.0, Pacing::AsFastAsDevices);
        let mut env = RigEnv::new(board, Box::new(camera), tracker, maze, config, None).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        env.stop_when(stop.clone());
        env.new_game(1).unwrap();
        let tilt = BoardAngles::new(0.1, -0.1);
        let started = Instant::now();
        while device.with_plant(|p| (p.position[0] - 2048.0).abs() < 50.0) {
            env.step(tilt).unwrap();
            assert!(
                started.elapsed() < Duration::from_secs(5),
                "the servos never tilted"
            );
        }
        stop.store(true, Ordering::Relaxed);
        assert!(env.step(tilt).is_err());
        device.with_plant(|p| {
            for x in &p.position {
                assert!((x - 2048.0).abs() <= 6.0, "torque off at {:?}", p.position);
            }
            assert!(p.torque.iter().all(|on| !on), "{:?}", p.torque);
        });
    }

    struct NoCamera;

    impl FrameSource for NoCamera {
        fn read_frame(&mut self, _: &mut Frame) -> rig::Result<()> {
            Err(rig::error::CameraError::EndOfStream { frames: 0 }.into())
        }
    }

    /// A simulated rig refereed on the tracked positions, 30 steps into a game, and the knob that
    /// shifts its camera's sequence numbers.
    fn rig_with_seq_jump(max_dropped: u64) -> (SimulatedRig, Arc<AtomicU64>) {
        let mut rig = simulated_rig(Maze::builtin("A").unwrap(), small()).unwrap();
        let mut tracker = rig.env.tracker.config().clone();
        tracker.max_dropped = max_dropped;
        rig.env.tracker = Tracker::new(tracker).unwrap();
        let jump = Arc::new(AtomicU64::new(0));
        let inner = std::mem::replace(&mut rig.env.camera, Box::new(NoCamera));
        rig.env.camera = Box::new(SeqJump {
            inner,
            jump: jump.clone(),
        });
        rig.env.referee_tracked_positions();
        rig.env.new_game(5).unwrap();
        for _ in 0..30 {
            rig.env.step(BoardAngles::LEVEL).unwrap();
        }
        (rig, jump)
    }

    fn camera_trip(rig: &mut SimulatedRig) -> String {
        let outcome = rig.env.step(BoardAngles::LEVEL);
        assert!(outcome.is_err(), "the game went on: {outcome:?}");
        match rig.env.stopped() {
            Some((Trip::Camera { error }, _)) => error.clone(),
            other => panic!("expected a camera trip, got {other:?}"),
        }
    }

    #[test]
    fn a_few_dropped_frames_tick_the_referee_once_each() {
        let (mut rig, jump) = rig_with_seq_jump(60);
        let before = rig.env.game.referee.elapsed();
        jump.store(5, Ordering::Relaxed);
        rig.env.step(BoardAngles::LEVEL).unwrap();
        let ticks = (rig.env.game.referee.elapsed() - before) * rig.env.config.control_hz;
        assert!((ticks - 6.0).abs() < 1e-6, "{ticks} ticks");
        assert_eq!(rig.env.stats().dropped_frames, 5);
        assert!(!rig.env.is_done());
    }

    #[test]
    fn a_corrupt_sequence_number_stops_the_rig_instead_of_ending_the_game() {
        let (mut rig, jump) = rig_with_seq_jump(60);
        jump.store(1 << 63, Ordering::Relaxed);
        let error = camera_trip(&mut rig);
        assert!(error.contains("jumped by more than 60 frames"), "{error}");
        assert!(rig.env.game.referee.elapsed() < 1.0);
    }

    #[test]
    fn a_sequence_number_going_back_stops_the_rig() {
        let (mut rig, jump) = rig_with_seq_jump(60);
        jump.store(u64::MAX - 10, Ordering::Relaxed);
        let error = camera_trip(&mut rig);
        assert!(error.contains("went back"), "{error}");
    }

    #[test]
    fn more_than_a_second_of_dropped_frames_stops_the_rig() {
        // A tracker that accepts any gap as drops: the loop's own limit, a second of frames.
        let (mut rig, jump) = rig_with_seq_jump(u64::MAX);
        jump.store(61, Ordering::Relaxed);
        let error = camera_trip(&mut rig);
        assert!(error.contains("61 frames dropped"), "{error}");
        assert_eq!(rig.env.stats().dropped_frames, 0);
    }
}
