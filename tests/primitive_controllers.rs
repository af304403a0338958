//! Each primitive on a small maze: it reaches its subgoal as the paper describes it, and it ends
//! for each of the paper's reasons (subgoal, hole, bounding box, 3 s, goal).

use marblemaze::env::Environment;
use marblemaze::primitive::{
    ControlParams, EndReason, Plan, Primitive, Subgoal, Surroundings, perform,
};
use mazesim::geometry::{BoardAngles, Direction4, Point2, Vec2};
use mazesim::maze::Maze;
use mazesim::sim::{SimConfig, Simulator};

/// A 20 cm × 15 cm field: a wall across from the left edge to x = 0.12 (top face y = 0.0775, a
/// marble on it at y = 0.0835), a hole at (0.16, 0.03), the goal at the bottom right.
const FIELD: &str = r#"
version = 1
name = "field"
width = 0.20
height = 0.15
marble_radius = 0.006
start = [0.03, 0.11]
path = [[0.03, 0.11], [0.17, 0.11], [0.185, 0.06], [0.185, 0.015]]
goal = { center = [0.185, 0.015], radius = 0.008 }
[[walls]]
a = [0.0, 0.075]
b = [0.12, 0.075]
thickness = 0.005
[[holes]]
center = [0.16, 0.03]
radius = 0.0075
"#;

const ON_WALL_Y: f64 = 0.0835;

fn sim() -> Simulator {
    let maze = Maze::from_toml_str(FIELD, "field").unwrap();
    Simulator::new(maze.clone(), SimConfig::for_maze(&maze), 11).unwrap()
}

fn settle(sim: &mut Simulator, p: Point2, angles: BoardAngles) {
    sim.place_marble(p, Vec2::zeros()).unwrap();
    sim.set_board_angles(angles);
    // A few frames so the sensor's filter locks on.
    for _ in 0..3 {
        Environment::step(sim, angles).unwrap();
    }
    sim.place_marble(p, Vec2::zeros()).unwrap();
}

#[test]
fn roll_to_corner_stops_within_3_mm_of_the_corner_inside_3_s() {
    let mut sim = sim();
    let s = Surroundings::new(sim.maze());
    let start = Point2::new(0.09, ON_WALL_Y);
    settle(&mut sim, start, BoardAngles::LEVEL);
    let corner = s
        .corner_ahead(start, Direction4::NegX, Direction4::NegY)
        .unwrap();
    assert!((corner - Point2::new(0.006, ON_WALL_Y)).norm() < 5e-4);
    let plan = Plan {
        primitive: Primitive::RollToCorner,
        subgoal: Subgoal::at_rest(corner),
        forward: Direction4::NegX,
        wall: Some(Direction4::NegY),
    };
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    let p = &out.performance;
    let truth = sim.true_state();
    println!("{p:?}");
    assert_eq!(p.end_reason, EndReason::SubgoalReached);
    assert!(p.duration() < 3.0);
    assert!(
        (truth.position - corner).norm() < 0.003,
        "stopped at {} not {}",
        truth.position,
        corner
    );
    assert!(truth.velocity.norm() < 0.015);
    // It rolled along the wall: the marble never rose more than 2 mm off it.
    assert!(
        sim.result()
            .trajectory
            .iter()
            .all(|t| t.true_position.y < ON_WALL_Y + 0.002)
    );
    assert!(p.progress.is_finite());
}

#[test]
fn roll_off_wall_leaves_the_wall_at_its_end_with_the_subgoal_speed() {
    let mut sim = sim();
    let s = Surroundings::new(sim.maze());
    let start = Point2::new(0.03, ON_WALL_Y);
    settle(&mut sim, start, BoardAngles::LEVEL);
    let end = s
        .wall_end_ahead(start, Direction4::PosX, Direction4::NegY)
        .unwrap();
    assert!((end.x - 0.12).abs() < 0.001);
    let plan = Plan {
        primitive: Primitive::RollOffWall,
        subgoal: Subgoal {
            position: end + Vec2::new(0.003, 0.0),
            velocity: Vec2::new(0.07, 0.0),
            angles: BoardAngles::LEVEL,
        },
        forward: Direction4::PosX,
        wall: Some(Direction4::NegY),
    };
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    let p = &out.performance;
    println!("{p:?}");
    assert_eq!(p.end_reason, EndReason::SubgoalReached);
    assert!(p.end.position.x >= 0.122);
    assert!(
        (p.end.velocity.x - 0.07).abs() < 0.03,
        "end velocity {}",
        p.end.velocity
    );
    assert!(
        sim.result()
            .trajectory
            .iter()
            .all(|t| t.true_position.y < ON_WALL_Y + 0.002)
    );
    assert!(p.duration() < 3.0);
}

