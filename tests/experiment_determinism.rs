//! One seed, one table: the experiment's rows do not depend on the thread count, another seed
//! gives other rows, and inconsistent specifications are refused before anything is played.

use marblemaze::agent::Condition;
use marblemaze::experiment::{
    ExperimentError, ExperimentSpec, MAX_GAMES, MAX_TEACHER_GAMES, MAX_THREADS, MAX_TOTAL_GAMES,
    MAX_TRIALS, derive_seed, run, to_csv,
};
use mazesim::maze::Maze;

fn small(seed: u64, threads: usize) -> ExperimentSpec {
    let mut spec = ExperimentSpec::fig8(Maze::builtin("A").unwrap());
    spec.conditions = vec![Condition::LG, Condition::GG];
    spec.trials = 2;
    spec.games = 3;
    spec.practice_from = 2;
    spec.teacher_games = 4;
    spec.threads = threads;
    spec.seed = seed;
    spec
}

#[test]
fn same_seed_same_rows_whatever_the_thread_count_and_other_seeds_differ() {
    let (pool1, one) = run(&small(5, 1), &|| {}).unwrap();
    let (pool2, two) = run(&small(5, 2), &|| {}).unwrap();
    assert_eq!(one.len(), 2 * 2 * 3);
    // Rows in (condition, trial, game) order, bit-identical.
    assert_eq!(one, two);
    assert_eq!(to_csv(&one), to_csv(&two));
    assert_eq!(pool1.results, pool2.results);
    let order: Vec<(Condition, usize, usize)> =
        one.iter().map(|r| (r.condition, r.trial, r.game)).collect();
    let mut expected = Vec::new();
    for c in [Condition::LG, Condition::GG] {
        for t in 0..2 {
            for g in 1..=3 {
                expected.push((c, t, g));
            }
        }
    }
    assert_eq!(order, expected);
    assert!(one.iter().all(|r| r.practice == (r.game >= 2)));

    let (pool3, other) = run(&small(6, 2), &|| {}).unwrap();
    assert_ne!(
        pool1.results, pool3.results,
        "teacher pool ignores the seed"
    );
    let times = |rows: &[marblemaze::experiment::GameRow]| -> Vec<u64> {
        rows.iter().map(|r| r.time_s.to_bits()).collect()
    };
    assert_ne!(times(&one), times(&other), "game times ignore the seed");
}

#[test]
fn derived_seeds_differ_per_part_and_order() {
    let a = derive_seed(&[1, 0, 1]);
    assert_eq!(a, derive_seed(&[1, 0, 1]));
    assert_ne!(a, derive_seed(&[1, 0, 2]));
    assert_ne!(a, derive_seed(&[1, 1, 0]));
    assert_ne!(a, derive_seed(&[2, 0, 1]));
    assert_ne!(derive_seed(&[1, 2]), derive_seed(&[2, 1]));
}

fn spec_error(spec: &ExperimentSpec) -> String {
    match spec.validate() {
        Err(ExperimentError::Spec(m)) => m,
        other => panic!("expected a spec error, got {other:?}"),
    }
}

