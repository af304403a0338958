//! The teacher: a scripted player that moves the marble from start to goal along the printed path
//! with the five primitives, the way the paper's human did for the robot to watch.
//!
//! # How it plays
//!
//! Before each primitive the teacher looks at where the marble is and what the printed path does
//! next (the distance table gives how far along the path the marble is; the path polyline gives
//! what comes after):
//!
//! - **In a corner** just reached with the board still leaning into it: often a **Corner**, the
//!   board brought almost level before moving out (people pause there).
//! - **A wall beside** (within 2·BALL_RADIUS) and the path running along it: roll along the wall.
//!   Where the path leaves the wall is found on the path; if the wall ends before that, **Roll Off
//!   Wall** to its end; if a corner comes first, **Roll To Corner** into it; otherwise **Roll From
//!   Wall** toward the path point where it leaves. The end locations come from the
//!   [`Surroundings`] (the corner, the wall end).
//! - **Otherwise, free space**: **Guide** to a point on the path a few centimetres ahead, no
//!   farther than the next sharp bend, on a straight line that keeps clear of walls and holes,
//!   arriving fast where the path goes straight on and slowly where it bends.
//!
//! # How it varies
//!
//! Every game draws a style from the game's seed: cruise speed, how far ahead it guides, how often
//! it levels the board in corners, small offsets of its lines across the path and short
//! hesitations (the board held level for a moment) before a primitive. Same seed, same game.

use crate::env::{EnvError, Environment};
use crate::primitive::{
    ControlParams, EndReason, Outcome, Performance, Plan, Primitive, Subgoal, Surroundings, perform,
};
use mazesim::distance::DistanceTable;
use mazesim::game::{GameEvent, GameResult};
use mazesim::geometry::{BoardAngles, Direction4, Point2, Vec2};
use mazesim::maze::Maze;
use mazesim::sim::Observation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The ranges a teacher's style is drawn from, per game (SI).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TeacherParams {
    /// The controllers' numbers before the style varies them.
    pub control: ControlParams,
    /// Cruise speed range, m/s.
    pub cruise_speed: (f64, f64),
    /// Guide look-ahead range along the path, metres.
    pub lookahead: (f64, f64),
    /// Probability of a Corner (levelling) after arriving in a corner with the board leaning.
    pub corner_probability: (f64, f64),
    /// Probability of a hesitation before a primitive started with the marble slow.
    pub hesitation_probability: f64,
    /// Longest hesitation, seconds.
    pub max_hesitation: f64,
    /// Largest offset of a Guide target across the path, metres.
    pub line_offset: f64,
    /// Keep Guide lines this clear of walls (marble surface to wall), metres.
    pub wall_clearance: f64,
    /// Keep Guide lines this clear of holes (marble centre to the rim), metres.
    pub hole_clearance: f64,
}

impl Default for TeacherParams {
    fn default() -> Self {
        TeacherParams {
            control: ControlParams::default(),
            cruise_speed: (0.10, 0.14),
            lookahead: (0.035, 0.055),
            corner_probability: (0.4, 0.8),
            hesitation_probability: 0.25,
            max_hesitation: 0.15,
            line_offset: 0.002,
            wall_clearance: 0.002,
            hole_clearance: 0.006,
        }
    }
}

/// One game's style, drawn from its seed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Style {
    /// Cruise speed, m/s.
    pub cruise_speed: f64,
    /// Guide look-ahead, metres.
    pub lookahead: f64,
    /// Probability of a Corner after a Roll To Corner.
    pub corner_probability: f64,
}

/// A teacher's game: what it did and how the game went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TeacherGame {
    /// The maze's name.
    pub maze: String,
    /// The seed the game was played with (the environment's and the teacher's).
    pub seed: u64,
    /// The style drawn for it.
    pub style: Style,
    /// Every primitive performance, in order: the ground truth segmentation is checked against.
    pub performances: Vec<Performance>,
    /// The game's events, in order.
    pub events: Vec<GameEvent>,
    /// The game's result (with its trajectory when the environment records one).
    pub result: GameResult,
}