#[test]
fn roll_from_wall_rolls_along_then_leaves_toward_the_point() {
    let mut sim = sim();
    let start = Point2::new(0.02, ON_WALL_Y);
    settle(&mut sim, start, BoardAngles::LEVEL);
    let target = Point2::new(0.10, 0.105);
    let plan = Plan {
        primitive: Primitive::RollFromWall,
        subgoal: Subgoal {
            position: target,
            velocity: Vec2::new(0.03, 0.03),
            angles: BoardAngles::LEVEL,
        },
        forward: Direction4::PosX,
        wall: Some(Direction4::NegY),
    };
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    let p = &out.performance;
    println!("{p:?}");
    assert_eq!(p.end_reason, EndReason::SubgoalReached);
    assert!(
        (p.end.position - target).norm() < 0.008,
        "ended at {}",
        p.end.position
    );
    let traj = sim.result().trajectory;
    // On the wall for the first half of the way.
    assert!(
        traj.iter()
            .filter(|t| t.true_position.x < 0.05)
            .all(|t| t.true_position.y < ON_WALL_Y + 0.002)
    );
}

#[test]
fn guide_reaches_a_free_space_target_within_3_mm_without_touching_a_wall() {
    let mut sim = sim();
    let s = Surroundings::new(sim.maze());
    let start = Point2::new(0.03, 0.11);
    settle(&mut sim, start, BoardAngles::LEVEL);
    let target = Point2::new(0.15, 0.125);
    let plan = Plan::guide(Subgoal::at_rest(target));
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    let p = &out.performance;
    println!("{p:?}");
    assert_eq!(p.end_reason, EndReason::SubgoalReached);
    assert!((sim.true_state().position - target).norm() < 0.004);
    assert!(
        sim.result()
            .trajectory
            .iter()
            .all(|t| s.gap(t.true_position) > 0.005)
    );
    assert!(p.duration() < 3.0);
}

#[test]
fn guide_passes_through_a_target_at_the_subgoal_velocity() {
    let mut sim = sim();
    let start = Point2::new(0.03, 0.12);
    settle(&mut sim, start, BoardAngles::LEVEL);
    let target = Point2::new(0.12, 0.11);
    let v = (target - start).normalize() * 0.08;
    let plan = Plan::guide(Subgoal {
        position: target,
        velocity: v,
        angles: BoardAngles::LEVEL,
    });
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    let p = &out.performance;
    println!("{p:?}");
    assert_eq!(p.end_reason, EndReason::SubgoalReached);
    assert!(
        (p.end.velocity - v).norm() < 0.03,
        "end velocity {}",
        p.end.velocity
    );
}

#[test]
fn corner_settles_in_the_corner_and_levels_the_board() {
    let mut sim = sim();
    let corner = Point2::new(0.006, ON_WALL_Y);
    let lean = 3f64.to_radians();
    settle(
        &mut sim,
        corner + Vec2::new(0.01, 0.0),
        BoardAngles::new(-lean, -lean),
    );
    let almost_level = BoardAngles::new(-0.4f64.to_radians(), -0.4f64.to_radians());
    let plan = Plan {
        primitive: Primitive::Corner,
        subgoal: Subgoal {
            position: corner,
            velocity: Vec2::zeros(),
            angles: almost_level,
        },
        forward: Direction4::NegX,
        wall: Some(Direction4::NegY),
    };
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    let p = &out.performance;
    println!("{p:?}");
    assert_eq!(p.end_reason, EndReason::SubgoalReached);
    assert!((sim.true_state().position - corner).norm() < 0.003);
    let a = sim.true_state().angles;
    assert!(
        (a.x - almost_level.x).abs() < 0.5f64.to_radians()
            && (a.y - almost_level.y).abs() < 0.5f64.to_radians()
    );
}

#[test]
fn a_guide_over_a_hole_ends_in_the_hole() {
    let mut sim = sim();
    settle(&mut sim, Point2::new(0.14, 0.05), BoardAngles::LEVEL);
    let plan = Plan::guide(Subgoal::at_rest(Point2::new(0.175, 0.012)));
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    assert_eq!(out.performance.end_reason, EndReason::Hole);
    // The record ends where the marble fell, next to the hole, not where the game put it back.
    assert!((out.performance.end.position - Point2::new(0.16, 0.03)).norm() < 0.009);
    assert_eq!(sim.failures(), 1);
}

#[test]
fn a_marble_thrown_sideways_leaves_the_bounding_box() {
    let mut sim = sim();
    settle(&mut sim, Point2::new(0.05, 0.11), BoardAngles::LEVEL);
    sim.place_marble(Point2::new(0.05, 0.11), Vec2::new(0.0, 0.5))
        .unwrap();
    let plan = Plan::guide(Subgoal::at_rest(Point2::new(0.09, 0.11)));
    let params = ControlParams::default();
    let out = perform(&mut sim, &plan, &params).unwrap();
    assert_eq!(out.performance.end_reason, EndReason::OutOfBounds);
    assert!(out.performance.end.position.y > 0.11 + params.box_margin);
}

