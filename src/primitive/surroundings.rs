//! What a marble centred at a point has around it: how far it can roll in a direction before it
//! touches a wall, whether a wall runs beside it, and where the corner or the wall end along that
//! wall lies. The primitives take their end locations from here (paper, Section II-A: "the
//! location of local features currently available, such as wall ends and corners, are used to
//! identify the end location for the Roll Off Wall and Roll To Corner primitives").
//!
//! Walls are the maze's rectangles (border included) and the queries are exact distance-field
//! queries on them: the gap between the marble and the nearest wall is a 1-Lipschitz function of
//! the centre, so a ray is followed by sphere tracing (each step as long as the gap) and ends on
//! the contact to within [`CONTACT_TOLERANCE`].

use mazesim::geometry::{Direction4, Point2, Vec2};
use mazesim::maze::{Hole, Maze, Wall};

/// How close to a wall a traced ray stops, metres.
pub const CONTACT_TOLERANCE: f64 = 1e-5;

/// Step along a wall when looking for its end, metres.
const SCAN_STEP: f64 = 0.0005;

/// How far into the side wall, beyond the marble's contact point, the wall-end probe looks, metres.
const END_PROBE_DEPTH: f64 = 0.001;

/// The probe counts as past the wall's end when it is this clear of every wall, metres.
const END_PROBE_CLEAR: f64 = 0.0005;

/// The walls and holes of one maze, for marble-sized geometric queries.
#[derive(Clone, Debug)]
pub struct Surroundings {
    walls: Vec<Wall>,
    holes: Vec<Hole>,
    radius: f64,
    width: f64,
    height: f64,
}

impl Surroundings {
    /// The surroundings of `maze` for its marble radius.
    pub fn new(maze: &Maze) -> Surroundings {
        Surroundings {
            walls: maze.all_walls(),
            holes: maze.holes.clone(),
            radius: maze.marble_radius,
            width: maze.width,
            height: maze.height,
        }
    }

    /// The marble radius the queries use, metres.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The paper's "within 2·BALL_RADIUS": a wall whose gap to the marble is at most this is
    /// beside it, metres.
    pub fn beside_range(&self) -> f64 {
        2.0 * self.radius
    }

    /// The holes.
    pub fn holes(&self) -> &[Hole] {
        &self.holes
    }

    /// Gap between the surface of a marble centred at `p` and the nearest wall, metres (negative
    /// when it overlaps a wall).
    pub fn gap(&self, p: Point2) -> f64 {
        self.walls
            .iter()
            .map(|w| w.distance_to_point(p))
            .fold(f64::INFINITY, f64::min)
            - self.radius
    }

