//! The maze: board size, walls, holes, start, goal region and the printed path (metres).
//!
//! A [`Maze`] is always valid: it is built only by [`Maze::from_toml_str`], [`Maze::load`] or
//! [`Maze::builtin`], which check the file and name the file, the field and the fault.
//! The border of the playing field is a wall all round; it is not listed in the file.

use crate::geometry::{Point2, Vec2};
use serde::{Deserialize, Serialize};

/// The maze file format version this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// A straight wall: a segment from `a` to `b` with a thickness (metres). The wall occupies every
/// point within `thickness / 2` of the segment (a capsule-free rectangle: ends are square).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// One end of the wall's centre line.
    pub a: Point2,
    /// The other end of the wall's centre line.
    pub b: Point2,
    /// Full thickness, metres.
    pub thickness: f64,
}

impl Wall {
    /// Unit vector from `a` to `b`.
    pub fn direction(&self) -> Vec2 {
        (self.b - self.a).normalize()
    }

    /// Length of the centre line, metres.
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }
}

/// A hole the marble can fall into (metres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hole {
    /// Centre of the hole.
    pub center: Point2,
    /// Radius of the hole's rim.
    pub radius: f64,
}

/// The goal region: the game ends when the marble's centre is inside it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Centre of the goal region.
    pub center: Point2,
    /// Radius of the goal region.
    pub radius: f64,
}

/// A valid maze. Construct with [`Maze::from_toml_str`], [`Maze::load`] or [`Maze::builtin`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Maze {
    /// Human-readable name.
    pub name: String,
    /// Playing field width (x), metres.
    pub width: f64,
    /// Playing field height (y), metres.
    pub height: f64,
    /// Interior walls (the border is implicit, see [`Maze::border_walls`]).
    pub walls: Vec<Wall>,
    /// Holes.
    pub holes: Vec<Hole>,
    /// Where the marble starts, at rest.
    pub start: Point2,
    /// The goal region.
    pub goal: Goal,
    /// The path printed on the board, a polyline from `start` to the goal's centre.
    pub path: Vec<Point2>,
    /// Marble radius this maze is laid out for, metres (checks like "start inside a wall" use it).
    pub marble_radius: f64,
}
