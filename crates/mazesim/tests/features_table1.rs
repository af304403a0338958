//! The local features of the paper's Section II: a maze that recreates the five marble positions
//! of Fig. 4 must give Table I's rows, also when the whole maze is turned by 90°; plus the
//! corner and wall-end locations the primitives use, and the local frame.

use mazesim::features::{Feature, LocalFeatures, MazeGeometry, local_features, local_state};
use mazesim::maze::{Goal, Hole, Maze, Wall};
use mazesim::{BoardAngles, Direction4, Point2, Vec2};

use Feature::*;

const MM: f64 = 0.001;
const ROOM: f64 = 0.2;

/// Table I, forward / left / reverse / right.
const TABLE_I: [[Feature; 4]; 5] = [
    [Corner, WallEnd, Corner, WallCorner],
    [Corner, WallEdge, Corner, WallCorner],
    [Corner, WallCorner, Corner, Hole],
    [Hole, WallEnd, Wall, WallHole],
    [Corner, Hole, Corner, WallEnd],
];

/// One room per position, drawn in the marble's frame (mm; marble at the origin, forward +x,
/// left +y): walls as centre-line segments 5 mm thick, holes of 7.5 mm radius.
fn room(k: usize) -> (Vec<[f64; 4]>, Vec<[f64; 2]>) {
    // Box round the room, inner faces at +-95 mm.
    let mut walls = vec![
        [-100.0, -97.5, 100.0, -97.5],
        [97.5, -100.0, 97.5, 100.0],
        [100.0, 97.5, -100.0, 97.5],
        [-97.5, 100.0, -97.5, -100.0],
    ];
    let mut holes = vec![];
    match k {
        // A corridor: the left wall ends ahead, the right one runs into the far wall.
        0 => walls.extend([
            [-62.5, -10.5, 52.5, -10.5],
            [-62.5, 12.5, 25.0, 12.5],
            [52.5, -13.0, 52.5, 40.0],
            [-62.5, -13.0, -62.5, 15.0],
        ]),
        // The same, the marble just past the left wall's end.
        1 => walls.extend([
            [-62.5, -10.5, 52.5, -10.5],
            [-62.5, 12.5, -3.0, 12.5],
            [52.5, -13.0, 52.5, 40.0],
            [-62.5, -13.0, -62.5, 15.0],
        ]),
        // Along a wall into a corner, a hole on the open right.
        2 => {
            walls.extend([
                [-62.5, 12.5, 52.5, 12.5],
                [52.5, -40.0, 52.5, 15.0],
                [-62.5, -40.0, -62.5, 15.0],
            ]);
            holes.push([0.0, -25.0]);
        }
        // Between two walls just begun, a hole ahead by the right wall, open space behind.
        3 => {
            walls.extend([[-20.0, -14.5, 80.0, -14.5], [-20.0, 12.5, 15.0, 12.5]]);
            holes.push([35.0, -4.0]);
        }
        // A right wall ending ahead, a hole on the left, a room with corners ahead and behind.
        4 => {
            walls.extend([
                [-52.5, -12.5, 20.0, -12.5],
                [-52.5, -15.0, -52.5, 38.0],
                [-52.5, 35.5, 52.5, 35.5],
                [52.5, -30.0, 52.5, 38.0],
            ]);
            holes.push([0.0, 18.0]);
        }
        _ => unreachable!(),
    }
    (walls, holes)
}

/// The five rooms side by side; room k's forward is `Direction4::ALL[k % 4]`, so the frame turns
/// from room to room. Returns the maze and, per room, the marble's position and forward.
fn fig4_maze() -> (Maze, Vec<(Point2, Direction4)>) {
    let mut walls = vec![];
    let mut holes = vec![];
    let mut spots = vec![];
    for k in 0..5 {
        let center = Point2::new(ROOM / 2.0 + ROOM * k as f64, ROOM / 2.0);
        let fwd = Direction4::ALL[k % 4];
        let place = |x: f64, y: f64| center + fwd.to_board(Vec2::new(x * MM, y * MM));
        let (ws, hs) = room(k);
        for w in ws {
            walls.push(Wall {
                a: place(w[0], w[1]),
                b: place(w[2], w[3]),
                thickness: 5.0 * MM,
            });
        }
        for h in hs {
            holes.push(Hole {
                center: place(h[0], h[1]),
                radius: 7.5 * MM,
            });
        }
        spots.push((center, fwd));
    }
    let maze = Maze {
        name: "fig4".into(),
        width: ROOM * 5.0,
        height: ROOM,
        walls,
        holes,
        start: spots[0].0,
        goal: Goal {
            center: Point2::new(0.05, 0.05),
            radius: 0.01,
        },
        path: vec![spots[0].0, Point2::new(0.05, 0.05)],
        marble_radius: 0.006,
    };
    (maze, spots)
}

fn row(f: &LocalFeatures) -> [Feature; 4] {
    f.as_array()
}

#[test]
fn fig4_positions_give_table1() {
    let (maze, spots) = fig4_maze();
    let g = MazeGeometry::new(&maze);
    for (k, (p, fwd)) in spots.iter().enumerate() {
        let f = local_features(&g, *p, *fwd);
        assert_eq!(row(&f), TABLE_I[k], "position {} (forward {fwd:?})", k + 1);
    }
}

/// Turn a point 90° counter-clockwise about the field so it lands in the turned field.
fn turn(p: Point2, height: f64) -> Point2 {
    Point2::new(height - p.y, p.x)
}

