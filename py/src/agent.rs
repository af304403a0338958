//! `Agent`: the paper's learning agent from Python, built from observed teacher games, playing
//! one game per call (without the GIL) and answering what it would decide at a state.

use crate::errors::{agent_error, agent_file_error, experiment_error, maze_error, sim_error};
use crate::game::performances_from_dict;
use crate::geometry::Direction4;
use crate::maze::Maze;
use crate::policy::{Decision, Policy};
use crate::sim::{GameResult, Simulator, maze_arg, merge, to_python};
use marblemaze::agent::stepwise::Rules;
use marblemaze::agent::{self as rust, AgentConfig, AgentGame, Condition, Rewards};
use marblemaze::experiment::{ExperimentSpec, MAX_TEACHER_GAMES, derive_seed, observe_teacher};
use marblemaze::primitive::{MarbleState, Performance, Subgoal};
use marblemaze::segment::Segmenter;
use mazesim::sim::{SimConfig, Simulator as RustSimulator};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// Teacher games observed when neither `teacher_games` nor `observations` is given (the paper's
/// draw per trial).
const DEFAULT_TEACHER_GAMES: usize = 3;

/// A condition by name ("GG", "LG", "LL", any case).
pub(crate) fn condition_arg(name: &str) -> PyResult<Condition> {
    Condition::parse(name)
        .ok_or_else(|| PyValueError::new_err(format!("condition `{name}`: expected GG, LG or LL")))
}

/// The paper's configuration for `condition` with the entries of `overrides` replaced. Rewards
/// are read number by number so a NaN reaches the Rust check and its message.
fn config_with(
    condition: Condition,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<AgentConfig> {
    let mut config = AgentConfig::paper(condition);
    let Some(overrides) = overrides else {
        return Ok(config);
    };
    let rest = overrides.copy()?;
    if let Some(r) = rest.get_item("rewards")? {
        let r = r.cast::<PyDict>().map_err(|_| {
            PyValueError::new_err("agent configuration: `rewards` must be a dict of numbers")
        })?;
        config.rewards = rewards_with(config.rewards, r)?;
        rest.del_item("rewards")?;
    }
    // `agent.config` carries the condition: it may come back with it, if it is the same one.
    if let Some(c) = rest.get_item("condition")? {
        let named = c
            .extract::<String>()
            .ok()
            .and_then(|s| Condition::parse(&s));
        if named != Some(condition) {
            return Err(PyValueError::new_err(format!(
                "agent configuration: `condition` is {c}, the condition argument {condition}: \
                 give the condition as the argument"
            )));
        }
        rest.del_item("condition")?;
    }
    let bad = |m: String| PyValueError::new_err(format!("agent configuration: {m}"));
    let over = crate::sim::json_of(rest.as_any(), "").map_err(bad)?;
    let mut value = serde_json::to_value(config).map_err(|e| bad(e.to_string()))?;
    merge(&mut value, over, "").map_err(bad)?;
    serde_json::from_value(value).map_err(|e| bad(e.to_string()))
}

/// `base` with the rewards named in `d` replaced (keys per_cm_progress, per_second, hole, goal,
/// no_progress), checked finite.
pub(crate) fn rewards_with(base: Rewards, d: &Bound<'_, PyDict>) -> PyResult<Rewards> {
    let mut r = base;
    for (k, v) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyValueError::new_err("rewards: keys must be strings"))?;
        let slot = match key.as_str() {
            "per_cm_progress" => &mut r.per_cm_progress,
            "per_second" => &mut r.per_second,
            "hole" => &mut r.hole,
            "goal" => &mut r.goal,
            "no_progress" => &mut r.no_progress,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "unknown reward `{key}` (known: per_cm_progress, per_second, hole, goal, \
                     no_progress)"
                )));
            }
        };
        *slot = v.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "reward `{key}` must be a number, got {}",
                v.repr().map_or_else(|_| "?".into(), |s| s.to_string())
            ))
        })?;
    }
    r.check()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(r)
}

