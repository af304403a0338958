//! The agent's rules on small controlled cases: no data point chosen twice in a row, the Corner
//! lock-out until the marble is 2 cm from that corner, the paper's rewards, Q values that change
//! only in practice games, a configuration refused by the field at fault, and the `experiment`
//! subcommand's output folder.

use marblemaze::agent::{Agent, AgentConfig, AgentGame, Condition, Rewards};
use marblemaze::experiment::{ExperimentSpec, observe_teacher};
use marblemaze::primitive::{EndReason, MarbleState, Performance, Primitive};
use mazesim::distance::{DEFAULT_CELL, DistanceTable};
use mazesim::geometry::{BoardAngles, Point2, Vec2};
use mazesim::maze::Maze;
use mazesim::sim::{SimConfig, Simulator};
use std::process::Command;

/// An LG agent that observed 3 teacher games on board A, and a simulator of board A.
fn lg_agent(seed: u64) -> (Agent, Simulator) {
    let a = Maze::builtin("A").unwrap();
    let mut spec = ExperimentSpec::fig8(a.clone());
    spec.teacher_games = 3;
    spec.seed = seed;
    let pool = observe_teacher(&spec).unwrap();
    let observed: Vec<Performance> = pool.games.concat();
    assert!(
        observed.len() > 20,
        "{} observed performances",
        observed.len()
    );
    let table = DistanceTable::new(&a, DEFAULT_CELL).unwrap();
    let agent =
        Agent::from_observation(AgentConfig::paper(Condition::LG), &a, &table, &observed).unwrap();
    // Recorded: the Corner rule is checked on every observed position, not only at decisions.
    let sim = Simulator::new(a.clone(), SimConfig::for_maze(&a), seed).unwrap();
    (agent, sim)
}

/// A few games, the later ones learning from practice, so the rules are seen under changing Q.
fn play_some(seed: u64) -> Vec<AgentGame> {
    let (mut agent, mut sim) = lg_agent(seed);
    (0..8u64)
        .map(|g| agent.play(&mut sim, 1000 + g, g >= 4).unwrap())
        .collect()
}

#[test]
fn no_point_twice_in_a_row_and_corner_lock_out() {
    let games = play_some(7);
    let mut pairs = 0;
    // Corners chosen under a lock-out, the rules relaxed because nothing else applied.
    let mut corner_follow_ups = 0;
    // Decisions taken while a Corner lock-out held: the rule had something to forbid; and of
    // those, the ones where it was in force (not relaxed for want of anything else).
    let mut locked_decisions = 0;
    let mut enforced = 0;
    for (g, game) in games.iter().enumerate() {
        let d = &game.decisions;
        assert!(d.len() > 10, "game {g}: only {} decisions", d.len());
        for i in 1..d.len() {
            // A failure re-places the marble and restarts the rules.
            if d[i - 1].performance.end_reason.is_failure() {
                continue;
            }
            pairs += 1;
            assert_ne!(
                d[i].chosen,
                d[i - 1].chosen,
                "game {g}: point {} chosen at decisions {} and {i}",
                d[i].chosen,
                i - 1
            );
        }
        // The Corner rule, decision by decision, from every observed position of the game: after
        // a Corner (not a failure), Corner points stay locked out until an observed position is
        // 2 cm from where it ended, mid-primitive included; a failure or a later Corner resets it.
        let seen = &game.result.trajectory;
        assert!(!seen.is_empty(), "game {g}: no trajectory recorded");
        let mut lock: Option<(Point2, f64)> = None;
        for (j, dj) in d.iter().enumerate() {
            if let Some((corner, since)) = lock {
                let away = seen
                    .iter()
                    .filter(|t| t.time > since && t.time <= dj.performance.start_time + 1e-9)
                    .any(|t| (t.observed_position - corner).norm() >= 0.02);
                if away {
                    lock = None;
                }
            }
            assert_eq!(
                dj.corner_locked,
                lock.is_some(),
                "game {g}: decision {j} at {:.3} s, lock {lock:?}",
                dj.performance.start_time
            );
            if dj.corner_locked {
                locked_decisions += 1;
                if !dj.relaxed {
                    enforced += 1;
                    assert_ne!(dj.primitive, Primitive::Corner, "game {g}: decision {j}");
                }
            }
            if dj.primitive == Primitive::Corner && dj.corner_locked {
                corner_follow_ups += 1;
            }
            lock = if dj.performance.end_reason.is_failure() {
                None
            } else if dj.primitive == Primitive::Corner {
                Some((dj.performance.end.position, dj.performance.end_time))
            } else {
                lock
            };
        }
    }
    assert!(
        pairs > 50,
        "only {pairs} consecutive decision pairs checked"
    );
    let corners: usize = games
        .iter()
        .flat_map(|g| &g.decisions)
        .filter(|d| d.primitive == Primitive::Corner)
        .count();
    assert!(corners > 0, "no Corner decision in {} games", games.len());
    assert!(
        enforced > 0,
        "no decision was taken under a Corner lock-out in force ({locked_decisions} locked)"
    );
    eprintln!(
        "{pairs} decision pairs, {corners} Corner decisions, {locked_decisions} decisions under \
         a lock-out, {corner_follow_ups} Corner under it (rules relaxed)"
    );
}

