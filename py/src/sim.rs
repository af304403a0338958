//! `Simulator` and `GameResult`: states as numpy arrays, events as dicts, the trajectory as a dict
//! of arrays (a `pandas.DataFrame` takes it as-is).

use crate::distance::DistanceTable;
use crate::errors::{config_error, maze_error, sim_error};
use crate::maze::Maze;
use mazesim::game::GameEvent;
use mazesim::sim::{Observation, SimConfig, TrueState};
use mazesim::{BoardAngles, Point2, Vec2};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use std::path::PathBuf;

/// Names of the observation array's entries, in order.
pub const OBSERVATION_FIELDS: [&str; 7] = ["time", "x", "y", "vx", "vy", "angle_x", "angle_y"];
/// Names of the true-state array's entries, in order.
pub const TRUE_STATE_FIELDS: [&str; 9] = [
    "time",
    "x",
    "y",
    "vx",
    "vy",
    "angle_x",
    "angle_y",
    "command_x",
    "command_y",
];

/// A maze argument: a `Maze`, a built-in name or a path to a maze file.
pub(crate) fn maze_arg(obj: &Bound<'_, PyAny>) -> PyResult<mazesim::Maze> {
    if let Ok(m) = obj.cast::<Maze>() {
        return Ok(m.get().inner.clone());
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return mazesim::Maze::resolve(&s.to_cow()?).map_err(maze_error);
    }
    if let Ok(p) = obj.extract::<PathBuf>() {
        return mazesim::Maze::load(&p).map_err(maze_error);
    }
    Err(PyTypeError::new_err(format!(
        "maze: expected a Maze, a built-in maze name or a path to a maze file, got {}",
        obj.get_type().name()?
    )))
}

/// A command argument: two board angles (x, y), radians, as a numpy array or any pair of numbers.
pub(crate) fn angles_arg(obj: &Bound<'_, PyAny>) -> PyResult<BoardAngles> {
    // `get_owned` copies the two numbers under the GIL without registering a borrow of the array:
    // this is the hot path of every step, and a borrow costs more than the step's conversions.
    let unaligned = obj
        .cast::<numpy::PyUntypedArray>()
        .is_ok_and(|u| !u.is_aligned());
    let pair = if unaligned {
        // An unaligned array: read through the sequence protocol, never through its pointer.
        obj.extract::<[f64; 2]>().ok()
    } else if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        match (
            PyUntypedArrayMethods::len(a),
            a.get_owned(0),
            a.get_owned(1),
        ) {
            (2, Some(x), Some(y)) => Some([x, y]),
            _ => None,
        }
    } else if let Ok(a) = obj.cast::<PyArray1<f32>>() {
        match (
            PyUntypedArrayMethods::len(a),
            a.get_owned(0),
            a.get_owned(1),
        ) {
            (2, Some(x), Some(y)) => Some([f64::from(x), f64::from(y)]),
            _ => None,
        }
    } else {
        obj.extract::<[f64; 2]>().ok()
    };
    pair.map(|[x, y]| BoardAngles::new(x, y)).ok_or_else(|| {
        PyValueError::new_err(format!(
            "action: expected two board angles (x, y) in radians, got {}",
            obj.repr()
                .map(|r| r.to_string())
                .unwrap_or_else(|_| "an object without repr".into())
        ))
    })
}

/// Merge `over` into `base` key by key; a key `base` lacks is an error naming its full path.
pub(crate) fn merge(
    base: &mut serde_json::Value,
    over: serde_json::Value,
    at: &str,
) -> Result<(), String> {
    match (base, over) {
        (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
            for (k, v) in o {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v, &path)?,
                    None => {
                        let known: Vec<&str> = b.keys().map(String::as_str).collect();
                        return Err(format!(
                            "unknown field `{path}` (known here: {})",
                            known.join(", ")
                        ));
                    }
                }
            }
            Ok(())
        }
        (slot, v) => {
            if slot.is_object() {
                return Err(format!("field `{at}` is a table of settings, got {v}"));
            }
            *slot = v;
            Ok(())
        }
    }
}

/// Deepest nesting of a configuration dict (the settings nest three levels): a dict that
/// contains itself would otherwise recurse until the Rust stack overflows, which Python's
/// recursion limit does not see, and abort the interpreter.
const MAX_CONFIG_DEPTH: usize = 32;

/// A configuration dict as JSON, each number checked where it is: a NaN or infinite one is an
/// error naming its key path (JSON has no NaN, and serde's message would name a column of a
/// text), and numpy scalars count as the numbers they are.
pub(crate) fn json_of(obj: &Bound<'_, PyAny>, at: &str) -> Result<serde_json::Value, String> {
    json_at(obj, at, 0)
}

