//! The `marblemaze` binary: parse the command line, run one subcommand, map errors to an exit code.
//!
//! Each subcommand is one function taking its parsed arguments; the work itself lives in the
//! library crates.

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use marblemaze::control::PathFollower;
use mazesim::maze::Maze;
use mazesim::sim::{SimConfig, Simulator};
use std::process::ExitCode;

/// Learning to play a tilting marble maze from observation and practice.
#[derive(Parser)]
#[command(name = "marblemaze", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// One learning trial, headless: the teacher plays the board, the robot observes three of its
    /// games, then plays (observing only, then learning from practice) and prints how its time
    /// and failures change, window by window.
    Trial(TrialArgs),
    /// Play one simulated game with the built-in path-following controller and print the result.
    Play(PlayArgs),
    /// Run one of the paper's experiments headless (fig5, fig8, fig9) and write its CSV, summary,
    /// plot and a few MCAP recordings to a folder.
    Experiment(ExperimentArgs),
    /// Play simulated teacher games (the scripted player the robot watches) and record each to
    /// MCAP, with a JSON summary of every game and the teacher's own primitive labels.
    Teach(TeachArgs),
    /// Play one game on the rig: real servos and a camera (`--port`, `--camera`), or the whole
    /// loop against the simulated servo device over a pty and the simulated camera
    /// (`--simulated`); prints the game result.
    Rig(RigArgs),
}

