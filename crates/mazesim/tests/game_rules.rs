//! The game's rules on board A: a forced hole and a forced 10 s stall each add 10 s and re-place
//! the marble at rest further along the path; the goal ends the game; the clock is capped.

use mazesim::game::GameEvent;
use mazesim::maze::Maze;
use mazesim::sim::{SimConfig, Simulator};
use mazesim::{BoardAngles, Vec2};

fn board_a() -> Simulator {
    let maze = Maze::builtin("A").unwrap();
    let config = SimConfig::for_maze(&maze);
    Simulator::new(maze, config, 3).unwrap()
}

#[test]
fn a_forced_hole_adds_ten_seconds_and_replaces_the_marble_ahead() {
    let mut s = board_a();
    let hole = s.maze().holes[0];
    // Roll the marble onto the hole from 2 cm away on a level board.
    let from = hole.center - Vec2::new(0.02, 0.0);
    s.place_marble(from, Vec2::new(0.2, 0.0)).unwrap();
    let mut events = vec![];
    for _ in 0..30 {
        events.extend(s.step(BoardAngles::LEVEL).events);
    }
    let Some(&GameEvent::FellInHole {
        hole: index,
        at,
        replaced_at,
    }) = events
        .iter()
        .find(|e| matches!(e, GameEvent::FellInHole { .. }))
    else {
        panic!("no hole event: {events:?}");
    };
    assert_eq!(index, 0);
    assert!((at - hole.center).norm() < hole.radius);
    assert_eq!(s.failures(), 1);
    assert!(
        (s.clock() - (s.time() + 10.0)).abs() < 1e-9,
        "clock {} time {}",
        s.clock(),
        s.time()
    );
    // Re-placed ahead of the hole along the path, clear of every hole, and at rest.
    let table = s.distance_table();
    let ahead = table.distance(at) - table.distance(replaced_at);
    assert!(ahead > 0.02, "re-placed only {ahead} m ahead");
    for h in &s.maze().holes {
        assert!((replaced_at - h.center).norm() >= h.radius + s.maze().marble_radius - 1e-9);
    }
    let st = s.true_state();
    assert!(
        (st.position - replaced_at).norm() < 0.003,
        "{:?} vs {replaced_at:?}",
        st.position
    );
    assert!(!s.is_done());
}

#[test]
fn a_ten_second_stall_adds_ten_seconds_and_replaces_the_marble_ahead() {
    let mut s = board_a();
    let start = s.maze().start;
    let d0 = s.distance_table().distance(start);
    let mut stall = None;
    let mut steps = 0;
    while stall.is_none() {
        for e in s.step(BoardAngles::LEVEL).events {
            if let GameEvent::NoProgress { at, replaced_at } = e {
                stall = Some((at, replaced_at, s.time()));
            }
        }
        steps += 1;
        assert!(steps < 60 * 11, "no stall after {} s", s.time());
    }
    let (at, replaced_at, when) = stall.unwrap();
    assert!(
        (when - 10.0).abs() < 1.0 / 60.0 + 1e-9,
        "stall declared at {when} s"
    );
    assert_eq!(at, start);
    assert_eq!(s.failures(), 1);
    assert!((s.clock() - (s.time() + 10.0)).abs() < 1e-9);
    let d1 = s.distance_table().distance(replaced_at);
    let ahead = d0 - d1;
    let expected = s.config().rules.replace_ahead;
    assert!(
        (ahead - expected).abs() < 0.006,
        "re-placed {ahead} m ahead, expected {expected}"
    );
    let st = s.true_state();
    assert_eq!(st.position, replaced_at);
    assert_eq!(st.velocity, Vec2::zeros());
    // A second stall 10 s later: 2 failures, 20 s of penalties.
    for _ in 0..(60 * 10 + 1) {
        s.step(BoardAngles::LEVEL);
    }
    assert_eq!(s.failures(), 2);
    assert!((s.clock() - (s.time() + 20.0)).abs() < 1e-9);
}

