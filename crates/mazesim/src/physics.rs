//! The marble on the tilted board, seen from above: a rapier2d world in board coordinates.
//!
//! # Model
//!
//! - **Marble**: a dynamic ball (radius [`MarbleParams::radius`], the mass of a steel sphere) with
//!   continuous collision detection, rotation locked: the in-plane spin of a 2-D ball would let it
//!   "roll" along walls without loss, which a real marble (rolling on the floor, sliding on the wall)
//!   does not do.
//! - **Walls**: fixed cuboids, the border frame included ([`Maze::all_walls`]).
//! - **Gravity in the board plane** from the *actual* board angles:
//!   `a = (5/7)·g·(sin θx, sin θy)`. The 5/7 is the rolling-without-slipping factor of a solid
//!   sphere. Angle coupling: each angle is taken as the slope of its own board axis (the board
//!   surface is `z = −x·tan θx − y·tan θy`), so gravity's component along the x axis is exactly
//!   `g·sin θx` whatever θy is. A gimbal would give `g·sin θx·cos θy` on its inner axis; the
//!   difference is at most 1.5 % at 10°, below everything else this model neglects.
//! - **Rolling resistance**: a deceleration of constant magnitude
//!   [`MarbleParams::rolling_resistance`] against the velocity (a velocity change, never a
//!   reversal), plus a static threshold: a marble at rest stays at rest until the in-plane gravity
//!   exceeds [`MarbleParams::static_threshold`]. So a marble comes to rest on a nearly level board
//!   and in a corner of a slightly tilted one, as on a real board, instead of creeping for ever.
//! - **Walls**: restitution [`MarbleParams::wall_restitution`] (a steel ball on wood bounces
//!   weakly) and a low friction [`MarbleParams::wall_friction`], so a marble pressed against a wall
//!   rolls along it and stops in the corner at its end.
//! - **Holes**: the marble falls when its centre comes within the hole's rim radius of the hole's
//!   centre, tested on the segment travelled in each tick ([`hole_crossed`]), so a fast marble
//!   cannot skip over a hole between two ticks. A marble whose centre passes beyond the rim does
//!   not fall.
//!
//! Rapier works at the millimetre scale here (`length_unit` 0.01, so its slop and prediction
//! distances are a fraction of a millimetre, not centimetres) with one rapier step per physics tick
//! near walls.
//!
//! # Speed: free flight
//!
//! A rapier step costs microseconds even for one ball, most of it collision work that is wasted
//! while the marble is in open space. A clearance grid (2 mm cells, built once per maze) gives a
//! lower bound on the gap between the marble and the nearest wall; when the gap exceeds this
//! tick's travel plus [`FREE_FLIGHT_MARGIN`], the tick is integrated here with the same
//! semi-implicit Euler rule rapier uses (`v += a·dt/n; x += v·dt/n` over its n solver substeps,
//! so x gains v₀·dt + a·dt²·(n + 1)/(2n)) and rapier is skipped. The marble cannot touch a wall
//! during such a tick, so the result is the one rapier would give (to its f32 rounding; a test
//! compares the two), and rapier's body is re-synchronised before its next step.
//!
//! rapier2d uses glam `f32` types; the project's math is nalgebra `f64`. [`to_rapier`] and
//! [`from_rapier`] are the only crossing.

use crate::error::SimError;
use crate::geometry::{BoardAngles, Point2, Vec2};
use crate::maze::{Hole, MAX_BOARD_SIDE, Maze, Wall};
use crate::units::G;
use rapier2d::prelude::{
    ColliderBuilder, ColliderHandle, PhysicsWorld, Real, RigidBodyBuilder, RigidBodyHandle, Vector,
};
use serde::{Deserialize, Serialize};

/// Gap, metres, between a placed marble's surface and a wall within which
/// [`BoardPhysics::touching_wall`] counts it as touching before rapier has stepped (rapier's
/// own contact tolerance at this scale is a fraction of a millimetre).
pub const PLACED_CONTACT_GAP: f64 = 1e-4;

/// Extra gap, metres, a free-flight tick keeps from every wall (covers rapier's own prediction
/// distance and rounding).
pub const FREE_FLIGHT_MARGIN: f64 = 0.001;

/// Cell of the clearance grid, metres.
const CLEARANCE_CELL: f64 = 0.002;

/// Density of steel, kg/m³.
pub const STEEL_DENSITY: f64 = 7850.0;

/// The rolling factor of a solid sphere: a ball rolling without slipping down a slope θ
/// accelerates at `ROLLING_FACTOR · g · sin θ`.
pub const ROLLING_FACTOR: f64 = 5.0 / 7.0;

