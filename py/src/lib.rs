//! Python bindings of marblemaze, compiled as `marblemaze._marblemaze`.
//!
//! This crate only converts types (numpy arrays in and out, Python enums and dicts) and maps the
//! Rust errors to Python exceptions ([`errors`]); every computation lives in the Rust crates
//! (`mazesim`, `mbpolicy`, `rig`, the root `marblemaze`). The Python package in `python/marblemaze`
//! re-exports this module and adds the pure-Python parts (Gymnasium environment, plots, recordings).

#![deny(missing_docs)]

mod geometry;

use pyo3::prelude::*;

/// Compiled core of the `marblemaze` package: mazes, simulator and policies (Rust).
#[pymodule]
mod _marblemaze {
    use pyo3::prelude::*;

    #[pymodule_export]
    use super::geometry::{Direction4, cm_to_m, deg_to_rad, m_to_cm, rad_to_deg};

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("__version__", env!("CARGO_PKG_VERSION"))?;
        m.add("G", mazesim::units::G)?;
        m.add("M_PER_CM", mazesim::units::M_PER_CM)?;
        Ok(())
    }
}