fn rewards_dict<'py>(py: Python<'py>, r: &Rewards) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("per_cm_progress", r.per_cm_progress)?;
    d.set_item("per_second", r.per_second)?;
    d.set_item("hole", r.hole)?;
    d.set_item("goal", r.goal)?;
    d.set_item("no_progress", r.no_progress)?;
    Ok(d)
}

/// One observation source: a dict of arrays of performances, or a recording read and segmented.
fn observed_from(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    maze: &mazesim::Maze,
    i: usize,
) -> PyResult<Vec<Performance>> {
    if let Ok(d) = obj.cast::<PyDict>() {
        return performances_from_dict(d, &format!("observations[{i}]"));
    }
    let Ok(path) = obj.extract::<PathBuf>() else {
        return Err(PyTypeError::new_err(format!(
            "observations[{i}]: expected a dict of arrays of performances (as `segment` gives) \
             or the path of a recording, got {}",
            obj.get_type().name()?
        )));
    };
    let segmented = py.detach(|| -> PyResult<Vec<Performance>> {
        let rec = marblemaze::record::read_recording(&path).map_err(crate::errors::record_error)?;
        if rec.info.maze != *maze {
            return Err(PyValueError::new_err(format!(
                "observations[{i}]: {} is a game on maze `{}`, the agent observes `{}`",
                path.display(),
                rec.info.maze.name,
                maze.name
            )));
        }
        // What a camera saw of the game, segmented: the same path a human's recording takes,
        // and checked as `segment` checks an array (a step's row is its index).
        let seen: Vec<_> = rec.steps.iter().map(|s| s.observation).collect();
        if let Some(fault) = crate::game::observations_fault(&seen, maze) {
            return Err(PyValueError::new_err(format!(
                "observations[{i}]: {}: observed steps: {fault}",
                path.display()
            )));
        }
        Ok(Segmenter::for_maze(maze)
            .map_err(maze_error)?
            .segment(&seen)
            .records())
    })?;
    Ok(segmented)
}

/// A marble state from an observation: 7 numbers laid out as `OBSERVATION_FIELDS` (time first)
/// or 6 (x, y, vx, vy, angle_x, angle_y).
fn marble_state(obj: &Bound<'_, PyAny>) -> PyResult<MarbleState> {
    // The copy without a borrow needs an aligned, contiguous array; any other goes through
    // the sequence protocol.
    let fast = obj
        .cast::<PyArray1<f64>>()
        .ok()
        .filter(|a| a.is_aligned())
        .and_then(|a| a.to_vec().ok());
    let v: Vec<f64> = match fast {
        Some(v) => v,
        None => obj.extract().map_err(|_| {
            PyTypeError::new_err("observation: expected a 1-D array or sequence of numbers")
        })?,
    };
    let s = match v.len() {
        7 => &v[1..],
        6 => &v[..],
        n => {
            return Err(PyValueError::new_err(format!(
                "observation: expected 7 numbers (OBSERVATION_FIELDS) or 6 (x, y, vx, vy, \
                 angle_x, angle_y), got {n}"
            )));
        }
    };
    const NAMES: [&str; 6] = ["x", "y", "vx", "vy", "angle_x", "angle_y"];
    if let Some((name, v)) = NAMES.iter().zip(s).find(|(_, v)| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "observation: {name} is {v}, not a finite number"
        )));
    }
    Ok(MarbleState {
        position: mazesim::Point2::new(s[0], s[1]),
        velocity: mazesim::Vec2::new(s[2], s[3]),
        angles: mazesim::BoardAngles::new(s[4], s[5]),
    })
}

fn subgoal_array<'py>(py: Python<'py>, s: &Subgoal) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, &s.to_array())
}

