//! Local features (the paper's Section II, Table I): `Feature`, `MazeGeometry` and its queries.

use crate::distance::{finite, point, reach};
use crate::geometry::Direction4;
use crate::maze::Maze;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// One direction's feature, Table I's values; `int(feature)` is the code policies compare.
#[pyclass(eq, eq_int, frozen, hash, from_py_object, module = "marblemaze")]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Feature {
    /// Nothing within range.
    Nothing,
    /// A wall.
    Wall,
    /// A corner: the wall met makes a corner with another.
    Corner,
    /// A hole.
    Hole,
    /// Side only: a wall beside the marble that ends ahead ("Wall/End").
    WallEnd,
    /// Side only: a wall that ends right beside the marble ("Wall Edge").
    WallEdge,
    /// Side only: a wall beside the marble running into a corner ahead ("Wall/Corner").
    WallCorner,
    /// Side only: a wall beside the marble with a hole along it ahead ("Wall/Hole").
    WallHole,
}

impl From<mazesim::features::Feature> for Feature {
    fn from(f: mazesim::features::Feature) -> Self {
        use mazesim::features::Feature as F;
        match f {
            F::Nothing => Feature::Nothing,
            F::Wall => Feature::Wall,
            F::Corner => Feature::Corner,
            F::Hole => Feature::Hole,
            F::WallEnd => Feature::WallEnd,
            F::WallEdge => Feature::WallEdge,
            F::WallCorner => Feature::WallCorner,
            F::WallHole => Feature::WallHole,
        }
    }
}

impl From<Feature> for mazesim::features::Feature {
    fn from(f: Feature) -> Self {
        use mazesim::features::Feature as F;
        match f {
            Feature::Nothing => F::Nothing,
            Feature::Wall => F::Wall,
            Feature::Corner => F::Corner,
            Feature::Hole => F::Hole,
            Feature::WallEnd => F::WallEnd,
            Feature::WallEdge => F::WallEdge,
            Feature::WallCorner => F::WallCorner,
            Feature::WallHole => F::WallHole,
        }
    }
}

#[pymethods]
impl Feature {
    /// The paper's name, as printed in Table I (e.g. "Wall/End").
    #[getter]
    fn paper_name(&self) -> &'static str {
        mazesim::features::Feature::from(*self).paper_name()
    }
}

fn features_dict<'py>(
    py: Python<'py>,
    f: &mazesim::features::LocalFeatures,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("forward", Feature::from(f.forward))?;
    d.set_item("left", Feature::from(f.left))?;
    d.set_item("reverse", Feature::from(f.reverse))?;
    d.set_item("right", Feature::from(f.right))?;
    Ok(d)
}

/// The vector (x, y) of the argument `name`, which must be finite.
fn vector(name: &str, x: f64, y: f64) -> PyResult<mazesim::Vec2> {
    if x.is_finite() && y.is_finite() {
        Ok(mazesim::Vec2::new(x, y))
    } else {
        Err(PyValueError::new_err(format!(
            "{name} ({x}, {y}) is not a finite vector"
        )))
    }
}

/// The shapes of a maze's walls and holes, built once, with the queries the local features and
/// the primitives' end points need (metres).
#[pyclass(frozen, module = "marblemaze")]
pub struct MazeGeometry {
    inner: mazesim::features::MazeGeometry,
}

#[pymethods]
impl MazeGeometry {
    /// The geometry of `maze`.
    #[new]
    fn new(maze: &Maze) -> Self {
        MazeGeometry {
            inner: mazesim::features::MazeGeometry::new(&maze.inner),
        }
    }

    /// The marble radius the features are computed for, metres.
    #[getter]
    fn marble_radius(&self) -> f64 {
        self.inner.marble_radius()
    }