fn json_at(obj: &Bound<'_, PyAny>, at: &str, depth: usize) -> Result<serde_json::Value, String> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyList, PyString, PyTuple};
    use serde_json::Value;
    if depth > MAX_CONFIG_DEPTH {
        return Err(format!(
            "`{at}` nests more than {MAX_CONFIG_DEPTH} levels deep (does a dict or list contain itself?)"
        ));
    }
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Value::String(s.to_string()));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = serde_json::Map::new();
        for (k, v) in d.iter() {
            let key: String = k
                .extract()
                .map_err(|_| format!("`{at}` has a key that is not a string: {k}"))?;
            let path = if at.is_empty() {
                key.clone()
            } else {
                format!("{at}.{key}")
            };
            map.insert(key, json_at(&v, &path, depth + 1)?);
        }
        return Ok(Value::Object(map));
    }
    if obj.cast::<PyList>().is_ok() || obj.cast::<PyTuple>().is_ok() {
        let items = obj
            .try_iter()
            .map_err(|e| format!("`{at}`: {e}"))?
            .enumerate()
            .map(|(i, v)| {
                let v = v.map_err(|e| format!("`{at}[{i}]`: {e}"))?;
                json_at(&v, &format!("{at}[{i}]"), depth + 1)
            })
            .collect::<Result<_, _>>()?;
        return Ok(Value::Array(items));
    }
    // Integers (Python's or numpy's, through __index__) stay integers.
    if obj.cast::<PyInt>().is_ok() || obj.hasattr("__index__").unwrap_or(false) {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Value::from(i));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Value::from(u));
        }
    }
    if obj.cast::<PyFloat>().is_ok() || obj.hasattr("__float__").unwrap_or(false) {
        let v: f64 = obj
            .extract()
            .map_err(|_| format!("`{at}` is not a number: {obj}"))?;
        return serde_json::Number::from_f64(v)
            .map(Value::Number)
            .ok_or_else(|| format!("field `{at}` is {v}, not a finite number"));
    }
    Err(format!(
        "field `{at}` has a value of type {} that is not a setting",
        obj.get_type()
    ))
}

/// The maze's default configuration with the entries of `overrides` (a nested dict) replaced.
fn config_with(maze: &mazesim::Maze, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<SimConfig> {
    let base = SimConfig::for_maze(maze);
    let Some(overrides) = overrides else {
        return Ok(base);
    };
    let over = json_of(overrides.as_any(), "").map_err(config_error)?;
    let mut value = serde_json::to_value(base).map_err(config_error)?;
    merge(&mut value, over, "").map_err(config_error)?;
    serde_json::from_value(value).map_err(config_error)
}

/// A JSON-serialisable Rust value as Python objects (dicts, lists, numbers).
pub(crate) fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(config_error)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The columns of an observation as Python sees it.
pub(crate) const OBSERVATION_COLUMNS: [&str; 7] =
    ["time", "x", "y", "vx", "vy", "angle_x", "angle_y"];

/// An observation's values in [`OBSERVATION_COLUMNS`] order.
pub(crate) fn observation_row(o: &Observation) -> [f64; 7] {
    [
        o.time,
        o.position.x,
        o.position.y,
        o.velocity.x,
        o.velocity.y,
        o.angles.x,
        o.angles.y,
    ]
}

fn observation_array<'py>(py: Python<'py>, o: &Observation) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &observation_row(o))
}

fn true_state_array<'py>(py: Python<'py>, s: &TrueState) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(
        py,
        &[
            s.time,
            s.position.x,
            s.position.y,
            s.velocity.x,
            s.velocity.y,
            s.angles.x,
            s.angles.y,
            s.command.x,
            s.command.y,
        ],
    )
}

/// A game event as a dict with key "event" ("fell_in_hole", "no_progress", "reached_goal",
/// "time_limit") and, where they apply, "hole", "at" and "replaced_at".
pub(crate) fn event_dict<'py>(py: Python<'py>, e: &GameEvent) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let xy = |p: &Point2| (p.x, p.y);
    match e {
        GameEvent::FellInHole {
            hole,
            at,
            replaced_at,
        } => {
            d.set_item("event", "fell_in_hole")?;
            d.set_item("hole", *hole)?;
            d.set_item("at", xy(at))?;
            d.set_item("replaced_at", xy(replaced_at))?;
        }
        GameEvent::NoProgress { at, replaced_at } => {
            d.set_item("event", "no_progress")?;
            d.set_item("at", xy(at))?;
            d.set_item("replaced_at", xy(replaced_at))?;
        }
        GameEvent::ReachedGoal => d.set_item("event", "reached_goal")?,
        GameEvent::TimeLimit => d.set_item("event", "time_limit")?,
    }
    Ok(d)
}

