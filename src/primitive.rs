//! The paper's library of behavioural primitives (its *Action Generation* module) and the record of
//! one primitive performance.
//!
//! A primitive is a small controller that tilts the board at the control rate to bring the marble
//! to a [`Subgoal`]: where the marble should end, its velocity there and the board angles at the
//! end. The same [`Performance`] record describes a primitive the teacher or the robot performed
//! and a segment cut from observed play, so learning from observation and from practice store the
//! same thing.

mod control;
mod surroundings;

pub use control::{
    ControlParams, Outcome, Performer, Plan, ROLLING_ACCEL, accel_of, angles_for, perform,
    speed_profile,
};
pub use surroundings::{CONTACT_TOLERANCE, Surroundings};

use mazesim::features::{Feature, LocalFeatures};
use mazesim::geometry::{BoardAngles, Direction4, Point2, Vec2};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The five primitives of the marble maze (paper, Section I, Fig. 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Primitive {
    /// The marble rolls along a wall and stops when it arrives at a corner.
    RollToCorner,
    /// The marble rolls along a wall and then rolls off the end of the wall.
    RollOffWall,
    /// The marble rolls along a wall and is then maneuvered off the wall.
    RollFromWall,
    /// The marble is rolled from one location to another without touching a wall.
    Guide,
    /// The marble is moved into a corner and the board is then almost levelled, so that the next
    /// primitive can move it out of the corner.
    Corner,
}

impl Primitive {
    /// All five, in the order of [`Primitive::index`].
    pub const ALL: [Primitive; 5] = [
        Primitive::RollToCorner,
        Primitive::RollOffWall,
        Primitive::RollFromWall,
        Primitive::Guide,
        Primitive::Corner,
    ];

    /// The paper's name, e.g. "Roll To Corner".
    pub fn name(self) -> &'static str {
        match self {
            Primitive::RollToCorner => "Roll To Corner",
            Primitive::RollOffWall => "Roll Off Wall",
            Primitive::RollFromWall => "Roll From Wall",
            Primitive::Guide => "Guide",
            Primitive::Corner => "Corner",
        }
    }

    /// A stable small integer (0..5) for tables and the policy's stored data points; the position
    /// in [`Primitive::ALL`].
    pub fn index(self) -> u8 {
        match self {
            Primitive::RollToCorner => 0,
            Primitive::RollOffWall => 1,
            Primitive::RollFromWall => 2,
            Primitive::Guide => 3,
            Primitive::Corner => 4,
        }
    }

    /// Inverse of [`Primitive::index`]; `None` for 5 and above.
    pub fn from_index(index: u8) -> Option<Primitive> {
        Primitive::ALL.get(usize::from(index)).copied()
    }

    /// Whether this primitive can be used by a marble at `p` whose desired direction is
    /// `forward` (paper, Section II-A): Roll To Corner needs a wall beside with a corner ahead
    /// along it, Roll Off Wall a wall beside that ends ahead, Roll From Wall a wall beside,
    /// Corner a corner ahead along a wall beside or the marble lying in one; Guide is always
    /// usable.
    pub fn applicable(self, surroundings: &Surroundings, p: Point2, forward: Direction4) -> bool {
        let sides = [forward.left(), forward.right()];
        let beside = || {
            sides
                .into_iter()
                .filter(|s| surroundings.wall_beside(p, *s).is_some())
        };
        match self {
            Primitive::Guide => true,
            Primitive::RollFromWall => beside().next().is_some(),
            Primitive::RollToCorner => {
                beside().any(|s| surroundings.corner_ahead(p, forward, s).is_some())
            }
            Primitive::RollOffWall => {
                beside().any(|s| surroundings.wall_end_ahead(p, forward, s).is_some())
            }
            Primitive::Corner => {
                surroundings.corner_at(p, surroundings.radius()).is_some()
                    || beside().any(|s| surroundings.corner_ahead(p, forward, s).is_some())
            }
        }
    }

    /// Whether this primitive fits the local features seen around the marble (paper, Section
    /// II-A: "if a data point specifies a Roll to Corner primitive and there is no corner
    /// available in the current situation, this data point will not be considered"): Roll To
    /// Corner needs a corner ahead or a wall beside running into one (Wall/Corner); Roll Off Wall
    /// a wall beside that ends (Wall/End, Wall Edge); Roll From Wall any wall beside; Corner a
    /// corner in any direction or a Wall/Corner beside; Guide always fits.
    ///
    /// This is the paper's filter read literally, and it differs from [`Primitive::applicable`]
    /// both ways. Away from a wall it is looser: the forward feature sees a corner up to
    /// [`LOOK_RANGE`](mazesim::features::LOOK_RANGE) (10 cm) ahead, so Roll To Corner fits a
    /// marble in open space heading for one, Corner fits a corner seen in any direction, and Roll
    /// From Wall fits a plain `Wall` on a side beyond 2·BALL_RADIUS (up to
    /// [`SIDE_RANGE`](mazesim::features::SIDE_RANGE)). Along a wall it is stricter: the side
    /// features look only `LOOK_RANGE` ahead, while `applicable` follows the wall with no range
    /// limit ([`MazeGeometry::corner_along`](mazesim::features::MazeGeometry::corner_along),
    /// [`MazeGeometry::wall_end_along`](mazesim::features::MazeGeometry::wall_end_along)): a
    /// corner 20 cm ahead along the wall makes Roll To Corner and Corner applicable, a wall end
    /// there Roll Off Wall, where the side reads a plain `Wall` and none of them fits. The agent
    /// masks with `applicable`, which asks what the controller needs (a wall to roll along, and
    /// the corner or wall end ahead along it, however far): a Roll To Corner chosen in open space
    /// would have no wall to roll along. `fits` stays to show where the two agree (on a wall,
    /// with the corner or the wall end within the look range).
    pub fn fits(self, features: &LocalFeatures) -> bool {
        let sides = [features.left, features.right];
        let wall_beside = |f: &Feature| {
            matches!(
                f,
                Feature::Wall
                    | Feature::WallEnd
                    | Feature::WallEdge
                    | Feature::WallCorner
                    | Feature::WallHole
            )
        };
        match self {
            Primitive::Guide => true,
            Primitive::RollFromWall => sides.iter().any(wall_beside),
            Primitive::RollOffWall => sides
                .iter()
                .any(|f| matches!(f, Feature::WallEnd | Feature::WallEdge)),
            Primitive::RollToCorner => {
                features.forward == Feature::Corner || sides.contains(&Feature::WallCorner)
            }
            Primitive::Corner => {
                features.as_array().contains(&Feature::Corner)
                    || sides.contains(&Feature::WallCorner)
            }
        }
    }

    /// True for the three primitives that roll the marble along a wall first.
    pub fn follows_wall(self) -> bool {
        matches!(
            self,
            Primitive::RollToCorner | Primitive::RollOffWall | Primitive::RollFromWall
        )
    }
}

