//! The local representation of the paper's Section II (Fig. 3-4, Table I): what a marble would see
//! looking forward (the desired movement direction), left, reverse and right, plus its velocity
//! and the board angles in that frame.
//!
//! Features are found with parry2d queries (ray casts, point and support queries) against shapes
//! of the walls and holes built once in a [`MazeGeometry`]; the distance table's grid is not used.
//!
//! # What each direction records
//!
//! Let `r` be the marble radius, `p` its centre and `d` the direction looked in.
//!
//! **Forward and reverse**: what a marble moving from `p` along `d` meets first within
//! [`LOOK_RANGE`] of its centre:
//! - [`Feature::Hole`] when a hole is on the way before any wall: the marble's disc, moved along
//!   the ray, would overlap the hole's rim;
//! - [`Feature::Corner`] when it meets a wall and, stopped against that wall, has another wall on
//!   its left or right within [`CORNER_GAP`] of its surface (it could roll into the corner);
//! - [`Feature::Wall`] when it meets a wall that makes no corner there;
//! - [`Feature::Nothing`] otherwise.
//!
//! **Left and right** (the side rule): when a wall lies on that side within [`SIDE_WALL_GAP`]
//! (= 2·BALL_RADIUS) of the marble's surface, the feature found *along that wall in the desired
//! direction* is recorded with it, looking up to [`LOOK_RANGE`] ahead; whichever comes first of
//! - [`Feature::WallEnd`]: the wall's face ends (no wall continues it beside the marble's line),
//! - [`Feature::WallCorner`]: the forward wall the marble would stop against, the side wall running
//!   up to it,
//! - [`Feature::WallHole`]: a hole a marble rolling ahead while touching that wall would overlap,
//!
//! and [`Feature::Wall`] when none of them lies within range. With no wall that close, the side
//! records (first match): [`Feature::Hole`] when a hole lies on that side within [`SIDE_RANGE`] of
//! the centre before any wall; [`Feature::WallEdge`] when a wall *ends beside the marble*: a corner
//! of a wall's rectangle lies on that side, laterally within `r + SIDE_WALL_GAP` of the centre and
//! within `2r` of it along the desired direction (the marble has just rolled past a wall's end, or
//! is about to reach one); [`Feature::Wall`] when a wall lies on that side within [`SIDE_RANGE`];
//! else [`Feature::Nothing`]. [`Feature::WallEnd`] is computed only for the sides, as in the paper.
//!
//! These rules give Table I's rows for the five marble positions of Fig. 4 (see the
//! `features_table1` test).

use crate::geometry::{BoardAngles, Direction4, Point2, Vec2};
use crate::maze::Maze;
use parry2d::math::{Pose, Real, Vector};
use parry2d::query::{PointQuery, Ray, RayCast};
use parry2d::shape::{Ball, Cuboid, SupportMap};
use serde::{Deserialize, Serialize};

/// How far forward, backward and along a side wall the features are looked for, metres (from the
/// marble's centre).
pub const LOOK_RANGE: f64 = 0.10;

/// How far to the sides holes and walls are seen, metres (from the marble's centre).
pub const SIDE_RANGE: f64 = 0.05;

/// The stopped marble makes a corner with a wall at most this far from its surface, metres.
pub const CORNER_GAP: f64 = 0.03;

/// The side rule's reach, in marble radii: a wall within `2·r` of the marble's surface is "seen on
/// the side" (paper: "within 2*BALL_RADIUS").
pub const SIDE_WALL_GAP_RADII: f64 = 2.0;

/// Continuation walls of a side face (walls meeting end to end) followed at most this many times.
const MAX_FACE_PIECES: usize = 16;

/// How close to a wall the marble-sized queries ([`MazeGeometry::free_travel`] and those built on
/// it) stop a traced marble, metres.
pub const CONTACT_TOLERANCE: f64 = 1e-5;

/// A marble touching a wall moves into it when the cosine between its direction and the wall's
/// outward normal is below minus this; otherwise the wall cannot stop it.
const INTO_WALL_COSINE: f64 = 1e-3;

/// How far behind the face a marble rolls along another wall may lie and still continue that face
/// for [`MazeGeometry::wall_end_along`], metres beyond the marble's radius: walls set back further
/// leave a step the marble rolls off.
const FLUSH_DEPTH: f64 = 0.0015;

/// The side rule's reach for the default 6 mm marble, metres (`SIDE_WALL_GAP_RADII · r`).
pub const SIDE_WALL_GAP: f64 = SIDE_WALL_GAP_RADII * crate::maze::DEFAULT_MARBLE_RADIUS;