#[derive(Args)]
struct RigArgs {
    /// Run against the simulated servo device (over a pty) and the simulated camera.
    #[arg(long)]
    simulated: bool,
    /// Serial port of the servo bus (hardware), e.g. /dev/ttyUSB0.
    #[arg(long, required_unless_present = "simulated")]
    port: Option<String>,
    /// Camera (hardware): a V4L2 device such as /dev/video0 when built with the `v4l2` feature,
    /// else a raw frame stream (file, named pipe; `-` for standard input).
    #[arg(long, required_unless_present = "simulated")]
    camera: Option<String>,
    /// A built-in maze (A, B, tutorial) or the path of a maze file: the board being played.
    #[arg(long, default_value = "A")]
    maze: String,
    /// Who plays: teacher or follow.
    #[arg(long, default_value = "teacher")]
    player: String,
    /// Seed of the game (the teacher's style; in simulation also the simulator, camera noise and
    /// injected faults).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Servo calibration, JSON: {"axes": [x axis, y axis]}, each {"id", "offset_ticks" (level),
    /// "direction" ("Forward" or "Reverse"), "min_rad", "max_rad"} (crates/rig/README.md);
    /// default IDs 1 and 2, level at 2048 ticks, ±10°. The simulated servos take it too.
    #[arg(long)]
    calibration: Option<std::path::PathBuf>,
    /// Baud rate of the servo bus (hardware).
    #[arg(long, default_value_t = 1_000_000)]
    baud: u32,
    /// Camera image width, pixels: asked of a V4L2 camera and rendered by the simulated one
    /// (default 640); given with `--height`, required of every frame of a raw stream, which is
    /// otherwise held to its first frame's size (a header naming another is refused as damaged).
    #[arg(long, requires = "height")]
    width: Option<u32>,
    /// Camera image height, pixels (default 360; see `--width`).
    #[arg(long, requires = "width")]
    height: Option<u32>,
    /// Simulated rig: pace the loop at 60 Hz of wall time (default: as fast as the devices answer).
    #[arg(long)]
    real_time: bool,
    /// Simulated rig: fraction of the servo device's status packets corrupted.
    #[arg(long, default_value_t = 0.0)]
    corrupt_packets: f64,
    /// Cap on the game's clock, penalties included, seconds.
    #[arg(long)]
    max_time: Option<f64>,
    /// Log the game to this MCAP file.
    #[arg(long)]
    record: Option<std::path::PathBuf>,
    /// Print the result as one JSON object (the fields of `play --json`).
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct TeachArgs {
    /// A built-in maze (A, B, tutorial) or the path of a maze file.
    #[arg(long, default_value = "A")]
    maze: String,
    /// How many games.
    #[arg(long, default_value_t = 20)]
    games: usize,
    /// The seed every game's seed is drawn from.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (created if missing): one `.mcap` per game and `teacher.json`.
    #[arg(long, default_value = "teacher")]
    out: std::path::PathBuf,
}

#[derive(Args)]
struct ExperimentArgs {
    /// Which figure: fig5 (LG observing A, playing B, 160 games, practice from 51), fig8 (GG, LG,
    /// LL on A, 30 trials × 500 games) or fig9 (LG observing A, playing B, the Fig. 8 schedule).
    figure: String,
    /// Output folder (created if missing).
    #[arg(long, default_value = "out")]
    out: std::path::PathBuf,
    /// Trials per condition (default: the paper's).
    #[arg(long)]
    trials: Option<usize>,
    /// Games per trial (default: the paper's).
    #[arg(long)]
    games: Option<usize>,
    /// First game (1-based) that learns from practice (default: the paper's).
    #[arg(long)]
    practice_from: Option<usize>,
    /// Conditions to run, comma-separated (GG, LG, LL; default: the figure's).
    #[arg(long, value_delimiter = ',')]
    conditions: Option<Vec<String>>,
    /// Teacher games in the observation pool (default 20).
    #[arg(long)]
    teacher_games: Option<usize>,
    /// Teacher games each trial draws from the pool to observe (default: the paper's 3).
    #[arg(long)]
    drawn_games: Option<usize>,
    /// The reward of a stall (no progress for 10 s), to study it; default −10 000, the game's
    /// 10 s penalty at −1000 per second (0 charges only the stalled primitive's own time).
    #[arg(long, allow_negative_numbers = true)]
    no_progress_reward: Option<f64>,
    /// Cell size of the Q states' position grid, cm, to study it (default 2).
    #[arg(long)]
    q_cell_cm: Option<f64>,
    /// Worker threads (0: one per core). Results do not depend on it.
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// The seed every random choice flows from.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The board observed.
    #[arg(long, default_value = "A")]
    observe_maze: String,
    /// The board played (default: the observed board for fig8, B for fig5 and fig9).
    #[arg(long)]
    play_maze: Option<String>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct TrialArgs {
    /// A built-in maze (A, B, tutorial) or the path of a maze file: the board observed and played.
    #[arg(long, default_value = "A")]
    maze: String,
    /// How the robot learns: GG, LG or LL (observation, then practice, in the global or local
    /// representation; the paper's Section IV-B).
    #[arg(long, default_value = "LG")]
    condition: String,
    /// Games the robot plays (the paper's trial: 500).
    #[arg(long, default_value_t = 500)]
    games: usize,
    /// First game (1-based) that learns from practice (the paper's: 101).
    #[arg(long, default_value_t = 101)]
    practice_from: usize,
    /// Games per line of the summary.
    #[arg(long, default_value_t = 50)]
    window: usize,
    /// The seed every random choice flows from.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the summary as JSON (the windows and every game).
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PlayArgs {
    /// A built-in maze (A, B, tutorial) or the path of a maze file.
    #[arg(long, default_value = "A")]
    maze: String,
    /// Seed of the game's random draws (the sensor's noise).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Cap on the game's clock, penalties included, seconds.
    #[arg(long)]
    max_time: Option<f64>,
    /// Print the result as one JSON object.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let outcome = match cli.command {
        Command::Trial(args) => trial(args),
        Command::Play(args) => play(args),
        Command::Experiment(args) => experiment(args),
        Command::Teach(args) => teach(args),
        Command::Rig(args) => rig(args),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes on one line, each cause once. The library errors end their message
/// with their source's (so they read whole on their own, from Python too), and `{:#}` would print
/// that text again for every level of the chain.
fn one_line(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut last = String::new();
    for cause in e.chain() {
        let msg = cause.to_string();
        if last.ends_with(&msg) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&msg);
        last = msg;
    }
    out
}

/// `marblemaze play`: one game with the path follower.
fn play(args: PlayArgs) -> anyhow::Result<()> {
    let maze = load_maze(&args.maze)?;
    let mut config = SimConfig::for_maze(&maze);
    if let Some(t) = args.max_time {
        config.rules.max_game_time = t;
    }
    let name = maze.name.clone();
    let mut sim = Simulator::new(maze, config, args.seed).context("setting up the simulator")?;
    sim.set_recording(false);
    let result = PathFollower::default().play(&mut sim);
    if args.json {
        let out = serde_json::json!({
            "maze": name,
            "seed": args.seed,
            "reached_goal": result.reached_goal,
            "time_s": result.time_s,
            "failures": result.failures,
            "path_length_m": result.path_length_m,
            "avg_velocity_cm_s": result.avg_velocity_cm_s(),
        });
        println!("{out}");
    } else {
        println!("maze {name}, seed {}", args.seed);
        println!(
            "reached goal: {}",
            if result.reached_goal { "yes" } else { "no" }
        );
        println!(
            "time: {:.2} s (with {} failures, {} s each)",
            result.time_s,
            result.failures,
            sim.config().rules.penalty
        );
        println!(
            "path length: {:.1} cm",
            mazesim::units::m_to_cm(result.path_length_m)
        );
        println!(
            "average marble velocity: {:.2} cm/s",
            result.avg_velocity_cm_s()
        );
    }
    Ok(())
}

/// A built-in maze (A, B, tutorial) or a maze file, by the name given on the command line.
fn load_maze(name: &str) -> anyhow::Result<Maze> {
    Maze::resolve(name).with_context(|| format!("loading maze `{name}`"))
}

/// A learning condition (GG, LG or LL), by the name given on the command line.
fn parse_condition(name: &str) -> anyhow::Result<marblemaze::agent::Condition> {
    marblemaze::agent::Condition::parse(name)
        .with_context(|| format!("unknown condition `{name}` (expected GG, LG or LL)"))
}

/// `marblemaze trial`: one trial of the Fig. 8 study on one board, summarised per window.
fn trial(args: TrialArgs) -> anyhow::Result<()> {
    use marblemaze::experiment::{self as ex, ExperimentSpec};
    let maze = load_maze(&args.maze)?;
    let condition = parse_condition(&args.condition)?;
    if args.window == 0 {
        anyhow::bail!("--window must be at least 1 game");
    }
    // One trial of the Fig. 8 study: the same teacher pool, draw and schedule.
    let mut spec = ExperimentSpec::fig8(maze);
    spec.trials = 1;
    spec.games = args.games;
    spec.practice_from = args.practice_from;
    spec.conditions = vec![condition];
    spec.seed = args.seed;
    spec.record_games.clear();
    spec.validate()?;
    let started = std::time::Instant::now();
    let (pool, rows) = ex::run(&spec, &|| {})?;
    let wall = started.elapsed().as_secs_f64();
    let summaries = ex::summarize(&rows, args.window);
    if args.json {
        let out = serde_json::json!({
            "maze": spec.play_maze.name,
            "condition": condition,
            "games": spec.games,
            "practice_from": spec.practice_from,
            "seed": spec.seed,
            "teacher_games": pool.results.len(),
            "windows": summaries,
            "rows": rows,
        });
        println!("{out}");
        return Ok(());
    }
    let teacher_t: Vec<f64> = pool.results.iter().map(|r| r.0).collect();
    let (t_mean, t_std) = ex::mean_std(&teacher_t);
    println!(
        "trial on {}: {condition}, {} games, practice from game {}, seed {}, {wall:.1} s wall\n\
         teacher: {} games without a failure, {t_mean:.1} ± {t_std:.1} s; the robot observed {} of them\n",
        spec.play_maze.name,
        spec.games,
        spec.practice_from,
        spec.seed,
        pool.results.len(),
        spec.drawn_games,
    );
    println!("games      mean time (s)  failures/game  velocity (cm/s)  goal rate");
    for w in &summaries {
        let phase = if w.first_game >= spec.practice_from {
            "practice"
        } else if w.last_game < spec.practice_from {
            "observation only"
        } else {
            "both"
        };
        println!(
            "{:>3}-{:<3}    {:>10.1}     {:>10.2}     {:>12.2}     {:>7.2}    {phase}",
            w.first_game,
            w.last_game,
            w.time_mean_s,
            w.failures_per_game,
            w.velocity_cm_s,
            w.goal_rate
        );
    }
    Ok(())
}

/// `marblemaze experiment`: one of the paper's experiments, headless.
fn experiment(args: ExperimentArgs) -> anyhow::Result<()> {
    use marblemaze::experiment::{self as ex, ExperimentSpec};
    let load = load_maze;
    let observe = load(&args.observe_maze)?;
    let mut spec = match args.figure.to_ascii_lowercase().as_str() {
        "fig8" => ExperimentSpec::fig8(observe),
        "fig9" => ExperimentSpec::fig9(observe, load(args.play_maze.as_deref().unwrap_or("B"))?),
        "fig5" => ExperimentSpec::fig5(observe, load(args.play_maze.as_deref().unwrap_or("B"))?),
        other => anyhow::bail!("unknown figure `{other}` (expected fig5, fig8 or fig9)"),
    };
    if let (Some(p), "fig8") = (&args.play_maze, args.figure.to_ascii_lowercase().as_str()) {
        spec.play_maze = load(p)?;
    }
    if let Some(t) = args.trials {
        spec.trials = t;
    }
    if let Some(g) = args.games {
        spec.games = g;
        spec.record_games.retain(|&x| x <= g);
        if !spec.record_games.contains(&g) {
            spec.record_games.push(g);
        }
    }
    if let Some(p) = args.practice_from {
        spec.practice_from = p;
    }
    if let Some(t) = args.teacher_games {
        spec.teacher_games = t;
    }
    if let Some(d) = args.drawn_games {
        spec.drawn_games = d;
    }
    if let Some(r) = args.no_progress_reward {
        spec.rewards.no_progress = r;
    }
    if let Some(c) = args.q_cell_cm {
        spec.q_grid.position_cm = c;
    }
    if let Some(cs) = &args.conditions {
        spec.conditions = cs
            .iter()
            .map(|c| parse_condition(c))
            .collect::<anyhow::Result<_>>()?;
    }
    spec.threads = args.threads;
    spec.seed = args.seed;
    // Checked before the output directory is made: a refused run leaves nothing behind.
    spec.validate()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    spec.record_dir = Some(args.out.clone());

    let jobs = spec.total_trials().map_or(0, |n| n as u64);
    let bar = indicatif::ProgressBar::new(jobs);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} trials ({eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let (pool, rows) = ex::run(&spec, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();

    let name = spec.figure.name();
    let csv_path = args.out.join(format!("{name}-games.csv"));
    write_output(&csv_path, ex::to_csv(&rows))?;
    let summaries = ex::summarize(&rows, 50);
    let teacher_v: Vec<f64> = pool.results.iter().map(|r| r.2).collect();
    let teacher_t: Vec<f64> = pool.results.iter().map(|r| r.0).collect();
    let header = format!(
        "{name}: {} trials × {} games, practice from game {}, observed {}, played {}, seed {}, {:.0} s wall\n\
         teacher pool: {} games, time {:.1} ± {:.1} s, velocity {:.2} cm/s\n",
        spec.trials,
        spec.games,
        spec.practice_from,
        spec.observe_maze.name,
        spec.play_maze.name,
        spec.seed,
        wall,
        pool.results.len(),
        ex::mean_std(&teacher_t).0,
        ex::mean_std(&teacher_t).1,
        ex::mean_std(&teacher_v).0,
    );
    let mut table = ex::summary_table(&summaries);
    let mut written = Vec::new();
    if spec.figure == ex::Figure::Fig5 {
        // The hardware study's own statistics (Section IV-A), beside the paper's one run.
        let mut all = Vec::new();
        for &c in &spec.conditions {
            let stats = ex::study_statistics(&rows, c, spec.practice_from, spec.games);
            table.push_str(&format!("\n{c}: the hardware study's statistics\n"));
            table.push_str(&ex::study_table(&stats));
            all.push(serde_json::json!({ "condition": c, "statistics": stats }));
        }
        let path = args.out.join(format!("{name}-statistics.json"));
        write_output(&path, serde_json::to_string_pretty(&all)?)?;
        written.push(path);
    }
    let summary_path = args.out.join(format!("{name}-summary.txt"));
    write_output(&summary_path, format!("{header}{table}"))?;
    let json_path = args.out.join(format!("{name}-summary.json"));
    write_output(&json_path, serde_json::to_string_pretty(&summaries)?)?;
    let plot_path = args.out.join(format!("{name}.png"));
    let title = format!(
        "{name}: time to reach the goal ({} trials, mean ± std)",
        spec.trials
    );
    marblemaze::plot::learning_plot(
        &plot_path,
        &title,
        &marblemaze::plot::curves(&rows),
        Some(spec.practice_from),
        (spec.games / 20).max(1),
        (1000, 600),
    )?;
    if args.json {
        println!("{}", serde_json::to_string(&summaries)?);
    } else {
        print!("{header}{table}");
        let mut paths = vec![csv_path, summary_path, json_path, plot_path];
        paths.extend(written);
        let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        println!("wrote {}", names.join(", "));
    }
    Ok(())
}

/// `marblemaze teach`: recorded teacher games.
fn teach(args: TeachArgs) -> anyhow::Result<()> {
    use marblemaze::primitive::Primitive;
    use marblemaze::record::{GameInfo, Recorder};
    use marblemaze::teacher::{Teacher, TeacherParams, game_seed};
    let maze = load_maze(&args.maze)?;
    let config = SimConfig::for_maze(&maze);
    let mut sim =
        Simulator::new(maze.clone(), config, args.seed).context("setting up the simulator")?;
    sim.set_recording(false);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let params = TeacherParams::default();
    let mut summary = Vec::new();
    let mut counts = [0usize; 5];
    let (mut flawless, mut velocity) = (0usize, 0.0);
    for i in 0..args.games {
        let seed = game_seed(args.seed, i);
        let file = args.out.join(format!(
            "teacher-{}-{:03}.mcap",
            file_name_part(&maze.name),
            i + 1
        ));
        let info = GameInfo {
            player: "teacher".to_string(),
            maze: maze.clone(),
            seed,
            control_hz: config.control_hz,
            note: format!(
                "marblemaze teach --maze {} --games {} --seed {} (game {})",
                args.maze,
                args.games,
                args.seed,
                i + 1
            ),
        };
        let recorder = Recorder::create(&file, &info)
            .with_context(|| format!("creating {}", file.display()))?;
        let mut watched = marblemaze::env::Watched {
            env: &mut sim,
            observer: recorder,
        };
        let game = Teacher::new(&maze, params, seed)
            .play(&mut watched, seed)
            .with_context(|| format!("teacher game {} (seed {seed})", i + 1))?;
        watched
            .observer
            .finish(Some(&game.result))
            .with_context(|| format!("closing {}", file.display()))?;
        let c = game.counts();
        for (t, k) in counts.iter_mut().zip(c) {
            *t += k;
        }
        flawless += usize::from(game.flawless());
        velocity += game.result.avg_velocity_cm_s();
        println!(
            "game {:>3}: {} in {:6.2} s, {} failures, {:.2} cm/s, {} primitives -> {}",
            i + 1,
            if game.result.reached_goal {
                "goal"
            } else {
                "no goal"
            },
            game.result.time_s,
            game.result.failures,
            game.result.avg_velocity_cm_s(),
            game.performances.len(),
            file.display()
        );
        summary.push(serde_json::json!({
            "game": i + 1,
            "file": file.file_name().map(|f| f.to_string_lossy().into_owned()),
            "seed": seed,
            "reached_goal": game.result.reached_goal,
            "failures": game.result.failures,
            "time_s": game.result.time_s,
            "avg_velocity_cm_s": game.result.avg_velocity_cm_s(),
            "style": game.style,
            "counts": Primitive::ALL.iter().zip(c).map(|(p, k)| (p.name().to_string(), k)).collect::<std::collections::BTreeMap<_, _>>(),
            "performances": game.performances,
        }));
    }
    let n = args.games.max(1) as f64;
    let json = args.out.join("teacher.json");
    let text = serde_json::to_string_pretty(
        &serde_json::json!({ "maze": maze.name, "seed": args.seed, "games": summary }),
    )?;
    write_output(&json, text)?;
    println!(
        "{} games on {}: {:.0} % without failure, mean velocity {:.2} cm/s (the paper's human: 6.3)",
        args.games,
        maze.name,
        100.0 * flawless as f64 / n,
        velocity / n
    );
    let paper = [34, 36, 12, 105, 20];
    for ((p, k), q) in Primitive::ALL.iter().zip(counts).zip(paper) {
        println!(
            "  {:<15} {:>5} ({:.1} per game; paper: {q} in 3 games)",
            p.name(),
            k,
            k as f64 / n
        );
    }
    println!("summary: {}", json.display());
    Ok(())
}

/// Writes one output file through a temporary sibling renamed over `path`, so a failure (a full
/// disk at the end of a long run) leaves the previous run's file whole.
fn write_output(path: &std::path::Path, contents: impl AsRef<[u8]>) -> anyhow::Result<()> {
    mbpolicy::write_atomic(path, contents.as_ref())
        .with_context(|| format!("writing {}", path.display()))
}

/// `name` (a maze's name, from a user's file) as one safe file-name component: ASCII letters,
/// digits, `_`, `.` and `-` are kept, anything else (a `/` above all) becomes `_`, and the
/// result is never empty, `.` or `..`.
fn file_name_part(name: &str) -> String {
    let part: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    match part.as_str() {
        "" => "_".to_string(),
        "." | ".." => part.replace('.', "_"),
        _ => part,
    }
}

/// `marblemaze rig`: one game on the real or the simulated rig.
fn rig(args: RigArgs) -> anyhow::Result<()> {
    use marblemaze::hil::{Pacing, Player, RigConfig, RigEnv, SimRigOptions, play_game};
    let maze = load_maze(&args.maze)?;
    let player = Player::parse(&args.player).with_context(|| {
        format!(
            "unknown player `{}` (expected teacher or follow)",
            args.player
        )
    })?;
    let calibration = match &args.calibration {
        Some(path) => {
            // A regular file only: a device such as /dev/zero would be read until memory ran out.
            let bytes = mbpolicy::read_file(path)
                .with_context(|| format!("reading calibration {}", path.display()))?;
            serde_json::from_slice::<rig::board::Calibration>(&bytes)
                .with_context(|| format!("calibration {}", path.display()))?
        }
        None => rig::board::Calibration::default(),
    };
    // The simulated servo device lives as long as the game: dropping its handle closes the link.
    let mut _device = None;
    let mut env = if args.simulated {
        anyhow::ensure!(
            (0.0..1.0).contains(&args.corrupt_packets),
            "--corrupt-packets {} must be in [0, 1)",
            args.corrupt_packets
        );
        let mut sim = SimConfig::for_maze(&maze);
        if let Some(t) = args.max_time {
            sim.rules.max_game_time = t;
        }
        let options = SimRigOptions {
            seed: args.seed,
            faults: rig::device::Faults {
                corrupt_packets: args.corrupt_packets,
                ..rig::device::Faults::default()
            },
            pacing: if args.real_time {
                Pacing::RealTime
            } else {
                Pacing::AsFastAsDevices
            },
            width: args.width.unwrap_or(DEFAULT_CAMERA_SIZE.0),
            height: args.height.unwrap_or(DEFAULT_CAMERA_SIZE.1),
            sim: Some(sim),
            rig: None,
            calibration,
        };
        let sim_rig = marblemaze::hil::simulated_rig(maze.clone(), options)
            .context("setting up the simulated rig")?;
        _device = Some(sim_rig.device);
        sim_rig.env
    } else {
        let (Some(port), Some(camera)) = (&args.port, &args.camera) else {
            anyhow::bail!("hardware needs --port and --camera (or use --simulated)");
        };
        let bus = rig::bus::Bus::open(
            port,
            rig::bus::BusConfig {
                baud: args.baud,
                ..rig::bus::BusConfig::default()
            },
        )
        .with_context(|| format!("opening the servo bus on {port}"))?;
        let board = rig::board::Board::connect(bus, calibration)
            .with_context(|| format!("servos on {port}"))?;
        let size = args.width.zip(args.height);
        let source = open_camera(camera, size)?;
        let tracker = rig::tracker::TrackerConfig::new(
            rig::render::default_markers(maze.width, maze.height),
            maze.marble_radius,
        );
        let mut config = RigConfig {
            max_tilt: calibration
                .axes
                .iter()
                .map(|a| a.max_rad.min(-a.min_rad))
                .fold(f64::INFINITY, f64::min),
            ..RigConfig::default()
        };
        if let Some(t) = args.max_time {
            config.rules.max_game_time = t;
        }
        RigEnv::new(board, source, tracker, maze.clone(), config, None)
            .context("setting up the rig")?
    };
    if let Some(path) = &args.record {
        env.record_to(path, player.name(), args.seed, "marblemaze rig")
            .with_context(|| format!("creating {}", path.display()))?;
    }
    // Ctrl-C or SIGTERM would end the process with the board tilted and powered and the log
    // unfinished: they stop the loop instead, which levels the board and turns torque off.
    let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let raised = interrupt.clone();
    ctrlc::set_handler(move || {
        if raised.swap(true, std::sync::atomic::Ordering::Relaxed) {
            // A second one: the loop may be blocked (a stalled camera); the operator means now.
            eprintln!("interrupted again: exiting without levelling the board");
            std::process::exit(130);
        }
        eprintln!("interrupted: levelling the board, torque off (again to exit at once)");
    })
    .context("installing the Ctrl-C handler")?;
    env.stop_when(interrupt);
    let started = std::time::Instant::now();
    let outcome = play_game(&mut env, player, args.seed);
    let wall = started.elapsed().as_secs_f64();
    let stats = env.stats();
    let result = match outcome {
        Ok(result) => result,
        Err(e) => {
            // The log of a stopped game explains the stop: close it (at its name unless an
            // earlier recording is there), as a stop by the watchdog does.
            match env.finish_recording() {
                Ok(Some(at)) => eprintln!("the stopped game's log is at {}", at.display()),
                Ok(None) => {}
                Err(closing) => eprintln!("warning: closing the rig's log: {closing}"),
            }
            return Err(anyhow::Error::new(e).context("the rig stopped"));
        }
    };
    env.finish_recording().context("closing the rig's log")?;
    if args.json {
        let out = serde_json::json!({
            "maze": maze.name,
            "seed": args.seed,
            "reached_goal": result.reached_goal,
            "time_s": result.time_s,
            "failures": result.failures,
            "path_length_m": result.path_length_m,
            "avg_velocity_cm_s": result.avg_velocity_cm_s(),
        });
        println!("{out}");
    } else {
        println!(
            "maze {}, seed {}, player {}{}",
            maze.name,
            args.seed,
            player.name(),
            if args.simulated {
                " (simulated rig)"
            } else {
                ""
            }
        );
        println!(
            "reached goal: {}",
            if result.reached_goal { "yes" } else { "no" }
        );
        println!(
            "time: {:.2} s (with {} failures)",
            result.time_s, result.failures
        );
        println!(
            "average marble velocity: {:.2} cm/s",
            result.avg_velocity_cm_s()
        );
        println!(
            "loop: {} iterations in {:.2} s wall ({:.0} Hz with the player; devices alone {:.0} Hz), longest {:.1} ms, {} servo errors, {} frames without the marble, {} dropped frames",
            stats.steps,
            wall,
            stats.steps as f64 / wall.max(1e-9),
            stats.rate_hz(),
            stats.max_iteration.as_secs_f64() * 1e3,
            stats.servo_errors,
            stats.missing_frames,
            stats.dropped_frames
        );
    }
    Ok(())
}

/// The camera image size where `--width`/`--height` are not given: a V4L2 camera is asked for
/// it and the simulated camera renders it.
const DEFAULT_CAMERA_SIZE: (u32, u32) = (640, 360);

/// The camera for `marblemaze rig`: V4L2 for a video device when built with the feature, else a
/// raw frame stream held to `size` when given, else to its first frame's size (a header naming
/// another size is a damaged frame, refused before its pixels are read).
fn open_camera(
    path: &str,
    size: Option<(u32, u32)>,
) -> anyhow::Result<Box<dyn rig::camera::FrameSource>> {
    let (width, height) = size.unwrap_or(DEFAULT_CAMERA_SIZE);
    if let Some(camera) = open_v4l2(path, width, height) {
        return camera;
    }

    if path == "-" {
        // A stalled producer fails the read (and the watchdog stops the rig) instead of
        // blocking the loop with the board tilted.
        #[cfg(unix)]
        let stdin = rig::camera::TimedReader::new(std::io::stdin(), rig::camera::RAW_FRAME_TIMEOUT);
        #[cfg(not(unix))]
        let stdin = std::io::stdin();
        let stdin = std::io::BufReader::with_capacity(1 << 20, stdin);
        return Ok(Box::new(held_to(
            rig::camera::RawFrameReader::new(stdin),
            size,
        )?));
    }
    let reader = rig::camera::RawFrameReader::open(path)
        .with_context(|| format!("opening raw frame stream {path}"))?;
    Ok(Box::new(held_to(reader, size)?))
}

/// A raw frame reader held to `size`, or to its first frame's size.
fn held_to<R: std::io::Read>(
    reader: rig::camera::RawFrameReader<R>,
    size: Option<(u32, u32)>,
) -> anyhow::Result<rig::camera::RawFrameReader<R>> {
    match size {
        Some((w, h)) => reader
            .with_frame_size(w, h)
            .context("--width/--height for the raw frame stream"),
        None => Ok(reader.with_size_from_first_frame()),
    }
}

/// A V4L2 capture for a video device path; `None` for anything else.
#[cfg(feature = "v4l2")]
fn open_v4l2(
    path: &str,
    width: u32,
    height: u32,
) -> Option<anyhow::Result<Box<dyn rig::camera::FrameSource>>> {
    path.starts_with("/dev/video").then(|| {
        let fps = marblemaze::hil::RigConfig::default().control_hz.round() as u32;
        let cam = rig::camera::V4l2Camera::open(path, width, height, fps)
            .with_context(|| format!("opening camera {path}"))?;
        Ok(Box::new(cam) as Box<dyn rig::camera::FrameSource>)
    })
}

/// Without the `v4l2` feature every camera path is a raw frame stream; a video device says so.
#[cfg(not(feature = "v4l2"))]
fn open_v4l2(
    path: &str,
    _width: u32,
    _height: u32,
) -> Option<anyhow::Result<Box<dyn rig::camera::FrameSource>>> {
    path.starts_with("/dev/video").then(|| {
        Err(anyhow::anyhow!(
            "{path} is a video device: build with `--features v4l2` for V4L2 capture (or give a raw frame stream)"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::{file_name_part, held_to, one_line};

    /// Two raw frames of `width` × `height`, as a producer writes them.
    fn raw_stream(width: u32, height: u32) -> Vec<u8> {
        use rig::camera::{Frame, PixelFormat, RawFrameWriter};
        let mut w = RawFrameWriter::new(Vec::new());
        for seq in 0..2 {
            let frame = Frame {
                width,
                height,
                format: PixelFormat::Rgb8,
                timestamp: seq as f64 / 60.0,
                seq,
                data: vec![seq as u8; (width * height * 3) as usize],
            };
            w.write_frame(&frame).unwrap();
        }
        w.into_inner()
    }

    #[test]
    fn a_raw_stream_takes_its_first_frames_size_unless_the_flags_name_one() {
        use rig::camera::{Frame, FrameSource, RawFrameReader};
        let bytes = raw_stream(64, 36);
        let reader = |size| {
            held_to(
                RawFrameReader::new(std::io::Cursor::new(bytes.clone())),
                size,
            )
        };
        let mut frame = Frame::default();
        // No --width/--height: any size, held from the first frame on.
        let mut r = reader(None).unwrap();
        for _ in 0..2 {
            r.read_frame(&mut frame).unwrap();
            assert_eq!((frame.width, frame.height), (64, 36));
        }
        // Flags that match, and flags that do not: the first frame is refused by its size.
        let mut r = reader(Some((64, 36))).unwrap();
        r.read_frame(&mut frame).unwrap();
        let mut r = reader(Some((640, 360))).unwrap();
        let e = r.read_frame(&mut frame).unwrap_err().to_string();
        assert!(e.contains("64x36") && e.contains("640x360"), "{e}");
        // A size no reader takes is the flags' fault, named as such.
        let e = format!("{:#}", reader(Some((0, 360))).err().unwrap());
        assert!(e.contains("--width/--height"), "{e}");
    }

    #[test]
    fn an_error_chain_prints_each_cause_once() {
        #[derive(Debug, thiserror::Error)]
        #[error("rig log: {0}")]
        struct Outer(#[from] Inner);
        #[derive(Debug, thiserror::Error)]
        #[error("game.mcap: cannot create the recording: {0}")]
        struct Inner(#[from] std::io::Error);
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory");
        let e = anyhow::Error::new(Outer(Inner(io))).context("creating game.mcap");
        assert_eq!(
            one_line(&e),
            "creating game.mcap: rig log: game.mcap: cannot create the recording: no such directory"
        );
        // A cause that adds its own words is kept.
        let e = anyhow::anyhow!("the link died").context("the rig stopped");
        assert_eq!(one_line(&e), "the rig stopped: the link died");
    }

    #[test]
    fn maze_names_become_single_safe_file_name_parts() {
        for (name, part) in [
            ("A", "A"),
            ("board-B_v1.2", "board-B_v1.2"),
            ("../../x", ".._.._x"),
            ("/etc/passwd", "_etc_passwd"),
            ("a\\b c", "a_b_c"),
            ("labyrinthe été", "labyrinthe__t_"),
            ("", "_"),
            (".", "_"),
            ("..", "__"),
        ] {
            assert_eq!(file_name_part(name), part, "{name:?}");
        }
    }
}
