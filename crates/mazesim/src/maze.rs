//! The maze: board size, walls, holes, start, goal region and the printed path (metres).
//!
//! A [`Maze`] read by [`Maze::from_toml_str`], [`Maze::load`] or [`Maze::builtin`] (or
//! deserialised with serde) is valid: they check the file and name the file, the field and the
//! fault. Its fields are public, so a maze edited in code is checked where it is used
//! ([`Maze::validate`], called by [`crate::sim::Simulator::new`] and
//! [`crate::distance::DistanceTable::new`]).
//! The border of the playing field is a wall all round; it is not listed in the file
//! (see [`Maze::border_walls`]).
//!
//! The file format (version [`FORMAT_VERSION`]) is described with an example in the crate README.

use crate::error::MazeError;
use crate::geometry::{Point2, Vec2};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The maze file format version this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// Marble radius assumed when a file does not give one (a 12 mm steel ball), metres.
pub const DEFAULT_MARBLE_RADIUS: f64 = 0.006;

/// Thickness of the frame round the playing field, metres. Its inner faces are the field's edges.
pub const BORDER_THICKNESS: f64 = 0.01;

/// Slack for checks on hand-written coordinates (a wall flush with the border is on the board).
const TOLERANCE: f64 = 1e-9;

/// The longest side a maze may have, metres. The paper's board is 28 cm by 23 cm; a side of
/// kilometres would only make the simulator's grids (the distance table's 2 mm cells, the
/// physics clearance grid) allocate without end.
pub const MAX_BOARD_SIDE: f64 = 2.0;

/// The most path points a maze may have. The paper's boards need a few dozen; the checks compare
/// every path segment with every wall and hole, so a file of a million points (still under the
/// size limit) would keep a loader busy for hours.
pub const MAX_ELEMENTS: usize = 4096;

/// The most walls, and the most holes, a maze may have. The paper's boards have at most 6 walls
/// and 9 holes; every cell of the distance table and every millimetre a controller samples
/// measures each of them, so thousands would stall every simulator and every game for minutes.
pub const MAX_OBSTACLES: usize = 256;

/// A straight wall: a rectangle whose centre line runs from `a` to `b`, `thickness` wide
/// (metres). The ends are square and sit at `a` and `b`: the wall does not reach past them, so two
/// walls meeting in a corner should overlap by half a thickness.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// One end of the wall's centre line.
    pub a: Point2,
    /// The other end of the wall's centre line.
    pub b: Point2,
    /// Full thickness, metres.
    pub thickness: f64,
}

impl Wall {
    /// Unit vector from `a` to `b`.
    pub fn direction(&self) -> Vec2 {
        (self.b - self.a).normalize()
    }

    /// Length of the centre line, metres.
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }

    /// The wall's centre point.
    pub fn center(&self) -> Point2 {
        nalgebra::center(&self.a, &self.b)
    }

    /// The rectangle's four corners, counter-clockwise.
    pub fn corners(&self) -> [Point2; 4] {
        let d = self.direction();
        let n = Vec2::new(-d.y, d.x) * (self.thickness / 2.0);
        [self.a - n, self.b - n, self.b + n, self.a + n]
    }

    /// Euclidean distance from `p` to the wall's rectangle (0 inside it).
    pub fn distance_to_point(&self, p: Point2) -> f64 {
        let d = self.direction();
        let r = p - self.a;
        let u = r.dot(&d);
        let v = d.x * r.y - d.y * r.x;
        let du = (-u).max(u - self.length()).max(0.0);
        let dv = (v.abs() - self.thickness / 2.0).max(0.0);
        du.hypot(dv)
    }

    /// Euclidean distance from the segment `p`–`q` to the wall's rectangle (0 when they touch).
    pub fn distance_to_segment(&self, p: Point2, q: Point2) -> f64 {
        let c = self.corners();
        let mut best = self.distance_to_point(p).min(self.distance_to_point(q));
        for i in 0..4 {
            let (e0, e1) = (c[i], c[(i + 1) % 4]);
            best = best.min(segment_segment_distance(p, q, e0, e1));
        }
        best
    }
}

