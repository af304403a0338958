//! The paper's experiments, headless: Fig. 8 (GG, LG, LL on board A), Fig. 9 (LG observing board A
//! and playing board B) and Fig. 5 (the hardware study's schedule: 160 games, practice from game
//! 51, LG on another board than the one observed).
//!
//! The schedule of the simulator study (Section IV-B): a database of 20 teacher games without a
//! failure; each trial draws 3 of them and builds its observation database by segmenting them;
//! games 1 to `practice_from − 1` learn from observation only; from `practice_from` on the agent
//! also learns from practice.
//!
//! Every random choice flows from [`ExperimentSpec::seed`]: the teacher games, each trial's draw of
//! games, each game's sensor noise. Trials run in parallel on a rayon pool; their results are
//! collected in trial order, so a seed gives the same table whatever the thread count.

use crate::agent::{Agent, AgentConfig, AgentError, Condition, QStateGrid, Rewards};
use crate::env::{EnvError, Environment, GameObserver, Watched};
use crate::primitive::Performance;
use crate::record::{GameInfo, GameRecording, StepSample, TimedEvent};
use crate::segment::{SegmentParams, Segmenter};
use crate::teacher::{Teacher, TeacherParams};
use mazesim::distance::DistanceTable;
use mazesim::game::GameEvent;
use mazesim::maze::Maze;
use mazesim::sim::{Observation, TrueState};
use mazesim::sim::{SimConfig, Simulator};
use rand::SeedableRng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::PathBuf;
use thiserror::Error;

/// What can stop an experiment.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// The simulator rejected its configuration.
    #[error("simulator: {0}")]
    Sim(#[from] mazesim::error::SimError),
    /// A maze or distance table could not be built.
    #[error("maze: {0}")]
    Maze(#[from] mazesim::error::MazeError),
    /// The agent failed.
    #[error(transparent)]
    Agent(#[from] AgentError),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The teacher could not play a game without a failure.
    #[error(
        "the teacher failed to play {wanted} games without a failure on {maze} within {tried} tries"
    )]
    Teacher {
        /// Games wanted.
        wanted: usize,
        /// Games tried.
        tried: usize,
        /// The maze.
        maze: String,
    },
    /// The specification is inconsistent.
    #[error("invalid experiment: {0}")]
    Spec(String),
    /// A recording could not be written.
    #[error("recording: {0}")]
    Record(String),
    /// The thread pool could not be built.
    #[error("thread pool: {0}")]
    Pool(String),
    /// One trial failed; which one, and why.
    #[error("{condition} trial {trial}: {error}")]
    Trial {
        /// The trial's condition.
        condition: Condition,
        /// The trial (0-based).
        trial: usize,
        /// What failed (in the message, not a `source`: a chain would print it twice).
        error: Box<ExperimentError>,
    },
}

/// The paper's figures this module reproduces.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Figure {
    /// The hardware study: LG observing one board, playing another, 160 games.
    Fig5,
    /// The simulator study on board A: GG, LG, LL.
    Fig8,
    /// LG observing board A, playing board B.
    Fig9,
}

impl Figure {
    /// "fig5", "fig8" or "fig9".
    pub fn name(self) -> &'static str {
        match self {
            Figure::Fig5 => "fig5",
            Figure::Fig8 => "fig8",
            Figure::Fig9 => "fig9",
        }
    }
}

/// The most trials per condition [`ExperimentSpec::validate`] accepts (the paper: 30).
pub const MAX_TRIALS: usize = 10_000;
/// The most games per trial [`ExperimentSpec::validate`] accepts (the paper: 500).
pub const MAX_GAMES: usize = 1_000_000;
/// The most games of a whole experiment (conditions × trials × games) [`ExperimentSpec::validate`]
/// accepts: every game keeps a row in memory until the end (the paper's Fig. 8: 45 000).
pub const MAX_TOTAL_GAMES: usize = 10_000_000;
/// The most teacher games in the observation pool [`ExperimentSpec::validate`] accepts (the
/// paper: 20).
pub const MAX_TEACHER_GAMES: usize = 10_000;
/// The most worker threads [`ExperimentSpec::validate`] accepts: each is an OS thread, and
/// more than a few per core only cost.
pub const MAX_THREADS: usize = 1024;

