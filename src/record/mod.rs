//! Recording games to MCAP and reading them back.
//!
//! Every game can be recorded with a [`Recorder`]: the teacher's (`marblemaze teach`), the
//! learning agent's in an experiment (chosen games of trial 0, through
//! [`GameRecording::write`]) and a game on the rig (`marblemaze rig --record`). A recording
//! holds the observed and the true marble state, the commanded and the actual board angles at every
//! control period, the game's events (penalties, goal), the primitives the player performed and
//! the primitive segments cut from the observed play. [`read_recording`] loads a file back into
//! the same types ([`GameRecording`]).
//!
//! The file opens in Foxglove with no plugin: every channel uses the `json` message encoding with
//! a `jsonschema` schema, and the viewing channels use Foxglove's well-known types (the maze and
//! the marble on `/scene` as foxglove.SceneUpdate, the board's tilt on `/tf` as
//! foxglove.FrameTransform, events and primitive starts on `/log` as foxglove.Log).
//!
//! # Crash safety
//!
//! The recorder closes an MCAP chunk and hands it to the operating system every
//! [`RecorderOptions::flush_every`] seconds of game time (and at every game event), so a process
//! killed in the middle of a game leaves a file from which [`read_recovering`] returns
//! everything but at most the last flush period. [`read_recording`] refuses such a file with
//! [`RecordError::Truncated`]; damaged bytes give [`RecordError::Corrupt`]. Neither panics.
//!
//! A recording bound for `game.mcap` is written to `game.mcap.partial`
//! ([`Recorder::partial_path`]) and renamed to `game.mcap` when it is finished, so a game whose
//! recorder is dropped unfinished (an error) or killed leaves any earlier `game.mcap` whole; its
//! own log is the `.partial` file, which is where to point [`read_recovering`], and a later
//! recording to the same name moves it to `game.mcap.partial.1` (the first free number) rather
//! than truncate it. (The rig closes the log of a game its watchdog stopped, which explains the
//! stop, at its name only when no earlier recording is there, else at its `.partial` name.) [`GameRecording::write`] replaces its file atomically too.

mod error;
mod reader;
mod schema;
mod wire;
mod writer;

pub use error::RecordError;
pub use reader::{
    Recovered, read_recording, read_recording_bytes, read_recovering, read_recovering_bytes,
};
pub use writer::{Recorder, RecorderOptions};

use crate::primitive::Performance;
use mazesim::Maze;
use mazesim::game::{GameEvent, GameResult, TrajectorySample};
use mazesim::sim::{Observation, TrueState};

/// Who played which maze, with which seed: the recording's header.
#[derive(Clone, Debug, PartialEq)]
pub struct GameInfo {
    /// The player, e.g. "teacher" or "robot".
    pub player: String,
    /// The maze the game was played on (the whole maze is stored in the file).
    pub maze: Maze,
    /// The seed the game was played with.
    pub seed: u64,
    /// The control rate, Hz.
    pub control_hz: f64,
    /// Free text (the command line, the experiment's name, ...).
    pub note: String,
}

/// One control period: what the robot saw and what really happened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepSample {
    /// The observation (noisy filtered position, its velocity, measured angles).
    pub observation: Observation,
    /// The true state (true position and velocity, actual and commanded angles).
    pub truth: TrueState,
}

/// A game event with the game time it happened at.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedEvent {
    /// Game time, seconds.
    pub time: f64,
    /// What happened.
    pub event: GameEvent,
}

/// A whole recorded game, as read back from a file.
#[derive(Clone, Debug, PartialEq)]
pub struct GameRecording {
    /// The header.
    pub info: GameInfo,
    /// Every control period, in time order.
    pub steps: Vec<StepSample>,
    /// The game's events, in time order.
    pub events: Vec<TimedEvent>,
    /// The primitives the player performed, by its own account (the teacher's labels, or the
    /// robot's choices), in time order.
    pub performed: Vec<Performance>,
    /// Primitive performances cut from the observed play by segmentation, in time order.
    pub segments: Vec<Performance>,
    /// The game's outcome, when the game was finished. Its `trajectory` is rebuilt from the
    /// steps.
    pub result: Option<GameResult>,
}

impl GameRecording {
    /// A recording with a header and nothing else yet.
    pub fn new(info: GameInfo) -> GameRecording {
        GameRecording {
            info,
            steps: Vec::new(),
            events: Vec::new(),
            performed: Vec::new(),
            segments: Vec::new(),
            result: None,
        }
    }

    /// Game time of the last step, seconds (0 with no steps).
    pub fn duration(&self) -> f64 {
        self.steps.last().map_or(0.0, |s| s.truth.time)
    }

    /// The observations alone, in time order (what segmentation works from).
    pub fn observations(&self) -> Vec<Observation> {
        self.steps.iter().map(|s| s.observation).collect()
    }

    /// The steps as the simulator's trajectory samples.
    pub fn trajectory(&self) -> Vec<TrajectorySample> {
        self.steps.iter().map(trajectory_sample).collect()
    }

    /// Write the whole recording to `path`, replacing the file only once the new one is
    /// complete (a temporary sibling renamed over it): a failure leaves the old file whole.
    pub fn write(&self, path: &std::path::Path) -> Result<(), RecordError> {
        let bytes = self.mcap_bytes(path)?;
        mbpolicy::write_atomic(path, &bytes).map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            action: "cannot write the recording",
            source,
        })
    }

    /// The whole recording as the bytes of an MCAP file.
    pub fn to_mcap_bytes(&self) -> Result<Vec<u8>, RecordError> {
        self.mcap_bytes(std::path::Path::new("<memory>"))
    }

    /// [`GameRecording::to_mcap_bytes`], with errors naming `name`.
    fn mcap_bytes(&self, name: &std::path::Path) -> Result<Vec<u8>, RecordError> {
        let mut rec = Recorder::new(
            std::io::Cursor::new(Vec::new()),
            name,
            &self.info,
            RecorderOptions::default(),
        )?;
        self.write_into(&mut rec)?;
        Ok(rec.finish(self.result.as_ref())?.into_inner())
    }

    fn write_into<W: std::io::Write + std::io::Seek>(
        &self,
        rec: &mut Recorder<W>,
    ) -> Result<(), RecordError> {
        // Merge by time so the file's messages come in time order, as a live game writes them.
        let mut events = self.events.iter().peekable();
        let mut performed = self.performed.iter().peekable();
        let mut segments = self.segments.iter().peekable();
        for s in &self.steps {
            let t = s.truth.time;
            while let Some(e) = events.next_if(|e| e.time <= t) {
                rec.event(e.time, &e.event)?;
            }
            while let Some(p) = performed.next_if(|p| p.end_time <= t) {
                rec.performed(p)?;
            }
            while let Some(p) = segments.next_if(|p| p.end_time <= t) {
                rec.segment(p)?;
            }
            rec.step(&s.observation, &s.truth)?;
        }
        for e in events {
            rec.event(e.time, &e.event)?;
        }
        for p in performed {
            rec.performed(p)?;
        }
        for p in segments {
            rec.segment(p)?;
        }
        Ok(())
    }
}

pub(crate) fn trajectory_sample(s: &StepSample) -> TrajectorySample {
    TrajectorySample {
        time: s.truth.time,
        true_position: s.truth.position,
        observed_position: s.observation.position,
        velocity: s.truth.velocity,
        angles: s.truth.angles,
        command: s.truth.command,
    }
}
