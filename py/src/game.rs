//! The root package's loop from Python: teacher games (optionally recorded to MCAP) and recordings
//! read back, as dicts of numpy arrays.

use crate::errors::{env_error, record_error, sim_error};
use crate::sim::{GameResult, event_dict, maze_arg};
use marblemaze::env::Watched;
use marblemaze::primitive::Performance;
use marblemaze::record::{GameInfo, Recorder};
use marblemaze::teacher::{Teacher, TeacherParams};
use mazesim::sim::{Observation, SimConfig, Simulator};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

/// Performances as a dict of arrays (one entry per performance), for pandas.
fn performances_dict<'py>(py: Python<'py>, ps: &[Performance]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let names: Vec<&str> = ps.iter().map(|p| p.primitive.name()).collect();
    d.set_item("primitive", names)?;
    d.set_item(
        "end_reason",
        ps.iter().map(|p| p.end_reason.label()).collect::<Vec<_>>(),
    )?;
    type Get = fn(&Performance) -> f64;
    let cols: [(&str, Get); 17] = [
        ("start_time", |p| p.start_time),
        ("end_time", |p| p.end_time),
        ("progress", |p| p.progress),
        ("start_x", |p| p.start.position.x),
        ("start_y", |p| p.start.position.y),
        ("start_vx", |p| p.start.velocity.x),
        ("start_vy", |p| p.start.velocity.y),
        ("start_angle_x", |p| p.start.angles.x),
        ("start_angle_y", |p| p.start.angles.y),
        ("end_x", |p| p.end.position.x),
        ("end_y", |p| p.end.position.y),
        ("end_vx", |p| p.end.velocity.x),
        ("end_vy", |p| p.end.velocity.y),
        ("end_angle_x", |p| p.end.angles.x),
        ("end_angle_y", |p| p.end.angles.y),
        ("subgoal_x", |p| {
            p.subgoal.map_or(f64::NAN, |s| s.position.x)
        }),
        ("subgoal_y", |p| {
            p.subgoal.map_or(f64::NAN, |s| s.position.y)
        }),
    ];
    for (name, get) in cols {
        d.set_item(name, PyArray1::from_vec(py, ps.iter().map(get).collect()))?;
    }
    Ok(d)
}

/// Play one game of the built-in teacher (the simulated human of the paper's observation study) on
/// `maze` with `seed` (the simulator's noise and the teacher's style), without the GIL. With
/// `record`, the game is written to that MCAP file as it is played. Returns a dict: "maze",
/// "seed", "performances" (dict of arrays), "events" (list of dicts), "result" (`GameResult`,
/// with its trajectory).
#[pyfunction]
#[pyo3(signature = (maze = None, seed = 0, record = None))]
pub fn play_teacher<'py>(
    py: Python<'py>,
    maze: Option<&Bound<'py, PyAny>>,
    seed: u64,
    record: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let maze = match maze {
        Some(m) => maze_arg(m)?,
        None => mazesim::Maze::builtin(mazesim::Maze::builtin_names()[0])
            .map_err(crate::errors::maze_error)?,
    };
    let config = SimConfig::for_maze(&maze);
    // The simulator's set-up (its distance table) is work too: all of it runs without the GIL.
    let game = py.detach(|| -> Result<_, PyErr> {
        let mut sim = Simulator::new(maze.clone(), config, seed).map_err(sim_error)?;
        let mut teacher = Teacher::new(&maze, TeacherParams::default(), seed);
        match record {
            None => teacher.play(&mut sim, seed).map_err(env_error),
            Some(path) => {
                let info = GameInfo {
                    player: "teacher".to_string(),
                    maze: maze.clone(),
                    seed,
                    control_hz: config.control_hz,
                    note: "marblemaze.play_teacher".to_string(),
                };
                let recorder = Recorder::create(&path, &info).map_err(record_error)?;
                let mut env = Watched {
                    env: &mut sim,
                    observer: recorder,
                };
                let game = teacher.play(&mut env, seed).map_err(env_error)?;
                env.observer
                    .finish(Some(&game.result))
                    .map_err(record_error)?;
                Ok(game)
            }
        }
    })?;
    let d = PyDict::new(py);
    d.set_item("maze", &game.maze)?;
    d.set_item("seed", game.seed)?;
    d.set_item("performances", performances_dict(py, &game.performances)?)?;
    let events = PyList::empty(py);
    for e in &game.events {
        events.append(event_dict(py, e)?)?;
    }
    d.set_item("events", events)?;
    d.set_item("result", GameResult { inner: game.result })?;
    Ok(d)
}