/// One experiment: who observes what, who plays what, how often.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExperimentSpec {
    /// Which figure it reproduces (names the output).
    pub figure: Figure,
    /// The conditions compared.
    pub conditions: Vec<Condition>,
    /// The board the teacher plays (observed).
    pub observe_maze: Maze,
    /// The board the agent plays.
    pub play_maze: Maze,
    /// Trials per condition (the paper: 30).
    pub trials: usize,
    /// Games per trial (the paper: 500; Fig. 5: 160).
    pub games: usize,
    /// The first game (1-based) that learns from practice (the paper: 101; Fig. 5: 51).
    pub practice_from: usize,
    /// Teacher games in the observation pool (the paper: 20).
    pub teacher_games: usize,
    /// Teacher games drawn per trial (the paper: 3).
    pub drawn_games: usize,
    /// Worker threads (0: rayon's default).
    pub threads: usize,
    /// The seed every random choice flows from.
    pub seed: u64,
    /// Where to write MCAP recordings of [`ExperimentSpec::record_games`] (trial 0 of each
    /// condition); `None` records nothing.
    pub record_dir: Option<PathBuf>,
    /// Games (1-based) of trial 0 to record.
    pub record_games: Vec<usize>,
    /// The agents' rewards (the paper's by default); changed only to study their effect.
    pub rewards: Rewards,
    /// The grid of the agents' Q states (the default by default); changed only to study it.
    pub q_grid: QStateGrid,
}

impl ExperimentSpec {
    /// The paper's Fig. 8: GG, LG, LL on board A, 30 trials × 500 games, practice from 101.
    pub fn fig8(board_a: Maze) -> ExperimentSpec {
        ExperimentSpec {
            figure: Figure::Fig8,
            conditions: Condition::ALL.to_vec(),
            observe_maze: board_a.clone(),
            play_maze: board_a,
            trials: 30,
            games: 500,
            practice_from: 101,
            teacher_games: 20,
            drawn_games: 3,
            threads: 0,
            seed: 1,
            record_dir: None,
            record_games: vec![1, 100, 500],
            rewards: Rewards::default(),
            q_grid: QStateGrid::default(),
        }
    }

    /// The paper's Fig. 9: LG observing board A and playing board B, the Fig. 8 schedule.
    pub fn fig9(board_a: Maze, board_b: Maze) -> ExperimentSpec {
        let mut spec = ExperimentSpec::fig8(board_a);
        spec.figure = Figure::Fig9;
        spec.conditions = vec![Condition::LG];
        spec.play_maze = board_b;
        spec
    }

    /// The paper's Fig. 5 schedule: LG observing board A, playing board B, 160 games, practice
    /// from game 51, one trial (the robot's single run).
    pub fn fig5(board_a: Maze, board_b: Maze) -> ExperimentSpec {
        ExperimentSpec {
            figure: Figure::Fig5,
            conditions: vec![Condition::LG],
            observe_maze: board_a,
            play_maze: board_b,
            trials: 1,
            games: 160,
            practice_from: 51,
            teacher_games: 20,
            drawn_games: 3,
            threads: 0,
            seed: 1,
            record_dir: None,
            record_games: vec![1, 50, 160],
            rewards: Rewards::default(),
            q_grid: QStateGrid::default(),
        }
    }

