//! Board geometry and units: `Direction4` as a Python enum and the SI/paper-unit conversions.

use pyo3::prelude::*;

/// One of the four movement directions parallel and perpendicular to the maze walls.
#[pyclass(eq, eq_int, frozen, hash, from_py_object, module = "marblemaze")]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Direction4 {
    /// Toward +x.
    PosX,
    /// Toward +y.
    PosY,
    /// Toward -x.
    NegX,
    /// Toward -y.
    NegY,
}

impl From<mazesim::Direction4> for Direction4 {
    fn from(d: mazesim::Direction4) -> Self {
        match d {
            mazesim::Direction4::PosX => Direction4::PosX,
            mazesim::Direction4::PosY => Direction4::PosY,
            mazesim::Direction4::NegX => Direction4::NegX,
            mazesim::Direction4::NegY => Direction4::NegY,
        }
    }
}

impl From<Direction4> for mazesim::Direction4 {
    fn from(d: Direction4) -> Self {
        match d {
            Direction4::PosX => mazesim::Direction4::PosX,
            Direction4::PosY => mazesim::Direction4::PosY,
            Direction4::NegX => mazesim::Direction4::NegX,
            Direction4::NegY => mazesim::Direction4::NegY,
        }
    }
}

/// A pair of floats as a board vector.
fn vec2(v: (f64, f64)) -> mazesim::Vec2 {
    mazesim::Vec2::new(v.0, v.1)
}

#[pymethods]
impl Direction4 {
    /// The unit vector (x, y) of this direction.
    fn unit(&self) -> (f64, f64) {
        let u = mazesim::Direction4::from(*self).unit();
        (u.x, u.y)
    }

    /// The direction 90 degrees counter-clockwise ("left" when this one is "forward").
    fn left(&self) -> Direction4 {
        mazesim::Direction4::from(*self).left().into()
    }

    /// The direction 90 degrees clockwise ("right" when this one is "forward").
    fn right(&self) -> Direction4 {
        mazesim::Direction4::from(*self).right().into()
    }

    /// The opposite direction.
    fn reverse(&self) -> Direction4 {
        mazesim::Direction4::from(*self).reverse().into()
    }

    /// A board-frame vector (x, y) in the local frame whose forward axis is this direction:
    /// (forward component, left component).
    #[pyo3(name = "to_local")]
    fn in_local_frame(&self, v: (f64, f64)) -> (f64, f64) {
        let l = mazesim::Direction4::from(*self).to_local(vec2(v));
        (l.x, l.y)
    }

    /// Inverse of `to_local`: a local (forward, left) vector back in board coordinates.
    #[pyo3(name = "to_board")]
    fn in_board_frame(&self, local: (f64, f64)) -> (f64, f64) {
        let b = mazesim::Direction4::from(*self).to_board(vec2(local));
        (b.x, b.y)
    }

    /// The direction nearest to the vector (x, y) (ties toward x); None for a zero or non-finite
    /// vector.
    #[staticmethod]
    fn nearest(v: (f64, f64)) -> Option<Direction4> {
        mazesim::Direction4::nearest(vec2(v)).map(Into::into)
    }

    /// All four, counter-clockwise from +x.
    #[staticmethod]
    fn all() -> Vec<Direction4> {
        mazesim::Direction4::ALL.iter().map(|&d| d.into()).collect()
    }
}

/// Metres to centimetres.
#[pyfunction]
pub fn m_to_cm(m: f64) -> f64 {
    mazesim::units::m_to_cm(m)
}

/// Centimetres to metres.
#[pyfunction]
pub fn cm_to_m(cm: f64) -> f64 {
    mazesim::units::cm_to_m(cm)
}

/// Radians to degrees.
#[pyfunction]
pub fn rad_to_deg(rad: f64) -> f64 {
    mazesim::units::rad_to_deg(rad)
}

/// Degrees to radians.
#[pyfunction]
pub fn deg_to_rad(deg: f64) -> f64 {
    mazesim::units::deg_to_rad(deg)
}
