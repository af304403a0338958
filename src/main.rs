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