    /// Checks the numbers fit together, and that they stay within [`MAX_TRIALS`],
    /// [`MAX_GAMES`], [`MAX_TOTAL_GAMES`] and [`MAX_TEACHER_GAMES`].
    pub fn validate(&self) -> Result<(), ExperimentError> {
        let bad = |m: String| Err(ExperimentError::Spec(m));
        if self.conditions.is_empty() {
            return bad("no condition to run".into());
        }
        if self.trials == 0 || self.games == 0 {
            return bad(format!(
                "trials ({}) and games ({}) must be at least 1",
                self.trials, self.games
            ));
        }
        if self.trials > MAX_TRIALS || self.games > MAX_GAMES {
            return bad(format!(
                "trials ({}) must be at most {MAX_TRIALS} and games ({}) at most {MAX_GAMES}",
                self.trials, self.games
            ));
        }
        if self.total_games().is_none_or(|n| n > MAX_TOTAL_GAMES) {
            return bad(format!(
                "{} conditions × {} trials × {} games is more than {MAX_TOTAL_GAMES} games",
                self.conditions.len(),
                self.trials,
                self.games
            ));
        }
        if self.teacher_games > MAX_TEACHER_GAMES {
            return bad(format!(
                "teacher_games ({}) must be at most {MAX_TEACHER_GAMES}",
                self.teacher_games
            ));
        }
        if self.threads > MAX_THREADS {
            return bad(format!(
                "threads ({}) must be at most {MAX_THREADS} (0: one per core)",
                self.threads
            ));
        }
        if self.practice_from == 0 {
            return bad("practice_from is 1-based: 1 practises from the first game".into());
        }
        // Past the last game means no practice at all (a short run of a figure keeps the
        // figure's default); past any game there can be is a mistake, and the statistics' game
        // windows would overflow on it.
        if self.practice_from > MAX_GAMES + 1 {
            return bad(format!(
                "practice_from ({}) is past any game there can be (at most {} games)",
                self.practice_from, MAX_GAMES
            ));
        }
        if self.drawn_games == 0 || self.drawn_games > self.teacher_games {
            return bad(format!(
                "drawn_games ({}) must be between 1 and teacher_games ({})",
                self.drawn_games, self.teacher_games
            ));
        }
        if let Err(e) = self.rewards.check() {
            return bad(e.to_string());
        }
        if let Err(e) = self.q_grid.check() {
            return bad(e.to_string());
        }
        if self.conditions.contains(&Condition::GG) && self.observe_maze != self.play_maze {
            return bad("GG cannot play a board other than the one it observed (its points are in board coordinates)".into());
        }
        Ok(())
    }

    /// The trials of the whole experiment (conditions × trials), `None` when that overflows.
    pub fn total_trials(&self) -> Option<usize> {
        self.conditions.len().checked_mul(self.trials)
    }

    /// The games of the whole experiment (conditions × trials × games), `None` when that
    /// overflows.
    pub fn total_games(&self) -> Option<usize> {
        self.total_trials()?.checked_mul(self.games)
    }
}

/// One game of one trial: a row of the output CSV.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GameRow {
    /// The condition.
    pub condition: Condition,
    /// Trial number, from 0.
    pub trial: usize,
    /// Game number, from 1.
    pub game: usize,
    /// Whether the game learnt from practice.
    pub practice: bool,
    /// Time to the goal with penalties, seconds.
    pub time_s: f64,
    /// Holes and stalls.
    pub failures: u32,
    /// Average marble velocity (penalties and re-placements excluded), cm/s.
    pub avg_velocity_cm_s: f64,
    /// Whether the goal was reached within the game's time cap.
    pub reached_goal: bool,
}

/// The teacher's observed games.
#[derive(Clone, Debug)]
pub struct ObservationPool {
    /// Per teacher game, the performances segmentation cut from its observed play.
    pub games: Vec<Vec<Performance>>,
    /// Per teacher game, its time, failures and velocity.
    pub results: Vec<(f64, u32, f64)>,
}