impl TeacherGame {
    /// How many performances of each primitive, in the order of [`Primitive::ALL`].
    pub fn counts(&self) -> [usize; 5] {
        let mut c = [0; 5];
        for p in &self.performances {
            c[usize::from(p.primitive.index())] += 1;
        }
        c
    }

    /// The primitive being performed at game time `t`, if any.
    pub fn label_at(&self, t: f64) -> Option<Primitive> {
        let i = self.performances.partition_point(|p| p.end_time <= t);
        self.performances
            .get(i)
            .filter(|p| p.start_time <= t)
            .map(|p| p.primitive)
    }

    /// True when the marble reached the goal with no failure (no hole, no stall).
    pub fn flawless(&self) -> bool {
        self.result.reached_goal && self.result.failures == 0
    }
}

/// The printed path as a polyline with arc lengths.
#[derive(Clone, Debug)]
struct PathLine {
    points: Vec<Point2>,
    cum: Vec<f64>,
}

impl PathLine {
    fn new(maze: &Maze) -> PathLine {
        let mut cum = vec![0.0];
        for w in maze.path.windows(2) {
            let last = cum[cum.len() - 1];
            cum.push(last + (w[1] - w[0]).norm());
        }
        PathLine {
            points: maze.path.clone(),
            cum,
        }
    }

    fn total(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }

    fn segment(&self, s: f64) -> usize {
        let last = self.points.len().saturating_sub(2);
        self.cum
            .partition_point(|c| *c <= s)
            .saturating_sub(1)
            .min(last)
    }

