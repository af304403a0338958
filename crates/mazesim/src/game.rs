//! The game's rules (the paper's): a clock, the goal, penalties and a cap on the game's length.
//!
//! - The game ends when the marble's centre is inside the goal region.
//! - A **hole** (the marble falls, see [`crate::physics`]) or **no progress for
//!   [`GameRules::stall_time`] seconds** adds [`GameRules::penalty`] seconds to the clock, counts a
//!   failure and re-places the marble at rest [`GameRules::replace_ahead`] metres further along the
//!   printed path ([`DistanceTable::replacement_point`], which also steps past holes): "the marble was
//!   moved forward in the maze".
//!   - After a hole the distance ahead is measured from the marble's last position before the
//!     fall (the hole's own centre can take its table value from another stretch of the path).
//!   - After a stall, from where the marble is.
//!   - Never into the goal: the re-placement stops where the path comes within a marble radius
//!     of the goal region, so a failure cannot win the game.
//! - **Progress** is a new minimum of the distance to the goal ([`DistanceTable::distance`]) by at
//!   least [`GameRules::progress_step`] (1 mm): the running minimum only moves when the marble
//!   beats it by that much, so sensor-scale jitter against a wall is not progress. The stall timer
//!   restarts on progress and on every re-placement; the minimum restarts from the re-placed spot.
//! - The game also ends when the clock, penalties included, reaches [`GameRules::max_game_time`].
//!
//! [`DistanceTable::replacement_point`]: crate::distance::DistanceTable::replacement_point
//! [`DistanceTable::distance`]: crate::distance::DistanceTable::distance

use crate::geometry::{BoardAngles, Point2, Vec2};
use crate::units::m_to_cm;
use serde::{Deserialize, Serialize};

/// The rules' numbers.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GameRules {
    /// Seconds added to the clock per failure (default 10, the paper's).
    pub penalty: f64,
    /// Seconds without progress that count as a failure (default 10, the paper's).
    pub stall_time: f64,
    /// Smallest decrease of the best distance to goal that counts as progress, metres (default 1 mm).
    pub progress_step: f64,
    /// How far along the path a re-placed marble is put, metres (default 3 cm).
    pub replace_ahead: f64,
    /// Cap on the game's clock, penalties included, seconds (default 300).
    pub max_game_time: f64,
}

impl Default for GameRules {
    fn default() -> Self {
        GameRules {
            penalty: 10.0,
            stall_time: 10.0,
            progress_step: 0.001,
            replace_ahead: 0.03,
            max_game_time: 300.0,
        }
    }
}

/// Something the rules did during a step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum GameEvent {
    /// The marble fell into hole `hole` (index into [`crate::Maze::holes`]) at `at`; it was put
    /// back at rest at `replaced_at`. A failure: penalty added.
    FellInHole {
        /// Index of the hole.
        hole: usize,
        /// Where the marble was judged to fall: the point of the tick's travel nearest the
        /// hole's centre (within the rim, up to one tick's travel inside it).
        at: Point2,
        /// Where the marble was put back.
        replaced_at: Point2,
    },
    /// No progress for the stall time with the marble at `at`; it was put back at rest at
    /// `replaced_at`. A failure: penalty added.
    NoProgress {
        /// Where the marble was.
        at: Point2,
        /// Where the marble was put back.
        replaced_at: Point2,
    },
    /// The marble reached the goal: the game is over.
    ReachedGoal,
    /// The clock reached the cap: the game is over.
    TimeLimit,
}

/// One control period of a game, as recorded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySample {
    /// Simulated time since the game started (no penalties), s.
    pub time: f64,
    /// The marble's true centre, m.
    pub true_position: Point2,
    /// The position the sensor reported, m.
    pub observed_position: Point2,
    /// The marble's true velocity, m/s.
    pub velocity: Vec2,
    /// The actual board angles, rad.
    pub angles: BoardAngles,
    /// The commanded board angles, rad.
    pub command: BoardAngles,
}

