//! The distance-to-goal table: it falls along the printed path, reaches ~0 at the goal, is finite
//! wherever the marble's centre can be, and its desired direction points along the path.

use mazesim::distance::{DEFAULT_CELL, DistanceTable};
use mazesim::error::MazeError;
use mazesim::maze::Maze;
use mazesim::{Direction4, Point2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn along(m: &Maze, s: f64) -> (Point2, mazesim::Vec2) {
    let mut left = s;
    for w in m.path.windows(2) {
        let len = (w[1] - w[0]).norm();
        if left <= len {
            return (w[0] + (w[1] - w[0]) * (left / len), (w[1] - w[0]) / len);
        }
        left -= len;
    }
    let n = m.path.len();
    (m.path[n - 1], (m.path[n - 1] - m.path[n - 2]).normalize())
}

#[test]
fn distance_falls_along_the_path_and_is_zero_at_the_goal() {
    for name in Maze::builtin_names() {
        let m = Maze::builtin(name).unwrap();
        let t = DistanceTable::new(&m, DEFAULT_CELL).unwrap();
        let total = m.path_length();
        assert!(
            (t.distance(m.start) - total).abs() < 0.004,
            "{name}: start {} vs {total}",
            t.distance(m.start)
        );
        assert!(
            t.distance(m.goal.center) < 0.004,
            "{name}: goal {}",
            t.distance(m.goal.center)
        );
        // Every 1 cm along the path the table falls by 1 cm, to within a cell or two.
        let mut s = 0.0;
        let mut prev = t.distance(m.start);
        while s + 0.01 <= total {
            s += 0.01;
            let d = t.distance(along(&m, s).0);
            assert!(d < prev, "{name}: no decrease at s = {s}");
            assert!(
                (prev - d - 0.01).abs() < 0.005,
                "{name}: fell {} at s = {s}",
                prev - d
            );
            assert!(
                (d - (total - s)).abs() < 0.004,
                "{name}: {d} at s = {s}, expected {}",
                total - s
            );
            prev = d;
        }
    }
}

#[test]
fn desired_direction_follows_the_path() {
    for name in Maze::builtin_names() {
        let m = Maze::builtin(name).unwrap();
        let t = DistanceTable::new(&m, DEFAULT_CELL).unwrap();
        // On the path, away from its bends, the direction is the path's own, snapped.
        let total = m.path_length();
        let mut s = 0.0;
        while s < total {
            let (p, tangent) = along(&m, s);
            let near_bend = m.path.iter().any(|v| (v - p).norm() < 0.006);
            if !near_bend {
                let d = t.desired_direction(p);
                // A stretch near 45 degrees may snap either way; it must not point against the path.
                let clear_cut = (tangent.x.abs() - tangent.y.abs()).abs() > 0.2;
                if clear_cut {
                    assert_eq!(
                        Some(d),
                        Direction4::nearest(tangent),
                        "{name}: s = {s:.3} at {p:?}"
                    );
                } else {
                    assert!(
                        d.unit().dot(&tangent) > 0.5,
                        "{name}: s = {s:.3} at {p:?}: {d:?}"
                    );
                }
            }
            s += 0.003;
        }
        // Anywhere the marble can be, the direction points along the stretch of path it is beside.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut checked = 0;
        while checked < 2000 {
            let p = Point2::new(
                rng.random_range(0.0..m.width),
                rng.random_range(0.0..m.height),
            );
            if !m.is_free(p) {
                continue;
            }
            checked += 1;
            // Near a bend of the path either of its two stretches counts.
            let s = t.path_position(p);
            let c = 2.0 * t.cell_size();
            let d = t.desired_direction(p);
            let along = [s - c, s, s + c]
                .iter()
                .any(|s| d.unit().dot(&t.tangent_at(*s)) > 0.0);
            assert!(
                along,
                "{name}: at {p:?} {d:?} against the path {:?}",
                t.tangent_at(s)
            );
        }
    }
}

#[test]
fn every_free_place_has_a_finite_value() {
    let m = Maze::builtin("A").unwrap();
    let t = DistanceTable::new(&m, DEFAULT_CELL).unwrap();
    let (nx, ny) = t.shape();
    assert_eq!((nx, ny), (138, 116));
    let v = t.values();
    assert_eq!(v.len(), nx * ny);
    let mut free = 0;
    for iy in 0..ny {
        for ix in 0..nx {
            let c = t.cell_center(ix, iy);
            let val = v[iy * nx + ix];
            assert_eq!(m.is_free(c), val.is_finite(), "cell ({ix}, {iy})");
            free += usize::from(val.is_finite());
        }
    }
    assert!(free > nx * ny / 2, "{free} free cells");
    // A point pressed into a wall still gets a value, that of the free space beside it.
    let in_wall = Point2::new(0.1, 0.158);
    assert!(t.distance(in_wall).is_finite());
    assert!(t.distance(Point2::new(-1.0, f64::NAN)).is_finite());
}

#[test]
fn table_does_not_leak_through_walls() {
    // Just above and just below the first long wall of board A the path is a whole lane apart.
    let m = Maze::builtin("A").unwrap();
    let t = DistanceTable::new(&m, DEFAULT_CELL).unwrap();
    let above = t.distance(Point2::new(0.1, 0.168));
    let below = t.distance(Point2::new(0.1, 0.148));
    assert!(above - below > 0.2, "above {above}, below {below}");
}

#[test]
fn point_ahead_is_on_the_path_further_along() {
    let m = Maze::builtin("A").unwrap();
    let t = DistanceTable::new(&m, DEFAULT_CELL).unwrap();
    let p = Point2::new(0.10, 0.18);
    let q = t.point_ahead(p, 0.05);
    assert!(m.is_free(q));
    let gain = t.distance(p) - t.distance(q);
    assert!((gain - 0.05).abs() < 0.005, "gain {gain}");
    assert!(
        m.holes
            .iter()
            .all(|h| (q - h.center).norm() >= h.radius + m.marble_radius)
    );
    // As far ahead as it goes: the path's end, the goal's centre; a penalty's re-placement
    // stops short, just beyond a marble radius from the goal region.
    let end = t.point_ahead(p, 10.0);
    assert!((end - m.goal.center).norm() < 1e-9);
    let replaced = t.replacement_point(p, 10.0);
    let gap = (replaced - m.goal.center).norm() - m.goal.radius;
    assert!(
        gap >= m.marble_radius && gap < m.marble_radius + DEFAULT_CELL,
        "gap {gap}"
    );
    assert!(t.distance(replaced) < m.goal.radius + m.marble_radius + 0.005);
    // Short of the limit the two agree.
    assert_eq!(t.replacement_point(p, 0.05), q);
}

#[test]
fn bad_cell_sizes_are_errors() {
    let m = Maze::builtin("tutorial").unwrap();
    for (c, fault) in [
        (0.0, "positive"),
        (-0.002, "positive"),
        (f64::NAN, "positive"),
        (0.05, "marble radius"),
    ] {
        match DistanceTable::new(&m, c) {
            Err(MazeError::CellSize { fault: f, .. }) => assert!(f.contains(fault), "{c}: {f}"),
            Err(other) => panic!("cell {c}: not a cell-size error: {other}"),
            Ok(_) => panic!("cell {c} accepted"),
        }
    }
    assert!(DistanceTable::new(&m, 0.001).is_ok());
}

#[test]
fn a_maze_built_by_hand_with_a_one_point_path_is_an_error_not_a_panic() {
    let mut maze = Maze::builtin("A").unwrap();
    maze.path.truncate(1);
    let err = DistanceTable::new(&maze, DEFAULT_CELL).unwrap_err();
    assert!(err.to_string().contains("path"), "{err}");
}

/// A path may pass by the goal region and come back to it: a penalty's re-placement is capped at
/// the last approach, not at the first pass, which would put the marble back along the path.
#[test]
fn the_replacement_limit_is_the_paths_last_approach_to_the_goal() {
    use mazesim::maze::Goal;
    let maze = Maze {
        name: "a path that passes by its goal".into(),
        width: 0.2,
        height: 0.1,
        walls: vec![],
        holes: vec![],
        start: Point2::new(0.02, 0.05),
        goal: Goal {
            center: Point2::new(0.10, 0.063),
            radius: 0.01,
        },
        // Along y = 0.05, 1.3 cm below the goal's centre, then round and back to it from above.
        path: vec![
            Point2::new(0.02, 0.05),
            Point2::new(0.18, 0.05),
            Point2::new(0.18, 0.085),
            Point2::new(0.10, 0.085),
            Point2::new(0.10, 0.063),
        ],
        marble_radius: 0.006,
    };
    maze.validate().unwrap();
    let t = DistanceTable::new(&maze, DEFAULT_CELL).unwrap();
    let replaced = t.replacement_point(maze.start, 10.0);
    let gap = (replaced - maze.goal.center).norm() - maze.goal.radius;
    assert!(
        gap >= maze.marble_radius,
        "re-placed into the goal: {replaced:?}"
    );
    assert!(
        t.distance(replaced) < maze.goal.radius + maze.marble_radius + 0.005,
        "re-placed at {replaced:?}, {} m of path from the goal",
        t.distance(replaced)
    );
}