/// A hole the marble can fall into (metres).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hole {
    /// Centre of the hole.
    pub center: Point2,
    /// Radius of the hole's rim.
    pub radius: f64,
}

/// The goal region: the game ends when the marble's centre is inside it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Centre of the goal region.
    pub center: Point2,
    /// Radius of the goal region.
    pub radius: f64,
}

/// A valid maze. Construct with [`Maze::from_toml_str`], [`Maze::load`] or [`Maze::builtin`];
/// one deserialised with serde is checked as a maze file is. (The fields are public, so a maze
/// edited in code is checked where it is used: [`crate::sim::Simulator::new`] and
/// [`crate::distance::DistanceTable::new`] validate it.)
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MazeFields")]
pub struct Maze {
    /// Human-readable name.
    pub name: String,
    /// Playing field width (x), metres.
    pub width: f64,
    /// Playing field height (y), metres.
    pub height: f64,
    /// Interior walls (the border is implicit, see [`Maze::border_walls`]).
    pub walls: Vec<Wall>,
    /// Holes.
    pub holes: Vec<Hole>,
    /// Where the marble starts, at rest.
    pub start: Point2,
    /// The goal region.
    pub goal: Goal,
    /// The path printed on the board, a polyline from `start` to the goal's centre.
    pub path: Vec<Point2>,
    /// Marble radius this maze is laid out for, metres (checks like "start inside a wall" use it).
    pub marble_radius: f64,
}

/// The built-in boards, as files in the maze format, compiled into the crate.
const BUILTINS: [(&str, &str); 3] = [
    ("A", include_str!("../mazes/a.toml")),
    ("B", include_str!("../mazes/b.toml")),
    ("tutorial", include_str!("../mazes/tutorial.toml")),
];

const BUILTIN_NAMES: [&str; 3] = ["A", "B", "tutorial"];

/// Largest maze file [`Maze::load`] reads, bytes (16 MiB; the built-in boards are under 3 kB).
pub const MAX_MAZE_FILE_BYTES: u64 = 16 << 20;