/// A played game as a dict: its scalars, its `GameResult` and its decisions as a dict of arrays.
fn game_dict<'py>(
    py: Python<'py>,
    game: &AgentGame,
    maze: &str,
    seed: u64,
    practice: bool,
    q_entries: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let r = &game.result;
    let d = PyDict::new(py);
    d.set_item("maze", maze)?;
    d.set_item("seed", seed)?;
    d.set_item("practice", practice)?;
    d.set_item("time_s", r.time_s)?;
    d.set_item("failures", r.failures)?;
    d.set_item("reached_goal", r.reached_goal)?;
    d.set_item("avg_velocity_cm_s", r.avg_velocity_cm_s())?;
    d.set_item("q_entries", q_entries)?;
    let ds = &game.decisions;
    let t = PyDict::new(py);
    t.set_item(
        "primitive",
        ds.iter().map(|x| x.primitive.name()).collect::<Vec<_>>(),
    )?;
    t.set_item(
        "primitive_code",
        PyArray1::from_vec(py, ds.iter().map(|x| x.primitive.index()).collect()),
    )?;
    t.set_item(
        "chosen",
        PyArray1::from_vec(py, ds.iter().map(|x| x.chosen).collect()),
    )?;
    t.set_item(
        "end_reason",
        ds.iter()
            .map(|x| x.performance.end_reason.label())
            .collect::<Vec<_>>(),
    )?;
    t.set_item(
        "relaxed",
        PyArray1::from_vec(py, ds.iter().map(|x| x.relaxed).collect()),
    )?;
    t.set_item(
        "corner_locked",
        PyArray1::from_vec(py, ds.iter().map(|x| x.corner_locked).collect()),
    )?;
    type Get = fn(&rust::DecisionRecord) -> f64;
    let cols: [(&str, Get); 18] = [
        ("start_time", |x| x.performance.start_time),
        ("end_time", |x| x.performance.end_time),
        ("reward", |x| x.reward),
        ("progress", |x| x.performance.progress),
        ("start_x", |x| x.performance.start.position.x),
        ("start_y", |x| x.performance.start.position.y),
        ("start_vx", |x| x.performance.start.velocity.x),
        ("start_vy", |x| x.performance.start.velocity.y),
        ("end_x", |x| x.performance.end.position.x),
        ("end_y", |x| x.performance.end.position.y),
        ("end_vx", |x| x.performance.end.velocity.x),
        ("end_vy", |x| x.performance.end.velocity.y),
        ("subgoal_x", |x| {
            x.performance.subgoal.map_or(f64::NAN, |s| s.position.x)
        }),
        ("subgoal_y", |x| {
            x.performance.subgoal.map_or(f64::NAN, |s| s.position.y)
        }),
        ("subgoal_vx", |x| {
            x.performance.subgoal.map_or(f64::NAN, |s| s.velocity.x)
        }),
        ("subgoal_vy", |x| {
            x.performance.subgoal.map_or(f64::NAN, |s| s.velocity.y)
        }),
        ("subgoal_angle_x", |x| {
            x.performance.subgoal.map_or(f64::NAN, |s| s.angles.x)
        }),
        ("subgoal_angle_y", |x| {
            x.performance.subgoal.map_or(f64::NAN, |s| s.angles.y)
        }),
    ];
    for (name, get) in cols {
        t.set_item(name, PyArray1::from_vec(py, ds.iter().map(get).collect()))?;
    }
    d.set_item("decisions", t)?;
    d.set_item(
        "result",
        GameResult {
            inner: game.result.clone(),
        },
    )?;
    Ok(d)
}

/// The paper's learning agent (Sections II-IV): a memory of observed primitive performances, a Q
/// table, and the rules. Built from observation; plays one game per `play_game` call, learning
/// from practice when asked.
#[pyclass(module = "marblemaze")]
pub struct Agent {
    inner: rust::Agent,
    /// The maze observed (or, for a loaded agent, the one it was saved playing): GG's points are in
    /// its board coordinates.
    observed: mazesim::Maze,
    seed: u64,
    games_played: u64,
    /// A simulator of the maze last played or asked about (recording off), kept between calls.
    sim: Option<RustSimulator>,
}