/// Parameters of the marble and its contacts.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MarbleParams {
    /// Radius, metres (default 6 mm).
    pub radius: f64,
    /// Density, kg/m³ (default steel).
    pub density: f64,
    /// Rolling resistance, a constant deceleration in m/s² (default 0.02, a rolling-resistance
    /// coefficient of 0.002: a marble at 5 cm/s on a level board stops after v²/2a = 6.25 cm).
    pub rolling_resistance: f64,
    /// In-plane gravity needed to start a marble at rest, m/s² (default 0.04, a tilt of 0.33°).
    pub static_threshold: f64,
    /// Speed under which the marble counts as at rest, m/s (default 1 mm/s).
    pub rest_speed: f64,
    /// Restitution of the marble against walls (default 0.4).
    pub wall_restitution: f64,
    /// Friction coefficient of the marble against walls (default 0.05).
    pub wall_friction: f64,
    /// Solver iterations per rapier step (default 2: one ball against fixed walls needs few).
    pub solver_iterations: usize,
}

impl Default for MarbleParams {
    fn default() -> Self {
        MarbleParams {
            radius: 0.006,
            density: STEEL_DENSITY,
            rolling_resistance: 0.02,
            static_threshold: 0.04,
            rest_speed: 0.001,
            wall_restitution: 0.4,
            wall_friction: 0.05,
            solver_iterations: 2,
        }
    }
}

impl MarbleParams {
    /// Mass of the marble (a solid sphere), kg.
    pub fn mass(&self) -> f64 {
        self.density * 4.0 / 3.0 * std::f64::consts::PI * self.radius.powi(3)
    }
}

/// The in-plane acceleration gravity gives a rolling marble at board angles `angles`, m/s²
/// (see the module docs for the coupling of the two angles).
pub fn in_plane_gravity(angles: BoardAngles) -> Vec2 {
    Vec2::new(angles.x.sin(), angles.y.sin()) * (ROLLING_FACTOR * G)
}

/// [`SimError::NotFinite`] unless both coordinates of `v` are finite.
pub(crate) fn check_finite(
    call: &'static str,
    argument: &'static str,
    v: Vec2,
) -> Result<(), SimError> {
    if v.x.is_finite() && v.y.is_finite() {
        Ok(())
    } else {
        Err(SimError::NotFinite {
            call,
            argument,
            value: format!("({}, {})", v.x, v.y),
        })
    }
}

/// Project vector to rapier's (glam, f32) vector. With [`from_rapier`], the only place the two math
/// libraries meet.
#[inline]
pub fn to_rapier(v: Vec2) -> Vector {
    Vector::new(v.x as Real, v.y as Real)
}

/// Rapier's (glam, f32) vector to the project's vector.
#[inline]
pub fn from_rapier(v: Vector) -> Vec2 {
    Vec2::new(f64::from(v.x), f64::from(v.y))
}

/// The first hole whose rim the marble's centre enters on the way from `from` to `to`, with the
/// point where it enters (the closest point of the segment to the hole's centre).
pub fn hole_crossed(holes: &[Hole], from: Point2, to: Point2) -> Option<(usize, Point2)> {
    let d = to - from;
    let len2 = d.norm_squared();
    let mut best: Option<(usize, Point2, f64)> = None;
    for (i, h) in holes.iter().enumerate() {
        let t = if len2 > 0.0 {
            ((h.center - from).dot(&d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let closest = from + d * t;
        if (closest - h.center).norm_squared() < h.radius * h.radius
            && best.is_none_or(|(_, _, bt)| t < bt)
        {
            best = Some((i, closest, t));
        }
    }
    best.map(|(i, p, _)| (i, p))
}

/// A lower bound on the distance from a point to the nearest wall surface, on a grid.
#[derive(Clone, Debug)]
struct Clearance {
    nx: usize,
    ny: usize,
    /// Distance from each cell's centre to the nearest wall, minus the cell's half-diagonal.
    bound: Vec<f64>,
}

impl Clearance {
    fn new(walls: &[Wall], width: f64, height: f64) -> Self {
        let c = CLEARANCE_CELL;
        let nx = (width / c).ceil().max(1.0) as usize;
        let ny = (height / c).ceil().max(1.0) as usize;
        let half_diagonal = c * std::f64::consts::FRAC_1_SQRT_2;
        let mut bound = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let p = Point2::new((ix as f64 + 0.5) * c, (iy as f64 + 0.5) * c);
                let d = walls
                    .iter()
                    .map(|w| w.distance_to_point(p))
                    .fold(f64::INFINITY, f64::min);
                bound.push(d - half_diagonal);
            }
        }
        Clearance { nx, ny, bound }
    }

    /// Lower bound on the distance from `p` to the nearest wall; 0 off the grid.
    fn at(&self, p: Point2) -> f64 {
        let (fx, fy) = (
            (p.x / CLEARANCE_CELL).floor(),
            (p.y / CLEARANCE_CELL).floor(),
        );
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.nx as f64 && fy < self.ny as f64) {
            return 0.0;
        }
        self.bound[fy as usize * self.nx + fx as usize]
    }
}