/// Read a recording written by `play_teacher(record=...)` (or the `marblemaze` binary) back, without
/// the GIL: a dict with "player", "maze" (a `Maze`), "seed", "control_hz", "note", "steps" (dict
/// of arrays, one entry per control period), "events" (list of dicts with "time"), "performed"
/// and "segments" (dicts of arrays) and "result" (a `GameResult` or None).
#[pyfunction]
pub fn read_recording<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let rec = py
        .detach(|| marblemaze::record::read_recording(&path))
        .map_err(record_error)?;
    let d = PyDict::new(py);
    d.set_item("player", &rec.info.player)?;
    d.set_item(
        "maze",
        crate::maze::Maze {
            inner: rec.info.maze.clone(),
        },
    )?;
    d.set_item("seed", rec.info.seed)?;
    d.set_item("control_hz", rec.info.control_hz)?;
    d.set_item("note", &rec.info.note)?;
    let steps = PyDict::new(py);
    type Get = fn(&marblemaze::record::StepSample) -> f64;
    let cols: [(&str, Get); 16] = [
        ("time", |s| s.truth.time),
        ("observed_x", |s| s.observation.position.x),
        ("observed_y", |s| s.observation.position.y),
        ("observed_vx", |s| s.observation.velocity.x),
        ("observed_vy", |s| s.observation.velocity.y),
        ("observed_angle_x", |s| s.observation.angles.x),
        ("observed_angle_y", |s| s.observation.angles.y),
        ("true_x", |s| s.truth.position.x),
        ("true_y", |s| s.truth.position.y),
        ("true_vx", |s| s.truth.velocity.x),
        ("true_vy", |s| s.truth.velocity.y),
        ("angle_x", |s| s.truth.angles.x),
        ("angle_y", |s| s.truth.angles.y),
        ("command_x", |s| s.truth.command.x),
        ("command_y", |s| s.truth.command.y),
        ("observed_time", |s| s.observation.time),
    ];
    for (name, get) in cols {
        steps.set_item(
            name,
            PyArray1::from_vec(py, rec.steps.iter().map(get).collect()),
        )?;
    }
    d.set_item("steps", steps)?;
    let events = PyList::empty(py);
    for e in &rec.events {
        let ed = event_dict(py, &e.event)?;
        ed.set_item("time", e.time)?;
        events.append(ed)?;
    }
    d.set_item("events", events)?;
    d.set_item("performed", performances_dict(py, &rec.performed)?)?;
    d.set_item("segments", performances_dict(py, &rec.segments)?)?;
    match rec.result {
        Some(r) => d.set_item("result", GameResult { inner: r })?,
        None => d.set_item("result", py.None())?,
    }
    Ok(d)
}

/// The fastest an observed marble may move, m/s: far beyond a marble on a tilted board (under
/// 1 m/s) or a sensor's jump at a re-placement, far below a unit mistake or garbage.
const MAX_OBSERVED_SPEED: f64 = 100.0;

