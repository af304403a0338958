//! Errors of the maze, the distance table and the simulator.
//!
//! Every maze error names its origin (the file name, or `builtin:<name>`), the field and the fault,
//! so a user editing a maze file by hand can find the line to fix.

use thiserror::Error;

/// What can go wrong reading, checking or using a maze.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum MazeError {
    /// The file could not be read.
    #[error("{origin}: cannot read the maze file: {source}")]
    Io {
        /// The file.
        origin: String,
        /// Why it could not be read.
        #[source]
        source: std::io::Error,
    },
    /// The text is not TOML, or a key is missing, unknown or of the wrong type.
    #[error("{origin}: {message}")]
    Parse {
        /// The file.
        origin: String,
        /// The parser's message (names the key and the line).
        message: String,
    },
    /// The file declares a format version this crate does not read.
    #[error(
        "{origin}: field `version`: version {found} is not supported (this crate reads version {supported})"
    )]
    Version {
        /// The file.
        origin: String,
        /// The version found in the file (as written).
        found: String,
        /// The version this crate reads.
        supported: u32,
    },
    /// The file parses but describes an impossible maze.
    #[error("{origin}: field `{field}`: {fault}")]
    Invalid {
        /// The file.
        origin: String,
        /// The offending field, e.g. `walls[3].thickness` or `path[2]`.
        field: String,
        /// What is wrong with it.
        fault: String,
    },
    /// No built-in maze has this name.
    #[error("no built-in maze is called `{name}` (built-in: {known})")]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
        /// The names that exist, comma-separated.
        known: String,
    },
    /// A distance table was asked with a cell size that cannot work.
    #[error("distance table: cell size {cell} m is not usable ({fault})")]
    CellSize {
        /// The cell size asked for, metres.
        cell: f64,
        /// Why it cannot be used.
        fault: String,
    },
}

/// What can go wrong setting up a simulator.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SimError {
    /// A configuration field has a value the simulator cannot use.
    #[error("simulator configuration: field `{field}`: {fault}")]
    Config {
        /// The offending field, e.g. `physics_hz` or `marble.radius`.
        field: String,
        /// What is wrong with it.
        fault: String,
    },
    /// The maze is invalid, or its distance table cannot be built.
    #[error(transparent)]
    Maze(#[from] MazeError),
    /// A value handed to a simulator call is NaN or infinite.
    #[error("simulator: {call}: argument `{argument}` must be finite, got {value}")]
    NotFinite {
        /// The call, e.g. `place_marble`.
        call: &'static str,
        /// The offending argument, e.g. `position`.
        argument: &'static str,
        /// The value given.
        value: String,
    },
    /// A value handed to a simulator call is finite but beyond what the simulation can
    /// represent or mean.
    #[error("simulator: {call}: argument `{argument}` = {value} is beyond {limit}")]
    OutOfRange {
        /// The call, e.g. `place_marble`.
        call: &'static str,
        /// The offending argument, e.g. `position`.
        argument: &'static str,
        /// The value given.
        value: String,
        /// The bound it passed, with its unit.
        limit: String,
    },
}