impl fmt::Display for Primitive {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not one of the five primitives.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "`{0}` is not a primitive (expected one of: Roll To Corner, Roll Off Wall, Roll From Wall, Guide, Corner)"
)]
pub struct UnknownPrimitive(pub String);

impl FromStr for Primitive {
    type Err = UnknownPrimitive;

    /// Accepts the paper's name in any case, with spaces, `_`, `-` or none between words
    /// ("Roll To Corner", "roll_to_corner", "RollToCorner").
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let key: String = s
            .chars()
            .filter(|c| !matches!(c, ' ' | '_' | '-'))
            .flat_map(char::to_lowercase)
            .collect();
        Primitive::ALL
            .into_iter()
            .find(|p| p.name().replace(' ', "").to_lowercase() == key)
            .ok_or_else(|| UnknownPrimitive(s.to_string()))
    }
}

/// The marble and the board at one instant, board frame, SI (m, m/s, rad).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarbleState {
    /// Marble centre, metres.
    pub position: Point2,
    /// Marble velocity, m/s.
    pub velocity: Vec2,
    /// Board angles, radians.
    pub angles: BoardAngles,
}

/// The six numbers of a state, in the order the trace and the recordings name them.
fn six(position: Point2, velocity: Vec2, angles: BoardAngles) -> [f64; 6] {
    [
        position.x, position.y, velocity.x, velocity.y, angles.x, angles.y,
    ]
}

impl MarbleState {
    /// (x, y, vx, vy, angle_x, angle_y).
    pub fn to_array(&self) -> [f64; 6] {
        six(self.position, self.velocity, self.angles)
    }
}

/// What a primitive is asked to achieve (board frame, SI): where the marble should end, its
/// velocity there and the board angles at the end.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Subgoal {
    /// Where the marble should end, metres.
    pub position: Point2,
    /// The marble's velocity at the end, m/s.
    pub velocity: Vec2,
    /// The board angles at the end, radians.
    pub angles: BoardAngles,
}

impl Subgoal {
    /// (x, y, vx, vy, angle_x, angle_y) at the end.
    pub fn to_array(&self) -> [f64; 6] {
        six(self.position, self.velocity, self.angles)
    }