fn event_list<'py>(py: Python<'py>, events: &[GameEvent]) -> PyResult<Bound<'py, PyList>> {
    let l = PyList::empty(py);
    for e in events {
        l.append(event_dict(py, e)?)?;
    }
    Ok(l)
}

/// A simulated marble maze: the marble's physics, the servos, a vision-like sensor and the game's
/// rules, stepped at the control rate (60 Hz by default).
#[pyclass(module = "marblemaze")]
pub struct Simulator {
    pub(crate) inner: mazesim::sim::Simulator,
}

#[pymethods]
impl Simulator {
    /// A simulator for `maze` (a `Maze`, a built-in name or a maze file path). `config` is a nested
    /// dict replacing entries of the default configuration (see `Simulator.config`), `seed` seeds
    /// the sensor noise.
    #[new]
    #[pyo3(signature = (maze = None, config = None, seed = 0))]
    fn new(
        py: Python<'_>,
        maze: Option<&Bound<'_, PyAny>>,
        config: Option<&Bound<'_, PyDict>>,
        seed: u64,
    ) -> PyResult<Self> {
        let maze = match maze {
            Some(m) => maze_arg(m)?,
            None => {
                mazesim::Maze::builtin(mazesim::Maze::builtin_names()[0]).map_err(maze_error)?
            }
        };
        let config = config_with(&maze, config)?;
        py.detach(|| mazesim::sim::Simulator::new(maze, config, seed))
            .map(|inner| Simulator { inner })
            .map_err(sim_error)
    }

    /// A new game (marble at the start at rest, board level, clock at 0, noise seeded by `seed`);
    /// returns the observation.
    #[pyo3(signature = (seed = 0))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> Bound<'py, PyArray1<f64>> {
        self.inner.reset(seed);
        observation_array(py, &self.inner.observation())
    }

    /// One control period with the board commanded to `action` = (angle_x, angle_y) radians
    /// (clamped to the tilt limit; NaN means level). Returns (observation, true_state, events):
    /// float64 arrays laid out as `OBSERVATION_FIELDS` and `TRUE_STATE_FIELDS`, and a list of
    /// event dicts.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyList>,
    )> {
        let command = angles_arg(action)?;
        let report = self.inner.step(command);
        Ok((
            observation_array(py, &self.inner.observation()),
            true_state_array(py, &self.inner.true_state()),
            event_list(py, &report.events)?,
        ))
    }

    /// Hold `action` for up to `steps` control periods (stopping when the game ends), without the
    /// GIL; returns (periods stepped, events in order).
    fn run_steps<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        steps: usize,
    ) -> PyResult<(usize, Bound<'py, PyList>)> {
        let command = angles_arg(action)?;
        let sim = &mut self.inner;
        let (done, events) = py.detach(|| {
            let mut events = Vec::new();
            let mut done = 0;
            while done < steps && !sim.is_done() {
                events.extend(sim.step(command).events);
                done += 1;
            }
            (done, events)
        });
        Ok((done, event_list(py, &events)?))
    }

    /// What the robot sees now, laid out as `OBSERVATION_FIELDS`.
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        observation_array(py, &self.inner.observation())
    }

    /// The true state now, laid out as `TRUE_STATE_FIELDS`.
    fn true_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        true_state_array(py, &self.inner.true_state())
    }

    /// The game's result so far (final once `is_done`).
    fn result(&self) -> GameResult {
        GameResult {
            inner: self.inner.result(),
        }
    }

    /// Put the marble at (x, y) with velocity (vx, vy) at once; the sensor re-acquires it there.
    /// A NaN or infinite value, a coordinate beyond 100 m or a speed beyond 100 m/s raises
    /// `ValueError` and leaves the marble where it was.
    #[pyo3(signature = (x, y, vx = 0.0, vy = 0.0))]
    fn place_marble(&mut self, x: f64, y: f64, vx: f64, vy: f64) -> PyResult<()> {
        // A bad argument, not a bad configuration: plain ValueError, not SimConfigError.
        self.inner
            .place_marble(Point2::new(x, y), Vec2::new(vx, vy))
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Set the actual board angles at once (clamped to the tilt limit), the servos at rest there.
    fn set_board_angles(&mut self, angle_x: f64, angle_y: f64) {
        self.inner
            .set_board_angles(BoardAngles::new(angle_x, angle_y));
    }

    /// Record the trajectory (on by default; off makes long runs cheaper).
    fn set_recording(&mut self, on: bool) {
        self.inner.set_recording(on);
    }

    /// The maze.
    #[getter]
    fn maze(&self) -> Maze {
        Maze {
            inner: self.inner.maze().clone(),
        }
    }

    /// The maze's distance-to-goal table.
    #[getter]
    fn distance_table(&self) -> DistanceTable {
        DistanceTable {
            inner: self.inner.distance_table().clone(),
        }
    }

    /// The configuration as a nested dict (the keys `Simulator(config=...)` accepts).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, self.inner.config())
    }

    /// Largest board angle on each axis, radians.
    #[getter]
    fn max_tilt(&self) -> f64 {
        self.inner.config().max_tilt
    }

    /// One control period, s.
    #[getter]
    fn control_dt(&self) -> f64 {
        self.inner.control_dt()
    }

    /// One physics tick, s.
    #[getter]
    fn physics_dt(&self) -> f64 {
        self.inner.physics_dt()
    }

    /// Simulated time since the game started (no penalties), s.
    #[getter]
    fn time(&self) -> f64 {
        self.inner.time()
    }

    /// The game clock, penalties included, s.
    #[getter]
    fn clock(&self) -> f64 {
        self.inner.clock()
    }

    /// Failures (holes and stalls) so far.
    #[getter]
    fn failures(&self) -> u32 {
        self.inner.failures()
    }

    /// True when the game is over (goal or time limit).
    #[getter]
    fn is_done(&self) -> bool {
        self.inner.is_done()
    }

    /// True when the marble touches a wall now.
    #[getter]
    fn touching_wall(&self) -> bool {
        self.inner.touching_wall()
    }
}

