//! The distance-to-goal table of the paper's Section II: a grid over the board holding, for every
//! place the marble's centre can be, the distance to the goal along the printed path.
//!
//! # The rule
//!
//! The paper initialises the table "from the printed path". Here each free cell takes the
//! path-distance-to-goal of *its nearest point of the path*, where "nearest" is measured through
//! free space (a wavefront, Dijkstra over the 8-connected grid, started from points sampled along
//! the path every half cell). Measuring through free space matters: a cell just below a wall must
//! not take its value from the path running just above it, on the far side of the wall.
//!
//! So the value does not change when the marble moves across the path and falls by one metre per
//! metre moved along it. Progress (the reward's "distance along the path") is the decrease of this
//! value.
//!
//! A cell is free when a marble centred on it overlaps no wall and is not over a hole
//! ([`Maze::is_free`]). Free cells the wavefront cannot reach (a pocket walled in by holes) take the
//! value of the nearest reached cell, so every place the centre can be has a finite value.
//! [`DistanceTable::distance`] also answers for points in blocked cells (a marble pressed into a wall
//! by the physics' contact tolerance) with the value of the nearest free cell.
//!
//! # The desired direction
//!
//! From the neighbouring cells: the gradient of the table by central differences (one-sided where a
//! neighbour is blocked), negated and snapped to the four wall-parallel directions. Neighbours whose
//! value comes from a distant stretch of the path (across the seam where two wavefronts meet, e.g.
//! beside a wall the path goes round) are left out, so the direction follows the stretch of path the
//! marble is beside. Where the table is flat (beyond the outside of a bend in the path) the direction
//! of the path just past the cell's nearest path point is used.

use crate::error::MazeError;
use crate::geometry::{Direction4, Point2, Vec2};
use crate::maze::{Hole, Maze};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};

/// The default cell size, metres (the issue asks for 2 mm or finer).
pub const DEFAULT_CELL: f64 = 0.002;

/// Neighbour values whose nearest path points lie farther apart along the path than this many cells
/// (beyond the geometric step) belong to another stretch of the path.
const SEAM_CELLS: f64 = 4.0;

/// Where the table is flat the direction is the path's this many cells past the nearest point.
const PLATEAU_LOOKAHEAD_CELLS: f64 = 2.0;

/// The distance-to-goal table. Build with [`DistanceTable::new`].
#[derive(Clone, Debug)]
pub struct DistanceTable {
    cell: f64,
    nx: usize,
    ny: usize,
    /// Distance to goal; INFINITY where the centre cannot be.
    values: Vec<f64>,
    /// Distance to goal for every cell, blocked ones taking their nearest free cell's value.
    filled: Vec<f64>,
    /// Arc length from the start of the cell's nearest path point, every cell.
    seed_s: Vec<f64>,
    free: Vec<bool>,
    /// For every cell, the reached free cell it takes its value from (itself when reached).
    source: Vec<usize>,
    path: Vec<Point2>,
    /// Arc length from the start at each path vertex.
    cum: Vec<f64>,
    holes: Vec<Hole>,
    marble_radius: f64,
    /// Arc length where the path comes within a marble radius of the goal region: no
    /// re-placement goes further, so a penalty never puts the marble in the goal.
    replace_limit: f64,
}

#[derive(Clone, Copy, PartialEq)]
struct Front {
    key: f64,
    cell: usize,
    s: f64,
}

impl Eq for Front {}