impl Maze {
    /// Parse and check a maze file's text. `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Maze, MazeError> {
        // The version is read first, on its own, so a file of another version is reported as such
        // and not as a list of keys this version does not know.
        let table: toml::Table = toml::from_str(text).map_err(|e| parse_error(origin, &e))?;
        match table.get("version") {
            None => {
                return Err(MazeError::Parse {
                    origin: origin.to_string(),
                    message: "missing field `version`".to_string(),
                });
            }
            Some(toml::Value::Integer(v)) if *v == i64::from(FORMAT_VERSION) => {}
            Some(v) => {
                return Err(MazeError::Version {
                    origin: origin.to_string(),
                    found: v.to_string(),
                    supported: FORMAT_VERSION,
                });
            }
        }
        let file: MazeFile = toml::from_str(text).map_err(|e| parse_error(origin, &e))?;
        let maze = file.into_maze();
        maze.validate_as(origin)?;
        Ok(maze)
    }

    /// Read and check a maze file: a regular file of at most [`MAX_MAZE_FILE_BYTES`].
    pub fn load(path: &Path) -> Result<Maze, MazeError> {
        use std::io::Read;
        let origin = path.display().to_string();
        let io = |source| MazeError::Io {
            origin: origin.clone(),
            source,
        };
        let refuse = |what: String| io(std::io::Error::new(std::io::ErrorKind::InvalidData, what));
        // Asked before opening: opening a FIFO blocks until a writer comes, and a device such as
        // /dev/zero never ends (callers from Python hold the GIL meanwhile).
        if !std::fs::metadata(path).map_err(io)?.is_file() {
            return Err(refuse("not a regular file".into()));
        }
        let mut text = String::new();
        std::fs::File::open(path)
            .map_err(io)?
            .take(MAX_MAZE_FILE_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(io)?;
        if text.len() as u64 > MAX_MAZE_FILE_BYTES {
            return Err(refuse(format!(
                "larger than {MAX_MAZE_FILE_BYTES} bytes, which no maze needs"
            )));
        }
        Maze::from_toml_str(&text, &origin)
    }

    /// A built-in board: `"A"` (the default, like the paper's software maze), `"B"` (another
    /// layout, for transfer) or `"tutorial"` (a small board). Case-insensitive.
    pub fn builtin(name: &str) -> Result<Maze, MazeError> {
        let text = BUILTINS
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, t)| *t)
            .ok_or_else(|| MazeError::UnknownBuiltin {
                name: name.to_string(),
                known: BUILTIN_NAMES.join(", "),
            })?;
        Maze::from_toml_str(text, &format!("builtin:{name}"))
    }

    /// The names [`Maze::builtin`] accepts, the default first.
    pub fn builtin_names() -> &'static [&'static str] {
        &BUILTIN_NAMES
    }

    /// A built-in board when `name_or_path` names one, else the maze file at that path.
    pub fn resolve(name_or_path: &str) -> Result<Maze, MazeError> {
        if BUILTIN_NAMES
            .iter()
            .any(|n| n.eq_ignore_ascii_case(name_or_path))
        {
            Maze::builtin(name_or_path)
        } else {
            Maze::load(Path::new(name_or_path))
        }
    }

    /// The maze in the file format; [`Maze::from_toml_str`] reads it back to an equal maze.
    pub fn to_toml_string(&self) -> String {
        let file = MazeFile::from_maze(self);
        // A struct of numbers, strings and arrays always serialises; the fallback keeps this total.
        toml::to_string(&file).unwrap_or_else(|e| format!("# cannot serialise maze: {e}\n"))
    }

    /// Check the maze: what [`Maze::from_toml_str`] checks, with origin `maze:<name>`.
    pub fn validate(&self) -> Result<(), MazeError> {
        self.validate_as(&format!("maze:{}", self.name))
    }

    /// The frame round the field: bottom, right, top, left. Each is [`BORDER_THICKNESS`] thick and
    /// lies just outside the field, its inner face on the field's edge; they overlap at the corners.
    pub fn border_walls(&self) -> [Wall; 4] {
        let (w, h, t) = (self.width, self.height, BORDER_THICKNESS);
        let wall = |ax, ay, bx, by| Wall {
            a: Point2::new(ax, ay),
            b: Point2::new(bx, by),
            thickness: t,
        };
        [
            wall(-t, -t / 2.0, w + t, -t / 2.0),
            wall(w + t / 2.0, -t, w + t / 2.0, h + t),
            wall(w + t, h + t / 2.0, -t, h + t / 2.0),
            wall(-t / 2.0, h + t, -t / 2.0, -t),
        ]
    }

    /// The border walls followed by the interior walls. Index `i >= 4` is `walls[i - 4]`.
    pub fn all_walls(&self) -> Vec<Wall> {
        let mut all = self.border_walls().to_vec();
        all.extend_from_slice(&self.walls);
        all
    }

    /// Length of the printed path, metres.
    pub fn path_length(&self) -> f64 {
        self.path.windows(2).map(|s| (s[1] - s[0]).norm()).sum()
    }

    /// True when a marble centred at `p` overlaps no wall (border included) and is not over a hole.
    pub fn is_free(&self, p: Point2) -> bool {
        let r = self.marble_radius;
        p.x >= r
            && p.y >= r
            && p.x <= self.width - r
            && p.y <= self.height - r
            && self.walls.iter().all(|w| w.distance_to_point(p) >= r)
            && self.holes.iter().all(|h| (p - h.center).norm() >= h.radius)
    }

    fn validate_as(&self, origin: &str) -> Result<(), MazeError> {
        let bad = |field: String, fault: String| MazeError::Invalid {
            origin: origin.to_string(),
            field,
            fault,
        };
        for (field, side) in [("width", self.width), ("height", self.height)] {
            positive(side).map_err(|f| bad(field.into(), f))?;
            if side > MAX_BOARD_SIDE {
                return Err(bad(
                    field.into(),
                    format!("{side} m is larger than a board can be here ({MAX_BOARD_SIDE} m)"),
                ));
            }
        }
        for (field, count, most) in [
            ("walls", self.walls.len(), MAX_OBSTACLES),
            ("holes", self.holes.len(), MAX_OBSTACLES),
            ("path", self.path.len(), MAX_ELEMENTS),
        ] {
            if count > most {
                return Err(bad(
                    field.into(),
                    format!("{count} entries, more than a maze may have ({most})"),
                ));
            }
        }
        positive(self.marble_radius).map_err(|f| bad("marble_radius".into(), f))?;
        let r = self.marble_radius;
        if 2.0 * r >= self.width.min(self.height) {
            return Err(bad(
                "marble_radius".into(),
                format!("a marble of radius {r} m does not fit on the board"),
            ));
        }
        let on_board = |p: Point2| {
            p.x >= -TOLERANCE
                && p.y >= -TOLERANCE
                && p.x <= self.width + TOLERANCE
                && p.y <= self.height + TOLERANCE
        };

        for (i, w) in self.walls.iter().enumerate() {
            finite_point(w.a).map_err(|f| bad(format!("walls[{i}].a"), f))?;
            finite_point(w.b).map_err(|f| bad(format!("walls[{i}].b"), f))?;
            positive(w.thickness).map_err(|f| bad(format!("walls[{i}].thickness"), f))?;
            if w.length() <= 0.0 {
                return Err(bad(
                    format!("walls[{i}]"),
                    "a and b are the same point (zero length)".into(),
                ));
            }
            if let Some(c) = w.corners().into_iter().find(|c| !on_board(*c)) {
                return Err(bad(
                    format!("walls[{i}]"),
                    format!(
                        "the wall is off the board: its corner ({:.4}, {:.4}) lies outside the field \
                         0..{} x 0..{} m",
                        c.x, c.y, self.width, self.height
                    ),
                ));
            }
        }

        for (i, h) in self.holes.iter().enumerate() {
            finite_point(h.center).map_err(|f| bad(format!("holes[{i}].center"), f))?;
            positive(h.radius).map_err(|f| bad(format!("holes[{i}].radius"), f))?;
            if !on_board(h.center) {
                return Err(bad(
                    format!("holes[{i}].center"),
                    "the hole's centre is off the board".into(),
                ));
            }
        }

        finite_point(self.start).map_err(|f| bad("start".into(), f))?;
        self.check_marble_spot(self.start)
            .map_err(|f| bad("start".into(), f))?;

        finite_point(self.goal.center).map_err(|f| bad("goal.center".into(), f))?;
        positive(self.goal.radius).map_err(|f| bad("goal.radius".into(), f))?;
        if !on_board(self.goal.center) {
            return Err(bad(
                "goal.center".into(),
                "the goal is off the board".into(),
            ));
        }
        let start_to_goal = (self.start - self.goal.center).norm();
        if start_to_goal <= self.goal.radius {
            return Err(bad(
                "start".into(),
                format!(
                    "the start is inside the goal region ({start_to_goal:.4} m from its centre, \
                     radius {}): the game would be won before it began",
                    self.goal.radius
                ),
            ));
        }

        if self.path.len() < 2 {
            return Err(bad(
                "path".into(),
                format!("needs at least 2 points, found {}", self.path.len()),
            ));
        }
        for (i, p) in self.path.iter().enumerate() {
            finite_point(*p).map_err(|f| bad(format!("path[{i}]"), f))?;
        }
        if self.path_length() <= 0.0 {
            return Err(bad("path".into(), "has zero length".into()));
        }
        let first = self.path[0];
        if (first - self.start).norm() > r {
            return Err(bad(
                "path[0]".into(),
                format!(
                    "the path must begin at the start; it begins {:.4} m away",
                    (first - self.start).norm()
                ),
            ));
        }
        let last_i = self.path.len() - 1;
        if (self.path[last_i] - self.goal.center).norm() > self.goal.radius {
            return Err(bad(
                format!("path[{last_i}]"),
                "the path must end inside the goal region".into(),
            ));
        }
        let border = self.border_walls();
        const SIDES: [&str; 4] = ["bottom", "right", "top", "left"];
        for (i, s) in self.path.windows(2).enumerate() {
            let field = format!("path[{i}]..path[{}]", i + 1);
            for (j, w) in border.iter().enumerate() {
                let d = w.distance_to_segment(s[0], s[1]);
                if d < r {
                    return Err(bad(
                        field,
                        format!(
                            "the path comes within {d:.4} m of the {} edge of the board, closer than the \
                             marble radius {r} m",
                            SIDES[j]
                        ),
                    ));
                }
            }
            for (j, w) in self.walls.iter().enumerate() {
                let d = w.distance_to_segment(s[0], s[1]);
                if d < r {
                    return Err(bad(
                        field,
                        format!(
                            "the path crosses walls[{j}]: it comes within {d:.4} m of it, closer than the \
                             marble radius {r} m"
                        ),
                    ));
                }
            }
            for (j, h) in self.holes.iter().enumerate() {
                let d = point_segment_distance(h.center, s[0], s[1]);
                if d < h.radius {
                    return Err(bad(
                        field,
                        format!(
                            "the path passes over holes[{j}] ({d:.4} m from its centre, rim radius {})",
                            h.radius
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Why a marble could not rest at `p` (it overlaps a wall or the border, or is over a hole).
    fn check_marble_spot(&self, p: Point2) -> Result<(), String> {
        let r = self.marble_radius;
        if p.x < r || p.y < r || p.x > self.width - r || p.y > self.height - r {
            return Err(format!(
                "({:.4}, {:.4}) is off the board or closer to its edge than the marble radius {r} m",
                p.x, p.y
            ));
        }
        for (j, w) in self.walls.iter().enumerate() {
            let d = w.distance_to_point(p);
            if d < r {
                return Err(format!(
                    "the marble there is inside walls[{j}] ({d:.4} m from it, radius {r} m)"
                ));
            }
        }
        for (j, h) in self.holes.iter().enumerate() {
            let d = (p - h.center).norm();
            if d < h.radius {
                return Err(format!(
                    "the marble there is over holes[{j}] ({d:.4} m from its centre)"
                ));
            }
        }
        Ok(())
    }
}

fn parse_error(origin: &str, e: &toml::de::Error) -> MazeError {
    MazeError::Parse {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    }
}

fn positive(v: f64) -> Result<(), String> {
    if v.is_nan() {
        Err("is NaN".into())
    } else if !v.is_finite() {
        Err(format!("is {v}, not a finite number"))
    } else if v <= 0.0 {
        Err(format!("is {v}; it must be positive"))
    } else {
        Ok(())
    }
}

fn finite_point(p: Point2) -> Result<(), String> {
    if p.x.is_finite() && p.y.is_finite() {
        Ok(())
    } else {
        Err(format!("({}, {}) is not a finite point", p.x, p.y))
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub fn point_segment_distance(p: Point2, a: Point2, b: Point2) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

fn cross(u: Vec2, v: Vec2) -> f64 {
    u.x * v.y - u.y * v.x
}

/// Distance between the segments `p`–`q` and `a`–`b` (0 when they cross).
pub fn segment_segment_distance(p: Point2, q: Point2, a: Point2, b: Point2) -> f64 {
    let d1 = cross(q - p, a - p);
    let d2 = cross(q - p, b - p);
    let d3 = cross(b - a, p - a);
    let d4 = cross(b - a, q - a);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return 0.0;
    }
    point_segment_distance(p, a, b)
        .min(point_segment_distance(q, a, b))
        .min(point_segment_distance(a, p, q))
        .min(point_segment_distance(b, p, q))
}

/// A maze as serde reads it, validated before it becomes a [`Maze`].
#[derive(Deserialize)]
struct MazeFields {
    name: String,
    width: f64,
    height: f64,
    walls: Vec<Wall>,
    holes: Vec<Hole>,
    start: Point2,
    goal: Goal,
    path: Vec<Point2>,
    marble_radius: f64,
}

impl TryFrom<MazeFields> for Maze {
    type Error = MazeError;

    fn try_from(f: MazeFields) -> Result<Self, MazeError> {
        let maze = Maze {
            name: f.name,
            width: f.width,
            height: f.height,
            walls: f.walls,
            holes: f.holes,
            start: f.start,
            goal: f.goal,
            path: f.path,
            marble_radius: f.marble_radius,
        };
        maze.validate()?;
        Ok(maze)
    }
}

// ---- the file format -------------------------------------------------------------------------

fn default_marble_radius() -> f64 {
    DEFAULT_MARBLE_RADIUS
}

/// One maze file, as written by hand. Field order matters for writing TOML: plain values first.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MazeFile {
    version: u32,
    name: String,
    width: f64,
    height: f64,
    #[serde(default = "default_marble_radius")]
    marble_radius: f64,
    start: [f64; 2],
    path: Vec<[f64; 2]>,
    goal: GoalFile,
    #[serde(default)]
    walls: Vec<WallFile>,
    #[serde(default)]
    holes: Vec<HoleFile>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalFile {
    center: [f64; 2],
    radius: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WallFile {
    a: [f64; 2],
    b: [f64; 2],
    thickness: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct HoleFile {
    center: [f64; 2],
    radius: f64,
}

fn pt(p: [f64; 2]) -> Point2 {
    Point2::new(p[0], p[1])
}

fn arr(p: Point2) -> [f64; 2] {
    [p.x, p.y]
}

impl MazeFile {
    fn into_maze(self) -> Maze {
        Maze {
            name: self.name,
            width: self.width,
            height: self.height,
            walls: self
                .walls
                .iter()
                .map(|w| Wall {
                    a: pt(w.a),
                    b: pt(w.b),
                    thickness: w.thickness,
                })
                .collect(),
            holes: self
                .holes
                .iter()
                .map(|h| Hole {
                    center: pt(h.center),
                    radius: h.radius,
                })
                .collect(),
            start: pt(self.start),
            goal: Goal {
                center: pt(self.goal.center),
                radius: self.goal.radius,
            },
            path: self.path.into_iter().map(pt).collect(),
            marble_radius: self.marble_radius,
        }
    }

    fn from_maze(m: &Maze) -> MazeFile {
        MazeFile {
            version: FORMAT_VERSION,
            name: m.name.clone(),
            width: m.width,
            height: m.height,
            marble_radius: m.marble_radius,
            start: arr(m.start),
            path: m.path.iter().copied().map(arr).collect(),
            goal: GoalFile {
                center: arr(m.goal.center),
                radius: m.goal.radius,
            },
            walls: m
                .walls
                .iter()
                .map(|w| WallFile {
                    a: arr(w.a),
                    b: arr(w.b),
                    thickness: w.thickness,
                })
                .collect(),
            holes: m
                .holes
                .iter()
                .map(|h| HoleFile {
                    center: arr(h.center),
                    radius: h.radius,
                })
                .collect(),
        }
    }
}