/// The outcome of a game.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GameResult {
    /// True when the marble reached the goal.
    pub reached_goal: bool,
    /// The clock at the end, penalties included, s.
    pub time_s: f64,
    /// Holes and stalls.
    pub failures: u32,
    /// Length of the maze's printed path, m.
    pub path_length_m: f64,
    /// Mean of the marble's true speed over the simulated time (penalties excluded), m/s.
    pub avg_velocity_m_s: f64,
    /// The game, one sample per control period (empty when recording was off).
    pub trajectory: Vec<TrajectorySample>,
}

impl GameResult {
    /// The average velocity in cm/s, as the paper reports it.
    pub fn avg_velocity_cm_s(&self) -> f64 {
        m_to_cm(self.avg_velocity_m_s)
    }
}

/// What the referee wants done after a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// Play on.
    Continue,
    /// The game is over (goal or time limit).
    Over(GameEvent),
    /// No progress for too long: re-place the marble (a failure).
    Stalled,
}

/// The referee: the clock, the best distance so far, the failures.
#[derive(Clone, Debug, PartialEq)]
pub struct Referee {
    rules: GameRules,
    dt: f64,
    ticks: u64,
    failures: u32,
    best_distance: f64,
    /// Ticks since the last progress.
    since_progress: u64,
    reached_goal: bool,
    over: bool,
}

impl Referee {
    /// A new game ticking every `dt` seconds; the marble starts `distance` metres from the goal.
    pub fn new(rules: GameRules, dt: f64, distance: f64) -> Self {
        Referee {
            rules,
            dt,
            ticks: 0,
            failures: 0,
            best_distance: distance,
            since_progress: 0,
            reached_goal: false,
            over: false,
        }
    }

    /// The rules.
    pub fn rules(&self) -> &GameRules {
        &self.rules
    }

    /// Simulated time since the start, s (no penalties).
    pub fn elapsed(&self) -> f64 {
        // Counted in ticks, so the clock does not drift by summing rounding errors.
        self.ticks as f64 * self.dt
    }

    /// The game clock, penalties included, s.
    pub fn clock(&self) -> f64 {
        self.elapsed() + self.rules.penalty * f64::from(self.failures)
    }

    /// Failures so far.
    pub fn failures(&self) -> u32 {
        self.failures
    }

    /// True when the goal was reached.
    pub fn reached_goal(&self) -> bool {
        self.reached_goal
    }

    /// True when the game is over.
    pub fn is_over(&self) -> bool {
        self.over
    }

    /// The best (smallest) distance to goal that counted as progress, m.
    pub fn best_distance(&self) -> f64 {
        self.best_distance
    }

    /// Seconds since the last progress.
    pub fn since_progress(&self) -> f64 {
        self.since_progress as f64 * self.dt
    }

    /// Let one tick pass with the marble `distance` metres from the goal; `in_goal` when its
    /// centre is in the goal region.
    pub fn tick(&mut self, distance: f64, in_goal: bool) -> Verdict {
        if self.over {
            return Verdict::Continue;
        }
        self.ticks += 1;
        self.since_progress += 1;
        if distance <= self.best_distance - self.rules.progress_step {
            self.best_distance = distance;
            self.since_progress = 0;
        }
        if in_goal {
            self.reached_goal = true;
            self.over = true;
            return Verdict::Over(GameEvent::ReachedGoal);
        }
        if self.clock() >= self.rules.max_game_time {
            self.over = true;
            return Verdict::Over(GameEvent::TimeLimit);
        }
        if self.since_progress() >= self.rules.stall_time - 1e-9 {
            return Verdict::Stalled;
        }
        Verdict::Continue
    }

    /// Count a failure (hole or stall) after which the marble was re-placed `distance` metres
    /// from the goal. Returns the time-limit event when the penalty ends the game.
    pub fn failure(&mut self, distance: f64) -> Option<GameEvent> {
        self.failures += 1;
        self.since_progress = 0;
        self.best_distance = distance;
        if !self.over && self.clock() >= self.rules.max_game_time {
            self.over = true;
            return Some(GameEvent::TimeLimit);
        }
        None
    }
}
