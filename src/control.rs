//! A simple built-in player: follow the printed path.
//!
//! [`PathFollower`] aims at a *look-ahead point* on the printed path
//! ([`DistanceTable::point_ahead`] of the observed position), asks for a velocity toward it of at
//! most [`PathFollowerParams::speed`], and tilts the board to close the velocity error within
//! [`PathFollowerParams::response_time`] — a PD on the board angles in disguise: the position
//! error is the P term, the observed velocity the D term. Inverting the physics' in-plane gravity
//! (`a = 5/7·g·sin θ`) turns the wanted acceleration into angles.
//!
//! It needs no learning and is no match for the paper's learners; it usually reaches the goal on
//! the built-in boards, slowly. It sees only what the robot sees ([`Observation`]).

use mazesim::distance::DistanceTable;
use mazesim::game::GameResult;
use mazesim::geometry::{BoardAngles, Vec2};
use mazesim::physics::ROLLING_FACTOR;
use mazesim::sim::{Observation, Simulator};
use mazesim::units::G;

/// The path follower's tuning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathFollowerParams {
    /// How far along the path the aim point is, metres (default 2.5 cm).
    pub lookahead: f64,
    /// Fastest velocity asked for, m/s (default 4 cm/s, below the paper's robot after practice).
    pub speed: f64,
    /// Time to close a velocity error, s (default 0.25 s).
    pub response_time: f64,
    /// Largest angle commanded, radians (default 6°: gentle, so the marble is not flung into holes).
    pub max_tilt: f64,
}

impl Default for PathFollowerParams {
    fn default() -> Self {
        PathFollowerParams {
            lookahead: 0.025,
            speed: 0.04,
            response_time: 0.25,
            max_tilt: 6f64.to_radians(),
        }
    }
}

/// Follows the printed path (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathFollower {
    /// Tuning.
    pub params: PathFollowerParams,
}

impl PathFollower {
    /// A follower with `params`.
    pub fn new(params: PathFollowerParams) -> Self {
        PathFollower { params }
    }

    /// The board command for what the robot sees now.
    pub fn command(&self, obs: &Observation, table: &DistanceTable) -> BoardAngles {
        let p = &self.params;
        let aim = table.point_ahead(obs.position, p.lookahead);
        let to_aim = aim - obs.position;
        let dist = to_aim.norm();
        let wanted = if dist > 1e-9 {
            to_aim * (p.speed * (dist / p.lookahead).min(1.0) / dist)
        } else {
            Vec2::zeros()
        };
        let accel = (wanted - obs.velocity) / p.response_time;
        let per_radian = ROLLING_FACTOR * G;
        let angle = |a: f64| {
            (a / per_radian)
                .clamp(-1.0, 1.0)
                .asin()
                .clamp(-p.max_tilt, p.max_tilt)
        };
        BoardAngles::new(angle(accel.x), angle(accel.y))
    }

    /// Play `sim`'s current game to its end and return the result.
    pub fn play(&self, sim: &mut Simulator) -> GameResult {
        while !sim.is_done() {
            let command = self.command(&sim.observation(), sim.distance_table());
            sim.step(command);
        }
        sim.result()
    }
}