/// What is wrong with `obs` as observed play on `maze`, if anything: the first value that is not
/// finite, a position off the board (beyond one board size from it), a speed beyond
/// [`MAX_OBSERVED_SPEED`], a board angle beyond 90 degrees, or a time not after the one before,
/// named by its column (as `OBSERVATION_FIELDS`) and row. The segmenter reads what it is given
/// (a NaN falls through its comparisons; a time running backwards makes its durations
/// negative), so everything that feeds it is checked here first.
pub(crate) fn observations_fault(obs: &[Observation], maze: &mazesim::Maze) -> Option<String> {
    use crate::sim::{OBSERVATION_COLUMNS, observation_row};
    let (w, h) = (maze.width, maze.height);
    for (i, o) in obs.iter().enumerate() {
        let row = observation_row(o);
        for (c, (&name, &v)) in OBSERVATION_COLUMNS.iter().zip(&row).enumerate() {
            let fault = if !v.is_finite() {
                Some("not a finite number".to_string())
            } else {
                match c {
                    1 if !(-w..=2.0 * w).contains(&v) => Some(format!(
                        "off the board (x from 0 to {w} m on maze `{}`)",
                        maze.name
                    )),
                    2 if !(-h..=2.0 * h).contains(&v) => Some(format!(
                        "off the board (y from 0 to {h} m on maze `{}`)",
                        maze.name
                    )),
                    3 | 4 if v.abs() > MAX_OBSERVED_SPEED => Some(format!(
                        "faster than a marble on a board moves (at most {MAX_OBSERVED_SPEED} m/s)"
                    )),
                    5 | 6 if v.abs() > std::f64::consts::FRAC_PI_2 => {
                        Some("more than 90 degrees from level (angles are radians)".to_string())
                    }
                    _ => None,
                }
            };
            if let Some(fault) = fault {
                return Some(format!("column `{name}` row {i} is {v:?}, {fault}"));
            }
        }
        if i > 0 && o.time <= obs[i - 1].time {
            return Some(format!(
                "column `time` row {i} is {:?}, not after row {} ({:?}): observations are in \
                 time order, one per control period",
                o.time,
                i - 1,
                obs[i - 1].time
            ));
        }
    }
    None
}

/// Cut observed play into primitive performances (the paper's segmentation by critical events):
/// `observations` is an (n, 7) array laid out as `OBSERVATION_FIELDS` (time, x, y, vx, vy,
/// angle_x, angle_y), in time order, on `maze`. Runs without the GIL. Returns the performances as
/// a dict of arrays, like `play_teacher`'s. A value that is not finite, a position off the board,
/// a speed beyond 100 m/s, an angle beyond 90 degrees or a time not after the one before is a
/// `ValueError` naming its column and row.
#[pyfunction]
pub fn segment<'py>(
    py: Python<'py>,
    maze: &Bound<'py, PyAny>,
    observations: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let maze = maze_arg(maze)?;
    let observations: numpy::PyReadonlyArray2<'py, f64> =
        crate::arrays::array(observations, "observations")?;
    let a = observations.as_array();
    if a.ncols() != 7 {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "observations: expected shape (n, 7) laid out as OBSERVATION_FIELDS, got {:?}",
            a.shape()
        )));
    }
    let obs: Vec<Observation> = a
        .rows()
        .into_iter()
        .map(|r| Observation {
            time: r[0],
            position: mazesim::Point2::new(r[1], r[2]),
            velocity: mazesim::Vec2::new(r[3], r[4]),
            angles: mazesim::BoardAngles::new(r[5], r[6]),
        })
        .collect();
    if let Some(fault) = observations_fault(&obs, &maze) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "observations: {fault}"
        )));
    }
    let records = py.detach(|| -> Result<Vec<Performance>, mazesim::error::MazeError> {
        Ok(marblemaze::segment::Segmenter::for_maze(&maze)?
            .segment(&obs)
            .records())
    });
    performances_dict(py, &records.map_err(crate::errors::maze_error)?)
}