/// Mixes numbers into a seed (SplitMix64 finaliser), so every (trial, game) gets its own stream.
pub fn derive_seed(parts: &[u64]) -> u64 {
    let mut h: u64 = 0x9E37_79B9_7F4A_7C15;
    for &p in parts {
        h ^= p
            .wrapping_add(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(h << 6)
            .wrapping_add(h >> 2);
        let mut z = h;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        h = z ^ (z >> 31);
    }
    h
}

/// Plays `spec.teacher_games` teacher games without a failure on the observed board and segments
/// each (learning from observation sees only the observed data).
pub fn observe_teacher(spec: &ExperimentSpec) -> Result<ObservationPool, ExperimentError> {
    let maze = spec.observe_maze.clone();
    let mut sim = Simulator::new(maze.clone(), SimConfig::for_maze(&maze), spec.seed)?;
    sim.set_recording(false);
    let segmenter = Segmenter::new(
        &maze,
        sim.distance_table().clone(),
        SegmentParams::default(),
    );
    let mut pool = ObservationPool {
        games: Vec::new(),
        results: Vec::new(),
    };
    let max_tries = spec.teacher_games.saturating_mul(5);
    let mut tried = 0;
    while pool.games.len() < spec.teacher_games {
        if tried == max_tries {
            return Err(ExperimentError::Teacher {
                wanted: spec.teacher_games,
                tried,
                maze: maze.name.clone(),
            });
        }
        let seed = derive_seed(&[spec.seed, 0x7EAC, tried as u64]);
        tried += 1;
        let mut teacher = Teacher::new(&maze, TeacherParams::default(), seed);
        let mut watched = Watched {
            env: &mut sim,
            observer: Collected::default(),
        };
        let game = teacher.play(&mut watched, seed)?;
        let observations = watched.observer.seen;
        let result = game.result;
        // The paper's database holds only games the human completed without a failure.
        if !result.reached_goal || result.failures > 0 {
            continue;
        }
        let segmentation = segmenter.segment(&observations);
        pool.games.push(segmentation.records());
        pool.results
            .push((result.time_s, result.failures, result.avg_velocity_cm_s()));
    }
    Ok(pool)
}

/// Runs one trial of one condition: build the observation database from the trial's draw of
/// teacher games, then play `spec.games` games.
pub fn run_trial(
    spec: &ExperimentSpec,
    pool: &ObservationPool,
    condition: Condition,
    trial: usize,
) -> Result<Vec<GameRow>, ExperimentError> {
    spec.validate()?;
    // The same draw of teacher games for every condition of a trial, so conditions differ only in
    // how they learn.
    let mut draw_rng = ChaCha8Rng::seed_from_u64(derive_seed(&[spec.seed, 0xD4A3, trial as u64]));
    let drawn = sample(
        &mut draw_rng,
        pool.games.len(),
        spec.drawn_games.min(pool.games.len()),
    );
    let observed: Vec<Performance> = drawn
        .iter()
        .flat_map(|i| pool.games[i].iter().cloned())
        .collect();

    let observe_table = DistanceTable::new(&spec.observe_maze, mazesim::distance::DEFAULT_CELL)?;
    let config = AgentConfig {
        rewards: spec.rewards,
        q_grid: spec.q_grid,
        ..AgentConfig::paper(condition)
    };
    let mut agent = Agent::from_observation(config, &spec.observe_maze, &observe_table, &observed)?;
    let maze = spec.play_maze.clone();
    let mut sim = Simulator::new(maze.clone(), SimConfig::for_maze(&maze), spec.seed)?;
    sim.set_recording(false);
    let mut rows = Vec::with_capacity(spec.games);
    for game in 1..=spec.games {
        let practice = game >= spec.practice_from;
        let seed = derive_seed(&[spec.seed, trial as u64, game as u64]);
        let record_to = spec
            .record_dir
            .as_ref()
            .filter(|_| trial == 0 && spec.record_games.contains(&game))
            .map(|d| {
                d.join(format!(
                    "{}-{}-trial{trial}-game{game}.mcap",
                    spec.figure.name(),
                    condition
                ))
            });
        let r = match record_to {
            None => agent.play(&mut sim, seed, practice)?.result,
            Some(path) => {
                let mut watched = Watched {
                    env: &mut sim,
                    observer: Collected::default(),
                };
                let played = agent.play(&mut watched, seed, practice)?;
                let mut rec = GameRecording::new(GameInfo {
                    player: format!("robot ({condition})"),
                    maze: maze.clone(),
                    seed,
                    control_hz: 1.0 / watched.control_dt(),
                    note: format!(
                        "{} trial {trial} game {game}, practice {practice}",
                        spec.figure.name()
                    ),
                });
                rec.steps = std::mem::take(&mut watched.observer.steps);
                rec.events = std::mem::take(&mut watched.observer.events);
                rec.performed = played
                    .decisions
                    .iter()
                    .map(|d| d.performance.clone())
                    .collect();
                rec.result = Some(played.result.clone());
                rec.write(&path)
                    .map_err(|e| ExperimentError::Record(e.to_string()))?;
                played.result
            }
        };
        rows.push(GameRow {
            condition,
            trial,
            game,
            practice,
            time_s: r.time_s,
            failures: r.failures,
            avg_velocity_cm_s: r.avg_velocity_cm_s(),
            reached_goal: r.reached_goal,
        });
    }
    Ok(rows)
}

/// The whole experiment: the teacher's pool, then every (condition, trial) in parallel.
/// `on_trial_done` is called after each trial (for a progress bar).
pub fn run(
    spec: &ExperimentSpec,
    on_trial_done: &(dyn Fn() + Sync),
) -> Result<(ObservationPool, Vec<GameRow>), ExperimentError> {
    spec.validate()?;
    let pool = observe_teacher(spec)?;
    let jobs: Vec<(Condition, usize)> = spec
        .conditions
        .iter()
        .flat_map(|&c| (0..spec.trials).map(move |t| (c, t)))
        .collect();
    let threads = rayon::ThreadPoolBuilder::new()
        .num_threads(spec.threads)
        .build()
        .map_err(|e| ExperimentError::Pool(e.to_string()))?;
    let per_job: Vec<Result<Vec<GameRow>, ExperimentError>> = threads.install(|| {
        jobs.par_iter()
            .map(|&(c, t)| {
                let r = run_trial(spec, &pool, c, t).map_err(|e| ExperimentError::Trial {
                    condition: c,
                    trial: t,
                    error: Box::new(e),
                });
                on_trial_done();
                r
            })
            .collect()
    });
    // `validate` bounded the total, so the capacity is a sane allocation.
    let mut rows = Vec::with_capacity(spec.total_games().unwrap_or(0));
    for r in per_job {
        rows.extend(r?);
    }
    Ok((pool, rows))
}

/// Mean and standard deviation (over trials) of a window of games for one condition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowSummary {
    /// The condition.
    pub condition: Condition,
    /// First game of the window (1-based, inclusive).
    pub first_game: usize,
    /// Last game of the window (inclusive).
    pub last_game: usize,
    /// Mean over trials of each trial's mean time in the window, seconds.
    pub time_mean_s: f64,
    /// Standard deviation over trials of that per-trial mean, seconds.
    pub time_std_s: f64,
    /// Mean failures per game.
    pub failures_per_game: f64,
    /// Total failures in the window, summed over trials, divided by the number of trials.
    pub failures_per_trial: f64,
    /// Mean average velocity, cm/s.
    pub velocity_cm_s: f64,
    /// Fraction of games that reached the goal.
    pub goal_rate: f64,
}