/// One direction's feature: Table I's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
pub enum Feature {
    /// Nothing within range.
    Nothing,
    /// A wall.
    Wall,
    /// A corner: the wall met makes a corner with another.
    Corner,
    /// A hole.
    Hole,
    /// Side only: a wall beside the marble that ends ahead ("Wall/End").
    WallEnd,
    /// Side only: a wall that ends right beside the marble ("Wall Edge").
    WallEdge,
    /// Side only: a wall beside the marble running into a corner ahead ("Wall/Corner").
    WallCorner,
    /// Side only: a wall beside the marble with a hole along it ahead ("Wall/Hole").
    WallHole,
}

impl Feature {
    /// All values, in declaration order.
    pub const ALL: [Feature; 8] = [
        Feature::Nothing,
        Feature::Wall,
        Feature::Corner,
        Feature::Hole,
        Feature::WallEnd,
        Feature::WallEdge,
        Feature::WallCorner,
        Feature::WallHole,
    ];

    /// The paper's name, as printed in Table I.
    pub fn paper_name(self) -> &'static str {
        match self {
            Feature::Nothing => "Nothing",
            Feature::Wall => "Wall",
            Feature::Corner => "Corner",
            Feature::Hole => "Hole",
            Feature::WallEnd => "Wall/End",
            Feature::WallEdge => "Wall Edge",
            Feature::WallCorner => "Wall/Corner",
            Feature::WallHole => "Wall/Hole",
        }
    }
}

impl std::fmt::Display for Feature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.paper_name())
    }
}

/// The features seen in the four directions of the local frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LocalFeatures {
    /// Along the desired movement direction.
    pub forward: Feature,
    /// 90° counter-clockwise of forward.
    pub left: Feature,
    /// Opposite forward.
    pub reverse: Feature,
    /// 90° clockwise of forward.
    pub right: Feature,
}

impl LocalFeatures {
    /// Forward, left, reverse, right: Table I's column order.
    pub fn as_array(&self) -> [Feature; 4] {
        [self.forward, self.left, self.reverse, self.right]
    }

    /// How many of the four directions carry the same feature in both (0..=4). The policy's
    /// feature *difference* is `1 - matches / 4`.
    pub fn matches(&self, other: &LocalFeatures) -> usize {
        self.as_array()
            .iter()
            .zip(other.as_array())
            .filter(|(a, b)| **a == *b)
            .count()
    }
}

/// The local frame: forward is the desired movement direction, left 90° counter-clockwise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LocalFrame {
    /// The desired movement direction.
    pub forward: Direction4,
}

impl LocalFrame {
    /// The frame whose forward axis is `forward`.
    pub fn new(forward: Direction4) -> Self {
        LocalFrame { forward }
    }

    /// The left direction, in board terms.
    pub fn left(&self) -> Direction4 {
        self.forward.left()
    }

    /// The reverse direction, in board terms.
    pub fn reverse(&self) -> Direction4 {
        self.forward.reverse()
    }

    /// The right direction, in board terms.
    pub fn right(&self) -> Direction4 {
        self.forward.right()
    }

    /// A board-frame vector (velocity, displacement) as (forward, left) components.
    pub fn vector_to_local(&self, v: Vec2) -> Vec2 {
        self.forward.to_local(v)
    }

    /// A (forward, left) vector back in board coordinates.
    pub fn vector_to_board(&self, v: Vec2) -> Vec2 {
        self.forward.to_board(v)
    }

    /// Board angles as (forward, left) slopes: `x` positive makes the marble roll forward, `y`
    /// positive makes it roll left. Exact for the four wall-parallel frames, where this is a
    /// relabelling with signs.
    pub fn angles_to_local(&self, a: BoardAngles) -> BoardAngles {
        BoardAngles::from_vec(self.forward.to_local(a.as_vec()))
    }

    /// Local (forward, left) angles back to the board's (x, y).
    pub fn angles_to_board(&self, a: BoardAngles) -> BoardAngles {
        BoardAngles::from_vec(self.forward.to_board(a.as_vec()))
    }
}

/// Everything the local representation records for one moment: the features, and the marble's
/// velocity and the board angles in the local frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LocalState {
    /// The frame (the desired movement direction).
    pub frame: LocalFrame,
    /// The four features.
    pub features: LocalFeatures,
    /// Marble velocity as (forward, left), m/s.
    pub velocity: Vec2,
    /// Board angles as (forward, left) slopes, radians.
    pub angles: BoardAngles,
}

/// The local state of a marble at `p` with velocity `v` on a board at `angles`, moving toward
/// `forward`.
pub fn local_state(
    geometry: &MazeGeometry,
    p: Point2,
    v: Vec2,
    angles: BoardAngles,
    forward: Direction4,
) -> LocalState {
    let frame = LocalFrame::new(forward);
    LocalState {
        frame,
        features: local_features(geometry, p, forward),
        velocity: frame.vector_to_local(v),
        angles: frame.angles_to_local(angles),
    }
}