    fn point(&self, s: f64) -> Point2 {
        let s = s.clamp(0.0, self.total());
        let k = self.segment(s);
        let len = self.cum[k + 1] - self.cum[k];
        let t = if len > 0.0 {
            ((s - self.cum[k]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.points[k] + (self.points[k + 1] - self.points[k]) * t
    }

    fn tangent(&self, s: f64) -> Vec2 {
        let k = self.segment(s.clamp(0.0, self.total()));
        let d = self.points[k + 1] - self.points[k];
        if d.norm() > 0.0 {
            d.normalize()
        } else {
            Vec2::new(1.0, 0.0)
        }
    }

    /// Arc length of the first vertex after `s` where the path bends by more than `angle`
    /// (radians), or the end of the path.
    fn next_bend(&self, s: f64, angle: f64) -> f64 {
        for k in 1..self.points.len().saturating_sub(1) {
            if self.cum[k] <= s + 1e-9 {
                continue;
            }
            let a = self.points[k] - self.points[k - 1];
            let b = self.points[k + 1] - self.points[k];
            if a.norm() > 0.0 && b.norm() > 0.0 && a.normalize().dot(&b.normalize()) < angle.cos() {
                return self.cum[k];
            }
        }
        self.total()
    }
}

/// The scripted teacher. See the module docs.
#[derive(Clone, Debug)]
pub struct Teacher {
    params: TeacherParams,
    surroundings: Surroundings,
    path: PathLine,
    goal: Point2,
    goal_radius: f64,
    rng: ChaCha8Rng,
    style: Style,
    last: Option<Primitive>,
    stuck: u32,
}

impl Teacher {
    /// A teacher for `maze` whose style and choices all flow from `seed`.
    pub fn new(maze: &Maze, params: TeacherParams, seed: u64) -> Teacher {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let draw = |rng: &mut ChaCha8Rng, (lo, hi): (f64, f64)| {
            if hi > lo {
                rng.random_range(lo..=hi)
            } else {
                lo
            }
        };
        let style = Style {
            cruise_speed: draw(&mut rng, params.cruise_speed),
            lookahead: draw(&mut rng, params.lookahead),
            corner_probability: draw(&mut rng, params.corner_probability),
        };
        Teacher {
            params,
            surroundings: Surroundings::new(maze),
            path: PathLine::new(maze),
            goal: maze.goal.center,
            goal_radius: maze.goal.radius,
            rng,
            style,
            last: None,
            stuck: 0,
        }
    }

    /// This game's style.
    pub fn style(&self) -> Style {
        self.style
    }

    /// The marble's arc position along the printed path, from the distance table.
    fn arc(&self, table: &DistanceTable, p: Point2) -> f64 {
        (self.path.total() - table.distance(p)).clamp(0.0, self.path.total())
    }

    /// The next primitive and the controllers' numbers for it, from what the robot sees now.
    pub fn choose(&mut self, obs: &Observation, table: &DistanceTable) -> (Plan, ControlParams) {
        let mut control = self.params.control;
        control.cruise_speed = self.style.cruise_speed;
        let speed = obs.velocity.norm();
        if speed < 0.03
            && self
                .rng
                .random_bool(self.params.hesitation_probability.clamp(0.0, 1.0))
        {
            control.reaction_delay = self
                .rng
                .random_range(0.0..=self.params.max_hesitation.max(0.0));
        }
        let p = obs.position;
        let s0 = self.arc(table, p);
        let plan = if self.stuck >= 3 {
            None
        } else {
            self.corner_plan(obs).or_else(|| self.wall_plan(p, s0))
        };
        let plan = plan.unwrap_or_else(|| self.guide_plan(p, s0, &control));
        (plan, control)
    }

    /// Corner: the marble lies in a corner after rolling into it, the board still leaning.
    fn corner_plan(&mut self, obs: &Observation) -> Option<Plan> {
        if self.last != Some(Primitive::RollToCorner) {
            return None;
        }
        let s = &self.surroundings;
        let (dx, dy) = s.corner_at(obs.position, 0.004)?;
        let leaning = obs.angles.x.abs().max(obs.angles.y.abs()) > 0.5f64.to_radians();
        if !leaning
            || !self
                .rng
                .random_bool(self.style.corner_probability.clamp(0.0, 1.0))
        {
            return None;
        }
        let lean = self.rng.random_range(0.2f64..=0.6).to_radians();
        let angles = BoardAngles::new(lean * dx.unit().x, lean * dy.unit().y);
        let corner = obs.position;
        Some(Plan {
            primitive: Primitive::Corner,
            subgoal: Subgoal {
                position: corner,
                velocity: Vec2::zeros(),
                angles,
            },
            forward: dx,
            wall: Some(dy),
        })
    }

    /// A wall primitive when a wall is beside the marble and the path runs along it.
    fn wall_plan(&mut self, p: Point2, s0: f64) -> Option<Plan> {
        let s = self.surroundings.clone();
        let r = s.radius();
        let ahead = self.path.point(s0 + 0.015);
        let forward = Direction4::nearest(ahead - p)
            .or_else(|| Direction4::nearest(self.path.tangent(s0)))?;
        let f = forward.unit();
        // The path must head along the wall, not across it.
        if self.path.tangent(s0 + 0.005).dot(&f) < 0.7 {
            return None;
        }
        let mut best: Option<(f64, Direction4)> = None;
        for side in [forward.left(), forward.right()] {
            if let Some(gap) = s.wall_beside(p, side)
                && best.is_none_or(|(g, _)| gap < g)
            {
                best = Some((gap, side));
            }
        }
        let (_, side) = best?;
        let w = side.unit();
        let contact = s.on_wall(p, side)?;
        // Where the path leaves this wall: its offset from the marble's line along the wall grows
        // beyond the paper's 2·BALL_RADIUS, or it turns toward the wall (past the wall's end), or
        // it turns back.
        let mut leave = None;
        let mut max_along = 0.0f64;
        let mut ds = 0.0;
        while ds < 0.30 && s0 + ds < self.path.total() {
            let q = self.path.point(s0 + ds);
            let off = (q - contact).dot(&-w);
            let along = (q - contact).dot(&f);
            max_along = max_along.max(along);
            if off > 2.0 * r + 0.003 || off < -0.01 || along < max_along - 0.01 {
                leave = Some((max_along, s0 + ds));
                break;
            }
            ds += 0.002;
        }
        let end_of_path = leave.is_none();
        let (leave_along, leave_s) = leave.unwrap_or((max_along, self.path.total()));
        // The path must run along the wall for a while; otherwise it is a Guide's job.
        if leave_along < 0.015 && !end_of_path {
            return None;
        }
        if let Some(end) = s.wall_end_ahead(p, forward, side) {
            let t_end = (end - contact).dot(&f);
            if t_end > 0.004 && t_end <= leave_along + 0.02 {
                let after = self.path.tangent(leave_s + 0.02);
                let end_speed = if after.dot(&f) < 0.5 { 0.04 } else { 0.07 };
                let end_speed = end_speed * self.rng.random_range(0.85..=1.15);
                return Some(Plan {
                    primitive: Primitive::RollOffWall,
                    subgoal: Subgoal {
                        position: end + f * 0.003,
                        velocity: f * end_speed,
                        angles: BoardAngles::LEVEL,
                    },
                    forward,
                    wall: Some(side),
                });
            }
        }
        if let Some(corner) = s.corner_ahead(p, forward, side) {
            let t_corner = (corner - contact).dot(&f);
            if t_corner > 0.004 && t_corner <= leave_along + 0.02 {
                let press = self.params.control.wall_press;
                let lean = f * press + w * press;
                return Some(Plan {
                    primitive: Primitive::RollToCorner,
                    subgoal: Subgoal {
                        position: corner,
                        velocity: Vec2::zeros(),
                        angles: BoardAngles::from_vec(lean),
                    },
                    forward,
                    wall: Some(side),
                });
            }
        }
        if end_of_path {
            return None;
        }
        // Roll From Wall: along the wall, then off it to the path point just past where the path
        // leaves the wall.
        let target = self.path.point(leave_s + 0.01);
        let release = contact + f * ((target - contact).dot(&f) - 0.01).max(0.0);
        if !s.segment_clear(release, target, 0.0)
            || s.hole_margin(target) < self.params.hole_clearance
        {
            return None;
        }
        let dir = (target - release).try_normalize(1e-9).unwrap_or(f);
        Some(Plan {
            primitive: Primitive::RollFromWall,
            subgoal: Subgoal {
                position: target,
                velocity: dir * (self.style.cruise_speed * 0.5),
                angles: BoardAngles::LEVEL,
            },
            forward,
            wall: Some(side),
        })
    }

    /// Guide: to a point on the path ahead on a clear straight line.
    fn guide_plan(&mut self, p: Point2, s0: f64, control: &ControlParams) -> Plan {
        let total = self.path.total();
        let bend = self.path.next_bend(s0 + 0.01, 30f64.to_radians());
        let mut reach = (self.style.lookahead * self.rng.random_range(0.85..=1.15))
            .min(bend - s0)
            .max(0.01);
        if (p - self.goal).norm() < self.style.lookahead || total - s0 < self.style.lookahead {
            reach = total - s0;
        }
        let mut target = self.path.point(s0 + reach);
        let mut s_target = s0 + reach;
        loop {
            if self.line_clear(p, target) || reach <= 0.01 {
                break;
            }
            reach *= 0.6;
            s_target = s0 + reach;
            target = self.path.point(s_target);
        }
        let offset = self
            .rng
            .random_range(-self.params.line_offset..=self.params.line_offset);
        let t = self.path.tangent(s_target);
        let shifted = self.keep_off_walls(target + Vec2::new(-t.y, t.x) * offset);
        if self.line_clear(p, shifted) {
            target = shifted;
        }
        let to_goal =
            (target - self.goal).norm() < self.goal_radius * 0.5 || s_target >= total - 1e-3;
        let dir = (target - p).try_normalize(1e-9).unwrap_or(t);
        let velocity = if to_goal {
            Vec2::zeros()
        } else {
            let after = self.path.tangent(s_target + 0.01);
            let turn = dir.dot(&after).clamp(0.25, 1.0);
            let mut speed = control.cruise_speed * turn;
            // A wall right after the target: arrive slowly so the next primitive lands on it.
            if self.surroundings.free_travel(target, dir, 0.02) < 0.015 {
                speed = speed.min(0.03);
            }
            dir * speed
        };
        Plan::guide(Subgoal {
            position: target,
            velocity,
            angles: BoardAngles::LEVEL,
        })
    }

    /// Move a target so a marble there keeps the wall clearance.
    fn keep_off_walls(&self, mut q: Point2) -> Point2 {
        let need = self.params.wall_clearance + 0.001;
        for d in Direction4::ALL {
            let t = self.surroundings.free_travel(q, d.unit(), need);
            if t < need {
                q -= d.unit() * (need - t);
            }
        }
        q
    }

    /// A straight Guide line from `a` to `b` keeps clear of walls and holes (a marble already
    /// closer than that at `a` may keep its clearance, not come closer).
    fn line_clear(&self, a: Point2, b: Point2) -> bool {
        let s = &self.surroundings;
        // Sampled every millimetre: a marble observed far off the board (a faulty fit of the
        // camera's markers) must not cost a billion samples in the control loop.
        if !s.geometry().could_lie_on_board(a, b) {
            return false;
        }
        let wall_need = self.params.wall_clearance.min(s.gap(a)) - 1e-4;
        let hole_need = self.params.hole_clearance.min(s.hole_margin(a));
        let n = ((b - a).norm() / 0.001).ceil().max(1.0) as usize;
        (0..=n).all(|k| {
            let q = a + (b - a) * (k as f64 / n as f64);
            s.gap(q) >= wall_need && s.hole_margin(q) >= hole_need
        })
    }

    /// Note how a performance went (the next choice depends on it).
    pub fn observe_outcome(&mut self, performance: &Performance) {
        self.last = Some(performance.primitive);
        if performance.progress.abs() < 0.002 && performance.end_reason != EndReason::SubgoalReached
            || performance.duration() <= 0.0
        {
            self.stuck += 1;
        } else if performance.progress > 0.005 {
            self.stuck = 0;
        }
        if self.stuck >= 3 && performance.primitive == Primitive::Guide {
            self.stuck = 0;
        }
    }

    /// Play one whole game in `env` (from a new game seeded with `seed`) until it is over.
    pub fn play(&mut self, env: &mut dyn Environment, seed: u64) -> Result<TeacherGame, EnvError> {
        env.new_game(seed)?;
        self.last = None;
        self.stuck = 0;
        let mut performances = Vec::new();
        let mut events = Vec::new();
        while !env.is_done() {
            let obs = env.observe();
            let (plan, control) = self.choose(&obs, env.distance_table());
            let Outcome {
                performance,
                events: ev,
            } = perform(env, &plan, &control)?;
            self.observe_outcome(&performance);
            env.note_performance(&performance)?;
            performances.push(performance);
            events.extend(ev);
        }
        Ok(TeacherGame {
            maze: env.maze().name.clone(),
            seed,
            style: self.style,
            performances,
            events,
            result: env.result(),
        })
    }
}

/// The seed of game `index` of a series started from `seed` (a fixed mix, so games differ and a
/// series is reproducible).
pub fn game_seed(seed: u64, index: usize) -> u64 {
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Play `games` teacher games in `env`, game `i` with seed [`game_seed`]`(seed, i)` for both the
/// environment and the teacher's style.
pub fn play_games(
    env: &mut dyn Environment,
    params: TeacherParams,
    games: usize,
    seed: u64,
) -> Result<Vec<TeacherGame>, EnvError> {
    let maze = env.maze().clone();
    (0..games)
        .map(|i| {
            let s = game_seed(seed, i);
            Teacher::new(&maze, params, s).play(env, s)
        })
        .collect()
}
