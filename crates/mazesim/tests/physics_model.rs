//! The physics model asserted with numbers: gravity with the rolling factor 5/7, walls that hold at
//! the highest speed the board can give, rolling along a wall into a corner, the static threshold,
//! the hole rule and the servo's documented rise time.

use mazesim::game::GameEvent;
use mazesim::maze::{Goal, Hole, Maze, Wall};
use mazesim::physics::{BoardPhysics, MarbleParams, in_plane_gravity};
use mazesim::servo::{Servo, ServoParams};
use mazesim::sim::{SimConfig, Simulator};
use mazesim::units::{G, deg_to_rad};
use mazesim::{BoardAngles, Point2, Vec2};

const W: f64 = 0.276;
const H: f64 = 0.231;
const R: f64 = 0.006;

/// A BRIO-size board with the given walls and holes; start lower-left, path along the top edge.
fn board(walls: Vec<Wall>, holes: Vec<Hole>) -> Maze {
    let maze = Maze {
        name: "test board".into(),
        width: W,
        height: H,
        walls,
        holes,
        start: Point2::new(0.02, 0.21),
        goal: Goal {
            center: Point2::new(0.25, 0.21),
            radius: 0.01,
        },
        path: vec![Point2::new(0.02, 0.21), Point2::new(0.25, 0.21)],
        marble_radius: R,
    };
    maze.validate().unwrap();
    maze
}

fn sim(maze: Maze) -> Simulator {
    let config = SimConfig::for_maze(&maze);
    Simulator::new(maze, config, 7).unwrap()
}

/// Hold the board at `angles` (servos at rest there) for `steps` control periods.
fn hold(s: &mut Simulator, angles: BoardAngles, steps: usize) {
    s.set_board_angles(angles);
    for _ in 0..steps {
        s.step(angles);
    }
}

#[test]
fn free_marble_accelerates_at_five_sevenths_g_sin_theta() {
    let ten = deg_to_rad(10.0);
    for angles in [
        BoardAngles::new(ten, 0.0),
        BoardAngles::new(0.0, -ten),
        BoardAngles::new(-ten, ten),
    ] {
        let mut s = sim(board(vec![], vec![]));
        s.place_marble(Point2::new(W / 2.0, H / 2.0), Vec2::zeros())
            .unwrap();
        // 0.2 s: the marble travels under 3 cm, far from any wall.
        hold(&mut s, angles, 12);
        let t = s.time();
        let v = s.true_state().velocity;
        for (axis, theta, measured) in [("x", angles.x, v.x / t), ("y", angles.y, v.y / t)] {
            let expected = 5.0 / 7.0 * G * theta.sin();
            if expected == 0.0 {
                assert!(measured.abs() < 1e-6, "{angles:?} axis {axis}: {measured}");
                continue;
            }
            let err = (measured - expected).abs() / expected.abs();
            assert!(
                err < 0.03,
                "{angles:?} axis {axis}: {measured} vs {expected} ({:.2} %)",
                err * 100.0
            );
        }
    }
}

#[test]
fn shallow_slope_without_rolling_resistance_is_also_five_sevenths() {
    let maze = board(vec![], vec![]);
    let mut config = SimConfig::for_maze(&maze);
    config.marble.rolling_resistance = 0.0;
    let mut s = Simulator::new(maze, config, 1).unwrap();
    s.place_marble(Point2::new(W / 2.0, H / 2.0), Vec2::zeros())
        .unwrap();
    let theta = deg_to_rad(2.0);
    hold(&mut s, BoardAngles::new(theta, 0.0), 30);
    let a = s.true_state().velocity.x / s.time();
    let expected = 5.0 / 7.0 * G * theta.sin();
    assert!((a - expected).abs() / expected < 0.03, "{a} vs {expected}");
    // And the model's own formula agrees with the physics.
    assert!((in_plane_gravity(BoardAngles::new(theta, 0.0)).x - expected).abs() < 1e-12);
}

