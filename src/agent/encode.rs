//! The one place where the robot's state becomes a query for the memory, and a regressed outcome
//! becomes a subgoal.
//!
//! The paper tuned its weights (100 / 1 / 1 global; 10 / 1 / 1 local), its kernel width δ = 10
//! and its β = 1000 for positions in centimetres, velocities in cm/s and board angles in degrees,
//! with rewards in centimetres and seconds. Everything else in the code is SI; this module converts
//! on the way into and out of `mbpolicy`, so the paper's parameters keep their meaning.
//!
//! | representation | continuous part of a point / query | categorical part | outcome |
//! |---|---|---|---|
//! | global | x, y (cm), vx, vy (cm/s), θx, θy (°) | none | end x, y (cm), end vx, vy (cm/s), end θx, θy (°), board frame |
//! | local | v_forward, v_left (cm/s), θ_forward, θ_left (°) | the feature seen forward, left, reverse, right | movement Δforward, Δleft (cm), end v_forward, v_left (cm/s), end θ_forward, θ_left (°), in the start's local frame |
//!
//! The local frame's forward axis is the desired movement direction at the marble (from the
//! distance table), so a local point carries over to any board.

use crate::primitive::{MarbleState, Subgoal};
use mazesim::distance::DistanceTable;
use mazesim::features::{LocalFeatures, MazeGeometry, local_features};
use mazesim::geometry::{BoardAngles, Direction4, Point2, Vec2};
use mazesim::units::{cm_to_m, deg_to_rad, m_to_cm, rad_to_deg};

/// Number of numbers in an outcome vector (both representations).
pub const OUTCOME_DIM: usize = 6;
/// Number of continuous dimensions of a global query.
pub const GLOBAL_DIM: usize = 6;
/// Number of continuous dimensions of a local query.
pub const LOCAL_DIM: usize = 4;
/// Number of categorical features of a local query (the four directions).
pub const LOCAL_FEATURES: usize = 4;

/// Which state representation a query or a data point uses (paper, Sections I-II).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Representation {
    /// Board coordinates: marble position and velocity, board angles.
    Global,
    /// What is seen from the marble: the four-direction features, and velocity and board angles
    /// in the frame of the desired movement direction.
    Local,
}

/// The marble's situation in the local representation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalState {
    /// The desired movement direction (the local frame's forward axis).
    pub forward: Direction4,
    /// The features seen forward, left, reverse and right.
    pub features: LocalFeatures,
    /// Marble velocity in the local frame (forward, left), m/s.
    pub velocity: Vec2,
    /// Board angles in the local frame (forward, left), radians: a positive `x` rolls the marble
    /// forward.
    pub angles: Vec2,
}

impl LocalState {
    /// The local state of a marble state on a maze.
    pub fn of(geometry: &MazeGeometry, distance: &DistanceTable, s: &MarbleState) -> LocalState {
        let forward = distance.desired_direction(s.position);
        LocalState {
            forward,
            features: local_features(geometry, s.position, forward),
            velocity: forward.to_local(s.velocity),
            angles: forward.to_local(s.angles.as_vec()),
        }
    }

    /// The four feature codes in the order forward, left, reverse, right.
    pub fn feature_codes(&self) -> [u8; LOCAL_FEATURES] {
        self.features.as_array().map(|f| f as u8)
    }

    /// The continuous part of the local query.
    pub fn continuous(&self) -> [f64; LOCAL_DIM] {
        [
            m_to_cm(self.velocity.x),
            m_to_cm(self.velocity.y),
            rad_to_deg(self.angles.x),
            rad_to_deg(self.angles.y),
        ]
    }
}

/// The continuous part of the global query of a marble state.
pub fn global_query(s: &MarbleState) -> [f64; GLOBAL_DIM] {
    [
        m_to_cm(s.position.x),
        m_to_cm(s.position.y),
        m_to_cm(s.velocity.x),
        m_to_cm(s.velocity.y),
        rad_to_deg(s.angles.x),
        rad_to_deg(s.angles.y),
    ]
}

/// The outcome of a performance from `start` to `end` in a representation: what the subgoal
/// regression learns.
pub fn outcome(
    rep: Representation,
    start: &MarbleState,
    forward: Direction4,
    end: &MarbleState,
) -> [f64; OUTCOME_DIM] {
    match rep {
        Representation::Global => [
            m_to_cm(end.position.x),
            m_to_cm(end.position.y),
            m_to_cm(end.velocity.x),
            m_to_cm(end.velocity.y),
            rad_to_deg(end.angles.x),
            rad_to_deg(end.angles.y),
        ],
        Representation::Local => {
            let moved = forward.to_local(end.position - start.position);
            let v = forward.to_local(end.velocity);
            let a = forward.to_local(end.angles.as_vec());
            [
                m_to_cm(moved.x),
                m_to_cm(moved.y),
                m_to_cm(v.x),
                m_to_cm(v.y),
                rad_to_deg(a.x),
                rad_to_deg(a.y),
            ]
        }
    }
}

/// The subgoal a regressed outcome stands for, for a marble now at `now` whose local frame has
/// forward axis `forward`. Inverse of [`outcome`].
pub fn subgoal(
    rep: Representation,
    now: &MarbleState,
    forward: Direction4,
    y: &[f64; OUTCOME_DIM],
) -> Subgoal {
    match rep {
        Representation::Global => Subgoal {
            position: Point2::new(cm_to_m(y[0]), cm_to_m(y[1])),
            velocity: Vec2::new(cm_to_m(y[2]), cm_to_m(y[3])),
            angles: BoardAngles::new(deg_to_rad(y[4]), deg_to_rad(y[5])),
        },
        Representation::Local => Subgoal {
            position: now.position + forward.to_board(Vec2::new(cm_to_m(y[0]), cm_to_m(y[1]))),
            velocity: forward.to_board(Vec2::new(cm_to_m(y[2]), cm_to_m(y[3]))),
            angles: BoardAngles::from_vec(
                forward.to_board(Vec2::new(deg_to_rad(y[4]), deg_to_rad(y[5]))),
            ),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(p: (f64, f64), v: (f64, f64), a: (f64, f64)) -> MarbleState {
        MarbleState {
            position: Point2::new(p.0, p.1),
            velocity: Vec2::new(v.0, v.1),
            angles: BoardAngles::new(a.0, a.1),
        }
    }

    #[test]
    fn outcome_and_subgoal_are_inverse_in_both_representations() {
        let start = state((0.10, 0.05), (0.02, -0.01), (0.05, 0.0));
        let end = state((0.14, 0.07), (-0.03, 0.04), (0.01, -0.08));
        for rep in [Representation::Global, Representation::Local] {
            for forward in Direction4::ALL {
                let y = outcome(rep, &start, forward, &end);
                let g = subgoal(rep, &start, forward, &y);
                assert!(
                    (g.position - end.position).norm() < 1e-12,
                    "{rep:?} {forward:?}"
                );
                assert!((g.velocity - end.velocity).norm() < 1e-12);
                assert!((g.angles.as_vec() - end.angles.as_vec()).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn queries_are_in_the_papers_units() {
        let s = state((0.10, 0.05), (0.02, -0.01), (10f64.to_radians(), 0.0));
        let q = global_query(&s);
        assert!((q[0] - 10.0).abs() < 1e-9 && (q[1] - 5.0).abs() < 1e-9);
        assert!((q[2] - 2.0).abs() < 1e-9 && (q[3] + 1.0).abs() < 1e-9);
        assert!((q[4] - 10.0).abs() < 1e-9 && q[5].abs() < 1e-12);
    }
}
