//! # marblemaze
//!
//! The loop that ties the three crates together: a robot learns to play a tilting marble maze from
//! watching a teacher and then gets better by practising (Bentivegna, Atkeson and Cheng, *Learning
//! Similar Tasks From Observation and Practice*).
//!
//! - [`mazesim`] simulates the board; [`mbpolicy`] is the memory-based learner; [`rig`] talks to a
//!   real board's servos and camera. None of them knows the others.
//! - [`env::Environment`] is what every player acts in: the simulator, or the rig through [`hil`].
//! - [`primitive`] holds the paper's five primitives as controllers (Action Generation);
//!   [`teacher`] plays whole games with them; [`segment`] cuts observed play back into primitive
//!   performances (learning from observation).
//! - [`agent`] is the learner playing the maze (GG, LG, LL), [`experiment`] the paper's Fig. 5, 8
//!   and 9, [`plot`] their PNG curves, [`record`] MCAP recordings of any game.
//! - [`control`] is a simple path follower, the `play` subcommand's player.
//!
//! ```no_run
//! use marblemaze::agent::Condition;
//! use marblemaze::experiment::{ExperimentSpec, run, summarize, summary_table};
//! use mazesim::Maze;
//!
//! let mut spec = ExperimentSpec::fig8(Maze::builtin("A")?);
//! spec.conditions = vec![Condition::LG];
//! spec.trials = 2;
//! spec.games = 40;
//! spec.practice_from = 11;
//! let (_pool, rows) = run(&spec, &|| ())?;
//! print!("{}", summary_table(&summarize(&rows, 10)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![deny(missing_docs)]

pub mod agent;
pub mod control;
pub mod env;
pub mod experiment;
pub mod hil;
pub mod plot;
pub mod primitive;
pub mod record;
pub mod segment;
pub mod teacher;