/// Mean and (population) standard deviation.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, v.sqrt())
}

/// The trials of condition `c` in `rows`, ascending.
fn trials_of(rows: &[GameRow], c: Condition) -> Vec<usize> {
    let mut trials: Vec<usize> = rows
        .iter()
        .filter(|r| r.condition == c)
        .map(|r| r.trial)
        .collect();
    trials.sort_unstable();
    trials.dedup();
    trials
}

/// Summaries of consecutive windows of `window` games, per condition.
pub fn summarize(rows: &[GameRow], window: usize) -> Vec<WindowSummary> {
    let window = window.max(1);
    let mut out = Vec::new();
    let mut conditions: Vec<Condition> = Vec::new();
    for r in rows {
        if !conditions.contains(&r.condition) {
            conditions.push(r.condition);
        }
    }
    let games = rows.iter().map(|r| r.game).max().unwrap_or(0);
    for c in conditions {
        let trials = trials_of(rows, c);
        let mut first = 1;
        while first <= games {
            let last = (first + window - 1).min(games);
            out.push(summarize_window(rows, c, &trials, first, last));
            first = last + 1;
        }
    }
    out
}

/// The summary of games `first..=last` of condition `c`.
pub fn summarize_window(
    rows: &[GameRow],
    c: Condition,
    trials: &[usize],
    first: usize,
    last: usize,
) -> WindowSummary {
    let in_window = |r: &&GameRow| r.condition == c && r.game >= first && r.game <= last;
    let per_trial: Vec<f64> = trials
        .iter()
        .map(|t| {
            let times: Vec<f64> = rows
                .iter()
                .filter(in_window)
                .filter(|r| r.trial == *t)
                .map(|r| r.time_s)
                .collect();
            mean_std(&times).0
        })
        .collect();
    let (time_mean_s, time_std_s) = mean_std(&per_trial);
    let all: Vec<&GameRow> = rows.iter().filter(in_window).collect();
    let n = all.len().max(1) as f64;
    let failures: f64 = all.iter().map(|r| f64::from(r.failures)).sum();
    WindowSummary {
        condition: c,
        first_game: first,
        last_game: last,
        time_mean_s,
        time_std_s,
        failures_per_game: failures / n,
        failures_per_trial: failures / trials.len().max(1) as f64,
        velocity_cm_s: all.iter().map(|r| r.avg_velocity_cm_s).sum::<f64>() / n,
        goal_rate: all.iter().filter(|r| r.reached_goal).count() as f64 / n,
    }
}