    /// How far the marble centre can move from `p` along the unit vector `dir` before the marble
    /// touches a wall, at most `max`, metres. 0 when it already touches one in that direction.
    ///
    /// A wall the marble already touches but moves along or away from is left out: walls are
    /// convex, so such a wall can never stop it (sphere tracing alone would stall on it).
    pub fn free_travel(&self, p: Point2, dir: Vec2, max: f64) -> f64 {
        let mut active = Vec::with_capacity(self.walls.len());
        for w in &self.walls {
            let d0 = w.distance_to_point(p) - self.radius;
            if d0 < CONTACT_TOLERANCE {
                let d1 = w.distance_to_point(p + dir * CONTACT_TOLERANCE) - self.radius;
                if d1 < d0 - CONTACT_TOLERANCE * 1e-3 {
                    return 0.0;
                }
                continue;
            }
            active.push(w);
        }
        let gap = |q: Point2| {
            active
                .iter()
                .map(|w| w.distance_to_point(q))
                .fold(f64::INFINITY, f64::min)
                - self.radius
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

    /// The gap to a wall on `side` of `p` (the free travel toward `side`), when it is at most the
    /// paper's 2·BALL_RADIUS.
    pub fn wall_beside(&self, p: Point2, side: Direction4) -> Option<f64> {
        let range = self.beside_range();
        let t = self.free_travel(p, side.unit(), range + CONTACT_TOLERANCE);
        (t <= range).then_some(t)
    }

    /// Where the marble touching the wall on `side` of `p` would be: `p` moved toward `side` until
    /// it touches, when a wall is beside.
    pub fn on_wall(&self, p: Point2, side: Direction4) -> Option<Point2> {
        self.wall_beside(p, side).map(|t| p + side.unit() * t)
    }

    /// Rolling from `p` along `forward` with the wall on `side` beside it: the corner the marble
    /// stops in (touching the wall ahead while the side wall is still beside), if the side wall
    /// lasts until the wall ahead. The point is where the marble centre rests, touching the side
    /// wall (when one is beside at `p`) and the wall ahead.
    pub fn corner_ahead(&self, p: Point2, forward: Direction4, side: Direction4) -> Option<Point2> {
        let start = self.on_wall(p, side)?;
        let reach = self.free_travel(start, forward.unit(), self.width.max(self.height));
        if let Some(end) = self.end_along(start, forward, side, reach)
            && end < reach
        {
            return None;
        }
        let stop = start + forward.unit() * reach;
        // Settle against the side wall too (the wall ahead may not be square to it).
        let settle = self.free_travel(stop, side.unit(), self.beside_range());
        Some(stop + side.unit() * settle)
    }

    /// Rolling from `p` along `forward` with the wall on `side` beside it: where the marble's
    /// centre passes the end of that wall (the side wall no longer within 2·BALL_RADIUS), if the
    /// wall ends before a wall ahead stops the marble. The point is on the marble's line along
    /// the wall, where its centre passes the wall's end face.
    pub fn wall_end_ahead(
        &self,
        p: Point2,
        forward: Direction4,
        side: Direction4,
    ) -> Option<Point2> {
        let start = self.on_wall(p, side)?;
        let reach = self.free_travel(start, forward.unit(), self.width.max(self.height));
        let end = self.end_along(start, forward, side, reach)?;
        Some(start + forward.unit() * end)
    }

    /// First distance along `forward` from `start` (at most `reach`) where the marble's centre
    /// has passed the end face of the wall on `side`: the spot just beyond its contact point is
    /// clear of walls.
    fn end_along(
        &self,
        start: Point2,
        forward: Direction4,
        side: Direction4,
        reach: f64,
    ) -> Option<f64> {
        let f = forward.unit();
        let probe = side.unit() * (self.radius + END_PROBE_DEPTH);
        let mut t = 0.0;
        while t <= reach {
            let c = start + f * t + probe;
            let d = self
                .walls
                .iter()
                .map(|w| w.distance_to_point(c))
                .fold(f64::INFINITY, f64::min);
            if d > END_PROBE_CLEAR {
                return Some(t);
            }
            t += SCAN_STEP;
        }
        None
    }

    /// The two walls a marble at `p` lies against, as the directions toward them (first the one
    /// of the x axis), when it touches (within `tolerance`) one wall along x and one along y.
    pub fn corner_at(&self, p: Point2, tolerance: f64) -> Option<(Direction4, Direction4)> {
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
    /// wall (sampled every millimetre).
    pub fn segment_clear(&self, a: Point2, b: Point2, margin: f64) -> bool {
        let n = ((b - a).norm() / 0.001).ceil().max(1.0) as usize;
        (0..=n).all(|k| self.gap(a + (b - a) * (k as f64 / n as f64)) >= margin)
    }

    /// Distance from the marble centre at `p` to the nearest hole's rim, metres (the marble falls
    /// when this becomes negative); infinite with no holes.
    pub fn hole_margin(&self, p: Point2) -> f64 {
        self.holes
            .iter()
            .map(|h| (p - h.center).norm() - h.radius)
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 20 cm × 15 cm field with one wall across the middle from the left edge to x = 0.12.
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
"#;
        Maze::from_toml_str(text, "t").unwrap()
    }

    #[test]
    fn free_travel_stops_on_contact() {
        let s = Surroundings::new(&field());
        // Up from y = 0.10 to the top border: the centre stops one radius below y = 0.15.
        let t = s.free_travel(Point2::new(0.05, 0.10), Direction4::PosY.unit(), 1.0);
        assert!((t - (0.15 - 0.006 - 0.10)).abs() < 1e-4, "{t}");
        // Down onto the wall's top face at y = 0.0775.
        let t = s.free_travel(Point2::new(0.05, 0.10), Direction4::NegY.unit(), 1.0);
        assert!((t - (0.10 - 0.0775 - 0.006)).abs() < 1e-4, "{t}");
    }

    #[test]
    fn corner_and_wall_end() {
        let s = Surroundings::new(&field());
        let on_wall = Point2::new(0.05, 0.0835);
        // Left along the wall's top: the corner with the left border.
        let c = s
            .corner_ahead(on_wall, Direction4::NegX, Direction4::NegY)
            .unwrap();
        assert!((c - Point2::new(0.006, 0.0835)).norm() < 5e-4, "{c}");
        assert!(
            s.wall_end_ahead(on_wall, Direction4::NegX, Direction4::NegY)
                .is_none()
        );
        // Right along it: its end at x = 0.12, no corner.
        let e = s
            .wall_end_ahead(on_wall, Direction4::PosX, Direction4::NegY)
            .unwrap();
        assert!(
            (e.x - 0.12).abs() < 1e-3 && (e.y - 0.0835).abs() < 5e-4,
            "{e}"
        );
        assert!(
            s.corner_ahead(on_wall, Direction4::PosX, Direction4::NegY)
                .is_none()
        );
        // No wall beside in open space.
        assert!(
            s.wall_beside(Point2::new(0.16, 0.10), Direction4::NegY)
                .is_none()
        );
        assert_eq!(
            s.corner_at(c, 1e-3),
            Some((Direction4::NegX, Direction4::NegY))
        );
    }
}
