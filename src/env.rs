//! The environment a player acts in: the simulator, or the rig (the real board, or its
//! simulated stand-in) through [`RigEnv`](crate::hil::RigEnv).
//!
//! Players (the teacher, the primitives, the learning agent) see only this trait, so the same code
//! drives a simulated game and the real board. One [`Environment::step`] is one control period:
//! the player commands the board angles, the environment advances by [`Environment::control_dt`]
//! and reports the game's events (penalties, goal, time limit).

use crate::primitive::Performance;
use mazesim::distance::DistanceTable;
use mazesim::game::{GameEvent, GameResult};
use mazesim::geometry::BoardAngles;
use mazesim::maze::Maze;
use mazesim::sim::{Observation, Simulator, TrueState};
use thiserror::Error;

/// What can stop an environment from taking a step.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum EnvError {
    /// A device (servo bus, camera) failed; the message names the device and the fault.
    #[error("device failure: {0}")]
    Device(#[source] Box<dyn std::error::Error + Send + Sync>),
    /// The environment was asked to act after its game ended.
    #[error("the game is over; start a new game before stepping")]
    GameOver,
    /// Something watching the game (a recorder) failed; the message says what.
    #[error("game observer failed: {0}")]
    Observer(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// A marble maze a player can act in: observe, command one control period, read the game.
pub trait Environment {
    /// What the robot sees now: the observed (noisy, filtered) marble position and velocity and
    /// the measured board angles, with the game time.
    fn observe(&self) -> Observation;

    /// Command the board to `command` (radians) for one control period and return the game's
    /// events during it, in order. A finished game gives [`EnvError::GameOver`].
    fn step(&mut self, command: BoardAngles) -> Result<Vec<GameEvent>, EnvError>;

    /// Start a new game: marble at the start at rest, board level, clock at 0. `seed` fixes the
    /// environment's own random draws where it has any (the simulator's sensor noise).
    fn new_game(&mut self, seed: u64) -> Result<(), EnvError>;

    /// The maze being played.
    fn maze(&self) -> &Maze;

    /// The maze's distance-to-goal table along the printed path.
    fn distance_table(&self) -> &DistanceTable;

    /// One control period, seconds.
    fn control_dt(&self) -> f64;

    /// Largest board angle the environment accepts on each axis, radians (commands beyond it
    /// are clamped).
    fn max_tilt(&self) -> f64;

    /// True once the game is over (goal reached or time limit).
    fn is_done(&self) -> bool;

    /// The game's result so far (final once [`Environment::is_done`]).
    fn result(&self) -> GameResult;

    /// The true marble and board state, where the environment knows it (a simulator does; a
    /// real board only knows what it observes). Used for recording, never for decisions.
    fn true_state(&self) -> Option<TrueState> {
        None
    }

    /// A player reports a primitive it has just finished. Environments that record the game
    /// log it; the default ignores it.
    fn note_performance(&mut self, performance: &Performance) -> Result<(), EnvError> {
        let _ = performance;
        Ok(())
    }
}

/// Something that watches a game as it is played (a recorder, a live display).
pub trait GameObserver {
    /// One control period has been played: what the robot sees after it, the true state where
    /// known, and the game's events during it.
    fn step(
        &mut self,
        observation: &Observation,
        truth: Option<&TrueState>,
        events: &[GameEvent],
    ) -> Result<(), EnvError>;

    /// The player finished a primitive.
    fn performed(&mut self, performance: &Performance) -> Result<(), EnvError>;
}

/// An environment whose every step (and every primitive the player reports) is shown to an
/// observer, so a game can be recorded as it is played without the player knowing.
pub struct Watched<E, O> {
    /// The environment played in.
    pub env: E,
    /// Who watches.
    pub observer: O,
}

impl<E: Environment, O: GameObserver> Environment for Watched<E, O> {
    fn observe(&self) -> Observation {
        self.env.observe()
    }

    fn step(&mut self, command: BoardAngles) -> Result<Vec<GameEvent>, EnvError> {
        let events = self.env.step(command)?;
        let obs = self.env.observe();
        let truth = self.env.true_state();
        self.observer.step(&obs, truth.as_ref(), &events)?;
        Ok(events)
    }

    fn new_game(&mut self, seed: u64) -> Result<(), EnvError> {
        self.env.new_game(seed)
    }

    fn maze(&self) -> &Maze {
        self.env.maze()
    }

    fn distance_table(&self) -> &DistanceTable {
        self.env.distance_table()
    }

    fn control_dt(&self) -> f64 {
        self.env.control_dt()
    }

    fn max_tilt(&self) -> f64 {
        self.env.max_tilt()
    }

    fn is_done(&self) -> bool {
        self.env.is_done()
    }

    fn result(&self) -> GameResult {
        self.env.result()
    }

    fn true_state(&self) -> Option<TrueState> {
        self.env.true_state()
    }

    fn note_performance(&mut self, performance: &Performance) -> Result<(), EnvError> {
        self.env.note_performance(performance)?;
        self.observer.performed(performance)
    }
}

impl<T: Environment + ?Sized> Environment for &mut T {
    fn observe(&self) -> Observation {
        (**self).observe()
    }

    fn step(&mut self, command: BoardAngles) -> Result<Vec<GameEvent>, EnvError> {
        (**self).step(command)
    }

    fn new_game(&mut self, seed: u64) -> Result<(), EnvError> {
        (**self).new_game(seed)
    }

    fn maze(&self) -> &Maze {
        (**self).maze()
    }

    fn distance_table(&self) -> &DistanceTable {
        (**self).distance_table()
    }

    fn control_dt(&self) -> f64 {
        (**self).control_dt()
    }

    fn max_tilt(&self) -> f64 {
        (**self).max_tilt()
    }

    fn is_done(&self) -> bool {
        (**self).is_done()
    }

    fn result(&self) -> GameResult {
        (**self).result()
    }

    fn true_state(&self) -> Option<TrueState> {
        (**self).true_state()
    }

    fn note_performance(&mut self, performance: &Performance) -> Result<(), EnvError> {
        (**self).note_performance(performance)
    }
}

impl Environment for Simulator {
    fn observe(&self) -> Observation {
        self.observation()
    }

    fn step(&mut self, command: BoardAngles) -> Result<Vec<GameEvent>, EnvError> {
        if self.is_done() {
            return Err(EnvError::GameOver);
        }
        Ok(Simulator::step(self, command).events)
    }

    fn new_game(&mut self, seed: u64) -> Result<(), EnvError> {
        self.reset(seed);
        Ok(())
    }

    fn maze(&self) -> &Maze {
        Simulator::maze(self)
    }

    fn distance_table(&self) -> &DistanceTable {
        Simulator::distance_table(self)
    }

    fn control_dt(&self) -> f64 {
        Simulator::control_dt(self)
    }

    fn max_tilt(&self) -> f64 {
        self.config().max_tilt
    }

    fn is_done(&self) -> bool {
        Simulator::is_done(self)
    }

    fn result(&self) -> GameResult {
        Simulator::result(self)
    }

    fn true_state(&self) -> Option<TrueState> {
        Some(Simulator::true_state(self))
    }
}