#[test]
fn fastest_marble_does_not_pass_a_wall() {
    // The fastest the board can make the marble: from rest, corner to corner across an empty board
    // tilted fully on both axes, v = sqrt(2·a·d). Use 1.5 times that.
    let ten = deg_to_rad(10.0);
    let a = in_plane_gravity(BoardAngles::new(ten, ten)).norm();
    let v_max = 1.5 * (2.0 * a * (W * W + H * H).sqrt()).sqrt();
    assert!(v_max > 1.5, "{v_max}");
    // A 5 mm wall across the whole board at x = 0.15 (no way round), the board tilted toward it.
    // Checked at every physics tick.
    let wall = Wall {
        a: Point2::new(0.15, 0.0),
        b: Point2::new(0.15, H),
        thickness: 0.005,
    };
    let mut maze = board(vec![], vec![]);
    maze.walls.push(wall);
    let config = SimConfig::for_maze(&maze);
    // Touching the wall, the centre is at its near face minus a radius. At 1.5 times the top speed
    // (8 mm per tick) the contact may overlap by up to 2.5 mm for a tick before it pushes back;
    // passing through would need the centre beyond the far face plus a radius (16.5 mm further).
    let touching = 0.15 - 0.0025 - R;
    for (i, dir) in [
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 0.4).normalize(),
        Vec2::new(1.0, -0.7).normalize(),
    ]
    .into_iter()
    .enumerate()
    {
        let mut physics = BoardPhysics::new(
            &maze,
            config.marble,
            1.0 / config.physics_hz,
            Point2::new(0.06, 0.1),
        )
        .expect("a valid tick and start");
        physics
            .place(Point2::new(0.06, 0.1), dir * v_max)
            .expect("finite values");
        let mut max_x: f64 = 0.0;
        for _ in 0..480 {
            physics.step(BoardAngles::new(ten, 0.0));
            max_x = max_x.max(physics.position().x);
        }
        assert!(
            max_x < touching + 0.0025,
            "case {i}: marble reached x = {max_x}"
        );
        let p = physics.position();
        assert!(
            p.x > touching - 0.0005,
            "case {i}: marble ended at {p:?}, not against the wall"
        );
    }
    // The border holds too.
    let mut s = sim(board(vec![], vec![]));
    s.place_marble(
        Point2::new(0.1, 0.1),
        Vec2::new(-1.0, -1.0).normalize() * v_max,
    )
    .unwrap();
    for _ in 0..120 {
        s.step(BoardAngles::new(-ten, -ten));
        let p = s.true_state().position;
        assert!(p.x > R - 0.0005 && p.y > R - 0.0005, "{p:?}");
    }
}

#[test]
fn marble_rolls_along_a_wall_and_rests_in_the_corner() {
    // Tilted mostly toward +x, a little toward −y: the marble falls onto the bottom edge, rolls along
    // it and stops in the lower-right corner.
    let mut s = sim(board(vec![], vec![]));
    s.place_marble(Point2::new(0.05, 0.03), Vec2::zeros())
        .unwrap();
    let angles = BoardAngles::new(deg_to_rad(3.0), deg_to_rad(-1.0));
    hold(&mut s, angles, 60 * 4);
    let st = s.true_state();
    let corner = Point2::new(W - R, R);
    assert!((st.position - corner).norm() < 0.0007, "{:?}", st.position);
    assert!(st.velocity.norm() < 0.002, "{:?}", st.velocity);
    assert!(s.touching_wall());
    // Levelled and moved away (as a re-placement does): the marble rests in open space, and no
    // rapier step follows on a level board, so the corner's contact must not linger.
    hold(&mut s, BoardAngles::LEVEL, 5);
    s.place_marble(Point2::new(W / 2.0, H / 2.0), Vec2::zeros())
        .unwrap();
    s.step(BoardAngles::LEVEL);
    assert!(!s.touching_wall());
    // And put back against the corner, it touches again.
    s.place_marble(corner, Vec2::zeros()).unwrap();
    s.step(BoardAngles::LEVEL);
    assert!(s.touching_wall());
}

#[test]
fn marble_rests_on_a_nearly_level_board_and_rolls_on_a_tilted_one() {
    let p0 = Point2::new(W / 2.0, H / 2.0);
    let tiny = deg_to_rad(0.2);
    let mut s = sim(board(vec![], vec![]));
    s.place_marble(p0, Vec2::zeros()).unwrap();
    hold(&mut s, BoardAngles::new(tiny, tiny * 0.5), 120);
    assert_eq!(s.true_state().position, p0);
    let mut s = sim(board(vec![], vec![]));
    s.place_marble(p0, Vec2::zeros()).unwrap();
    hold(&mut s, BoardAngles::new(deg_to_rad(0.5), 0.0), 60);
    assert!(s.true_state().position.x > p0.x + 0.005);
    // Rolling resistance stops a marble on a level board: 5 cm/s, decelerating at 0.02 m/s²,
    // rolls v²/2a = 6.25 cm.
    let mut s = sim(board(vec![], vec![]));
    s.place_marble(Point2::new(0.05, 0.1), Vec2::new(0.05, 0.0))
        .unwrap();
    hold(&mut s, BoardAngles::LEVEL, 240);
    let st = s.true_state();
    assert_eq!(st.velocity, Vec2::zeros());
    let rolled = st.position.x - 0.05;
    let expected = 0.05f64.powi(2) / (2.0 * MarbleParams::default().rolling_resistance);
    assert!((rolled - expected).abs() < 0.002, "{rolled} vs {expected}");
}