    /// A subgoal to stop at `position` on a level board.
    pub fn at_rest(position: Point2) -> Subgoal {
        Subgoal {
            position,
            velocity: Vec2::zeros(),
            angles: BoardAngles::LEVEL,
        }
    }
}

/// Why a primitive performance ended (paper, Section IV), plus the two ways the game itself can
/// interrupt one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum EndReason {
    /// The subgoal was reached. A segment cut from observed play ends this way at the next
    /// critical event.
    SubgoalReached,
    /// The marble fell into a hole.
    Hole,
    /// The marble left the bounding box that holds the start and the end location.
    OutOfBounds,
    /// Three seconds elapsed.
    Timeout,
    /// The marble reached the final goal.
    Goal,
    /// The game re-placed the marble after 10 s without progress.
    NoProgress,
    /// The game's time limit ran out.
    GameOver,
}

impl EndReason {
    /// Every end reason, in declaration order.
    pub const ALL: [EndReason; 7] = [
        EndReason::SubgoalReached,
        EndReason::Hole,
        EndReason::OutOfBounds,
        EndReason::Timeout,
        EndReason::Goal,
        EndReason::NoProgress,
        EndReason::GameOver,
    ];

    /// True when the game counts a failure (a penalty): a hole or no progress.
    pub fn is_failure(self) -> bool {
        matches!(self, EndReason::Hole | EndReason::NoProgress)
    }

    /// Short lower-case label, e.g. "subgoal", "hole".
    pub fn label(self) -> &'static str {
        match self {
            EndReason::SubgoalReached => "subgoal",
            EndReason::Hole => "hole",
            EndReason::OutOfBounds => "out of bounds",
            EndReason::Timeout => "timeout",
            EndReason::Goal => "goal",
            EndReason::NoProgress => "no progress",
            EndReason::GameOver => "game over",
        }
    }
}

impl fmt::Display for EndReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// One primitive performance: performed by a player (teacher or robot) or cut from observed play
/// by segmentation. Times are game-clock seconds; states are as observed (what the robot sees).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Performance {
    /// Which primitive.
    pub primitive: Primitive,
    /// The subgoal the player aimed at, when known (a segment of observed play only knows its
    /// outcome, `end`).
    pub subgoal: Option<Subgoal>,
    /// Game time at the start, seconds.
    pub start_time: f64,
    /// Game time at the end, seconds.
    pub end_time: f64,
    /// Marble and board at the start.
    pub start: MarbleState,
    /// Marble and board at the end (the outcome).
    pub end: MarbleState,
    /// Why it ended.
    pub end_reason: EndReason,
    /// Decrease of the distance to the goal along the printed path from start to end, metres
    /// (negative when the marble moved away from the goal).
    pub progress: f64,
}

impl Performance {
    /// Duration, seconds.
    pub fn duration(&self) -> f64 {
        self.end_time - self.start_time
    }

    /// The marble's movement from start to end, metres (board frame).
    pub fn movement(&self) -> Vec2 {
        self.end.position - self.start.position
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trips_and_names_parse() {
        for (i, p) in Primitive::ALL.into_iter().enumerate() {
            assert_eq!(usize::from(p.index()), i);
            assert_eq!(Primitive::from_index(p.index()), Some(p));
            assert_eq!(p.name().parse::<Primitive>(), Ok(p));
            assert_eq!(format!("{p:?}").parse::<Primitive>(), Ok(p));
        }
        assert_eq!(Primitive::from_index(5), None);
        assert_eq!(
            "roll_off_wall".parse::<Primitive>(),
            Ok(Primitive::RollOffWall)
        );
        assert!("roll".parse::<Primitive>().is_err());
    }

    #[test]
    fn performance_duration_and_movement() {
        let s = MarbleState {
            position: Point2::new(0.1, 0.1),
            velocity: Vec2::zeros(),
            angles: BoardAngles::LEVEL,
        };
        let e = MarbleState {
            position: Point2::new(0.15, 0.1),
            ..s
        };
        let p = Performance {
            primitive: Primitive::Guide,
            subgoal: Some(Subgoal::at_rest(e.position)),
            start_time: 1.5,
            end_time: 2.25,
            start: s,
            end: e,
            end_reason: EndReason::SubgoalReached,
            progress: 0.05,
        };
        assert!((p.duration() - 0.75).abs() < 1e-12);
        assert!((p.movement() - Vec2::new(0.05, 0.0)).norm() < 1e-12);
        let json = serde_json::to_string(&p).unwrap();
        let back: Performance = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
        assert!(EndReason::Hole.is_failure() && !EndReason::Timeout.is_failure());
    }
}