impl Ord for Front {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on key; ties broken by cell index so the order is fully determined.
        other
            .key
            .total_cmp(&self.key)
            .then_with(|| other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Front {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl DistanceTable {
    /// Build the table for `maze` with square cells of side `cell` metres (use [`DEFAULT_CELL`]).
    pub fn new(maze: &Maze, cell: f64) -> Result<DistanceTable, MazeError> {
        // Maze's fields are public: one built by hand may have a path of one point, say.
        maze.validate()?;
        if !(cell.is_finite() && cell > 0.0) {
            return Err(MazeError::CellSize {
                cell,
                fault: "it must be a positive number".into(),
            });
        }
        if cell > maze.marble_radius {
            return Err(MazeError::CellSize {
                cell,
                fault: format!(
                    "it must not exceed the marble radius {} m",
                    maze.marble_radius
                ),
            });
        }
        let nx = (maze.width / cell).ceil() as usize;
        let ny = (maze.height / cell).ceil() as usize;
        if nx.saturating_mul(ny) > 50_000_000 {
            return Err(MazeError::CellSize {
                cell,
                fault: format!("{nx} x {ny} cells is too many"),
            });
        }
        let n = nx * ny;
        let center = |i: usize| {
            Point2::new(
                ((i % nx) as f64 + 0.5) * cell,
                ((i / nx) as f64 + 0.5) * cell,
            )
        };
        let free: Vec<bool> = (0..n).map(|i| maze.is_free(center(i))).collect();

        let path = maze.path.clone();
        let mut cum = vec![0.0];
        for s in path.windows(2) {
            let last = cum[cum.len() - 1];
            cum.push(last + (s[1] - s[0]).norm());
        }
        let total = cum[cum.len() - 1];

        // Wavefront from points sampled along the path.
        let mut key = vec![f64::INFINITY; n];
        let mut seed_s = vec![f64::NAN; n];
        let mut heap = BinaryHeap::new();
        let samples = (total / (cell / 2.0)).ceil().max(1.0) as usize;
        for k in 0..=samples {
            let s = total * k as f64 / samples as f64;
            let p = point_at(&path, &cum, s);
            let Some(i) = cell_index(p, cell, nx, ny) else {
                continue;
            };
            if !free[i] {
                continue;
            }
            let d = (center(i) - p).norm();
            if d < key[i] {
                key[i] = d;
                seed_s[i] = s;
                heap.push(Front { key: d, cell: i, s });
            }
        }
        let diag = cell * std::f64::consts::SQRT_2;
        while let Some(Front { key: k, cell: i, s }) = heap.pop() {
            if k > key[i] || seed_s[i] != s {
                continue;
            }
            for (j, step) in neighbours8(i, nx, ny, cell, diag) {
                if !free[j] {
                    continue;
                }
                let nk = k + step;
                if nk < key[j] {
                    key[j] = nk;
                    seed_s[j] = s;
                    heap.push(Front {
                        key: nk,
                        cell: j,
                        s,
                    });
                }
            }
        }

        // Cells the wavefront did not reach take the nearest reached cell's path point: free ones
        // (walled-in pockets) become finite values, blocked ones feed `distance` near walls.
        let reached: Vec<bool> = key.iter().map(|k| k.is_finite()).collect();
        if !reached.iter().any(|r| *r) {
            return Err(MazeError::CellSize {
                cell,
                fault: "no cell of the printed path is free at this resolution".into(),
            });
        }
        let mut queue: VecDeque<usize> = (0..n).filter(|&i| reached[i]).collect();
        let mut done = reached.clone();
        let mut source: Vec<usize> = (0..n).collect();
        while let Some(i) = queue.pop_front() {
            for (j, _) in neighbours8(i, nx, ny, cell, diag) {
                if !done[j] {
                    done[j] = true;
                    seed_s[j] = seed_s[i];
                    source[j] = source[i];
                    queue.push_back(j);
                }
            }
        }
        let goal = maze.goal;
        let near_goal = |s: f64| {
            (point_at(&path, &cum, s) - goal.center).norm() < goal.radius + maze.marble_radius
        };
        // The path's last approach to the goal: a path may pass by the goal region earlier and
        // come back, and a re-placement there would put the marble back along the path.
        let sample = |k: usize| total * k as f64 / samples as f64;
        let replace_limit = (0..=samples)
            .rev()
            .take_while(|&k| near_goal(sample(k)))
            .last()
            .map_or(total, |k| (sample(k) - cell / 2.0).max(0.0));
        let filled: Vec<f64> = seed_s.iter().map(|s| total - s).collect();
        let values: Vec<f64> = (0..n)
            .map(|i| if free[i] { filled[i] } else { f64::INFINITY })
            .collect();
        Ok(DistanceTable {
            cell,
            nx,
            ny,
            values,
            filled,
            seed_s,
            free,
            source,
            path,
            cum,
            holes: maze.holes.clone(),
            marble_radius: maze.marble_radius,
            replace_limit,
        })
    }

    /// Distance from `p` to the goal along the printed path, metres. Finite everywhere: points off
    /// the board or in blocked cells take the nearest cell's value.
    pub fn distance(&self, p: Point2) -> f64 {
        self.filled[self.clamped_index(p)]
    }

    /// The desired movement direction at `p` (see the module docs for the rule).
    pub fn desired_direction(&self, p: Point2) -> Direction4 {
        // A point in a blocked cell (the marble's centre a hair closer to a wall than the cell's
        // centre is) is steered as from the free cell its value comes from.
        let i = self.source[self.clamped_index(p)];
        let (ix, iy) = (i % self.nx, i / self.nx);
        let s0 = self.seed_s[i];
        let v0 = self.filled[i];
        // A neighbour counts when its value continues this cell's stretch of path.
        let near = |jx: isize, jy: isize| -> Option<f64> {
            if jx < 0 || jy < 0 || jx as usize >= self.nx || jy as usize >= self.ny {
                return None;
            }
            let j = jy as usize * self.nx + jx as usize;
            if !self.free[j] && self.free[i] {
                return None;
            }
            ((self.seed_s[j] - s0).abs() <= SEAM_CELLS * self.cell).then_some(self.filled[j])
        };
        let slope = |minus: Option<f64>, plus: Option<f64>| match (minus, plus) {
            (Some(m), Some(p)) => (p - m) / 2.0,
            (Some(m), None) => v0 - m,
            (None, Some(p)) => p - v0,
            (None, None) => 0.0,
        };
        let (x, y) = (ix as isize, iy as isize);
        let g = Vec2::new(
            slope(near(x - 1, y), near(x + 1, y)),
            slope(near(x, y - 1), near(x, y + 1)),
        );
        // Along the path the table falls by about a cell per cell; much less means a flat patch.
        if g.norm() > 0.5 * self.cell
            && let Some(d) = Direction4::nearest(-g)
        {
            return d;
        }
        // Beyond the outside of a bend every cell's nearest path point is the bend itself: follow
        // the path as it leaves the bend.
        Direction4::nearest(self.tangent_at(s0 + PLATEAU_LOOKAHEAD_CELLS * self.cell))
            .unwrap_or(Direction4::PosX)
    }

    /// A free spot on the printed path about `ahead` metres closer to the goal than `p` (the goal's
    /// end of the path at most), moved further along while it lies within a marble radius of a
    /// hole's rim: an aim along the path.
    pub fn point_ahead(&self, p: Point2, ahead: f64) -> Point2 {
        self.free_point_ahead(p, ahead, self.path_total())
    }

    /// Where a penalty re-places the marble: [`DistanceTable::point_ahead`], but never past the
    /// point where the path comes within a marble radius of the goal region, so a failure
    /// cannot put the marble in the goal and win the game.
    pub fn replacement_point(&self, p: Point2, ahead: f64) -> Point2 {
        self.free_point_ahead(p, ahead, self.replace_limit)
    }

    fn free_point_ahead(&self, p: Point2, ahead: f64, limit: f64) -> Point2 {
        let total = self.path_total();
        let ahead = if ahead.is_finite() {
            ahead.max(0.0)
        } else {
            0.0
        };
        let mut s = (total - self.distance(p) + ahead).clamp(0.0, limit);
        let step = self.cell / 2.0;
        loop {
            let q = point_at(&self.path, &self.cum, s);
            let clear = self
                .holes
                .iter()
                .all(|h| (q - h.center).norm() >= h.radius + self.marble_radius);
            if clear || s >= limit {
                return q;
            }
            s = (s + step).min(limit);
        }
    }

    /// The cell side, metres.
    pub fn cell_size(&self) -> f64 {
        self.cell
    }

    /// Number of cells along x and y.
    pub fn shape(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// The table, row-major (`index = iy * nx + ix`); INFINITY where the centre cannot be.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The centre of cell (`ix`, `iy`).
    pub fn cell_center(&self, ix: usize, iy: usize) -> Point2 {
        Point2::new((ix as f64 + 0.5) * self.cell, (iy as f64 + 0.5) * self.cell)
    }

    /// Arc length along the printed path from its start to the point nearest `p` (through free
    /// space, as the table is built), metres.
    pub fn path_position(&self, p: Point2) -> f64 {
        self.seed_s[self.clamped_index(p)]
    }

    /// The unit direction of the printed path at arc length `s` from its start (the following
    /// segment at a vertex).
    pub fn tangent_at(&self, s: f64) -> Vec2 {
        let k = segment_at(&self.cum, s);
        let d = self.path[k + 1] - self.path[k];
        if d.norm() > 0.0 {
            d.normalize()
        } else {
            Vec2::new(1.0, 0.0)
        }
    }

    fn path_total(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }

    fn clamped_index(&self, p: Point2) -> usize {
        let c = |v: f64, n: usize| {
            let k = (v / self.cell).floor();
            if k.is_nan() || k < 0.0 {
                0
            } else {
                (k as usize).min(n - 1)
            }
        };
        c(p.y, self.ny) * self.nx + c(p.x, self.nx)
    }
}

fn cell_index(p: Point2, cell: f64, nx: usize, ny: usize) -> Option<usize> {
    let (fx, fy) = ((p.x / cell).floor(), (p.y / cell).floor());
    if fx < 0.0 || fy < 0.0 || fx >= nx as f64 || fy >= ny as f64 {
        return None;
    }
    Some(fy as usize * nx + fx as usize)
}

fn neighbours8(
    i: usize,
    nx: usize,
    ny: usize,
    cell: f64,
    diag: f64,
) -> impl Iterator<Item = (usize, f64)> {
    let (x, y) = ((i % nx) as isize, (i / nx) as isize);
    const STEPS: [(isize, isize); 8] = [
        (1, 0),
        (-1, 0),
        (0, 1),
        (0, -1),
        (1, 1),
        (1, -1),
        (-1, 1),
        (-1, -1),
    ];
    STEPS.into_iter().filter_map(move |(dx, dy)| {
        let (jx, jy) = (x + dx, y + dy);
        (jx >= 0 && jy >= 0 && (jx as usize) < nx && (jy as usize) < ny).then(|| {
            (
                jy as usize * nx + jx as usize,
                if dx != 0 && dy != 0 { diag } else { cell },
            )
        })
    })
}

/// Index of the path segment holding arc length `s` (the following one at a vertex).
fn segment_at(cum: &[f64], s: f64) -> usize {
    let last = cum.len().saturating_sub(2);
    let k = cum.partition_point(|c| *c <= s).saturating_sub(1);
    k.min(last)
}

fn point_at(path: &[Point2], cum: &[f64], s: f64) -> Point2 {
    let k = segment_at(cum, s);
    let len = cum[k + 1] - cum[k];
    let t = if len > 0.0 {
        ((s - cum[k]) / len).clamp(0.0, 1.0)
    } else {
        0.0
    };
    path[k] + (path[k + 1] - path[k]) * t
}