#[test]
fn marble_over_a_hole_falls_and_one_beyond_the_rim_does_not() {
    let hole = Hole {
        center: Point2::new(0.12, 0.1),
        radius: 0.0075,
    };
    // Rolling straight at the hole, and rolling past with the centre 0.5 mm inside the rim.
    for offset in [0.0, hole.radius - 0.0005] {
        let mut s = sim(board(vec![], vec![hole]));
        s.place_marble(Point2::new(0.05, 0.1 + offset), Vec2::new(0.3, 0.0))
            .unwrap();
        let mut fell = None;
        for _ in 0..60 {
            for e in s.step(BoardAngles::LEVEL).events {
                if let GameEvent::FellInHole {
                    hole,
                    at,
                    replaced_at,
                } = e
                {
                    fell = Some((hole, at, replaced_at));
                }
            }
        }
        let (h, at, _) = fell.unwrap_or_else(|| panic!("offset {offset}: the marble did not fall"));
        assert_eq!(h, 0);
        assert!((at - hole.center).norm() < hole.radius, "{at:?}");
        assert_eq!(s.failures(), 1);
    }
    // Past the hole with the centre 0.5 mm beyond the rim, and fast (1 m/s).
    for (offset, speed) in [(hole.radius + 0.0005, 0.3), (-(hole.radius + 0.0005), 1.0)] {
        let mut s = sim(board(vec![], vec![hole]));
        s.place_marble(Point2::new(0.05, 0.1 + offset), Vec2::new(speed, 0.0))
            .unwrap();
        for _ in 0..30 {
            let ev = s.step(BoardAngles::LEVEL).events;
            assert!(ev.is_empty(), "offset {offset}: {ev:?}");
        }
        assert!(s.true_state().position.x > hole.center.x + 0.02);
        assert_eq!(s.failures(), 0);
    }
}

#[test]
fn servo_reaches_ninety_percent_of_a_step_in_its_documented_time() {
    let params = ServoParams::default();
    let step = deg_to_rad(10.0);
    // The documented figure (module docs): about 0.132 s for 10° with the defaults.
    let documented = params.rise_time_90(step);
    assert!((documented - 0.132).abs() < 0.001, "{documented}");
    for dt in [1.0 / 240.0, 1.0 / 1000.0] {
        let mut servo = Servo::new(params, BoardAngles::LEVEL);
        let mut t = 0.0;
        while servo.actual().x < 0.9 * step {
            servo.step(BoardAngles::new(step, -step), dt);
            t += dt;
            assert!(t < 1.0);
        }
        assert!(
            (t - documented).abs() <= dt + 1e-9,
            "dt {dt}: {t} vs {documented}"
        );
        assert!((servo.actual().y + servo.actual().x).abs() < 1e-12);
    }
    // A small step is limited by the lag alone: 90 % after τ·ln 10.
    let small = deg_to_rad(0.5);
    let expected = params.rise_time_90(small);
    assert!(
        expected < 0.005 + params.time_constant * 10f64.ln(),
        "{expected}"
    );
    // The simulator's servos follow the same model: after the documented time, 90 % is reached.
    let mut s = sim(board(vec![], vec![]));
    let steps = (documented / s.control_dt()).ceil() as usize;
    for _ in 0..steps {
        s.step(BoardAngles::new(step, 0.0));
    }
    assert!(s.true_state().angles.x >= 0.9 * step);
    // Commands beyond the limit are clamped; NaN means level.
    for _ in 0..60 {
        s.step(BoardAngles::new(1.0, f64::NAN));
    }
    let a = s.true_state().angles;
    assert!(
        (a.x - deg_to_rad(10.0)).abs() < 1e-6 && a.y.abs() < 1e-12,
        "{a:?}"
    );
}