#[test]
fn progress_restarts_the_stall_timer() {
    // Creep toward the goal: any step of at least 1 mm toward the goal every few seconds is
    // progress, so no stall in 25 s.
    let mut s = board_a();
    let mut p = s.maze().start;
    for k in 0..25 * 60 {
        if k % (5 * 60) == 0 {
            p = s.distance_table().point_ahead(p, 0.002);
            s.place_marble(p, Vec2::zeros()).unwrap();
        }
        let ev = s.step(BoardAngles::LEVEL).events;
        assert!(ev.is_empty(), "{ev:?} at {} s", s.time());
    }
    assert_eq!(s.failures(), 0);
}

#[test]
fn the_goal_ends_the_game_and_the_clock_is_capped() {
    let mut s = board_a();
    let goal = s.maze().goal;
    s.place_marble(
        goal.center + Vec2::new(0.0, goal.radius + 0.003),
        Vec2::new(0.0, -0.1),
    )
    .unwrap();
    let mut events = vec![];
    for _ in 0..30 {
        events.extend(s.step(BoardAngles::LEVEL).events);
    }
    assert_eq!(events, vec![GameEvent::ReachedGoal]);
    assert!(s.is_done());
    let r = s.result();
    assert!(r.reached_goal);
    assert_eq!(r.failures, 0);
    assert!(r.time_s < 0.1, "{}", r.time_s);
    let t = s.time();
    assert!(s.step(BoardAngles::LEVEL).events.is_empty());
    assert_eq!(s.time(), t);

    // A short cap: the stall's penalty at 10 s takes the clock past it, so the game ends there
    // with TimeLimit, the goal not reached.
    let maze = Maze::builtin("A").unwrap();
    let mut config = SimConfig::for_maze(&maze);
    config.rules.max_game_time = 15.0;
    let mut s = Simulator::new(maze, config, 1).unwrap();
    let mut last = vec![];
    while !s.is_done() {
        last = s.step(BoardAngles::LEVEL).events;
        assert!(s.time() < 20.0);
    }
    assert_eq!(last.last(), Some(&GameEvent::TimeLimit));
    let r = s.result();
    assert!(!r.reached_goal);
    assert_eq!(r.failures, 1);
    assert!((s.time() - 10.0).abs() < 0.01, "{}", s.time());
    assert!((r.time_s - (s.time() + 10.0)).abs() < 1e-9, "{}", r.time_s);

    // Without failures the cap ends the game at the cap itself.
    let maze = Maze::builtin("A").unwrap();
    let mut config = SimConfig::for_maze(&maze);
    config.rules.max_game_time = 5.0;
    let mut s = Simulator::new(maze, config, 1).unwrap();
    while !s.is_done() {
        s.step(BoardAngles::LEVEL);
    }
    let r = s.result();
    assert_eq!(r.failures, 0);
    assert!((r.time_s - 5.0).abs() < 1e-6, "{}", r.time_s);
}