/// The features seen from `p` with desired movement direction `forward` (rules in the module docs).
pub fn local_features(geometry: &MazeGeometry, p: Point2, forward: Direction4) -> LocalFeatures {
    LocalFeatures {
        forward: geometry.ahead_feature(p, forward),
        left: geometry.side_feature(p, forward, forward.left()),
        reverse: geometry.ahead_feature(p, forward.reverse()),
        right: geometry.side_feature(p, forward, forward.right()),
    }
}

/// A wall as parry2d sees it.
#[derive(Clone, Debug)]
struct WallShape {
    shape: Cuboid,
    pose: Pose,
    corners: [Point2; 4],
}

/// A hole as parry2d sees it, and the same hole grown by the marble radius (the marble's disc
/// overlaps the rim when its centre is inside the grown ball).
#[derive(Clone, Debug)]
struct HoleShape {
    rim: Ball,
    grown: Ball,
    pose: Pose,
}

/// Parry2d shapes of a maze's walls (border first, as in [`Maze::all_walls`]) and holes, with the
/// queries the features and the primitives need. Build once per maze.
///
/// Two families of queries share the shapes:
/// - the local features' ([`local_features`], [`MazeGeometry::corner_ahead`],
///   [`MazeGeometry::wall_end_ahead`]): what the marble *sees* within [`LOOK_RANGE`], by ray casts
///   from its centre;
/// - the marble-sized contact queries ([`MazeGeometry::free_travel`], [`MazeGeometry::wall_beside`],
///   [`MazeGeometry::corner_along`], [`MazeGeometry::wall_end_along`],
///   [`MazeGeometry::walls_touching`], ...): where the marble's disc *goes*, by sphere tracing on
///   the walls' distance field, with no range limit. The primitives' applicability and end
///   locations are built on these.
///
/// Both measure a wall's face end the same way (its extreme point along the direction of travel,
/// following walls that continue it).
#[derive(Clone, Debug)]
pub struct MazeGeometry {
    walls: Vec<WallShape>,
    holes: Vec<HoleShape>,
    marble_radius: f64,
    /// The board's larger side: no free travel is longer, metres.
    extent: f64,
    /// The board's width and height, metres.
    size: (f64, f64),
}

// ---- the one place where nalgebra (f64) meets parry2d's math types --------------------------

fn to_parry(v: Vec2) -> Vector {
    Vector::new(v.x as Real, v.y as Real)
}

fn point_to_parry(p: Point2) -> Vector {
    to_parry(p.coords)
}

fn from_parry(v: Vector) -> Vec2 {
    Vec2::new(f64::from(v.x), f64::from(v.y))
}

fn ray(p: Point2, dir: Vec2) -> Ray {
    Ray::new(point_to_parry(p), to_parry(dir))
}

// ----------------------------------------------------------------------------------------------

impl MazeGeometry {
    /// The shapes of `maze`'s walls (border included) and holes.
    pub fn new(maze: &Maze) -> MazeGeometry {
        let walls = maze
            .all_walls()
            .iter()
            .map(|w| {
                let d = w.b - w.a;
                let c = w.center();
                WallShape {
                    shape: Cuboid::new(Vector::new(
                        (w.length() / 2.0) as Real,
                        (w.thickness / 2.0) as Real,
                    )),
                    pose: Pose::new(point_to_parry(c), d.y.atan2(d.x) as Real),
                    corners: w.corners(),
                }
            })
            .collect();
        let holes = maze
            .holes
            .iter()
            .map(|h| HoleShape {
                rim: Ball::new(h.radius as Real),
                grown: Ball::new((h.radius + maze.marble_radius) as Real),
                pose: Pose::from_translation(point_to_parry(h.center)),
            })
            .collect();
        MazeGeometry {
            walls,
            holes,
            marble_radius: maze.marble_radius,
            extent: maze.width.max(maze.height),
            size: (maze.width, maze.height),
        }
    }

    /// The marble radius the geometry was built for, metres.
    pub fn marble_radius(&self) -> f64 {
        self.marble_radius
    }

