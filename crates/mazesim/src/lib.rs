//! # mazesim
//!
//! A tilting marble-maze simulator: the maze and its printed path, the distance-to-goal table, the
//! marble's physics on a tilted board (rapier2d, seen from above), a vision-like sensor, the local
//! features of the paper's Section II, and the game's rules (penalties, re-placement, the clock).
//!
//! mazesim knows physics and mazes; it knows nothing of learning.
//!
//! Units are SI throughout (metres, seconds, radians); [`units`] converts to the paper's cm and
//! degrees where a user reads them.

#![deny(missing_docs)]

pub mod distance;
pub mod error;
pub mod features;
pub mod game;
pub mod geometry;
pub mod maze;
pub mod physics;
pub mod sensor;
pub mod servo;
pub mod sim;
pub mod units;

pub use geometry::{BoardAngles, Direction4, Point2, Vec2};
pub use maze::Maze;
