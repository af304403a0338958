//! `DistanceTable`: the distance to the goal along the printed path, and the desired direction.

use crate::errors::maze_error;
use crate::geometry::Direction4;
use crate::maze::Maze;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The distance-to-goal table of a maze: for every place the marble's centre can be, the distance
/// to the goal along the printed path (metres). Progress is a decrease of this distance.
#[pyclass(frozen, module = "marblemaze")]
pub struct DistanceTable {
    pub(crate) inner: mazesim::distance::DistanceTable,
}

/// The point (x, y), which must be finite: the table and the geometry clamp any point to the
/// board, so a NaN would silently read as the corner cell.
pub(crate) fn point(x: f64, y: f64) -> PyResult<mazesim::Point2> {
    match not_finite(x, y) {
        None => Ok(mazesim::Point2::new(x, y)),
        Some(fault) => Err(PyValueError::new_err(fault)),
    }
}

fn not_finite(x: f64, y: f64) -> Option<String> {
    (!(x.is_finite() && y.is_finite())).then(|| format!("({x}, {y}) is not a finite point"))
}

/// `value` of the argument `name`, which must be finite.
pub(crate) fn finite(name: &str, value: f64) -> PyResult<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} is {value}, not a finite number"
        )))
    }
}

/// `value` as a reach: a number or +∞ (unbounded), not NaN or −∞.
pub(crate) fn reach(name: &str, value: f64) -> PyResult<f64> {
    if value.is_nan() || value == f64::NEG_INFINITY {
        Err(PyValueError::new_err(format!(
            "{name} is {value}, not a number or +inf"
        )))
    } else {
        Ok(value)
    }
}

/// The rows of the argument `points`, an (n, 2) float64 array of finite points.
pub(crate) fn points(obj: &Bound<'_, PyAny>) -> PyResult<Vec<mazesim::Point2>> {
    let a: PyReadonlyArray2<'_, f64> = crate::arrays::array(obj, "points")?;
    let v = a.as_array();
    if v.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "points: expected an array of shape (n, 2), got shape {:?}",
            v.shape()
        )));
    }
    v.rows()
        .into_iter()
        .enumerate()
        .map(|(i, r)| match not_finite(r[0], r[1]) {
            None => Ok(mazesim::Point2::new(r[0], r[1])),
            Some(fault) => Err(PyValueError::new_err(format!("points: row {i} {fault}"))),
        })
        .collect()
}

#[pymethods]
impl DistanceTable {
    /// The table of `maze` with square cells of `cell` metres (default 2 mm).
    #[new]
    #[pyo3(signature = (maze, cell = mazesim::distance::DEFAULT_CELL))]
    fn new(py: Python<'_>, maze: &Maze, cell: f64) -> PyResult<Self> {
        let maze = &maze.inner;
        // A fine table of a big board takes a while: let other Python threads run meanwhile.
        py.detach(|| mazesim::distance::DistanceTable::new(maze, cell))
            .map(|inner| DistanceTable { inner })
            .map_err(maze_error)
    }

    /// Distance from (x, y) to the goal along the printed path, metres (finite everywhere; a
    /// point off the board reads its nearest cell). A point that is not finite is a `ValueError`.
    fn distance(&self, x: f64, y: f64) -> PyResult<f64> {
        Ok(self.inner.distance(point(x, y)?))
    }

    /// `distance` at each row of an (n, 2) array of points; shape (n,).
    fn distances<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ps = self::points(points)?;
        let d: Vec<f64> = ps.iter().map(|&p| self.inner.distance(p)).collect();
        Ok(PyArray1::from_vec(py, d))
    }

    /// The desired movement direction at (x, y).
    fn desired_direction(&self, x: f64, y: f64) -> PyResult<Direction4> {
        Ok(self.inner.desired_direction(point(x, y)?).into())
    }

    /// A free spot on the printed path about `ahead` metres closer to the goal than (x, y).
    fn point_ahead(&self, x: f64, y: f64, ahead: f64) -> PyResult<(f64, f64)> {
        let p = self
            .inner
            .point_ahead(point(x, y)?, finite("ahead", ahead)?);
        Ok((p.x, p.y))
    }

    /// Arc length along the printed path from its start to the point nearest (x, y), metres.
    fn path_position(&self, x: f64, y: f64) -> PyResult<f64> {
        Ok(self.inner.path_position(point(x, y)?))
    }

    /// The cell side, metres.
    #[getter]
    fn cell_size(&self) -> f64 {
        self.inner.cell_size()
    }

    /// Number of cells along x and y: (nx, ny).
    #[getter]
    fn shape(&self) -> (usize, usize) {
        self.inner.shape()
    }

    /// The table as a float64 array of shape (ny, nx), indexed `[iy, ix]`; `inf` where the marble's
    /// centre cannot be. `imshow(values, origin="lower", extent=table.extent)` draws it over the board.
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (nx, ny) = self.inner.shape();
        PyArray1::from_slice(py, self.inner.values()).reshape([ny, nx])
    }

    /// (x0, x1, y0, y1) of the table's cells, metres (matplotlib's `extent`).
    #[getter]
    fn extent(&self) -> (f64, f64, f64, f64) {
        let (nx, ny) = self.inner.shape();
        let c = self.inner.cell_size();
        (0.0, nx as f64 * c, 0.0, ny as f64 * c)
    }

    /// The centre (x, y) of cell (ix, iy).
    fn cell_center(&self, ix: usize, iy: usize) -> PyResult<(f64, f64)> {
        let (nx, ny) = self.inner.shape();
        if ix >= nx || iy >= ny {
            return Err(PyValueError::new_err(format!(
                "cell ({ix}, {iy}) is outside the table of {nx} x {ny} cells"
            )));
        }
        let p = self.inner.cell_center(ix, iy);
        Ok((p.x, p.y))
    }
}