#[test]
fn an_unreachable_subgoal_times_out_after_3_s() {
    let mut sim = sim();
    settle(&mut sim, Point2::new(0.05, ON_WALL_Y), BoardAngles::LEVEL);
    // Straight below, through the wall: the marble stays pressed on the wall's top.
    let plan = Plan::guide(Subgoal::at_rest(Point2::new(0.05, 0.07)));
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    assert_eq!(out.performance.end_reason, EndReason::Timeout);
    assert!((out.performance.duration() - 3.0).abs() < 0.02);
}

#[test]
fn rolling_into_the_goal_ends_with_the_goal() {
    let mut sim = sim();
    settle(&mut sim, Point2::new(0.185, 0.06), BoardAngles::LEVEL);
    let plan = Plan::guide(Subgoal::at_rest(Point2::new(0.185, 0.015)));
    let out = perform(&mut sim, &plan, &ControlParams::default()).unwrap();
    assert_eq!(out.performance.end_reason, EndReason::Goal);
    assert!(out.events.contains(&mazesim::game::GameEvent::ReachedGoal));
    assert!(out.performance.progress > 0.03);
    assert!(sim.is_done());
}

#[test]
fn applicability_follows_the_geometry() {
    let maze = Maze::from_toml_str(FIELD, "field").unwrap();
    let s = Surroundings::new(&maze);
    let on_wall = Point2::new(0.05, ON_WALL_Y);
    // Along the wall to the left: a corner (with the border), no wall end.
    assert!(Primitive::RollToCorner.applicable(&s, on_wall, Direction4::NegX));
    assert!(!Primitive::RollOffWall.applicable(&s, on_wall, Direction4::NegX));
    // To the right: the wall ends, no corner.
    assert!(Primitive::RollOffWall.applicable(&s, on_wall, Direction4::PosX));
    assert!(!Primitive::RollToCorner.applicable(&s, on_wall, Direction4::PosX));
    assert!(Primitive::RollFromWall.applicable(&s, on_wall, Direction4::PosX));
    // Open space: only Guide.
    let open = Point2::new(0.10, 0.115);
    for p in Primitive::ALL {
        assert_eq!(
            p.applicable(&s, open, Direction4::PosX),
            p == Primitive::Guide,
            "{p}"
        );
    }
    // In a corner.
    assert!(Primitive::Corner.applicable(&s, Point2::new(0.006, ON_WALL_Y), Direction4::PosY));
}

#[test]
fn the_local_features_allow_the_same_primitives_as_the_geometry() {
    use mazesim::features::{MazeGeometry, local_features};
    let maze = Maze::from_toml_str(FIELD, "field").unwrap();
    let s = Surroundings::new(&maze);
    let g = MazeGeometry::new(&maze);
    // On the wall, both agree on the wall primitives.
    let cases = [
        (Point2::new(0.05, ON_WALL_Y), Direction4::NegX),
        (Point2::new(0.05, ON_WALL_Y), Direction4::PosX),
    ];
    for (p, forward) in cases {
        let f = local_features(&g, p, forward);
        for prim in [
            Primitive::RollToCorner,
            Primitive::RollOffWall,
            Primitive::Guide,
        ] {
            assert_eq!(
                prim.fits(&f),
                prim.applicable(&s, p, forward),
                "{prim} at {p} toward {forward:?}: {f:?}"
            );
        }
        assert!(Primitive::RollFromWall.fits(&f));
    }
    // In open space the features see the corner far ahead, so Roll To Corner fits the paper's
    // filter; no wall ends beside the marble, so Roll Off Wall does not.
    let open = Point2::new(0.10, 0.115);
    let f = local_features(&g, open, Direction4::PosX);
    assert!(Primitive::Guide.fits(&f) && Primitive::RollToCorner.fits(&f));
    assert!(!Primitive::RollOffWall.fits(&f));
    // The end locations agree with the features' own: the corner and the wall end.
    let on_wall = Point2::new(0.05, ON_WALL_Y);
    let c1 = s
        .corner_ahead(on_wall, Direction4::NegX, Direction4::NegY)
        .unwrap();
    let c2 = g.corner_ahead(on_wall, Direction4::NegX).unwrap();
    assert!((c1 - c2).norm() < 0.001, "{c1} vs {c2}");
    let e1 = s
        .wall_end_ahead(on_wall, Direction4::PosX, Direction4::NegY)
        .unwrap();
    let e2 = g
        .wall_end_ahead(on_wall, Direction4::PosX, Direction4::NegY)
        .unwrap();
    assert!((e1 - e2).norm() < 0.001, "{e1} vs {e2}");
}
