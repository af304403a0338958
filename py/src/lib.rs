//! Python bindings of marblemaze, compiled as `marblemaze._marblemaze`.
//!
//! This crate converts types (numpy arrays in and out, Python enums and dicts), checks its
//! arguments and maps the Rust errors to Python exceptions ([`errors`]); the computations live in
//! the Rust crates (`mazesim`, `mbpolicy`, the root `marblemaze`), except the plausibility check of
//! observations handed in from Python (`game.rs`), which Rust callers never need. The Python
//! package in `python/marblemaze` re-exports this module and adds the pure-Python parts (Gymnasium
//! environment, plots, recordings).

#![deny(missing_docs)]

mod agent;
mod arrays;
mod distance;
mod errors;
mod experiment;
mod features;
mod game;
mod geometry;
mod maze;
mod policy;
mod sim;

use pyo3::prelude::*;

/// Compiled core of the `marblemaze` package: mazes, simulator and policies (Rust).
#[pymodule]
mod _marblemaze {
    use pyo3::prelude::*;
    use pyo3::types::PyTuple;

    #[pymodule_export]
    use super::agent::Agent;
    #[pymodule_export]
    use super::distance::DistanceTable;
    #[pymodule_export]
    use super::errors::{MazeError, PolicyError, RecordingError, SimConfigError};
    #[pymodule_export]
    use super::experiment::run_experiment;
    #[pymodule_export]
    use super::features::{Feature, MazeGeometry};
    #[pymodule_export]
    use super::game::{play_teacher, read_recording, segment};
    #[pymodule_export]
    use super::geometry::{Direction4, cm_to_m, deg_to_rad, m_to_cm, rad_to_deg};
    #[pymodule_export]
    use super::maze::Maze;
    #[pymodule_export]
    use super::policy::{Decision, GridDiscretiser, Policy};
    #[pymodule_export]
    use super::sim::{GameResult, Simulator};

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("G", mazesim::units::G)?;
        m.add("M_PER_CM", mazesim::units::M_PER_CM)?;
        m.add("DEFAULT_CELL", mazesim::distance::DEFAULT_CELL)?;
        let py = m.py();
        m.add(
            "OBSERVATION_FIELDS",
            PyTuple::new(py, super::sim::OBSERVATION_FIELDS)?,
        )?;
        m.add(
            "TRUE_STATE_FIELDS",
            PyTuple::new(py, super::sim::TRUE_STATE_FIELDS)?,
        )?;
        Ok(())
    }
}