fn performance(progress_cm: f64, seconds: f64, end_reason: EndReason) -> Performance {
    let s = MarbleState {
        position: Point2::new(0.1, 0.1),
        velocity: Vec2::new(0.0, 0.0),
        angles: BoardAngles::LEVEL,
    };
    Performance {
        primitive: Primitive::Guide,
        subgoal: None,
        start_time: 2.0,
        end_time: 2.0 + seconds,
        start: s,
        end: s,
        end_reason,
        progress: progress_cm / 100.0,
    }
}

#[test]
fn rewards_are_the_papers() {
    let r = Rewards::default();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
    // +500 per cm of progress, −1000 per second.
    let p = performance(3.0, 0.5, EndReason::SubgoalReached);
    assert!(close(r.of(&p), 3.0 * 500.0 - 500.0), "{}", r.of(&p));
    let p = performance(0.0, 2.0, EndReason::Timeout);
    assert!(close(r.of(&p), -2000.0), "{}", r.of(&p));
    // Moving away from the goal costs as much as progress earns.
    let p = performance(-2.0, 1.0, EndReason::OutOfBounds);
    assert!(close(r.of(&p), -1000.0 - 1000.0), "{}", r.of(&p));
    // A hole: −50 000 whatever the progress and time.
    let p = performance(4.0, 0.3, EndReason::Hole);
    assert!(close(r.of(&p), -50_000.0), "{}", r.of(&p));
    // The goal adds +10 000 to the progress and time terms.
    let p = performance(1.5, 0.8, EndReason::Goal);
    assert!(close(r.of(&p), 750.0 - 800.0 + 10_000.0), "{}", r.of(&p));
    // A stall: the game's 10 s penalty is charged as time, −1000 × 10 s, on top of the rest.
    let p = performance(0.5, 0.2, EndReason::NoProgress);
    assert!(close(r.of(&p), 250.0 - 200.0 - 10_000.0), "{}", r.of(&p));

    // A failure met just after a performance, while the board was held, is paid as if the
    // performance had ended in it.
    let p = performance(0.5, 0.2, EndReason::SubgoalReached);
    let earned = r.of(&p);
    assert_eq!(r.ended(earned, EndReason::SubgoalReached), earned);
    assert_eq!(r.ended(earned, EndReason::Hole), -50_000.0);
    assert!(close(
        r.ended(earned, EndReason::NoProgress),
        earned - 10_000.0
    ));
}

#[test]
fn q_values_change_only_in_practice() {
    let (mut agent, mut sim) = lg_agent(11);
    assert_eq!(agent.policy().q_table().entry_count(), 0);
    for g in 0..2 {
        let game = agent.play(&mut sim, 200 + g, false).unwrap();
        assert!(!game.decisions.is_empty());
        assert_eq!(
            agent.policy().q_table().entry_count(),
            0,
            "observation-only game {g} stored Q values"
        );
    }
    let game = agent.play(&mut sim, 300, true).unwrap();
    let after_practice = agent.policy().q_table().clone();
    let n = after_practice.entry_count();
    // Equation 3 updates every point the decision's regression used: at most N per decision.
    let most = game.decisions.len() * agent.config().params.neighbours;
    assert!(
        n > 0 && n <= most,
        "{n} Q entries after a practice game of {} decisions (at most {most})",
        game.decisions.len()
    );
    // Observation-only games after practice leave the learnt values alone.
    agent.play(&mut sim, 301, false).unwrap();
    assert!(*agent.policy().q_table() == after_practice);
    // A second practice game keeps learning.
    agent.play(&mut sim, 302, true).unwrap();
    assert!(*agent.policy().q_table() != after_practice);
}