impl Agent {
    /// The cached simulator for `maze`, built when the maze changes.
    fn sim_for(&mut self, py: Python<'_>, maze: mazesim::Maze) -> PyResult<&mut RustSimulator> {
        let reuse = matches!(&self.sim, Some(s) if *s.maze() == maze);
        if !reuse {
            let config = SimConfig::for_maze(&maze);
            let seed = self.seed;
            // A new board's distance table is built without the GIL.
            let mut sim = py
                .detach(|| RustSimulator::new(maze, config, seed))
                .map_err(sim_error)?;
            sim.set_recording(false);
            self.sim = Some(sim);
        }
        self.sim
            .as_mut()
            .ok_or_else(|| PyValueError::new_err("no simulator"))
    }

    fn current_maze(&self) -> mazesim::Maze {
        self.inner
            .maze()
            .cloned()
            .unwrap_or_else(|| self.observed.clone())
    }

    fn check_board(&self, maze: &mazesim::Maze) -> PyResult<()> {
        if self.inner.config().condition == Condition::GG && *maze != self.observed {
            return Err(PyValueError::new_err(format!(
                "GG cannot play `{}`: its points are in the board coordinates of `{}`",
                maze.name, self.observed.name
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl Agent {
    /// An agent that has observed teacher games on `maze` (a `Maze`, a built-in name or a maze
    /// file) in `condition` "GG", "LG" or "LL". The observations are either `teacher_games` games
    /// of the built-in teacher without a failure, played and segmented in Rust with seeds drawn
    /// from `seed` (the default: 3), or `observations`: a list of dicts of arrays of performances
    /// (what `segment` gives) or paths of recordings on `maze` (segmented here). `config` is a
    /// nested dict replacing entries of the paper's configuration (see `Agent.config`). Runs
    /// without the GIL.
    #[new]
    #[pyo3(signature = (maze = None, condition = "LG", *, teacher_games = None, observations = None,
        seed = 1, config = None))]
    fn new(
        py: Python<'_>,
        maze: Option<&Bound<'_, PyAny>>,
        condition: &str,
        teacher_games: Option<usize>,
        observations: Option<Vec<Bound<'_, PyAny>>>,
        seed: u64,
        config: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let maze = match maze {
            Some(m) => maze_arg(m)?,
            None => {
                mazesim::Maze::builtin(mazesim::Maze::builtin_names()[0]).map_err(maze_error)?
            }
        };
        let config = config_with(condition_arg(condition)?, config)?;
        // Checked before the teacher plays (up to 10 000 games without the GIL, past Ctrl-C),
        // not after; the learning parameters too.
        config.validate().map_err(agent_error)?;
        config
            .params
            .validate()
            .map_err(crate::errors::policy_error)?;
        let observed: Vec<Performance> = match (observations, teacher_games) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "give either teacher_games or observations, not both",
                ));
            }
            (Some(list), None) => {
                let mut all = Vec::new();
                for (i, obj) in list.iter().enumerate() {
                    all.extend(observed_from(py, obj, &maze, i)?);
                }
                all
            }
            (None, games) => {
                let games = games.unwrap_or(DEFAULT_TEACHER_GAMES);
                // Checked here: observe_teacher plays them without the GIL, past Ctrl-C.
                if games == 0 || games > MAX_TEACHER_GAMES {
                    return Err(PyValueError::new_err(format!(
                        "teacher_games ({games}) must be between 1 and {}",
                        MAX_TEACHER_GAMES
                    )));
                }
                let mut spec = ExperimentSpec::fig8(maze.clone());
                spec.teacher_games = games;
                spec.seed = seed;
                let pool = py
                    .detach(|| observe_teacher(&spec))
                    .map_err(experiment_error)?;
                pool.games.into_iter().flatten().collect()
            }
        };
        let inner = py.detach(|| -> Result<rust::Agent, PyErr> {
            let table =
                mazesim::distance::DistanceTable::new(&maze, mazesim::distance::DEFAULT_CELL)
                    .map_err(maze_error)?;
            rust::Agent::from_observation(config, &maze, &table, &observed).map_err(agent_error)
        })?;
        Ok(Agent {
            inner,
            observed: maze,
            seed,
            games_played: 0,
            sim: None,
        })
    }

    /// Play one game on `env`: a `Simulator` (played as it is configured, its trajectory recorded
    /// when its recording is on), a maze (a `Maze`, a built-in name or a file; simulated with the
    /// maze's default configuration, no trajectory) or None (the maze of the last game or
    /// decision, at first the one observed). With `practice` the Q values learn from the game
    /// (equation 3). `seed` fixes the game's sensor noise; by default it is drawn from the agent's
    /// seed and the number of games played, so a fresh agent with the same seed plays the same
    /// games. Runs without the GIL.
    ///
    /// Returns a dict: "maze", "seed", "practice", "time_s", "failures", "reached_goal",
    /// "avg_velocity_cm_s", "q_entries" (after the game), "result" (a `GameResult`) and
    /// "decisions", one entry per decision as a dict of arrays.
    #[pyo3(signature = (env = None, practice = false, *, seed = None))]
    fn play_game<'py>(
        &mut self,
        py: Python<'py>,
        env: Option<&Bound<'py, PyAny>>,
        practice: bool,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let seed = seed.unwrap_or_else(|| derive_seed(&[self.seed, 0xA6E7, self.games_played]));
        let played = match env {
            Some(obj) if obj.is_instance_of::<Simulator>() => {
                let mut user = obj
                    .cast::<Simulator>()
                    .map_err(|e| PyTypeError::new_err(e.to_string()))?
                    .try_borrow_mut()?;
                self.check_board(user.inner.maze())?;
                let sim = &mut user.inner;
                let agent = &mut self.inner;
                py.detach(|| agent.play(sim, seed, practice))
                    .map_err(agent_error)?
            }
            other => {
                let maze = match other {
                    Some(m) => maze_arg(m)?,
                    None => self.current_maze(),
                };
                self.check_board(&maze)?;
                self.sim_for(py, maze)?;
                let (Some(sim), agent) = (self.sim.as_mut(), &mut self.inner) else {
                    return Err(PyValueError::new_err("no simulator"));
                };
                py.detach(|| agent.play(sim, seed, practice))
                    .map_err(agent_error)?
            }
        };
        self.games_played += 1;
        let maze = self.current_maze();
        game_dict(
            py,
            &played,
            &maze.name,
            seed,
            practice,
            self.inner.policy().q_table().entry_count(),
        )
    }

    /// What the agent would decide now, without playing or learning: `observation` is 7 numbers
    /// laid out as `OBSERVATION_FIELDS` or 6 (x, y, vx, vy, angle_x, angle_y), on `maze` (None:
    /// the maze of the last game or decision). `last_point` is the point the previous decision used (never used
    /// twice in a row), `corner_locked` whether Corner points are locked out. None when no point
    /// applies; else a dict: "primitive", "primitive_code", "chosen", "state", "forward",
    /// "subgoal" (regressed: x, y, vx, vy, angle_x, angle_y), "plan_subgoal" (what the controller
    /// would aim at), "wall", "relaxed" and "decision" (the memory's `Decision`).
    #[pyo3(signature = (observation, maze = None, *, last_point = None, corner_locked = false))]
    fn decide<'py>(
        &mut self,
        py: Python<'py>,
        observation: &Bound<'py, PyAny>,
        maze: Option<&Bound<'py, PyAny>>,
        last_point: Option<u32>,
        corner_locked: bool,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let now = marble_state(observation)?;
        // Checked before the maze is switched: a refused call must leave the agent as it was.
        let points = self.inner.policy().database().len();
        if let Some(p) = last_point.filter(|&p| p as usize >= points) {
            return Err(PyValueError::new_err(format!(
                "last_point {p} is not a point of the agent's memory (it holds {points})"
            )));
        }
        let maze = match maze {
            Some(m) => maze_arg(m)?,
            None => self.current_maze(),
        };
        self.check_board(&maze)?;
        self.sim_for(py, maze.clone())?;
        let (Some(sim), agent) = (self.sim.as_ref(), &mut self.inner) else {
            return Err(PyValueError::new_err("no simulator"));
        };
        let rules = Rules {
            last_point,
            corner_locked,
        };
        let Some(i) = agent
            .intention(&maze, sim.distance_table(), &now, rules)
            .map_err(agent_error)?
        else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("primitive", i.primitive.name())?;
        d.set_item("primitive_code", i.primitive.index())?;
        d.set_item("chosen", i.chosen)?;
        d.set_item("state", i.state.0)?;
        d.set_item("forward", Direction4::from(i.forward))?;
        d.set_item("subgoal", subgoal_array(py, &i.subgoal))?;
        d.set_item("plan_subgoal", subgoal_array(py, &i.plan.subgoal))?;
        d.set_item("wall", i.plan.wall.map(Direction4::from))?;
        d.set_item("relaxed", i.relaxed)?;
        d.set_item("decision", Decision { inner: i.decision })?;
        Ok(Some(d))
    }

    /// The learning condition: "GG", "LG" or "LL".
    #[getter]
    fn condition(&self) -> &'static str {
        self.inner.config().condition.name()
    }

    /// The configuration as a nested dict: condition, params (initial_q, beta, gamma, neighbours,
    /// delta), rewards, q_grid, corner_release (m) — the keys `Agent(config=...)` accepts.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, self.inner.config())
    }

    /// The rewards per primitive performance: per_cm_progress, per_second, hole, goal (the
    /// paper's +500, -1000, -50 000, +10 000) and no_progress (-10 000, the game's 10 s stall
    /// penalty charged as time). Assign a dict to change some of them (from the next
    /// performance on; keys left out keep their value); every reward must be a finite number.
    #[getter]
    fn rewards<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        rewards_dict(py, &self.inner.config().rewards)
    }

    #[setter]
    fn set_rewards(&mut self, rewards: &Bound<'_, PyDict>) -> PyResult<()> {
        let r = rewards_with(self.inner.config().rewards, rewards)?;
        self.inner
            .set_rewards(r)
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Number of observed primitive performances in the memory (data points).
    #[getter]
    fn database_size(&self) -> usize {
        self.inner.policy().database().len()
    }

    /// Number of (state, point) pairs with a Q value of their own (grows with practice).
    #[getter]
    fn q_entries(&self) -> usize {
        self.inner.policy().q_table().entry_count()
    }

    /// Games played since the agent was built or loaded.
    #[getter]
    fn games_played(&self) -> u64 {
        self.games_played
    }

    /// The seed the teacher games and the default game seeds are drawn from.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The maze the agent plays now: that of its last game or decision, at first the one observed.
    #[getter]
    fn maze(&self) -> Maze {
        Maze {
            inner: self.current_maze(),
        }
    }

    /// A copy of the memory-based policy (data points, Q table, parameters), for analysis with
    /// `Policy.decide_many` and the like; changing it does not change the agent.
    fn policy(&self) -> Policy {
        Policy {
            inner: self.inner.policy().clone(),
        }
    }

    /// Write the whole agent (configuration, the maze it plays, memory and Q table) to `path`
    /// atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let inner = &self.inner;
        py.detach(|| inner.save(&path)).map_err(agent_file_error)
    }

    /// Read an agent written by `save`; `seed` seeds its default game seeds.
    #[staticmethod]
    #[pyo3(signature = (path, seed = 1))]
    fn load(py: Python<'_>, path: PathBuf, seed: u64) -> PyResult<Agent> {
        let inner = py
            .detach(|| rust::Agent::load(&path))
            .map_err(agent_file_error)?;
        let observed = inner
            .maze()
            .cloned()
            .ok_or_else(|| PyValueError::new_err("agent file: the agent has no maze"))?;
        Ok(Agent {
            inner,
            observed,
            seed,
            games_played: 0,
            sim: None,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "Agent(condition={}, maze={:?}, points={}, q_entries={}, games_played={})",
            self.inner.config().condition,
            self.current_maze().name,
            self.inner.policy().database().len(),
            self.inner.policy().q_table().entry_count(),
            self.games_played
        )
    }
}
