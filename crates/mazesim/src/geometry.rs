//! Plane geometry shared by the maze, the physics and the features: points and vectors in board
//! coordinates (metres; origin at the lower-left corner of the playing field, x to the right, y up,
//! seen from above) and the board's two tilt angles.

use serde::{Deserialize, Serialize};

/// A point on the board, metres.
pub type Point2 = nalgebra::Point2<f64>;
/// A vector in the board plane (a displacement in metres, or a velocity in m/s).
pub type Vec2 = nalgebra::Vector2<f64>;

/// The board's two tilt angles, radians.
///
/// `x` is the slope along the board's x axis: a positive `x` makes the marble roll toward +x.
/// Likewise `y` for the y axis. This is the pair a player commands and the pair the paper calls
/// (θx, θy).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BoardAngles {
    /// Slope along x, radians (positive: the marble rolls toward +x).
    pub x: f64,
    /// Slope along y, radians (positive: the marble rolls toward +y).
    pub y: f64,
}

impl BoardAngles {
    /// The level board.
    pub const LEVEL: BoardAngles = BoardAngles { x: 0.0, y: 0.0 };

    /// Angles from a pair, radians.
    pub const fn new(x: f64, y: f64) -> Self {
        BoardAngles { x, y }
    }

    /// As a vector (x, y), radians.
    pub fn as_vec(self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }

    /// From a vector (x, y), radians.
    pub fn from_vec(v: Vec2) -> Self {
        BoardAngles { x: v.x, y: v.y }
    }

    /// Each angle clamped to `[-limit, limit]`; a NaN angle becomes level (0), so a bad command
    /// can never tilt the board.
    pub fn clamped(self, limit: f64) -> Self {
        let c = |a: f64| {
            if a.is_nan() {
                0.0
            } else {
                a.clamp(-limit, limit)
            }
        };
        BoardAngles {
            x: c(self.x),
            y: c(self.y),
        }
    }

    /// True when both angles are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// The four movement directions parallel and perpendicular to the maze walls (paper, Section II).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
pub enum Direction4 {
    /// Toward +x.
    PosX,
    /// Toward +y.
    PosY,
    /// Toward −x.
    NegX,
    /// Toward −y.
    NegY,
}

impl Direction4 {
    /// All four, counter-clockwise from +x.
    pub const ALL: [Direction4; 4] = [
        Direction4::PosX,
        Direction4::PosY,
        Direction4::NegX,
        Direction4::NegY,
    ];

    /// The unit vector of this direction.
    pub fn unit(self) -> Vec2 {
        match self {
            Direction4::PosX => Vec2::new(1.0, 0.0),
            Direction4::PosY => Vec2::new(0.0, 1.0),
            Direction4::NegX => Vec2::new(-1.0, 0.0),
            Direction4::NegY => Vec2::new(0.0, -1.0),
        }
    }

    /// The direction 90° counter-clockwise: "left" when this one is "forward".
    pub fn left(self) -> Direction4 {
        match self {
            Direction4::PosX => Direction4::PosY,
            Direction4::PosY => Direction4::NegX,
            Direction4::NegX => Direction4::NegY,
            Direction4::NegY => Direction4::PosX,
        }
    }

    /// The direction 90° clockwise: "right" when this one is "forward".
    pub fn right(self) -> Direction4 {
        self.left().reverse()
    }

    /// The opposite direction.
    pub fn reverse(self) -> Direction4 {
        self.left().left()
    }

    /// The direction of the four nearest to `v` (ties broken toward x). `None` for a zero or
    /// non-finite vector.
    pub fn nearest(v: Vec2) -> Option<Direction4> {
        if !(v.x.is_finite() && v.y.is_finite()) || (v.x == 0.0 && v.y == 0.0) {
            return None;
        }
        Some(if v.x.abs() >= v.y.abs() {
            if v.x > 0.0 {
                Direction4::PosX
            } else {
                Direction4::NegX
            }
        } else if v.y > 0.0 {
            Direction4::PosY
        } else {
            Direction4::NegY
        })
    }

    /// Express a board-frame vector in the local frame whose forward axis is this direction:
    /// returns (forward component, left component).
    pub fn to_local(self, v: Vec2) -> Vec2 {
        let f = self.unit();
        let l = self.left().unit();
        Vec2::new(v.dot(&f), v.dot(&l))
    }

    /// Inverse of [`Direction4::to_local`].
    pub fn to_board(self, local: Vec2) -> Vec2 {
        self.unit() * local.x + self.left().unit() * local.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trip() {
        for d in Direction4::ALL {
            let v = Vec2::new(0.3, -0.7);
            let back = d.to_board(d.to_local(v));
            assert!((back - v).norm() < 1e-12);
            assert_eq!(d.reverse().reverse(), d);
            assert_eq!(d.left().right(), d);
            assert_eq!(d.to_local(d.unit()), Vec2::new(1.0, 0.0));
            assert_eq!(d.to_local(d.left().unit()), Vec2::new(0.0, 1.0));
        }
    }

    #[test]
    fn nearest_direction() {
        assert_eq!(
            Direction4::nearest(Vec2::new(1.0, 0.2)),
            Some(Direction4::PosX)
        );
        assert_eq!(
            Direction4::nearest(Vec2::new(0.1, -2.0)),
            Some(Direction4::NegY)
        );
        assert_eq!(Direction4::nearest(Vec2::new(0.0, 0.0)), None);
        assert_eq!(Direction4::nearest(Vec2::new(f64::NAN, 1.0)), None);
    }

    #[test]
    fn clamp_rejects_nan() {
        let a = BoardAngles::new(f64::NAN, 1.0).clamped(0.1);
        assert_eq!(a, BoardAngles::new(0.0, 0.1));
    }
}