    /// The first wall the ray from `p` along `dir` (any non-zero vector) meets within `max` metres:
    /// (distance, wall index as in [`Maze::all_walls`]). A `p` inside a wall meets it at 0.
    pub fn ray_to_wall(&self, p: Point2, dir: Vec2, max: f64) -> Option<(f64, usize)> {
        let n = dir.norm();
        if !(n > 0.0 && n.is_finite() && max > 0.0) {
            return None;
        }
        let r = ray(p, dir / n);
        self.walls
            .iter()
            .enumerate()
            .filter_map(|(i, w)| {
                w.shape
                    .cast_ray(&w.pose, &r, max as Real, true)
                    .map(|t| (f64::from(t), i))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The first hole a marble moving from `p` along `dir` would overlap (its disc touching the
    /// rim) within `max` metres of travel: (distance travelled, hole index).
    pub fn ray_to_hole(&self, p: Point2, dir: Vec2, max: f64) -> Option<(f64, usize)> {
        let n = dir.norm();
        if !(n > 0.0 && n.is_finite() && max > 0.0) {
            return None;
        }
        let r = ray(p, dir / n);
        self.holes
            .iter()
            .enumerate()
            .filter_map(|(i, h)| {
                h.grown
                    .cast_ray(&h.pose, &r, max as Real, true)
                    .map(|t| (f64::from(t), i))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// The hole whose rim, grown by `margin` metres, holds `p`. With `margin = 0` this is the fall
    /// rule: the marble falls once its centre is over the rim.
    pub fn hole_at(&self, p: Point2, margin: f64) -> Option<usize> {
        let q = point_to_parry(p);
        self.holes.iter().position(|h| {
            h.rim.contains_point(&h.pose, q)
                || f64::from(h.rim.distance_to_point(&h.pose, q, true)) < margin
        })
    }

    /// Where a marble moving from `p` along `dir` would come to rest in a corner: stopped by the
    /// first wall within [`LOOK_RANGE`], with another wall beside it within [`CORNER_GAP`] of its
    /// surface (the nearer side if both). The marble's centre touching both walls.
    pub fn corner_ahead(&self, p: Point2, dir: Direction4) -> Option<Point2> {
        let r = self.marble_radius;
        let (t, _) = self.ray_to_wall(p, dir.unit(), LOOK_RANGE)?;
        let stop = p + dir.unit() * (t - r).max(0.0);
        [dir.left(), dir.right()]
            .into_iter()
            .filter_map(|s| {
                self.ray_to_wall(stop, s.unit(), r + CORNER_GAP)
                    .map(|(ts, _)| (ts, s))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(ts, s)| stop + s.unit() * (ts - r).max(0.0))
    }

    /// Where the wall on `side` of a marble at `p` ends, looking along `dir` (up to [`LOOK_RANGE`]):
    /// the spot where a marble touching that wall is level with the end of its face. `None` when no
    /// wall lies on that side within the side rule's reach, its face runs on beyond the range, or a
    /// wall across the way stops the marble first.
    /// Walls meeting end to end count as one face.
    pub fn wall_end_ahead(&self, p: Point2, dir: Direction4, side: Direction4) -> Option<Point2> {
        let (e, lateral) = self.side_face_end(p, dir, side)?;
        let rolling = p + side.unit() * (lateral - self.marble_radius).max(0.0);
        // A wall across the way before the end makes a corner, not an end to roll off.
        let blocked = self
            .ray_to_wall(rolling, dir.unit(), LOOK_RANGE)
            .is_some_and(|(t, _)| t - self.marble_radius < e);
        (e <= LOOK_RANGE && !blocked).then(|| rolling + dir.unit() * e)
    }

    // ---- marble-sized contact queries ------------------------------------------------------

    /// Gap between the surface of a marble centred at `p` and the nearest wall, metres (negative
    /// when it overlaps a wall).
    pub fn wall_gap(&self, p: Point2) -> f64 {
        let q = point_to_parry(p);
        self.walls
            .iter()
            .map(|w| f64::from(w.shape.distance_to_point(&w.pose, q, true)))
            .fold(f64::INFINITY, f64::min)
            - self.marble_radius
    }

    /// How far the marble centre can move from `p` along the unit vector `dir` before the marble
    /// touches a wall, at most `max`, metres. 0 when it already touches one in that direction.
    ///
    /// Sphere tracing: the gap to the nearest wall is a 1-Lipschitz function of the centre, so
    /// each step is as long as the gap and the trace ends on the contact to within
    /// [`CONTACT_TOLERANCE`]. A wall the marble already touches but moves along or away from is
    /// left out: walls are convex, so such a wall can never stop it (tracing would stall on it).
    /// A wall ahead whose face is flush with the one the marble rolls along (walls meeting end
    /// to end) still stops it at the junction, where the marble comes within the tolerance of
    /// its corner; the built-in boards have no such junctions.
    pub fn free_travel(&self, p: Point2, dir: Vec2, max: f64) -> f64 {
        let r = self.marble_radius;
        let q = point_to_parry(p);
        let mut active = Vec::with_capacity(self.walls.len());
        for w in &self.walls {
            let proj = w.shape.project_point(&w.pose, q, true);
            if proj.is_inside {
                // A centre inside a wall: no direction leads deeper, as in the distance field.
                continue;
            }
            let away = p - Point2::from(from_parry(proj.point));
            if away.norm() - r < CONTACT_TOLERANCE {
                if away.dot(&dir) < -INTO_WALL_COSINE * away.norm() {
                    return 0.0;
                }
                continue;
            }
            active.push(w);
        }
        let gap = |c: Point2| {
            let c = point_to_parry(c);
            active
                .iter()
                .map(|w| f64::from(w.shape.distance_to_point(&w.pose, c, true)))
                .fold(f64::INFINITY, f64::min)
                - r
        };
        let mut t = 0.0;
        for _ in 0..10_000 {
            let g = gap(p + dir * t);
            if g < CONTACT_TOLERANCE || t >= max {
                break;
            }
            t += g;
        }
        t.min(max)
    }

    /// The gap to a wall on `side` of `p` (the free travel toward `side`), when it is within the
    /// side rule's reach (the paper's 2·BALL_RADIUS, [`SIDE_WALL_GAP_RADII`]).
    pub fn wall_beside(&self, p: Point2, side: Direction4) -> Option<f64> {
        let range = self.beside_range();
        let t = self.free_travel(p, side.unit(), range + CONTACT_TOLERANCE);
        (t <= range).then_some(t)
    }

    /// The side rule's reach as a gap between the marble's surface and a wall, metres.
    pub fn beside_range(&self) -> f64 {
        SIDE_WALL_GAP_RADII * self.marble_radius
    }

    /// Where the marble touching the wall on `side` of `p` would be: `p` moved toward `side` until
    /// it touches, when a wall is beside.
    pub fn on_wall(&self, p: Point2, side: Direction4) -> Option<Point2> {
        self.wall_beside(p, side).map(|t| p + side.unit() * t)
    }

    /// Rolling from `p` along `forward` with the wall on `side` beside it (moved onto that wall):
    /// the marble's start, how far it can roll before a wall ahead stops it, and how far along
    /// `forward` the side wall's face runs.
    fn roll_along(
        &self,
        p: Point2,
        forward: Direction4,
        side: Direction4,
    ) -> Option<(Point2, f64, f64)> {
        let start = self.on_wall(p, side)?;
        let reach = self.free_travel(start, forward.unit(), self.extent);
        let flush = self.marble_radius + FLUSH_DEPTH;
        // A marble touching the wall only past its end (on its rounded corner) has no face
        // beside it any more: the face has ended where it is.
        let end = self
            .ray_to_wall(start, side.unit(), flush)
            .map_or(0.0, |(_, wall)| {
                self.face_end(start, forward, side, wall, flush, reach)
            });
        Some((start, reach, end))
    }

    /// Rolling from `p` along `forward` with the wall on `side` beside it: the corner the marble
    /// stops in (touching the wall ahead while the side wall is still beside), if the side wall
    /// lasts until the wall ahead. The point is where the marble centre rests, touching the side
    /// wall (when one is beside at `p`) and the wall ahead. No range limit. When a wall is beside,
    /// this or [`MazeGeometry::wall_end_along`] answers, both only for a marble wedged where the
    /// face has already ended (it can roll no further and is past the end).
    pub fn corner_along(&self, p: Point2, forward: Direction4, side: Direction4) -> Option<Point2> {
        let (start, reach, end) = self.roll_along(p, forward, side)?;
        if end < reach {
            return None;
        }
        let stop = start + forward.unit() * reach;
        // Settle against the side wall too (the wall ahead may not be square to it).
        let settle = self.free_travel(stop, side.unit(), self.beside_range());
        Some(stop + side.unit() * settle)
    }

    /// Rolling from `p` along `forward` with the wall on `side` beside it: where the marble's
    /// centre passes the end of that wall's face, if it ends before a wall ahead stops the
    /// marble. The point is on the marble's line along the wall, level with the face's end. A
    /// wall continues the face when it lies at most 1.5 mm behind it; one set further back leaves
    /// a step the marble rolls off. No range limit (unlike [`MazeGeometry::wall_end_ahead`]).
    pub fn wall_end_along(
        &self,
        p: Point2,
        forward: Direction4,
        side: Direction4,
    ) -> Option<Point2> {
        let (start, reach, end) = self.roll_along(p, forward, side)?;
        (end <= reach).then(|| start + forward.unit() * end)
    }

    /// Whether both ends of a segment lie on the board (within a marble radius of its edge, for
    /// a position measured a little off it), so the segment is finite and no longer than the
    /// board's diagonal: the bound callers put on per-millimetre sampling along it.
    pub fn could_lie_on_board(&self, a: Point2, b: Point2) -> bool {
        let m = self.marble_radius;
        let on = |p: Point2| {
            (-m..=self.size.0 + m).contains(&p.x) && (-m..=self.size.1 + m).contains(&p.y)
        };
        on(a) && on(b)
    }

    /// The two walls a marble at `p` lies against, as the directions toward them (first the one
    /// of the x axis), when it touches (within `tolerance`) one wall along x and one along y.
    pub fn walls_touching(&self, p: Point2, tolerance: f64) -> Option<(Direction4, Direction4)> {
        let touching = |d: Direction4| {
            self.free_travel(p, d.unit(), tolerance + CONTACT_TOLERANCE) <= tolerance
        };
        let x = [Direction4::PosX, Direction4::NegX]
            .into_iter()
            .find(|d| touching(*d))?;
        let y = [Direction4::PosY, Direction4::NegY]
            .into_iter()
            .find(|d| touching(*d))?;
        Some((x, y))
    }

    /// True when the segment from `a` to `b` keeps a marble at least `margin` clear of every
    /// wall (sampled every millimetre). A segment with an end off the board (or not finite) is
    /// not clear: it is refused at once, where sampling a position a faulty sensor put a
    /// kilometre off would take a billion steps.
    pub fn segment_clear(&self, a: Point2, b: Point2, margin: f64) -> bool {
        if !self.could_lie_on_board(a, b) {
            return false;
        }
        let n = ((b - a).norm() / 0.001).ceil().max(1.0) as usize;
        (0..=n).all(|k| self.wall_gap(a + (b - a) * (k as f64 / n as f64)) >= margin)
    }

    /// Distance from the marble centre at `p` to the nearest hole's rim, metres (the marble falls
    /// when this becomes negative); infinite with no holes.
    pub fn hole_margin(&self, p: Point2) -> f64 {
        let q = point_to_parry(p);
        self.holes
            .iter()
            .map(|h| {
                let proj = h.rim.project_point(&h.pose, q, false);
                let d = (p - Point2::from(from_parry(proj.point))).norm();
                if proj.is_inside { -d } else { d }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Side-rule reach for this geometry's marble, centre to wall, metres.
    fn side_reach(&self) -> f64 {
        self.marble_radius * (1.0 + SIDE_WALL_GAP_RADII)
    }

    /// For the wall on `side` within the side rule's reach: how far along `dir` its face runs
    /// (following walls that continue it), and its lateral distance from `p`'s centre.
    fn side_face_end(&self, p: Point2, dir: Direction4, side: Direction4) -> Option<(f64, f64)> {
        let reach = self.side_reach();
        let (lateral, wall) = self.ray_to_wall(p, side.unit(), reach)?;
        Some((
            self.face_end(p, dir, side, wall, reach, LOOK_RANGE),
            lateral,
        ))
    }

    /// How far along `dir` from `p` the face of `wall` (on `side`) runs, following the walls that
    /// continue it: a wall met within `reach` of `p`'s line toward `side` just past a piece's end
    /// carries the face on. Never negative; the search stops once beyond `limit`.
    fn face_end(
        &self,
        p: Point2,
        dir: Direction4,
        side: Direction4,
        mut wall: usize,
        reach: f64,
        limit: f64,
    ) -> f64 {
        let d = to_parry(dir.unit());
        let mut end = 0.0_f64;
        for _ in 0..MAX_FACE_PIECES {
            let w = &self.walls[wall];
            let far = from_parry(w.shape.support_point(&w.pose, d));
            end = end.max((Point2::from(far) - p).dot(&dir.unit()));
            if end > limit {
                break;
            }
            // Just past this piece's end: does another wall carry the face on?
            let probe = p + dir.unit() * (end + 1e-4);
            match self.ray_to_wall(probe, side.unit(), reach) {
                Some((_, next)) if next != wall => wall = next,
                _ => break,
            }
        }
        end
    }

    /// Forward / reverse feature along `dir` (module docs).
    fn ahead_feature(&self, p: Point2, dir: Direction4) -> Feature {
        let wall = self.ray_to_wall(p, dir.unit(), LOOK_RANGE);
        let hole = self.ray_to_hole(p, dir.unit(), LOOK_RANGE);
        match (wall, hole) {
            (_, Some((th, _))) if wall.is_none_or(|(tw, _)| th < tw - self.marble_radius) => {
                Feature::Hole
            }
            (Some(_), _) => {
                if self.corner_ahead(p, dir).is_some() {
                    Feature::Corner
                } else {
                    Feature::Wall
                }
            }
            (None, _) => Feature::Nothing,
        }
    }

    /// Left / right feature on `side`, with desired direction `forward` (module docs).
    fn side_feature(&self, p: Point2, forward: Direction4, side: Direction4) -> Feature {
        let r = self.marble_radius;
        if let Some((end, lateral)) = self.side_face_end(p, forward, side) {
            // The marble rolling ahead while touching this wall.
            let rolling = p + side.unit() * (lateral - r).max(0.0);
            let corner = self
                .ray_to_wall(rolling, forward.unit(), LOOK_RANGE)
                .map(|(t, _)| (t - r).max(0.0));
            let hole = self
                .ray_to_hole(rolling, forward.unit(), LOOK_RANGE)
                .map(|(t, _)| t);
            let mut first: Option<(f64, Feature)> = None;
            for (at, f) in [
                ((end <= LOOK_RANGE).then_some(end), Feature::WallEnd),
                (corner, Feature::WallCorner),
                (hole, Feature::WallHole),
            ] {
                if let Some(at) = at
                    && first.is_none_or(|(best, _)| at < best)
                {
                    first = Some((at, f));
                }
            }
            return first.map_or(Feature::Wall, |(_, f)| f);
        }
        let wall = self.ray_to_wall(p, side.unit(), SIDE_RANGE);
        if let Some((th, _)) = self.ray_to_hole(p, side.unit(), SIDE_RANGE)
            && wall.is_none_or(|(tw, _)| th < tw)
        {
            return Feature::Hole;
        }
        if self.wall_edge_beside(p, forward, side) {
            return Feature::WallEdge;
        }
        if wall.is_some() {
            Feature::Wall
        } else {
            Feature::Nothing
        }
    }

    /// A corner of some wall's rectangle lies on `side`, laterally within the side rule's reach of
    /// the centre (beyond the marble's own radius) and within 2r along `forward`.
    fn wall_edge_beside(&self, p: Point2, forward: Direction4, side: Direction4) -> bool {
        let r = self.marble_radius;
        let reach = self.side_reach();
        // The region beside the marble, as a parry cuboid, tested against the walls' corners.
        let half = Vec2::new(2.0 * r, (reach - r) / 2.0);
        let center = p + side.unit() * ((reach + r) / 2.0);
        let along = forward.unit();
        let region = Cuboid::new(to_parry(half));
        let pose = Pose::new(point_to_parry(center), along.y.atan2(along.x) as Real);
        self.walls.iter().any(|w| {
            w.corners
                .iter()
                .any(|c| region.contains_point(&pose, point_to_parry(*c)))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 20 cm × 15 cm field (6 mm marble) with one wall across the middle from the left edge to
    /// x = 0.12 (its top face at y = 0.0775), a second wall continuing it up to x = 0.16 with its
    /// top face 3 mm lower (a step the marble rolls off), and one hole.
    fn field() -> Maze {
        let text = r#"
version = 1
name = "t"
width = 0.20
height = 0.15
marble_radius = 0.006
start = [0.02, 0.10]
path = [[0.02, 0.10], [0.18, 0.10], [0.18, 0.03]]
goal = { center = [0.18, 0.03], radius = 0.01 }
[[walls]]
a = [0.0, 0.075]
b = [0.12, 0.075]
thickness = 0.005
[[walls]]
a = [0.12, 0.072]
b = [0.16, 0.072]
thickness = 0.005
[[holes]]
center = [0.10, 0.03]
radius = 0.008
"#;
        Maze::from_toml_str(text, "t").unwrap()
    }

    /// Marble centre resting on the first walls' top face.
    const ON_WALL_Y: f64 = 0.0775 + 0.006;

    #[test]
    fn free_travel_stops_on_contact_and_ignores_walls_it_leaves() {
        let g = MazeGeometry::new(&field());
        // Up from y = 0.10 to the top border: the centre stops one radius below y = 0.15.
        let t = g.free_travel(Point2::new(0.05, 0.10), Direction4::PosY.unit(), 1.0);
        assert!((t - (0.15 - 0.006 - 0.10)).abs() < 1e-4, "{t}");
        // Down onto the wall's top face.
        let t = g.free_travel(Point2::new(0.05, 0.10), Direction4::NegY.unit(), 1.0);
        assert!((t - (0.10 - ON_WALL_Y)).abs() < 1e-4, "{t}");
        // Resting on the wall: into it is blocked, along it and away from it are not.
        let on = Point2::new(0.05, ON_WALL_Y);
        assert_eq!(g.free_travel(on, Direction4::NegY.unit(), 1.0), 0.0);
        let along = g.free_travel(on, Direction4::NegX.unit(), 1.0);
        assert!((along - (0.05 - 0.006)).abs() < 1e-4, "{along}");
        assert!(g.free_travel(on, Direction4::PosY.unit(), 1.0) > 0.05);
        // Never beyond `max`.
        assert_eq!(g.free_travel(on, Direction4::PosY.unit(), 0.01), 0.01);
        // The gap is the surface-to-wall distance.
        assert!(g.wall_gap(on).abs() < 1e-6);
        assert!((g.wall_gap(Point2::new(0.05, 0.10)) - (0.10 - ON_WALL_Y)).abs() < 1e-6);
    }

    #[test]
    fn the_side_rule_reaches_two_radii() {
        let g = MazeGeometry::new(&field());
        let near = Point2::new(0.05, ON_WALL_Y + 0.011);
        let t = g.wall_beside(near, Direction4::NegY).unwrap();
        assert!((t - 0.011).abs() < 1e-4, "{t}");
        let contact = g.on_wall(near, Direction4::NegY).unwrap();
        assert!(
            (contact - Point2::new(0.05, ON_WALL_Y)).norm() < 1e-4,
            "{contact}"
        );
        assert_eq!(
            g.wall_beside(Point2::new(0.05, ON_WALL_Y + 0.013), Direction4::NegY),
            None
        );
    }

    #[test]
    fn along_a_wall_a_corner_or_an_end() {
        let g = MazeGeometry::new(&field());
        let on_wall = Point2::new(0.05, ON_WALL_Y);
        // Left along the face: the corner with the left border, no end.
        let c = g
            .corner_along(on_wall, Direction4::NegX, Direction4::NegY)
            .unwrap();
        assert!((c - Point2::new(0.006, ON_WALL_Y)).norm() < 1e-4, "{c}");
        assert_eq!(
            g.wall_end_along(on_wall, Direction4::NegX, Direction4::NegY),
            None
        );
        // Right along it: the wall 3 mm lower from x = 0.12 does not carry the face on, so it
        // ends there.
        let e = g
            .wall_end_along(on_wall, Direction4::PosX, Direction4::NegY)
            .unwrap();
        assert!((e - Point2::new(0.12, ON_WALL_Y)).norm() < 1e-4, "{e}");
        assert_eq!(
            g.corner_along(on_wall, Direction4::PosX, Direction4::NegY),
            None
        );
        // Further out, with no range limit: the lower wall's own end, 16 cm from the left.
        let lower = Point2::new(0.13, 0.0745 + 0.006);
        let e = g
            .wall_end_along(lower, Direction4::PosX, Direction4::NegY)
            .unwrap();
        assert!((e - Point2::new(0.16, lower.y)).norm() < 1e-4, "{e}");
        // The side rule sees the lower wall within 2·r, so the features' end lies further on.
        let seen = g
            .wall_end_ahead(
                Point2::new(0.08, ON_WALL_Y),
                Direction4::PosX,
                Direction4::NegY,
            )
            .unwrap();
        assert!((seen.x - 0.16).abs() < 1e-4, "{seen}");
        // No wall beside in open space: neither.
        let open = Point2::new(0.16, 0.12);
        assert_eq!(
            g.corner_along(open, Direction4::PosX, Direction4::NegY),
            None
        );
        assert_eq!(
            g.wall_end_along(open, Direction4::PosX, Direction4::NegY),
            None
        );
    }

    #[test]
    fn a_marble_past_the_face_has_reached_its_end() {
        let g = MazeGeometry::new(&field());
        // Touching the lower wall's far corner from beyond its end: the face has already ended.
        let past = Point2::new(0.162, 0.0745 + 0.0055);
        let start = g.on_wall(past, Direction4::NegY).unwrap();
        let e = g
            .wall_end_along(past, Direction4::PosX, Direction4::NegY)
            .unwrap();
        assert!((e - start).norm() < 1e-9, "{e} vs {start}");
    }

    #[test]
    fn corners_touching_and_holes() {
        let g = MazeGeometry::new(&field());
        let corner = Point2::new(0.006, ON_WALL_Y);
        assert_eq!(
            g.walls_touching(corner, 1e-3),
            Some((Direction4::NegX, Direction4::NegY))
        );
        assert_eq!(g.walls_touching(Point2::new(0.05, ON_WALL_Y), 1e-3), None);
        // The hole margin is signed: negative once the centre is over the rim.
        assert!((g.hole_margin(Point2::new(0.12, 0.03)) - 0.012).abs() < 1e-6);
        assert!((g.hole_margin(Point2::new(0.104, 0.03)) + 0.004).abs() < 1e-6);
        assert!(g.segment_clear(Point2::new(0.02, 0.10), Point2::new(0.18, 0.10), 0.005));
        assert!(!g.segment_clear(Point2::new(0.05, 0.10), Point2::new(0.05, 0.05), 0.0));
        // A position a faulty sensor put far off the board: refused at once, not sampled.
        assert!(!g.segment_clear(Point2::new(1.0e9, -3.0e8), Point2::new(0.05, 0.10), 0.0));
        assert!(!g.segment_clear(Point2::new(f64::NAN, 0.1), Point2::new(0.05, 0.10), 0.0));
        // Short, but nowhere near the board: not clear either.
        assert!(!g.segment_clear(Point2::new(1.0e9, 0.0), Point2::new(1.0e9 + 0.1, 0.0), 0.0));
    }
}