#[test]
fn inconsistent_specifications_are_refused() {
    let a = Maze::builtin("A").unwrap();
    let b = Maze::builtin("B").unwrap();
    assert!(ExperimentSpec::fig8(a.clone()).validate().is_ok());
    assert!(
        ExperimentSpec::fig9(a.clone(), b.clone())
            .validate()
            .is_ok()
    );
    assert!(
        ExperimentSpec::fig5(a.clone(), b.clone())
            .validate()
            .is_ok()
    );

    // GG's points are in board A's coordinates: it cannot play board B.
    let mut gg_on_b = ExperimentSpec::fig9(a.clone(), b);
    gg_on_b.conditions = vec![Condition::LG, Condition::GG];
    assert!(spec_error(&gg_on_b).contains("GG"));

    let mut too_many = ExperimentSpec::fig8(a.clone());
    too_many.teacher_games = 2;
    too_many.drawn_games = 3;
    let m = spec_error(&too_many);
    assert!(
        m.contains("drawn_games (3)") && m.contains("teacher_games (2)"),
        "{m}"
    );

    let mut none_drawn = ExperimentSpec::fig8(a.clone());
    none_drawn.drawn_games = 0;
    spec_error(&none_drawn);

    let mut no_games = ExperimentSpec::fig8(a.clone());
    no_games.games = 0;
    assert!(spec_error(&no_games).contains("games (0)"));

    let mut no_trials = ExperimentSpec::fig8(a.clone());
    no_trials.trials = 0;
    assert!(spec_error(&no_trials).contains("trials (0)"));

    let mut nan_reward = ExperimentSpec::fig8(a.clone());
    nan_reward.rewards.no_progress = f64::NAN;
    assert!(spec_error(&nan_reward).contains("no_progress"));

    let mut no_cell = ExperimentSpec::fig8(a.clone());
    no_cell.q_grid.position_cm = 0.0;
    assert!(spec_error(&no_cell).contains("q_grid.position_cm"));
    let mut infinite_cell = ExperimentSpec::fig8(a.clone());
    infinite_cell.q_grid.position_cm = f64::INFINITY;
    assert!(spec_error(&infinite_cell).contains("q_grid.position_cm"));

    let mut no_condition = ExperimentSpec::fig8(a.clone());
    no_condition.conditions.clear();
    spec_error(&no_condition);

    let mut zero_based = ExperimentSpec::fig8(a.clone());
    zero_based.practice_from = 0;
    spec_error(&zero_based);
    let mut never = ExperimentSpec::fig8(a);
    never.practice_from = usize::MAX;
    assert!(spec_error(&never).contains("practice_from"));

    // `run` refuses before playing anything: no teacher games, no trials.
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let r = run(&no_games, &|| {
        calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    });
    assert!(matches!(r, Err(ExperimentError::Spec(_))));
    assert_eq!(calls.into_inner(), 0);
}

#[test]
fn oversized_specifications_are_refused_without_overflow() {
    let a = Maze::builtin("A").unwrap();
    let mut at_the_limits = ExperimentSpec::fig8(a.clone());
    at_the_limits.conditions = vec![Condition::LG];
    at_the_limits.trials = MAX_TRIALS;
    at_the_limits.games = MAX_TOTAL_GAMES / MAX_TRIALS;
    at_the_limits.teacher_games = MAX_TEACHER_GAMES;
    assert!(at_the_limits.validate().is_ok());

    // conditions × trials overflowed, and Vec::with_capacity(games) panicked.
    for (trials, games) in [
        (usize::MAX, 1),
        (1, usize::MAX),
        (MAX_TRIALS + 1, 1),
        (1, MAX_GAMES + 1),
    ] {
        let mut huge = ExperimentSpec::fig8(a.clone());
        huge.trials = trials;
        huge.games = games;
        let m = spec_error(&huge);
        assert!(m.contains(&format!("at most {MAX_TRIALS}")), "{m}");
        assert!(run(&huge, &|| {}).is_err());
    }
    let mut too_many_games = ExperimentSpec::fig8(a.clone());
    too_many_games.trials = MAX_TRIALS;
    too_many_games.games = MAX_GAMES;
    assert!(spec_error(&too_many_games).contains(&MAX_TOTAL_GAMES.to_string()));
    let mut huge_pool = ExperimentSpec::fig8(a.clone());
    huge_pool.teacher_games = usize::MAX;
    assert!(spec_error(&huge_pool).contains("teacher_games"));
    // Each worker is an OS thread: a million of them is a mistake, not a schedule.
    let mut threads = ExperimentSpec::fig8(a);
    threads.threads = MAX_THREADS;
    assert!(threads.validate().is_ok());
    threads.threads = 1_000_000;
    assert!(spec_error(&threads).contains(&format!("at most {MAX_THREADS}")));

    let out = tempfile::tempdir().unwrap();
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_marblemaze"))
        .args([
            "experiment",
            "fig8",
            "--trials",
            &usize::MAX.to_string(),
            "--out",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(!cli.status.success());
    let err = String::from_utf8_lossy(&cli.stderr);
    assert!(
        err.contains("invalid experiment") && !err.contains("panicked"),
        "{err}"
    );
}