/// The CSV of all games: condition, trial, game, practice, time_s, failures, avg_velocity_cm_s,
/// reached_goal.
pub fn to_csv(rows: &[GameRow]) -> String {
    let mut s = String::from(
        "condition,trial,game,practice,time_s,failures,avg_velocity_cm_s,reached_goal\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{:.3},{},{:.3},{}",
            r.condition,
            r.trial,
            r.game,
            r.practice,
            r.time_s,
            r.failures,
            r.avg_velocity_cm_s,
            r.reached_goal
        );
    }
    s
}

/// A plain-text table of window summaries (failures per trial are the window's total in one
/// trial; per game, that divided by the window's games).
pub fn summary_table(summaries: &[WindowSummary]) -> String {
    let mut s = String::from(
        "condition  games      time (s) mean ± std   failures/trial  failures/game  velocity (cm/s)  goal rate\n",
    );
    for w in summaries {
        let _ = writeln!(
            s,
            "{:<9}  {:>3}-{:<3}    {:>8.1} ± {:<8.1}   {:>10.2}      {:>9.2}      {:>8.2}        {:>6.2}",
            w.condition,
            w.first_game,
            w.last_game,
            w.time_mean_s,
            w.time_std_s,
            w.failures_per_trial,
            w.failures_per_game,
            w.velocity_cm_s,
            w.goal_rate
        );
    }
    s
}

/// One of the statistics the paper gives for its hardware study (Section IV-A, Fig. 5), over
/// the trials of a run: each trial's value, then their mean and (population) deviation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyStatistic {
    /// What it is, with the games it covers (e.g. "failures, games 111-160").
    pub name: String,
    /// The paper's figure for its one hardware run, where it gives one.
    pub paper: Option<f64>,
    /// Mean over trials.
    pub mean: f64,
    /// Standard deviation over trials.
    pub std: f64,
}