/// The outcome of a game: scalars as attributes, the trajectory as a dict of arrays.
#[pyclass(frozen, module = "marblemaze")]
pub struct GameResult {
    pub(crate) inner: mazesim::game::GameResult,
}

#[pymethods]
impl GameResult {
    /// True when the marble reached the goal.
    #[getter]
    fn reached_goal(&self) -> bool {
        self.inner.reached_goal
    }

    /// The clock at the end, penalties included, s.
    #[getter]
    fn time_s(&self) -> f64 {
        self.inner.time_s
    }

    /// Holes and stalls.
    #[getter]
    fn failures(&self) -> u32 {
        self.inner.failures
    }

    /// Length of the maze's printed path, m.
    #[getter]
    fn path_length_m(&self) -> f64 {
        self.inner.path_length_m
    }

    /// Mean true speed over the simulated time (penalties excluded), m/s.
    #[getter]
    fn avg_velocity_m_s(&self) -> f64 {
        self.inner.avg_velocity_m_s
    }

    /// The same in cm/s, as the paper reports it.
    #[getter]
    fn avg_velocity_cm_s(&self) -> f64 {
        self.inner.avg_velocity_cm_s()
    }

    /// One float64 array per quantity, one entry per control period: time, true_x, true_y,
    /// observed_x, observed_y, vx, vy, angle_x, angle_y, command_x, command_y.
    #[getter]
    fn trajectory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        type Get = fn(&mazesim::game::TrajectorySample) -> f64;
        let columns: [(&str, Get); 11] = [
            ("time", |s| s.time),
            ("true_x", |s| s.true_position.x),
            ("true_y", |s| s.true_position.y),
            ("observed_x", |s| s.observed_position.x),
            ("observed_y", |s| s.observed_position.y),
            ("vx", |s| s.velocity.x),
            ("vy", |s| s.velocity.y),
            ("angle_x", |s| s.angles.x),
            ("angle_y", |s| s.angles.y),
            ("command_x", |s| s.command.x),
            ("command_y", |s| s.command.y),
        ];
        let d = PyDict::new(py);
        for (name, get) in columns {
            let col: Vec<f64> = self.inner.trajectory.iter().map(get).collect();
            d.set_item(name, PyArray1::from_vec(py, col))?;
        }
        Ok(d)
    }

    /// The scalars as a dict.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("reached_goal", self.inner.reached_goal)?;
        d.set_item("time_s", self.inner.time_s)?;
        d.set_item("failures", self.inner.failures)?;
        d.set_item("path_length_m", self.inner.path_length_m)?;
        d.set_item("avg_velocity_m_s", self.inner.avg_velocity_m_s)?;
        d.set_item("avg_velocity_cm_s", self.inner.avg_velocity_cm_s())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "GameResult(reached_goal={}, time_s={:.2}, failures={}, avg_velocity_cm_s={:.2}, samples={})",
            if self.inner.reached_goal {
                "True"
            } else {
                "False"
            },
            self.inner.time_s,
            self.inner.failures,
            self.inner.avg_velocity_cm_s(),
            self.inner.trajectory.len()
        )
    }
}