#[test]
fn features_survive_turning_the_maze_by_90_degrees() {
    let (maze, spots) = fig4_maze();
    let h = maze.height;
    let turned = Maze {
        width: maze.height,
        height: maze.width,
        walls: maze
            .walls
            .iter()
            .map(|w| Wall {
                a: turn(w.a, h),
                b: turn(w.b, h),
                ..*w
            })
            .collect(),
        holes: maze
            .holes
            .iter()
            .map(|o| Hole {
                center: turn(o.center, h),
                ..*o
            })
            .collect(),
        start: turn(maze.start, h),
        goal: Goal {
            center: turn(maze.goal.center, h),
            ..maze.goal
        },
        path: maze.path.iter().map(|p| turn(*p, h)).collect(),
        ..maze.clone()
    };
    let g = MazeGeometry::new(&turned);
    for (k, (p, fwd)) in spots.iter().enumerate() {
        let f = local_features(&g, turn(*p, h), fwd.left());
        assert_eq!(row(&f), TABLE_I[k], "turned position {}", k + 1);
    }
}

#[test]
fn corner_and_wall_end_locations() {
    let (maze, spots) = fig4_maze();
    let g = MazeGeometry::new(&maze);
    let r = maze.marble_radius;
    // Position 1: the corner ahead lies where the marble touches the far wall and the right wall:
    // 44 mm ahead, 2 mm to the right.
    let (p, fwd) = spots[0];
    let c = g.corner_ahead(p, fwd).unwrap();
    let want = p + fwd.to_board(Vec2::new(0.044, -0.002));
    assert!((c - want).norm() < 1e-5, "{c:?} vs {want:?}");
    // The left wall ends 25 mm ahead; the marble touching it is 4 mm left of the start.
    let e = g.wall_end_ahead(p, fwd, fwd.left()).unwrap();
    let want = p + fwd.to_board(Vec2::new(0.025, 0.004));
    assert!((e - want).norm() < 1e-5, "{e:?} vs {want:?}");
    // The right wall runs into the far wall: no end within range.
    assert_eq!(g.wall_end_ahead(p, fwd, fwd.right()), None);
    // Position 4: open space behind, so no corner there.
    let (p4, f4) = spots[3];
    assert_eq!(g.corner_ahead(p4, f4.reverse()), None);
    // Holes: over the rim, and the disc overlapping it.
    let hole = maze.holes[2].center;
    assert_eq!(g.hole_at(hole, 0.0), Some(2));
    let beside = hole + Vec2::new(0.0075 + 0.003, 0.0);
    assert_eq!(g.hole_at(beside, 0.0), None);
    assert_eq!(g.hole_at(beside, r), Some(2));
    // A wall ray: from position 1 straight ahead, 50 mm to the far wall's face.
    let (t, i) = g.ray_to_wall(p, fwd.unit(), 0.2).unwrap();
    assert!((t - 0.05).abs() < 1e-5, "{t}");
    assert_eq!(maze.all_walls()[i].a, maze.walls[6].a);
}

#[test]
fn local_state_turns_velocity_and_angles() {
    let (maze, spots) = fig4_maze();
    let g = MazeGeometry::new(&maze);
    // Position 2's forward is +y: a velocity toward +y is all forward, a tilt toward -x rolls right.
    let (p, fwd) = spots[1];
    assert_eq!(fwd, Direction4::PosY);
    let s = local_state(
        &g,
        p,
        Vec2::new(0.0, 0.05),
        BoardAngles::new(-0.1, 0.02),
        fwd,
    );
    assert!((s.velocity - Vec2::new(0.05, 0.0)).norm() < 1e-12);
    assert!(
        (s.angles.x - 0.02).abs() < 1e-12 && (s.angles.y - 0.1).abs() < 1e-12,
        "{:?}",
        s.angles
    );
    assert_eq!(
        s.frame.angles_to_board(s.angles),
        BoardAngles::new(-0.1, 0.02)
    );
    assert_eq!(row(&s.features), TABLE_I[1]);
}

#[test]
fn matches_counts_equal_directions() {
    let a = LocalFeatures {
        forward: Corner,
        left: WallEnd,
        reverse: Corner,
        right: WallCorner,
    };
    let b = LocalFeatures {
        forward: Corner,
        left: WallEdge,
        reverse: Corner,
        right: WallCorner,
    };
    let c = LocalFeatures {
        forward: Hole,
        left: Hole,
        reverse: Wall,
        right: Nothing,
    };
    assert_eq!(a.matches(&a), 4);
    assert_eq!(a.matches(&b), 3);
    assert_eq!(a.matches(&c), 0);
    assert_eq!(Feature::WallCorner.to_string(), "Wall/Corner");
}

#[test]
fn tutorial_lane_features() {
    let maze = Maze::builtin("tutorial").unwrap();
    let g = MazeGeometry::new(&maze);
    // On the top lane, 5 cm from the left edge, looking along +x: the hole in the top-right corner
    // is on the way; the edge and the wall, 3 and 2.75 cm off, are walls beyond the side rule's
    // reach; behind, the left edge meets the top edge within reach: a corner.
    let f = local_features(&g, Point2::new(0.05, 0.09), Direction4::PosX);
    assert_eq!(row(&f), [Hole, Wall, Corner, Wall], "{f:?}");
    // Touching the wall's top face, looking the same way: the wall ends 6 cm ahead.
    let f = local_features(&g, Point2::new(0.05, 0.0685), Direction4::PosX);
    assert_eq!(f.right, WallEnd, "{f:?}");
}