/// The hardware study's statistics for condition `c` of a run whose practice starts at game
/// `practice_from` and which has `games` games: failures in the first 50 games, the first 50
/// practised, the last 50 and the last 24; games without a failure among the first 50; the
/// marble's average velocity over the first 5 games (the paper's "5 games played by the robot
/// in the new maze"), the first 5 practised and the last 5; the mean time over the first and
/// the last 50 games. A window that does not fit the run is left out.
pub fn study_statistics(
    rows: &[GameRow],
    c: Condition,
    practice_from: usize,
    games: usize,
) -> Vec<StudyStatistic> {
    let trials = trials_of(rows, c);
    let window = |first: usize, last: usize| {
        move |r: &GameRow| r.condition == c && r.game >= first && r.game <= last
    };
    let per_trial = |first: usize, last: usize, f: &dyn Fn(&[&GameRow]) -> f64| -> Vec<f64> {
        trials
            .iter()
            .map(|&t| {
                let games: Vec<&GameRow> = rows
                    .iter()
                    .filter(|r| r.trial == t && window(first, last)(r))
                    .collect();
                f(&games)
            })
            .collect()
    };
    let failures = |g: &[&GameRow]| g.iter().map(|r| f64::from(r.failures)).sum::<f64>();
    let flawless = |g: &[&GameRow]| g.iter().filter(|r| r.failures == 0).count() as f64;
    let velocity =
        |g: &[&GameRow]| mean_std(&g.iter().map(|r| r.avg_velocity_cm_s).collect::<Vec<_>>()).0;
    let time = |g: &[&GameRow]| mean_std(&g.iter().map(|r| r.time_s).collect::<Vec<_>>()).0;
    let last = games;
    let practised = practice_from.max(1);
    let span = |first: usize, n: usize| (first, first + n - 1);
    // The last n games; a run shorter than n gives a first game of 0, left out below.
    let tail = |n: usize| (last.saturating_sub(n - 1), last);
    let (last50, last24, last5) = (tail(50), tail(24), tail(5));
    /// A statistic's name, the paper's figure, its games and what it measures of each trial.
    type Planned<'m> = (
        String,
        Option<f64>,
        (usize, usize),
        &'m dyn Fn(&[&GameRow]) -> f64,
    );
    let plan: Vec<Planned> = vec![
        (
            "failures, games 1-50".into(),
            Some(56.0),
            span(1, 50),
            &failures,
        ),
        (
            format!("failures, games {}-{}", practised, practised + 49),
            Some(34.0),
            span(practised, 50),
            &failures,
        ),
        (
            format!("failures, last 50 games ({}-{last})", last50.0),
            Some(5.0),
            last50,
            &failures,
        ),
        (
            format!("failures, last 24 games ({}-{last})", last24.0),
            Some(0.0),
            last24,
            &failures,
        ),
        (
            "games without a failure, 1-50".into(),
            Some(9.0),
            span(1, 50),
            &flawless,
        ),
        (
            "velocity (cm/s), games 1-5".into(),
            Some(2.8),
            span(1, 5),
            &velocity,
        ),
        (
            format!(
                "velocity (cm/s), first 5 practised ({}-{})",
                practised,
                practised + 4
            ),
            Some(3.1),
            span(practised, 5),
            &velocity,
        ),
        (
            format!("velocity (cm/s), last 5 games ({}-{last})", last5.0),
            Some(4.5),
            last5,
            &velocity,
        ),
        ("mean time (s), games 1-50".into(), None, span(1, 50), &time),
        (
            format!("mean time (s), last 50 games ({}-{last})", last50.0),
            None,
            last50,
            &time,
        ),
    ];
    plan.into_iter()
        .filter(|(_, _, (first, end), _)| *first >= 1 && *end <= games && first <= end)
        .map(|(name, paper, (first, end), f)| {
            let (mean, std) = mean_std(&per_trial(first, end, f));
            StudyStatistic {
                name,
                paper,
                mean,
                std,
            }
        })
        .collect()
}

/// A plain-text table of [`study_statistics`] beside the paper's figures.
pub fn study_table(stats: &[StudyStatistic]) -> String {
    let mut s = String::from(
        "statistic                                      paper   this run, mean ± std\n",
    );
    for st in stats {
        let paper = st.paper.map_or_else(|| "-".to_string(), |p| format!("{p}"));
        let _ = writeln!(
            s,
            "{:<45}  {:>5}   {:.2} ± {:.2}",
            st.name, paper, st.mean, st.std
        );
    }
    s
}

/// What a camera watching a game keeps: every observation the player was shown (all learning
/// from observation gets to see) and, for a recording, the true state and the game's events.
#[derive(Default)]
struct Collected {
    seen: Vec<Observation>,
    steps: Vec<StepSample>,
    events: Vec<TimedEvent>,
}