#[test]
fn a_non_finite_placement_is_refused_and_changes_nothing() {
    let mut s = sim(board(vec![], vec![]));
    let p0 = Point2::new(0.05, 0.1);
    s.place_marble(p0, Vec2::zeros()).unwrap();
    let bad = [
        (Point2::new(f64::NAN, 0.1), Vec2::zeros(), "position"),
        (Point2::new(0.05, f64::INFINITY), Vec2::zeros(), "position"),
        (p0, Vec2::new(0.0, f64::NAN), "velocity"),
        (p0, Vec2::new(f64::NEG_INFINITY, 0.0), "velocity"),
    ];
    for (p, v, argument) in bad {
        let err = s.place_marble(p, v).unwrap_err();
        assert!(
            matches!(err, mazesim::error::SimError::NotFinite { argument: a, .. } if a == argument),
            "{err}"
        );
        assert!(err.to_string().contains(argument), "{err}");
    }
    // Finite, but beyond what rapier's f32 holds (1e39 is infinite there) or means.
    let huge = [
        (Point2::new(1e39, 0.1), Vec2::zeros(), "position"),
        (Point2::new(0.05, -101.0), Vec2::zeros(), "position"),
        (p0, Vec2::new(1e39, 0.0), "velocity"),
        (p0, Vec2::new(80.0, 80.0), "velocity"),
    ];
    for (p, v, argument) in huge {
        let err = s.place_marble(p, v).unwrap_err();
        assert!(
            matches!(err, mazesim::error::SimError::OutOfRange { argument: a, .. } if a == argument),
            "{err}"
        );
    }
    let st = s.true_state();
    assert_eq!((st.position, st.velocity), (p0, Vec2::zeros()));
    hold(&mut s, BoardAngles::new(deg_to_rad(1.0), 0.0), 30);
    assert!(s.true_state().position.x.is_finite());
    // Off the board is a what-if the rig's tests use (a camera sees an empty board).
    assert!(
        s.place_marble(Point2::new(-1.0, -1.0), Vec2::zeros())
            .is_ok()
    );
}

#[test]
fn board_physics_refuses_what_would_make_it_nan() {
    use mazesim::error::SimError;
    let maze = board(vec![], vec![]);
    let marble = SimConfig::for_maze(&maze).marble;
    let start = Point2::new(0.05, 0.1);
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let err = BoardPhysics::new(&maze, marble, dt, start).err();
        assert!(
            matches!(&err, Some(SimError::Config { field, .. }) if field == "dt"),
            "dt {dt}: {err:?}"
        );
    }
    let err = BoardPhysics::new(&maze, marble, 1e-3, Point2::new(f64::NAN, 0.1)).err();
    assert!(
        matches!(
            &err,
            Some(SimError::NotFinite {
                argument: "start",
                ..
            })
        ),
        "{err:?}"
    );
    let mut physics = BoardPhysics::new(&maze, marble, 1e-3, start).unwrap();
    let err = physics.place(start, Vec2::new(f64::NAN, 0.0)).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::NotFinite {
                argument: "velocity",
                ..
            }
        ),
        "{err}"
    );
    let err = physics
        .reset(Point2::new(0.05, f64::NEG_INFINITY))
        .unwrap_err();
    assert!(
        matches!(
            err,
            SimError::NotFinite {
                argument: "start",
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(
        (physics.position(), physics.velocity()),
        (start, Vec2::zeros())
    );
    // A NaN angle is level and an infinite one the steepest: the marble stays finite.
    for _ in 0..200 {
        physics.step(BoardAngles::new(f64::NAN, f64::INFINITY));
    }
    let (p, v) = (physics.position(), physics.velocity());
    assert!(p.x.is_finite() && p.y.is_finite() && v.x.is_finite() && v.y.is_finite());
    // Up against the top wall by now: rapier's f32 contact may shift x by a micrometre at most.
    assert!(
        (p.x - start.x).abs() < 1e-6,
        "the NaN axis stays level: {p:?}"
    );
    assert!(
        p.y > start.y,
        "the infinite axis tilts fully toward +y: {p:?}"
    );
}

/// A tick in open space integrated without rapier lands where rapier would put the marble:
/// 0.3 s of rolling from rest at 10°, every tick through rapier against the free-flight path.
#[test]
fn free_flight_integrates_as_rapier_does() {
    let maze = board(vec![], vec![]);
    let config = SimConfig::for_maze(&maze);
    let ten = deg_to_rad(10.0);
    let run = |free_flight: bool| {
        let mut physics = BoardPhysics::new(
            &maze,
            config.marble,
            1.0 / config.physics_hz,
            Point2::new(0.05, 0.1),
        )
        .unwrap();
        physics.set_free_flight(free_flight);
        for _ in 0..72 {
            physics.step(BoardAngles::new(ten, 0.0));
        }
        (physics.position(), physics.velocity())
    };
    let (p_rapier, v_rapier) = run(false);
    let (p_free, v_free) = run(true);
    let travelled = (p_rapier - Point2::new(0.05, 0.1)).norm();
    assert!(travelled > 0.03, "travelled only {travelled} m");
    // Rapier computes in f32: a few micrometres of rounding over 72 ticks. The integrators
    // differed by 0.38 mm when free flight took a single Euler step per tick.
    assert!(
        (p_rapier - p_free).norm() < 2e-5,
        "{p_rapier:?} vs {p_free:?}"
    );
    assert!(
        (v_rapier - v_free).norm() < 1e-4,
        "{v_rapier:?} vs {v_free:?}"
    );
}