    /// The features seen from (x, y) moving toward `forward`: a dict with keys forward, left,
    /// reverse and right, each a `Feature`.
    fn local_features<'py>(
        &self,
        py: Python<'py>,
        x: f64,
        y: f64,
        forward: Direction4,
    ) -> PyResult<Bound<'py, PyDict>> {
        let f = mazesim::features::local_features(&self.inner, point(x, y)?, forward.into());
        features_dict(py, &f)
    }

    /// Feature codes (`int(Feature)`) at each row of an (n, 2) array of points, each with its own
    /// forward direction (`forwards`, n codes of `Direction4`); shape (n, 4) uint8, columns
    /// forward, left, reverse, right.
    fn local_feature_codes<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        forwards: Vec<Direction4>,
    ) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let ps = crate::distance::points(points)?;
        if ps.len() != forwards.len() {
            return Err(PyValueError::new_err(format!(
                "local_feature_codes: {} points but {} forward directions",
                ps.len(),
                forwards.len()
            )));
        }
        let g = &self.inner;
        let flat: Vec<u8> = py.detach(|| {
            ps.iter()
                .zip(&forwards)
                .flat_map(|(&p, &d)| {
                    mazesim::features::local_features(g, p, d.into())
                        .as_array()
                        .map(|f| Feature::from(f) as u8)
                })
                .collect()
        });
        PyArray1::from_vec(py, flat).reshape([ps.len(), 4])
    }

    /// The local state at (x, y) with velocity (vx, vy) on a board at (angle_x, angle_y), moving
    /// toward `forward`: a dict with "features" (as `local_features`), "velocity" and "angles" as
    /// (forward, left) pairs.
    #[allow(clippy::too_many_arguments)]
    fn local_state<'py>(
        &self,
        py: Python<'py>,
        x: f64,
        y: f64,
        vx: f64,
        vy: f64,
        angle_x: f64,
        angle_y: f64,
        forward: Direction4,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s = mazesim::features::local_state(
            &self.inner,
            point(x, y)?,
            vector("velocity", vx, vy)?,
            mazesim::BoardAngles::new(finite("angles", angle_x)?, finite("angles", angle_y)?),
            forward.into(),
        );
        let d = PyDict::new(py);
        d.set_item("forward", forward)?;
        d.set_item("features", features_dict(py, &s.features)?)?;
        d.set_item("velocity", (s.velocity.x, s.velocity.y))?;
        d.set_item("angles", (s.angles.x, s.angles.y))?;
        Ok(d)
    }

    /// The first wall hit by a ray from (x, y) along (dx, dy) within `max` metres:
    /// (distance, wall index into `Maze.all_walls`), or None.
    fn ray_to_wall(
        &self,
        x: f64,
        y: f64,
        dx: f64,
        dy: f64,
        max: f64,
    ) -> PyResult<Option<(f64, usize)>> {
        Ok(self.inner.ray_to_wall(
            point(x, y)?,
            vector("direction", dx, dy)?,
            reach("max", max)?,
        ))
    }

    /// The first hole a marble at (x, y) moving along (dx, dy) would overlap within `max`
    /// metres (its disc swept, not a ray): (distance, hole index), or None.
    fn ray_to_hole(
        &self,
        x: f64,
        y: f64,
        dx: f64,
        dy: f64,
        max: f64,
    ) -> PyResult<Option<(f64, usize)>> {
        Ok(self.inner.ray_to_hole(
            point(x, y)?,
            vector("direction", dx, dy)?,
            reach("max", max)?,
        ))
    }

    /// The hole whose rim, grown by `margin`, contains (x, y), or None.
    #[pyo3(signature = (x, y, margin = 0.0))]
    fn hole_at(&self, x: f64, y: f64, margin: f64) -> PyResult<Option<usize>> {
        Ok(self.inner.hole_at(point(x, y)?, finite("margin", margin)?))
    }

    /// Where a marble rolling from (x, y) toward `direction` comes to rest in a corner, or None.
    fn corner_ahead(&self, x: f64, y: f64, direction: Direction4) -> PyResult<Option<(f64, f64)>> {
        Ok(self
            .inner
            .corner_ahead(point(x, y)?, direction.into())
            .map(|p| (p.x, p.y)))
    }

    /// Where the wall on `side` of a marble rolling from (x, y) toward `direction` ends, or None.
    fn wall_end_ahead(
        &self,
        x: f64,
        y: f64,
        direction: Direction4,
        side: Direction4,
    ) -> PyResult<Option<(f64, f64)>> {
        Ok(self
            .inner
            .wall_end_ahead(point(x, y)?, direction.into(), side.into())
            .map(|p| (p.x, p.y)))
    }
}