/// The rapier world of one board: fixed walls and the marble.
pub struct BoardPhysics {
    world: PhysicsWorld,
    walls: Vec<Wall>,
    clearance: Clearance,
    /// False after free-flight ticks: rapier's body lags the marble.
    synced: bool,
    marble: RigidBodyHandle,
    marble_collider: ColliderHandle,
    params: MarbleParams,
    dt: f64,
    position: Point2,
    velocity: Vec2,
    /// False to send every tick through rapier (a test's comparison of the two integrators).
    free_flight: bool,
    /// True while rapier's contacts describe where the marble is: a placement elsewhere makes
    /// them stale until rapier's next step, which a marble at rest on a level board never takes.
    contacts_current: bool,
}

impl BoardPhysics {
    /// Build the world for `maze` with a physics tick of `dt` seconds, the marble at rest at
    /// `start`. A tick that is not a positive number, or a start with a NaN or infinite
    /// coordinate, is refused ([`SimError::Config`], [`SimError::NotFinite`]): rapier would take
    /// either and make every later step NaN. `params` are taken as given
    /// ([`crate::sim::SimConfig::validate`] checks them).
    pub fn new(
        maze: &Maze,
        params: MarbleParams,
        dt: f64,
        start: Point2,
    ) -> Result<Self, SimError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SimError::Config {
                field: "dt".to_string(),
                fault: format!("{dt} s must be a positive number"),
            });
        }
        check_finite("BoardPhysics::new", "start", start.coords)?;
        // The world takes any walls (tests build boards no game could be played on), but its
        // clearance grid is sized by the board.
        for (field, side) in [("maze.width", maze.width), ("maze.height", maze.height)] {
            if !(side > 0.0 && side <= MAX_BOARD_SIDE) {
                return Err(SimError::Config {
                    field: field.to_string(),
                    fault: format!("{side} m is not a side of 0 to {MAX_BOARD_SIDE} m"),
                });
            }
        }
        let walls = maze.all_walls();
        let clearance = Clearance::new(&walls, maze.width, maze.height);
        let (world, marble, marble_collider) = Self::build(&walls, params, dt, start);
        Ok(BoardPhysics {
            world,
            walls,
            clearance,
            synced: true,
            marble,
            marble_collider,
            params,
            dt,
            position: start,
            velocity: Vec2::zeros(),
            free_flight: true,
            contacts_current: false,
        })
    }

    /// Whether ticks in open space skip rapier (on by default). Off, every tick goes through
    /// rapier: for tests that compare the two integrators.
    #[doc(hidden)]
    pub fn set_free_flight(&mut self, on: bool) {
        self.free_flight = on;
    }

    /// A fresh rapier world (no contact history), the marble at rest at `start`; the clearance
    /// grid is kept. A NaN or infinite coordinate is refused with [`SimError::NotFinite`] and
    /// leaves the world as it was.
    pub fn reset(&mut self, start: Point2) -> Result<(), SimError> {
        check_finite("BoardPhysics::reset", "start", start.coords)?;
        self.reset_unchecked(start);
        Ok(())
    }

    /// [`BoardPhysics::reset`] for a start the caller has checked (a validated maze's).
    pub(crate) fn reset_unchecked(&mut self, start: Point2) {
        let (world, marble, marble_collider) =
            Self::build(&self.walls, self.params, self.dt, start);
        self.world = world;
        self.marble = marble;
        self.marble_collider = marble_collider;
        self.synced = true;
        // A fresh world holds no contacts yet: measure the walls until rapier steps.
        self.contacts_current = false;
        self.position = start;
        self.velocity = Vec2::zeros();
    }

    /// The rapier world for `walls`, the marble at rest at `start`.
    fn build(
        walls: &[Wall],
        params: MarbleParams,
        dt: f64,
        start: Point2,
    ) -> (PhysicsWorld, RigidBodyHandle, ColliderHandle) {
        let mut world = PhysicsWorld::default();
        {
            let ip = &mut world.integration_parameters;
            ip.dt = dt as Real;
            ip.length_unit = 0.01;
            ip.num_solver_iterations = params.solver_iterations.max(1);
        }
        world.gravity = Vector::ZERO;
        let friction = params.wall_friction as Real;
        let restitution = params.wall_restitution as Real;
        for wall in walls {
            let d = wall.b - wall.a;
            let centre = Point2::from((wall.a.coords + wall.b.coords) * 0.5);
            let collider =
                ColliderBuilder::cuboid((d.norm() / 2.0) as Real, (wall.thickness / 2.0) as Real)
                    .translation(to_rapier(centre.coords))
                    .rotation(d.y.atan2(d.x) as Real)
                    .friction(friction)
                    .restitution(restitution);
            world.insert_collider(collider, None);
        }
        let body = RigidBodyBuilder::dynamic()
            .translation(to_rapier(start.coords))
            .ccd_enabled(true)
            .lock_rotations()
            .can_sleep(false);
        let marble = world.insert_body(body);
        let ball = ColliderBuilder::ball(params.radius as Real)
            .mass(params.mass() as Real)
            .friction(friction)
            .restitution(restitution);
        let marble_collider = world.insert_collider(ball, Some(marble));
        (world, marble, marble_collider)
    }

    /// The physics tick, seconds.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The marble's parameters.
    pub fn params(&self) -> &MarbleParams {
        &self.params
    }

    /// The marble's centre, metres.
    pub fn position(&self) -> Point2 {
        self.position
    }

    /// The marble's velocity, m/s.
    pub fn velocity(&self) -> Vec2 {
        self.velocity
    }

    /// Put the marble at `p` with velocity `v` at once. A NaN or infinite coordinate is refused
    /// with [`SimError::NotFinite`] and leaves the marble where it was.
    pub fn place(&mut self, p: Point2, v: Vec2) -> Result<(), SimError> {
        check_finite("BoardPhysics::place", "position", p.coords)?;
        check_finite("BoardPhysics::place", "velocity", v)?;
        self.place_unchecked(p, v);
        Ok(())
    }

    /// [`BoardPhysics::place`] for values the caller has checked, or that come from the
    /// simulation itself.
    pub(crate) fn place_unchecked(&mut self, p: Point2, v: Vec2) {
        if let Some(body) = self.world.bodies.get_mut(self.marble) {
            body.set_translation(to_rapier(p.coords), true);
            body.set_linvel(to_rapier(v), true);
        }
        if p != self.position {
            self.contacts_current = false;
        }
        self.position = p;
        self.velocity = v;
        self.synced = true;
    }

    /// Advance one tick with the board at `angles` (each clamped to ±90°; a NaN angle means
    /// level, as in [`BoardAngles::clamped`], so a bad angle cannot make the marble's state NaN).
    pub fn step(&mut self, angles: BoardAngles) {
        let gravity = in_plane_gravity(angles.clamped(std::f64::consts::FRAC_PI_2));
        let p = &self.params;
        let speed = self.velocity.norm();
        if speed < p.rest_speed && gravity.norm() <= p.static_threshold {
            // Held by static rolling resistance: nothing moves, so rapier has nothing to do.
            if speed > 0.0 {
                self.place_unchecked(self.position, Vec2::zeros());
            }
            return;
        }
        let slow = p.rolling_resistance * self.dt;
        let v = if speed > slow {
            self.velocity * (1.0 - slow / speed)
        } else {
            Vec2::zeros()
        };
        let v_free = v + gravity * self.dt;
        let gap = self.clearance.at(self.position) - p.radius;
        if self.free_flight && gap > v_free.norm() * self.dt + FREE_FLIGHT_MARGIN {
            // Rapier splits the tick into `solver_iterations` substeps of semi-implicit Euler:
            // over n substeps the displacement is v·dt + a·dt²·(n + 1)/(2n).
            let n = p.solver_iterations.max(1) as f64;
            self.velocity = v_free;
            self.position += v * self.dt + gravity * (self.dt * self.dt * (n + 1.0) / (2.0 * n));
            self.synced = false;
            return;
        }
        self.world.gravity = to_rapier(gravity);
        if let Some(body) = self.world.bodies.get_mut(self.marble) {
            if !self.synced {
                body.set_translation(to_rapier(self.position.coords), false);
            }
            body.set_linvel(to_rapier(v), false);
        }
        self.synced = true;
        self.world.step();
        self.contacts_current = true;
        if let Some(body) = self.world.bodies.get(self.marble) {
            self.position = Point2::from(from_rapier(body.translation()));
            self.velocity = from_rapier(body.linvel());
        }
    }

    /// True when the marble touches a wall (an active contact in rapier's narrow phase, or,
    /// just after a placement that rapier has not stepped from, a wall within
    /// [`PLACED_CONTACT_GAP`] of the marble's surface).
    pub fn touching_wall(&self) -> bool {
        if !self.contacts_current {
            let r = self.params.radius;
            return self
                .walls
                .iter()
                .any(|w| w.distance_to_point(self.position) - r <= PLACED_CONTACT_GAP);
        }
        // After a free-flight tick rapier's contacts are stale, and the marble is clear of walls.
        self.synced
            && self
                .world
                .narrow_phase
                .contact_pairs_with(self.marble_collider)
                .any(|pair| pair.has_any_active_contact())
    }
}
