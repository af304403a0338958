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
    /// Play one simulated game with the built-in path-following controller and print the result.
    Play(PlayArgs),
    /// Play simulated teacher games (the scripted player the robot watches) and record each to
    /// MCAP, with a JSON summary of every game and the teacher's own primitive labels.
    Teach(TeachArgs),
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
        Command::Play(args) => play(args),
        Command::Teach(args) => teach(args),
    };
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// `marblemaze play`: one game with the path follower.
fn play(args: PlayArgs) -> anyhow::Result<()> {
    let maze =
        Maze::resolve(&args.maze).with_context(|| format!("loading maze `{}`", args.maze))?;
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

/// Writes a game to MCAP as it is played.
struct McapObserver {
    recorder: marblemaze::record::Recorder<std::io::BufWriter<std::fs::File>>,
}

impl marblemaze::env::GameObserver for McapObserver {
    fn step(
        &mut self,
        observation: &mazesim::sim::Observation,
        truth: Option<&mazesim::sim::TrueState>,
        events: &[mazesim::game::GameEvent],
    ) -> Result<(), marblemaze::env::EnvError> {
        let fail =
            |e: marblemaze::record::RecordError| marblemaze::env::EnvError::Observer(Box::new(e));
        if let Some(truth) = truth {
            self.recorder.step(observation, truth).map_err(fail)?;
        }
        for e in events {
            self.recorder.event(observation.time, e).map_err(fail)?;
        }
        Ok(())
    }

    fn performed(
        &mut self,
        performance: &marblemaze::primitive::Performance,
    ) -> Result<(), marblemaze::env::EnvError> {
        self.recorder
            .performed(performance)
            .map_err(|e| marblemaze::env::EnvError::Observer(Box::new(e)))
    }
}

/// `marblemaze teach`: recorded teacher games.
fn teach(args: TeachArgs) -> anyhow::Result<()> {
    use marblemaze::primitive::Primitive;
    use marblemaze::record::{GameInfo, Recorder};
    use marblemaze::teacher::{Teacher, TeacherParams, game_seed};
    let maze =
        Maze::resolve(&args.maze).with_context(|| format!("loading maze `{}`", args.maze))?;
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
        let file = args
            .out
            .join(format!("teacher-{}-{:03}.mcap", maze.name, i + 1));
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
            observer: McapObserver { recorder },
        };
        let game = Teacher::new(&maze, params, seed)
            .play(&mut watched, seed)
            .with_context(|| format!("teacher game {} (seed {seed})", i + 1))?;
        watched
            .observer
            .recorder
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
    std::fs::write(&json, text).with_context(|| format!("writing {}", json.display()))?;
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
