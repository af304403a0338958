//! `Maze`: built-in boards and maze files, with walls, holes and the printed path as numpy arrays.

use crate::errors::maze_error;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use std::path::PathBuf;

/// A valid maze (metres). Build with `Maze.builtin`, `Maze.load`, `Maze.resolve` or `Maze.from_toml`.
#[pyclass(frozen, eq, module = "marblemaze")]
#[derive(Clone, PartialEq)]
pub struct Maze {
    pub(crate) inner: mazesim::Maze,
}

/// Rows of `width` floats as an `(n, width)` float64 array.
pub(crate) fn rows<'py>(
    py: Python<'py>,
    flat: Vec<f64>,
    width: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = flat.len() / width;
    PyArray1::from_vec(py, flat).reshape([n, width])
}

/// Walls as rows `(ax, ay, bx, by, thickness)`.
fn wall_rows<'py>(
    py: Python<'py>,
    walls: &[mazesim::maze::Wall],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat = walls
        .iter()
        .flat_map(|w| [w.a.x, w.a.y, w.b.x, w.b.y, w.thickness])
        .collect();
    rows(py, flat, 5)
}

#[pymethods]
impl Maze {
    /// A built-in board: "A" (the default), "B" or "tutorial"; case-insensitive.
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Maze> {
        mazesim::Maze::builtin(name)
            .map(|inner| Maze { inner })
            .map_err(maze_error)
    }

    /// The names `Maze.builtin` accepts, the default first.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        mazesim::Maze::builtin_names().to_vec()
    }

    /// Read and check a maze file (TOML).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Maze> {
        mazesim::Maze::load(&path)
            .map(|inner| Maze { inner })
            .map_err(maze_error)
    }

    /// A built-in board when `name_or_path` names one, else the maze file at that path.
    #[staticmethod]
    fn resolve(name_or_path: &str) -> PyResult<Maze> {
        mazesim::Maze::resolve(name_or_path)
            .map(|inner| Maze { inner })
            .map_err(maze_error)
    }

    /// Parse and check a maze file's text; `origin` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<string>"))]
    fn from_toml(text: &str, origin: &str) -> PyResult<Maze> {
        mazesim::Maze::from_toml_str(text, origin)
            .map(|inner| Maze { inner })
            .map_err(maze_error)
    }

    /// The maze in the file format; `Maze.from_toml` reads it back to an equal maze.
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// Human-readable name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Playing field width (x), metres.
    #[getter]
    fn width(&self) -> f64 {
        self.inner.width
    }

    /// Playing field height (y), metres.
    #[getter]
    fn height(&self) -> f64 {
        self.inner.height
    }

    /// Where the marble starts, (x, y) metres.
    #[getter]
    fn start(&self) -> (f64, f64) {
        (self.inner.start.x, self.inner.start.y)
    }

    /// Centre of the goal region, (x, y) metres.
    #[getter]
    fn goal_center(&self) -> (f64, f64) {
        (self.inner.goal.center.x, self.inner.goal.center.y)
    }

    /// Radius of the goal region, metres.
    #[getter]
    fn goal_radius(&self) -> f64 {
        self.inner.goal.radius
    }

    /// Marble radius the maze is laid out for, metres.
    #[getter]
    fn marble_radius(&self) -> f64 {
        self.inner.marble_radius
    }

    /// Interior walls, shape (n, 5): ax, ay, bx, by, thickness (metres).
    #[getter]
    fn walls<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        wall_rows(py, &self.inner.walls)
    }

    /// The frame round the field (bottom, right, top, left), shape (4, 5) like `walls`.
    #[getter]
    fn border_walls<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        wall_rows(py, &self.inner.border_walls())
    }

    /// Border walls then interior walls, shape (4 + n, 5) like `walls`.
    #[getter]
    fn all_walls<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        wall_rows(py, &self.inner.all_walls())
    }

    /// Holes, shape (n, 3): centre x, centre y, radius (metres).
    #[getter]
    fn holes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat = self
            .inner
            .holes
            .iter()
            .flat_map(|h| [h.center.x, h.center.y, h.radius])
            .collect();
        rows(py, flat, 3)
    }

    /// The printed path from start to goal, shape (n, 2), metres.
    #[getter]
    fn path<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat = self.inner.path.iter().flat_map(|p| [p.x, p.y]).collect();
        rows(py, flat, 2)
    }

    /// Length of the printed path, metres.
    #[getter]
    fn path_length(&self) -> f64 {
        self.inner.path_length()
    }

    /// True when a marble centred at (x, y) overlaps no wall and is not over a hole.
    fn is_free(&self, x: f64, y: f64) -> bool {
        self.inner.is_free(mazesim::Point2::new(x, y))
    }

    fn __repr__(&self) -> String {
        format!(
            "Maze(name={:?}, width={}, height={}, walls={}, holes={})",
            self.inner.name,
            self.inner.width,
            self.inner.height,
            self.inner.walls.len(),
            self.inner.holes.len()
        )
    }
}