impl GameObserver for Collected {
    fn step(
        &mut self,
        observation: &Observation,
        truth: Option<&TrueState>,
        events: &[GameEvent],
    ) -> Result<(), EnvError> {
        self.seen.push(*observation);
        if let Some(truth) = truth {
            self.steps.push(StepSample {
                observation: *observation,
                truth: *truth,
            });
        }
        self.events.extend(events.iter().map(|&event| TimedEvent {
            time: observation.time,
            event,
        }));
        Ok(())
    }

    fn performed(&mut self, _performance: &Performance) -> Result<(), EnvError> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two trials of 160 games with known failures, velocities and times.
    fn rows() -> Vec<GameRow> {
        let mut rows = Vec::new();
        for trial in 0..2 {
            for game in 1..=160 {
                rows.push(GameRow {
                    condition: Condition::LG,
                    trial,
                    game,
                    practice: game >= 51,
                    time_s: if game <= 50 {
                        40.0
                    } else {
                        20.0 + trial as f64
                    },
                    // Trial 0 fails once in every even game up to 100, trial 1 in every game.
                    failures: match (trial, game) {
                        (0, g) if g <= 100 && g % 2 == 0 => 1,
                        (1, _) => 1,
                        _ => 0,
                    },
                    avg_velocity_cm_s: game as f64 / 10.0,
                    reached_goal: true,
                });
            }
        }
        rows
    }

    /// A failed trial names itself and its cause once: the cause is in the message, not a
    /// `source` that an error chain would print again.
    #[test]
    fn a_failed_trial_names_itself_and_its_cause_once() {
        let e = ExperimentError::Trial {
            condition: Condition::LG,
            trial: 3,
            error: Box::new(ExperimentError::Spec("no games".into())),
        };
        assert_eq!(e.to_string(), "LG trial 3: invalid experiment: no games");
        assert!(std::error::Error::source(&e).is_none());
        let chain: Vec<String> = anyhow::Error::new(e)
            .chain()
            .map(|c| c.to_string())
            .collect();
        assert_eq!(chain, ["LG trial 3: invalid experiment: no games"]);
    }

    #[test]
    fn study_statistics_count_the_paper_windows_per_trial() {
        let stats = study_statistics(&rows(), Condition::LG, 51, 160);
        let get = |prefix: &str| {
            stats
                .iter()
                .find(|s| s.name.starts_with(prefix))
                .unwrap_or_else(|| panic!("no `{prefix}` in {stats:?}"))
        };
        let first = get("failures, games 1-50");
        assert_eq!(
            (first.mean, first.std, first.paper),
            (37.5, 12.5, Some(56.0))
        );
        let practised = get("failures, games 51-100");
        assert_eq!((practised.mean, practised.std), (37.5, 12.5));
        let last50 = get("failures, last 50 games (111-160)");
        assert_eq!((last50.mean, last50.std), (25.0, 25.0));
        let last24 = get("failures, last 24 games (137-160)");
        assert_eq!(last24.mean, 12.0);
        let flawless = get("games without a failure, 1-50");
        assert_eq!((flawless.mean, flawless.std), (12.5, 12.5));
        // Velocities are game / 10: games 1-5 average 0.3, 51-55 5.3, 156-160 15.8.
        assert!((get("velocity (cm/s), games 1-5").mean - 0.3).abs() < 1e-12);
        assert!((get("velocity (cm/s), first 5 practised (51-55)").mean - 5.3).abs() < 1e-12);
        assert!((get("velocity (cm/s), last 5 games (156-160)").mean - 15.8).abs() < 1e-12);
        let late = get("mean time (s), last 50 games");
        assert_eq!((late.mean, late.std), (20.5, 0.5));
        // A shorter run leaves out what does not fit it.
        let short = study_statistics(&rows(), Condition::LG, 51, 40);
        assert!(short.iter().all(|s| !s.name.contains("1-50")), "{short:?}");
    }
}