/// One float64 column of a dict of arrays (a numpy array or any sequence of numbers).
fn column(d: &Bound<'_, PyDict>, name: &str, what: &str) -> PyResult<Vec<f64>> {
    let Some(obj) = d.get_item(name)? else {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{what}: missing column `{name}`"
        )));
    };
    if let Ok(a) = obj.cast::<numpy::PyArray1<f64>>()
        && let Ok(v) = numpy::PyArrayMethods::to_vec(a)
    {
        return Ok(v);
    }
    obj.extract::<Vec<f64>>().map_err(|_| {
        pyo3::exceptions::PyValueError::new_err(format!(
            "{what}: column `{name}` must be a 1-D array or sequence of numbers"
        ))
    })
}

/// Performances from a dict of arrays laid out like `performances_dict`'s (what `segment`,
/// `play_teacher` and `read_recording` give): the inverse conversion. `end_reason` may be left
/// out ("subgoal"); the subgoal columns are not read.
pub(crate) fn performances_from_dict(
    d: &Bound<'_, PyDict>,
    what: &str,
) -> PyResult<Vec<Performance>> {
    use marblemaze::primitive::{EndReason, MarbleState, Primitive};
    use mazesim::{BoardAngles, Point2, Vec2};
    let bad = |m: String| pyo3::exceptions::PyValueError::new_err(format!("{what}: {m}"));
    let Some(names) = d.get_item("primitive")? else {
        return Err(bad("missing column `primitive`".into()));
    };
    let primitives: Vec<Primitive> = names
        .extract::<Vec<String>>()
        .map_err(|_| bad("column `primitive` must be a sequence of primitive names".into()))?
        .iter()
        .map(|n| n.parse::<Primitive>().map_err(|e| bad(e.to_string())))
        .collect::<PyResult<_>>()?;
    let n = primitives.len();
    let reasons: Vec<EndReason> = match d.get_item("end_reason")? {
        None => vec![EndReason::SubgoalReached; n],
        Some(obj) => obj
            .extract::<Vec<String>>()
            .map_err(|_| bad("column `end_reason` must be a sequence of labels".into()))?
            .iter()
            .map(|l| {
                marblemaze::primitive::EndReason::ALL
                    .into_iter()
                    .find(|r| r.label() == l)
                    .ok_or_else(|| bad(format!("unknown end reason `{l}`")))
            })
            .collect::<PyResult<_>>()?,
    };
    let names = [
        "start_time",
        "end_time",
        "progress",
        "start_x",
        "start_y",
        "start_vx",
        "start_vy",
        "start_angle_x",
        "start_angle_y",
        "end_x",
        "end_y",
        "end_vx",
        "end_vy",
        "end_angle_x",
        "end_angle_y",
    ];
    let cols: Vec<Vec<f64>> = names
        .iter()
        .map(|name| column(d, name, what))
        .collect::<PyResult<_>>()?;
    for (name, c) in names.iter().zip(&cols) {
        if c.len() != n {
            return Err(bad(format!(
                "column `{name}` has {} entries, `primitive` has {n}",
                c.len()
            )));
        }
    }
    if reasons.len() != n {
        return Err(bad(format!(
            "column `end_reason` has {} entries, `primitive` has {n}",
            reasons.len()
        )));
    }
    // Found here, a NaN is named by its column and row; found by the policy, only by the
    // element of a query.
    for (name, c) in names.iter().zip(&cols) {
        if let Some(i) = c.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!(
                "column `{name}` row {i} is {}, not a finite number",
                c[i]
            )));
        }
    }
    let state = |i: usize, at: usize| MarbleState {
        position: Point2::new(cols[at][i], cols[at + 1][i]),
        velocity: Vec2::new(cols[at + 2][i], cols[at + 3][i]),
        angles: BoardAngles::new(cols[at + 4][i], cols[at + 5][i]),
    };
    Ok((0..n)
        .map(|i| Performance {
            primitive: primitives[i],
            // A dict of arrays carries only a subgoal's position, and learning from observation
            // uses none: the outcome (`end`) is what the memory learns.
            subgoal: None,
            start_time: cols[0][i],
            end_time: cols[1][i],
            start: state(i, 3),
            end: state(i, 9),
            end_reason: reasons[i],
            progress: cols[2][i],
        })
        .collect())
}