#[test]
fn experiment_command_writes_csv_summary_plot_and_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_marblemaze"))
        .args([
            "experiment",
            "fig8",
            "--trials",
            "1",
            "--games",
            "3",
            "--teacher-games",
            "3",
            "--conditions",
            "LG",
            "--threads",
            "1",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "exit {:?}\nstdout:\n{stdout}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("LG"), "summary not printed:\n{stdout}");

    let csv = std::fs::read_to_string(dir.path().join("fig8-games.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "condition,trial,game,practice,time_s,failures,avg_velocity_cm_s,reached_goal"
    );
    assert_eq!(lines.len(), 4, "{csv}");
    for (i, line) in lines[1..].iter().enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 8, "{line}");
        assert_eq!((f[0], f[1], f[2]), ("LG", "0", &*(i + 1).to_string()));
        let t: f64 = f[4].parse().unwrap();
        assert!(t > 0.0, "{line}");
    }

    let summary = std::fs::read_to_string(dir.path().join("fig8-summary.txt")).unwrap();
    assert!(
        summary.contains("LG") && summary.contains("1-3"),
        "{summary}"
    );

    let png = std::fs::read(dir.path().join("fig8.png")).unwrap();
    assert!(png.len() > 1000, "{} bytes of PNG", png.len());
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    // Games 1 and the last one (3) of trial 0 are recorded.
    for game in [1, 3] {
        let path = dir.path().join(format!("fig8-LG-trial0-game{game}.mcap"));
        let bytes = std::fs::read(&path).unwrap();
        assert!(
            bytes.len() > 1000,
            "{}: {} bytes",
            path.display(),
            bytes.len()
        );
        assert_eq!(&bytes[..8], b"\x89MCAP0\r\n", "{}", path.display());
    }
}

#[test]
fn a_configuration_the_agent_cannot_use_is_refused_by_name() {
    use marblemaze::agent::AgentError;
    let a = Maze::builtin("A").unwrap();
    let table = DistanceTable::new(&a, DEFAULT_CELL).unwrap();
    let observed = [performance(3.0, 1.0, EndReason::SubgoalReached)];
    let mut nan_release = AgentConfig::paper(Condition::LG);
    nan_release.corner_release = f64::NAN;
    let mut negative_release = AgentConfig::paper(Condition::GG);
    negative_release.corner_release = -0.01;
    let mut nan_goal = AgentConfig::paper(Condition::LL);
    nan_goal.rewards.goal = f64::NAN;
    let mut infinite_cell = AgentConfig::paper(Condition::LG);
    infinite_cell.q_grid.position_cm = f64::INFINITY;
    // 2·10¹¹ cells a side on a 2 m board: no u64 key holds the grid.
    let mut tiny_cell = AgentConfig::paper(Condition::GG);
    tiny_cell.q_grid.position_cm = 1e-9;
    let mut nan_bins = AgentConfig::paper(Condition::LL);
    nan_bins.q_grid.velocity_cm_s = f64::NAN;
    // 200 000 bins a side: the global grid still fits a key, the local one (four feature
    // codes take 32 of its bits) does not.
    let mut fine_bins = AgentConfig::paper(Condition::GG);
    fine_bins.q_grid.velocity_cm_s = 0.001;
    fine_bins.q_grid.velocity_limit_cm_s = 100.0;
    for (config, field) in [
        (nan_release, "corner_release"),
        (negative_release, "corner_release"),
        (nan_goal, "rewards.goal"),
        (infinite_cell, "q_grid.position_cm"),
        (tiny_cell, "q_grid.position_cm"),
        (nan_bins, "q_grid.velocity_cm_s"),
        (fine_bins, "q_grid.velocity_cm_s"),
    ] {
        let err = Agent::from_observation(config, &a, &table, &observed).unwrap_err();
        assert!(
            matches!(&err, AgentError::Config { field: f, .. } if f == field),
            "{err}"
        );
        assert!(err.to_string().contains(field), "{err}");
    }
    assert!(AgentConfig::paper(Condition::LG).validate().is_ok());
}