/// Rates and times with no upper (or lower) bound would make one step, or one game, run for an
/// unbounded time: each is refused with the field named.
#[test]
fn configurations_that_would_run_without_bound_are_refused() {
    use mazesim::sim::{MAX_GAME_TIME, MAX_PHYSICS_HZ, SimConfig};
    type Change = fn(&mut SimConfig);
    let cases: [(&str, Change); 9] = [
        ("physics_hz", |c| c.physics_hz = MAX_PHYSICS_HZ * 60.0),
        // A marble this dense went through the walls; this light, too.
        ("marble.density", |c| c.marble.density = 1e30),
        ("marble.density", |c| c.marble.density = 1e-40),
        // Noise of this size made the observations NaN.
        ("sensor.position_noise", |c| c.sensor.position_noise = 1e308),
        ("sensor.position_noise", |c| c.sensor.position_noise = 0.3),
        ("control_hz", |c| {
            c.control_hz = 1e-300;
            c.physics_hz = 1e-300;
        }),
        ("rules.max_game_time", |c| c.rules.max_game_time = 1e300),
        ("rules.max_game_time", |c| {
            c.rules.max_game_time = MAX_GAME_TIME * 2.0
        }),
        ("rules.stall_time", |c| c.rules.stall_time = 1e-9),
    ];
    for (field, change) in cases {
        let mut config = SimConfig::default();
        change(&mut config);
        match config.validate() {
            Err(mazesim::error::SimError::Config { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected a configuration error, got {other:?}"),
        }
    }
    let mut config = SimConfig {
        physics_hz: MAX_PHYSICS_HZ,
        control_hz: 1000.0,
        ..SimConfig::default()
    };
    config.rules.max_game_time = MAX_GAME_TIME;
    config.rules.stall_time = 1.0 / 1000.0;
    assert!(config.validate().is_ok());
}

fn sim_on(name: &str) -> Simulator {
    let maze = Maze::builtin(name).unwrap();
    let config = SimConfig::for_maze(&maze);
    Simulator::new(maze, config, 3).unwrap()
}

/// Play level until `event` matches, at most `ticks` control periods.
fn level_until(s: &mut Simulator, ticks: usize, event: fn(&GameEvent) -> bool) -> Vec<GameEvent> {
    let mut events = vec![];
    for _ in 0..ticks {
        events.extend(s.step(BoardAngles::LEVEL).events);
        if events.iter().any(event) {
            break;
        }
    }
    events
}

/// The re-placement is "a little further ahead", never into the goal: a failure must not win
/// the game. On the tutorial board the last hole's rim is 4 cm of path from the goal.
#[test]
fn a_hole_just_before_the_goal_does_not_replace_the_marble_into_it() {
    let mut s = sim_on("tutorial");
    let goal = s.maze().goal;
    s.place_marble(mazesim::Point2::new(0.075, 0.028), Vec2::new(0.0, -0.1))
        .unwrap();
    let events = level_until(&mut s, 60, |e| matches!(e, GameEvent::FellInHole { .. }));
    let Some(&GameEvent::FellInHole { replaced_at, .. }) = events.last() else {
        panic!("no hole: {events:?}");
    };
    assert!(
        (replaced_at - goal.center).norm() > goal.radius,
        "re-placed into the goal at {replaced_at:?}"
    );
    assert!(
        !events.iter().any(|e| matches!(e, GameEvent::ReachedGoal)),
        "{events:?}"
    );
    assert!(!s.is_done());
    assert_eq!(s.failures(), 1);
}

/// A stall at board A's last turn, a few centimetres of path from the goal, is a failure and
/// the game goes on.
#[test]
fn a_stall_beside_the_goal_does_not_win_the_game() {
    let mut s = board_a();
    s.place_marble(mazesim::Point2::new(0.253, 0.062), Vec2::zeros())
        .unwrap();
    let events = level_until(&mut s, 60 * 11, |e| {
        matches!(e, GameEvent::NoProgress { .. })
    });
    let Some(&GameEvent::NoProgress { replaced_at, .. }) = events.last() else {
        panic!("no stall: {events:?}");
    };
    let goal = s.maze().goal;
    assert!(
        (replaced_at - goal.center).norm() > goal.radius,
        "{replaced_at:?}"
    );
    for _ in 0..30 {
        s.step(BoardAngles::LEVEL);
    }
    assert_eq!(s.failures(), 1);
    assert!(!s.result().reached_goal);
    assert!(!s.is_done());
}

/// After a hole the marble is moved forward from where it was: on board A hole 5's centre
/// takes its table value from another stretch of the path, 8 cm further on than the rim the
/// marble rolls in from.
#[test]
fn a_hole_moves_the_marble_forward_from_where_it_fell() {
    let mut s = board_a();
    let from = mazesim::Point2::new(0.120, 0.128);
    let before = s.distance_table().distance(from);
    s.place_marble(from, Vec2::new(0.0, 0.1)).unwrap();
    let events = level_until(&mut s, 60, |e| matches!(e, GameEvent::FellInHole { .. }));
    let Some(&GameEvent::FellInHole { replaced_at, .. }) = events.last() else {
        panic!("no hole: {events:?}");
    };
    let after = s.distance_table().distance(replaced_at);
    assert!(
        after < before,
        "re-placed at {after} m to go, from {before} m"
    );
}
