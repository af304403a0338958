//! Learning from observation, step one: cutting observed play into primitive performances
//! (paper, Sections II and IV).
//!
//! The robot sees only what a camera and the board's encoders give it: the noisy, filtered
//! marble position, the velocity computed from it and the measured board angles, 60 times a
//! second, plus the maze it is watching. From these alone it finds the *critical events* of the
//! play — the marble meets a wall, leaves a wall, lies against two walls, stops — and cuts the
//! play at them into performances of the five primitives:
//!
//! - along a wall and into a corner: **Roll To Corner**, over when the marble arrives there (it
//!   lies against two walls);
//! - along a wall and off the wall's end: **Roll Off Wall**, over when the marble leaves the
//!   wall; if it then curls round the end, that is a **Roll From Wall**;
//! - along a wall and away from it while the wall goes on: **Roll From Wall**, on while the
//!   marble moves away from the wall until it is 3·BALL_RADIUS clear;
//! - in a corner while the board is brought back almost level: **Corner**, from the arrival
//!   until the board tilts again for what comes next. The paper's Corner is "the ball is moved
//!   into a corner and the board is then almost leveled"; a move into the corner along a wall is
//!   already its Roll To Corner ("rolls along a wall and stops when it arrives at a corner"), so
//!   here the approach is that Roll To Corner and Corner is the levelling that follows (a
//!   reading: the paper does not say where one ends and the other begins);
//! - across open space without touching a wall: **Guide**, split where the marble stops and
//!   where the board, held steady, starts to swing again (a re-aim: the player begins a new
//!   move toward the next location).
//!
//! A wall primitive starts before the contact when the marble already rolls along the wall it
//! is about to meet, closing on it with the wall beside it (the paper's side rule: within
//! 2·BALL_RADIUS), or when it is about to touch it.
//!
//! Every performance gets its type, its state at the start (global: x, y, vx, vy, θx, θy; local:
//! the desired direction from the distance table, the features seen around the marble, and the
//! velocity and board angles in that local frame) and its outcome (the movement, the end
//! velocity, the board angles at the end), which is what the agent's observation database is
//! built from. The teacher's own labels are never read here; [`compare`] checks the result
//! against them afterwards.
//!
//! Contact is decided from the observed position with hysteresis (a marble must come within
//! [`SegmentParams::contact_enter`] of a wall to touch it and move beyond
//! [`SegmentParams::contact_leave`] to leave it), and contact changes shorter than
//! [`SegmentParams::min_run`] are bounces or noise, not events.

use crate::primitive::{EndReason, MarbleState, Performance, Primitive};
use mazesim::Maze;
use mazesim::distance::DistanceTable;
use mazesim::features::{LocalState, MazeGeometry, local_state};
use mazesim::geometry::{Direction4, Point2, Vec2};
use mazesim::maze::Wall;
use mazesim::sim::Observation;
use std::fmt;

/// The thresholds segmentation decides with (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentParams {
    /// A marble whose observed surface comes within this gap of a wall touches it, metres.
    pub contact_enter: f64,
    /// A touching marble leaves the wall when its observed gap grows beyond this, metres.
    pub contact_leave: f64,
    /// Contact states lasting less than this are bounces or noise and are merged into their
    /// neighbours, seconds.
    pub min_run: f64,
    /// Off a wall and back onto the same wall within this is a bounce, seconds.
    pub bounce: f64,
    /// Below this speed the marble counts as stopped, m/s.
    pub stop_speed: f64,
    /// The marble must stay below [`SegmentParams::stop_speed`] this long for a stop, seconds.
    pub stop_time: f64,
    /// Samples averaged to judge the speed (the observed velocity is noisy).
    pub speed_window: usize,
    /// A marble that leaves a wall within this distance past the wall's end (measured along
    /// the wall) rolled off the end, metres.
    pub end_margin: f64,
    /// A position jump larger than this between two samples is the game putting the marble
    /// back (a hole or a no-progress penalty), metres.
    pub jump: f64,
    /// No performance runs longer than this, seconds: the paper's 3 s limit on executing a
    /// primitive, applied to observed play so that every stored performance is one the robot
    /// could execute within its limit (a reading: the paper states the limit for execution
    /// only). A longer stretch is cut into pieces of the same primitive.
    pub max_duration: f64,
    /// Leaving a wall, the marble is manoeuvred off it (Roll From Wall) while it moves away from
    /// the wall, until its surface is this far from it (3·BALL_RADIUS), or until it stops,
    /// metres.
    pub tail_gap: f64,
    /// A marble rolling along a wall toward the one it meets next begins that wall's primitive
    /// once it is this close to it (the paper's side rule: a wall is seen beside the marble within
    /// 2·BALL_RADIUS of its surface), metres.
    pub beside_gap: f64,
    /// Free motion this close to the wall (or corner) the marble meets next is the start of that
    /// wall's primitive, metres of gap between the marble's surface and the wall.
    pub approach_gap: f64,
    /// Board angles within this of level count as "almost level" (the Corner primitive), radians.
    pub level_angle: f64,
    /// In a Corner the board still leans at least this much on both axes, radians.
    pub corner_lean: f64,
    /// Beside the wall it meets next, a marble slowed below this fraction of its speed at
    /// contact marks where the wall's primitive began.
    pub slow_down: f64,
    /// A Corner's levelling is over, and the next primitive has begun, when the board's tilt
    /// rises this much above the least tilt it was brought to, radians.
    pub tilt_rise: f64,
    /// A player starts each Guide by re-aiming the board at the next location: the measured tilt,
    /// which changed by less than this over [`SegmentParams::reaim_window`], starts to change by
    /// more, radians (2°). Within a move the board swings too (speeding the marble up, braking,
    /// holding it on its line), so what marks a new move is the *onset* of a swing after the
    /// board was held, not a swing as such; 2° in 0.1 s (20°/s, a fifth of the servos' slew
    /// rate) is well above the encoders' resolution (0.09°) and the tilt's jitter while the
    /// marble cruises.
    pub reaim_tilt: f64,
    /// The span the tilt's change is measured over, centred on the sample, seconds (0.1 s: six
    /// samples at 60 Hz, the servos' lag of 0.03 s and a slew of a few degrees).
    pub reaim_window: f64,
    /// A swing must last this long to be a re-aim, seconds (0.05 s: three samples; a single
    /// sample over the threshold is sensor noise).
    pub reaim_hold: f64,
    /// A re-aim closer than this to the start or the end of the Guide it would split is part of
    /// that start or end (the board's response to one re-aim settling), seconds.
    pub min_guide: f64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            contact_enter: 0.001,
            contact_leave: 0.002,
            min_run: 0.05,
            bounce: 0.3,
            stop_speed: 0.015,
            stop_time: 0.1,
            speed_window: 5,
            end_margin: 0.004,
            jump: 0.02,
            max_duration: 3.0,
            tail_gap: 0.018,
            beside_gap: 0.012,
            approach_gap: 0.004,
            level_angle: 1f64.to_radians(),
            corner_lean: 0.1f64.to_radians(),
            slow_down: 0.5,
            tilt_rise: 0.25f64.to_radians(),
            reaim_tilt: 2f64.to_radians(),
            reaim_window: 0.1,
            reaim_hold: 0.05,
            min_guide: 0.2,
        }
    }
}

/// The marble's contact with the maze at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Contact {
    /// Touching no wall.
    Free,
    /// Against one wall; `side` is the direction from the marble toward the wall, `wall` the
    /// wall's index in [`Maze::all_walls`].
    Wall {
        /// Direction from the marble to the wall.
        side: Direction4,
        /// Index in [`Maze::all_walls`].
        wall: usize,
    },
    /// Against two walls at right angles.
    Corner,
}

/// A critical event found in the observed play.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CriticalEvent {
    /// The marble met a wall.
    MeetsWall {
        /// Sample index.
        at: usize,
    },
    /// The marble left a wall (into free space).
    LeavesWall {
        /// Sample index.
        at: usize,
        /// True when it left past the wall's end.
        off_end: bool,
    },
    /// The marble came to lie against two walls.
    TwoWalls {
        /// Sample index.
        at: usize,
    },
    /// The marble stopped.
    Stops {
        /// Sample index.
        at: usize,
    },
    /// In open space the board, held steady, started to swing: a new Guide began.
    ReAims {
        /// Sample index.
        at: usize,
    },
    /// The game put the marble back (a hole or no progress).
    Replaced {
        /// Sample index of the first sample after the jump.
        at: usize,
    },
}

/// One primitive performance cut from observed play.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservedPerformance {
    /// Type, times, global state at the start, outcome at the end, why it ended, progress.
    /// `subgoal` is `None`: observation only shows the outcome.
    pub performance: Performance,
    /// The local state at the start: the desired direction from the distance table, the
    /// features seen in the four directions, velocity and board angles in that frame.
    pub local: LocalState,
    /// Index of the first sample.
    pub start_index: usize,
    /// One past the index of the last sample.
    pub end_index: usize,
}

/// The result of segmenting one game.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    /// The performances, in time order; they tile the play (except across re-placements).
    pub performances: Vec<ObservedPerformance>,
    /// The critical events, in time order.
    pub events: Vec<CriticalEvent>,
    /// The contact state of every sample (after hysteresis and debouncing).
    pub contacts: Vec<Contact>,
}

impl Segmentation {
    /// The bare performance records, for a recording or the observation database.
    pub fn records(&self) -> Vec<Performance> {
        self.performances
            .iter()
            .map(|p| p.performance.clone())
            .collect()
    }

    /// Performances per primitive, in [`Primitive::ALL`] order.
    pub fn counts(&self) -> [usize; 5] {
        count(self.performances.iter().map(|p| p.performance.primitive))
    }
}

/// Number of each primitive, in [`Primitive::ALL`] order.
pub fn count(primitives: impl IntoIterator<Item = Primitive>) -> [usize; 5] {
    let mut c = [0; 5];
    for p in primitives {
        c[usize::from(p.index())] += 1;
    }
    c
}

/// Cuts observed play on one maze into primitive performances.
pub struct Segmenter {
    maze: Maze,
    walls: Vec<Wall>,
    geometry: MazeGeometry,
    table: DistanceTable,
    params: SegmentParams,
}

impl Segmenter {
    /// A segmenter for `maze`, using `table` for the desired direction and the progress.
    pub fn new(maze: &Maze, table: DistanceTable, params: SegmentParams) -> Segmenter {
        Segmenter {
            maze: maze.clone(),
            walls: maze.all_walls(),
            geometry: MazeGeometry::new(maze),
            table,
            params,
        }
    }

    /// A segmenter for `maze` with the paper's defaults: the maze's distance table on the
    /// default cell and [`SegmentParams::default`]. Fails only if the maze's printed path cannot
    /// be turned into a distance table.
    pub fn for_maze(maze: &Maze) -> Result<Segmenter, mazesim::error::MazeError> {
        let table = DistanceTable::new(maze, mazesim::distance::DEFAULT_CELL)?;
        Ok(Segmenter::new(maze, table, SegmentParams::default()))
    }

    /// The thresholds in use.
    pub fn params(&self) -> &SegmentParams {
        &self.params
    }

    /// The distance table in use.
    pub fn table(&self) -> &DistanceTable {
        &self.table
    }

    /// Cut a game's observations (one per control period, in time order) into performances.
    pub fn segment(&self, obs: &[Observation]) -> Segmentation {
        let n = obs.len();
        if n == 0 {
            return Segmentation {
                performances: Vec::new(),
                events: Vec::new(),
                contacts: Vec::new(),
            };
        }
        let dt = sample_period(obs);
        let min_run = samples(self.params.min_run, dt).max(1);
        let raw = self.contacts(obs);
        let jumps = self.jumps(obs);
        let mut contacts = debounce(&raw, min_run, &jumps);
        let stopped = self.stops(obs, dt);
        // A short hop off a wall and back onto it is a bounce, not leaving the wall.
        let bounce = samples(self.params.bounce, dt);
        let first = runs(&contacts, &jumps);
        for k in 1..first.len().saturating_sub(1) {
            let (p, r, q) = (first[k - 1], first[k], first[k + 1]);
            if r.contact == Contact::Free
                && p.contact == q.contact
                && matches!(p.contact, Contact::Wall { .. })
                && r.end - r.start <= bounce
                && !after_jump_in(&jumps, r.start)
                && !after_jump_in(&jumps, q.start)
            {
                contacts[r.start..r.end]
                    .iter_mut()
                    .for_each(|c| *c = p.contact);
            }
        }
        // Curling round the end of a wall just rolled off is part of rolling off it, not a new
        // wall: free motion for what follows.
        let first = runs(&contacts, &jumps);
        for k in 1..first.len() {
            let (p, r) = (first[k - 1], first[k]);
            if let (Contact::Wall { wall: pw, side: ps }, Contact::Wall { wall, side }) =
                (p.contact, r.contact)
                && pw == wall
                && ps != side
                && !after_jump_in(&jumps, r.start)
                && self.left_off_end(obs, p.end - 1, ps, pw)
            {
                contacts[r.start..r.end]
                    .iter_mut()
                    .for_each(|c| *c = Contact::Free);
            }
        }
        let runs = runs(&contacts, &jumps);
        let after_jump = |i: usize| jumps.contains(&i);

        // Every sample gets a primitive; `cut[i]` starts a new performance at sample i.
        let mut label = vec![Primitive::Guide; n];
        let mut cut = vec![false; n];
        cut[0] = true;
        for &j in &jumps {
            cut[j] = true;
        }
        // A resting stretch in a corner without levelling belongs to what comes next.
        let mut rest_for_next: Vec<(usize, usize)> = Vec::new();
        let mut events = Vec::new();

        // Pass 1: the walls and the corners.
        for (k, run) in runs.iter().enumerate() {
            let prev = (!after_jump(run.start))
                .then(|| k.checked_sub(1).map(|j| runs[j]))
                .flatten();
            let next = runs.get(k + 1).filter(|r| !after_jump(r.start));
            if after_jump(run.start) {
                events.push(CriticalEvent::Replaced { at: run.start });
            }
            match run.contact {
                Contact::Wall { side, wall } => {
                    if prev.is_none_or(|p| p.contact == Contact::Free) {
                        events.push(CriticalEvent::MeetsWall { at: run.start });
                    }
                    let primitive = match next.map(|r| r.contact) {
                        Some(Contact::Corner) => Primitive::RollToCorner,
                        Some(_) => {
                            let off_end = self.left_off_end(obs, run.end - 1, side, wall);
                            if next.is_some_and(|r| r.contact == Contact::Free) {
                                events.push(CriticalEvent::LeavesWall {
                                    at: run.end,
                                    off_end,
                                });
                            }
                            if off_end {
                                Primitive::RollOffWall
                            } else {
                                Primitive::RollFromWall
                            }
                        }
                        None => Primitive::RollFromWall,
                    };
                    label[run.start..run.end]
                        .iter_mut()
                        .for_each(|l| *l = primitive);
                    cut[run.start] = true;
                }
                Contact::Corner => {
                    events.push(CriticalEvent::TwoWalls { at: run.start });
                    let from_wall = prev.filter(|p| matches!(p.contact, Contact::Wall { .. }));
                    let rest = (run.start..run.end).find(|&i| stopped[i]);
                    if let Some(rest) = rest {
                        events.push(CriticalEvent::Stops { at: rest });
                    }
                    // Rolled along a wall into the corner, the Roll To Corner is over on
                    // arrival (it "stops when it arrives at a corner"); thrown into the corner
                    // from open space, it lasts until the marble rests there.
                    let arrival = if from_wall.is_some() {
                        run.start
                    } else {
                        rest.unwrap_or(run.end)
                    };
                    label[run.start..arrival]
                        .iter_mut()
                        .for_each(|l| *l = Primitive::RollToCorner);
                    if from_wall.is_none() {
                        cut[run.start] = true;
                    }
                    // Corner: at rest in the corner while the board is brought back almost
                    // level, still leaning a little into both walls to hold the marble there.
                    // It starts on arrival (or where the levelling starts, if that comes
                    // first) and ends when the board tilts again: what tilts it is the next
                    // primitive, even before the marble leaves the corner's walls.
                    // The levelling may start while the marble settles, about to touch the
                    // corner's second wall, but not back along the wall it rolled down.
                    let mut lower = run.start;
                    let arrived_at = obs[run.start].position;
                    while from_wall.is_some_and(|p| lower > p.start)
                        && (obs[lower - 1].position - arrived_at).norm() <= self.params.approach_gap
                    {
                        lower -= 1;
                    }
                    let levelling =
                        rest.and_then(|r| self.levelling(obs, &stopped, lower, r, run.end));
                    match levelling {
                        Some((a, b)) => {
                            let a = a.min(arrival);
                            label[a..b].iter_mut().for_each(|l| *l = Primitive::Corner);
                            cut[a] = true;
                            if b < run.end {
                                cut[b] = true;
                                if next.is_some() {
                                    rest_for_next.push((b, run.end));
                                } else {
                                    label[b..run.end]
                                        .iter_mut()
                                        .for_each(|l| *l = Primitive::Corner);
                                }
                            }
                        }
                        None if next.is_some() => {
                            if arrival < run.end {
                                cut[arrival] = true;
                                rest_for_next.push((arrival, run.end));
                            }
                        }
                        None => {
                            // Resting where the play ends: the Roll To Corner came to its stop.
                            label[arrival..run.end]
                                .iter_mut()
                                .for_each(|l| *l = Primitive::RollToCorner);
                        }
                    }
                }
                Contact::Free => {}
            }
        }

        // Pass 2: open space — the tail of a roll off a wall, Guides, the approach to a wall.
        for (k, run) in runs.iter().enumerate() {
            if run.contact != Contact::Free {
                continue;
            }
            let prev = (!after_jump(run.start))
                .then(|| k.checked_sub(1).map(|j| runs[j]))
                .flatten();
            let next = runs.get(k + 1).filter(|r| !after_jump(r.start));
            let mut i = run.start;
            // Leaving a wall: the marble is manoeuvred off it (Roll From Wall) until it is clear
            // of the wall. After a roll off the wall's end that is so only when the marble
            // curls round the end (its centre passes the line of the wall's face); rolling
            // straight on past the end, what moves it on is a Guide.
            if let Some(p) = prev
                && let Contact::Wall { side, wall } = p.contact
                && let Some(w) = self.walls.get(wall)
            {
                let r = self.maze.marble_radius;
                // Moving away from the wall: over a few samples around `k` (the observed
                // position is noisy), the distance to it grows.
                let away = |k: usize| {
                    let (a, b) = (k.saturating_sub(2).max(run.start), (k + 2).min(run.end - 1));
                    let grown =
                        w.distance_to_point(obs[b].position) - w.distance_to_point(obs[a].position);
                    // An unseen marble (NaN) keeps what it was doing.
                    b == a || grown > 0.0 || grown.is_nan()
                };
                let mut j = run.start;
                while j < run.end
                    && !stopped[j]
                    && {
                        let g = w.distance_to_point(obs[j].position) - r;
                        g <= self.params.tail_gap || g.is_nan()
                    }
                    && away(j)
                {
                    j += 1;
                }
                let off_end = label[p.end - 1] == Primitive::RollOffWall;
                let left_from = obs[p.end - 1].position;
                let curls = (run.start..j).any(|k| {
                    let d = (obs[k].position - left_from).dot(&side.unit());
                    d.is_finite() && d > r
                });
                if j > run.start && (!off_end || curls) {
                    label[run.start..j]
                        .iter_mut()
                        .for_each(|l| *l = Primitive::RollFromWall);
                    // After a Roll From Wall it goes on; after a roll off the end it starts anew.
                    cut[run.start] = off_end;
                    i = j;
                }
            }
            // Approaching the wall or corner that comes next: that primitive has begun.
            let mut end = run.end;
            if let Some(nx) = next
                && nx.contact != Contact::Free
            {
                let walls = self.walls_touched(obs[nx.start].position);
                let r = self.maze.marble_radius;
                let gap = |q: Point2| {
                    walls
                        .iter()
                        .map(|&w| self.walls[w].distance_to_point(q) - r)
                        .fold(f64::INFINITY, f64::min)
                };
                // Rolling along the wall it meets next (moving more along it than across, and
                // the way the marble then rolls on it) once the wall is beside the marble, or
                // about to touch it: that wall's primitive has begun.
                let along = match nx.contact {
                    Contact::Wall { side, .. } => {
                        let u = side.left().unit();
                        let roll = (obs[nx.end - 1].position - obs[nx.start].position).dot(&u);
                        Some((side.unit(), if roll < 0.0 { -u } else { u }))
                    }
                    _ => None,
                };
                let rolling_along = |k: usize| {
                    along.is_some_and(|(toward, u)| {
                        let v = obs[k].velocity;
                        let (va, vt) = (v.dot(&u), v.dot(&toward));
                        let (a, b) = (k.saturating_sub(2).max(i), (k + 2).min(nx.start));
                        let closing = gap(obs[b].position) < gap(obs[a].position);
                        va > vt.abs()
                            && closing
                            && gap(obs[k].position) <= self.params.beside_gap
                            && self.beside_face(nx.contact, obs[k].position)
                    })
                };
                while end > i
                    && !stopped[end - 1]
                    && (gap(obs[end - 1].position) <= self.params.approach_gap
                        || rolling_along(end - 1))
                {
                    end -= 1;
                }
                // A player who slowed the marble down beside the wall (within 2·BALL_RADIUS)
                // and then let it roll on to it began the wall's primitive there.
                let beside = 2.0 * r;
                let mut b = end;
                while b > i && gap(obs[b - 1].position) <= beside {
                    b -= 1;
                }
                if let Some(slowest) = (b..end)
                    .min_by(|&x, &y| obs[x].velocity.norm().total_cmp(&obs[y].velocity.norm()))
                    && b < end
                    && obs[slowest].velocity.norm()
                        < self.params.slow_down * obs[end.min(n - 1)].velocity.norm()
                {
                    end = slowest;
                }
                if end < run.end {
                    let primitive = if nx.contact == Contact::Corner {
                        Primitive::RollToCorner
                    } else {
                        label[nx.start]
                    };
                    label[end..run.end].iter_mut().for_each(|l| *l = primitive);
                    cut[end] = true;
                    cut[nx.start] = false;
                }
            }
            // Guides, cut where the marble stops and starts again.
            let mut g = i;
            if g < end {
                cut[g] = true;
            }
            while g < end {
                while g < end && stopped[g] {
                    g += 1;
                }
                while g < end && !stopped[g] {
                    g += 1;
                }
                if g < end {
                    events.push(CriticalEvent::Stops { at: g });
                }
                while g < end && stopped[g] {
                    g += 1;
                }
                if g < end {
                    cut[g] = true;
                }
            }
            for l in &mut label[i..end] {
                *l = Primitive::Guide;
            }
        }
        for (a, b) in rest_for_next {
            if b < n && !after_jump(b) {
                let next = label[b];
                label[a..b].iter_mut().for_each(|l| *l = next);
                cut[b] = false;
            }
        }
        self.split_guides_at_reaims(obs, dt, &label, &mut cut, &mut events);

        // Performances: maximal stretches between cuts with one label, at most 3 s each.
        let max = samples(self.params.max_duration, dt).max(1);
        let mut pieces = Vec::new();
        let mut start = 0;
        for i in 1..=n {
            if i == n || cut[i] || label[i] != label[start] {
                let mut s = start;
                while i - s > max {
                    pieces.push(Piece {
                        start: s,
                        end: s + max,
                        primitive: label[start],
                        timeout: true,
                    });
                    s += max;
                }
                pieces.push(Piece {
                    start: s,
                    end: i,
                    primitive: label[start],
                    timeout: false,
                });
                start = i;
            }
        }
        let performances = pieces
            .iter()
            .map(|p| self.performance(obs, p, &jumps))
            .collect();
        events.sort_by_key(event_index);
        Segmentation {
            performances,
            events,
            contacts,
        }
    }

    /// Cut every Guide where the board is re-aimed (see [`SegmentParams::reaim_tilt`]): at the
    /// first sample of each swing of the measured tilt that lasts [`SegmentParams::reaim_hold`],
    /// at least [`SegmentParams::min_guide`] from the Guide's start and end and from the last cut.
    fn split_guides_at_reaims(
        &self,
        obs: &[Observation],
        dt: f64,
        label: &[Primitive],
        cut: &mut [bool],
        events: &mut Vec<CriticalEvent>,
    ) {
        let n = obs.len();
        let half = (samples(self.params.reaim_window, dt) / 2).max(1);
        let hold = samples(self.params.reaim_hold, dt).max(1);
        let gap = samples(self.params.min_guide, dt).max(1);
        let swinging: Vec<bool> = (0..n)
            .map(|i| {
                i >= half
                    && i + half < n
                    && (obs[i + half].angles.as_vec() - obs[i - half].angles.as_vec()).norm()
                        > self.params.reaim_tilt
            })
            .collect();
        let mut start = 0;
        for end in 1..=n {
            if end < n && !cut[end] && label[end] == label[start] {
                continue;
            }
            if label[start] == Primitive::Guide {
                let mut last = start;
                let mut i = start + 1;
                while i < end {
                    if !swinging[i] || swinging[i - 1] {
                        i += 1;
                        continue;
                    }
                    let mut j = i;
                    while j < end && swinging[j] {
                        j += 1;
                    }
                    if j - i >= hold && i - last >= gap && end - i >= gap {
                        cut[i] = true;
                        events.push(CriticalEvent::ReAims { at: i });
                        last = i;
                    }
                    i = j;
                }
            }
            start = end;
        }
    }

    /// The levelling of a Corner: the board brought from leaning into the corner back to almost
    /// level while the marble rests there (from sample `rest` on, before `upper`), still leaning
    /// a little into both walls (a board held dead level is a pause before what comes next).
    /// Returns the samples `start..end`: from the last sample before the tilt starts to fall (not
    /// before `lower`) to the first where it rises again by [`SegmentParams::tilt_rise`] or the
    /// marble moves.
    fn levelling(
        &self,
        obs: &[Observation],
        stopped: &[bool],
        lower: usize,
        rest: usize,
        upper: usize,
    ) -> Option<(usize, usize)> {
        let tilt = |i: usize| {
            let a = obs[i].angles;
            a.x.abs().max(a.y.abs())
        };
        let least = (rest..upper)
            .filter(|&i| stopped[i] && tilt(i).is_finite())
            .min_by(|&a, &b| tilt(a).total_cmp(&tilt(b)))?;
        let (lo, hi) = (self.params.corner_lean, self.params.level_angle);
        if tilt(least) > hi {
            return None;
        }
        // Back to where the tilt started falling (encoder steps: equal counts as not rising).
        let mut start = least;
        while start > lower && tilt(start - 1) >= tilt(start) {
            start -= 1;
        }
        while start < least && tilt(start + 1) >= tilt(start) {
            start += 1;
        }
        if tilt(start) <= hi {
            // The board was never leaning into the corner: nothing was levelled.
            return None;
        }
        let end = (least + 1..upper)
            .find(|&i| tilt(i) > tilt(least) + self.params.tilt_rise || !stopped[i])
            .unwrap_or(upper);
        let leaning = obs[start..end].iter().any(|o| {
            let (x, y) = (o.angles.x.abs(), o.angles.y.abs());
            x.max(y) <= hi && x.min(y) >= lo
        });
        leaning.then_some((start, end))
    }

    /// Whether `p` lies beside the face of the wall in `contact` (level with it along the wall,
    /// not past one of its ends), so that the wall is seen on that side.
    fn beside_face(&self, contact: Contact, p: Point2) -> bool {
        let Contact::Wall { wall, .. } = contact else {
            return false;
        };
        let Some(w) = self.walls.get(wall) else {
            return false;
        };
        let u = (p - w.a).dot(&w.direction());
        u.is_finite() && (0.0..=w.length()).contains(&u)
    }

    /// Indices of the walls a marble centred at `p` touches (within the contact gap).
    fn walls_touched(&self, p: Point2) -> Vec<usize> {
        let r = self.maze.marble_radius;
        (0..self.walls.len())
            .filter(|&w| self.walls[w].distance_to_point(p) - r <= self.params.contact_leave)
            .collect()
    }

    /// The contact state of each sample, from the observed position, with hysteresis.
    fn contacts(&self, obs: &[Observation]) -> Vec<Contact> {
        let r = self.maze.marble_radius;
        let mut touching = [false; 4];
        let mut out = Vec::with_capacity(obs.len());
        let mut last = Contact::Free;
        for o in obs {
            let p = o.position;
            if !(p.x.is_finite() && p.y.is_finite()) {
                // The marble was not seen: keep what it was doing.
                out.push(last);
                continue;
            }
            // Nearest wall on each side.
            let mut gap = [f64::INFINITY; 4];
            let mut which = [usize::MAX; 4];
            for (i, w) in self.walls.iter().enumerate() {
                let d = w.distance_to_point(p) - r;
                if d > self.params.contact_leave {
                    continue;
                }
                let Some(side) = side_of(w, p) else { continue };
                let s = side_index(side);
                if d < gap[s] {
                    gap[s] = d;
                    which[s] = i;
                }
            }
            for s in 0..4 {
                let limit = if touching[s] {
                    self.params.contact_leave
                } else {
                    self.params.contact_enter
                };
                touching[s] = gap[s] <= limit;
            }
            let sides: Vec<usize> = (0..4).filter(|&s| touching[s]).collect();
            let contact = match sides.as_slice() {
                [] => Contact::Free,
                [s] => Contact::Wall {
                    side: Direction4::ALL[*s],
                    wall: which[*s],
                },
                [a, b] if (a + 2) % 4 == *b || (b + 2) % 4 == *a => {
                    // Between two parallel walls: the nearer one is the wall it rolls along.
                    let s = if gap[*a] <= gap[*b] { *a } else { *b };
                    Contact::Wall {
                        side: Direction4::ALL[s],
                        wall: which[s],
                    }
                }
                _ => Contact::Corner,
            };
            out.push(contact);
            last = contact;
        }
        out
    }

    /// Indices of samples that follow a re-placement (a jump of the observed position).
    fn jumps(&self, obs: &[Observation]) -> Vec<usize> {
        let mut out = Vec::new();
        let mut last: Option<Point2> = None;
        for (i, o) in obs.iter().enumerate() {
            let p = o.position;
            if !(p.x.is_finite() && p.y.is_finite()) {
                continue;
            }
            if let Some(q) = last
                && (p - q).norm() > self.params.jump
            {
                out.push(i);
            }
            last = Some(p);
        }
        out
    }

    /// Whether the marble is stopped at each sample (speed averaged over a short window, held
    /// for at least [`SegmentParams::stop_time`]).
    fn stops(&self, obs: &[Observation], dt: f64) -> Vec<bool> {
        let n = obs.len();
        let w = self.params.speed_window.max(1);
        let speed: Vec<f64> = obs
            .iter()
            .map(|o| {
                let s = o.velocity.norm();
                if s.is_finite() { s } else { f64::INFINITY }
            })
            .collect();
        let slow: Vec<bool> = (0..n)
            .map(|i| {
                let lo = i.saturating_sub(w / 2);
                let hi = (i + w - w / 2).min(n);
                let mean = speed[lo..hi].iter().sum::<f64>() / (hi - lo) as f64;
                mean < self.params.stop_speed
            })
            .collect();
        let hold = samples(self.params.stop_time, dt).max(1);
        let mut stopped = vec![false; n];
        let mut i = 0;
        while i < n {
            if !slow[i] {
                i += 1;
                continue;
            }
            let mut j = i;
            while j < n && slow[j] {
                j += 1;
            }
            if j - i >= hold {
                stopped[i..j].iter_mut().for_each(|s| *s = true);
            }
            i = j;
        }
        stopped
    }

    /// Whether a marble last touching `wall` on `side` at sample `i` left past the wall's end:
    /// its position along the wall lies beyond an end (or within [`SegmentParams::end_margin`]
    /// of it) rather than beside the wall.
    fn left_off_end(&self, obs: &[Observation], i: usize, side: Direction4, wall: usize) -> bool {
        let Some(w) = self.walls.get(wall) else {
            return false;
        };
        // Look a few samples on, when the marble is clear of the wall, so noise at the moment of
        // leaving does not decide.
        let probe = (i + 1..obs.len().min(i + 8))
            .rev()
            .map(|k| obs[k].position)
            .find(|p| p.x.is_finite() && p.y.is_finite())
            .unwrap_or(obs[i].position);
        let along = side.left().unit();
        let u = (probe - w.a).dot(&along);
        let (lo, hi) = {
            let ub = (w.b - w.a).dot(&along);
            (0.0f64.min(ub), 0.0f64.max(ub))
        };
        // Half the wall's thickness shows past each end when the wall runs across `side`.
        let m = self.params.end_margin;
        // A neighbouring wall flush with this one continues it: the marble only left the end
        // if no wall on the same side lies under it now.
        let beyond = u < lo + m || u > hi - m;
        beyond && !self.wall_on_side(probe, side)
    }

    /// True when some wall lies on `side` of `p` within reach of a marble rolling along it.
    fn wall_on_side(&self, p: Point2, side: Direction4) -> bool {
        let r = self.maze.marble_radius;
        let reach = r + self.params.contact_leave + 0.002;
        let q = p + side.unit() * reach;
        self.walls.iter().any(|w| w.distance_to_point(q) <= 1e-9)
    }

    fn performance(
        &self,
        obs: &[Observation],
        piece: &Piece,
        jumps: &[usize],
    ) -> ObservedPerformance {
        let first = &obs[piece.start];
        let last = &obs[piece.end - 1];
        let state = |o: &Observation| MarbleState {
            position: o.position,
            velocity: o.velocity,
            angles: o.angles,
        };
        let start = state(first);
        let end = state(last);
        let end_reason =
            if piece.timeout {
                EndReason::Timeout
            } else if jumps.contains(&piece.end) {
                if self.maze.holes.iter().any(|h| {
                    (h.center - last.position).norm() <= h.radius + self.maze.marble_radius
                }) {
                    EndReason::Hole
                } else {
                    EndReason::NoProgress
                }
            } else if piece.end == obs.len() {
                if (last.position - self.maze.goal.center).norm() <= self.maze.goal.radius {
                    EndReason::Goal
                } else {
                    EndReason::GameOver
                }
            } else {
                EndReason::SubgoalReached
            };
        let progress = self.table.distance(start.position) - self.table.distance(end.position);
        let forward = self.table.desired_direction(start.position);
        ObservedPerformance {
            performance: Performance {
                primitive: piece.primitive,
                subgoal: None,
                start_time: first.time,
                end_time: last.time,
                start,
                end,
                end_reason,
                progress: if progress.is_finite() { progress } else { 0.0 },
            },
            local: local_state(
                &self.geometry,
                start.position,
                start.velocity,
                start.angles,
                forward,
            ),
            start_index: piece.start,
            end_index: piece.end,
        }
    }
}

/// A labelled stretch of samples `start..end`.
#[derive(Clone, Copy, Debug)]
struct Piece {
    start: usize,
    end: usize,
    primitive: Primitive,
    /// Ended by the time limit.
    timeout: bool,
}

/// A run of one contact state, samples `start..end`.
#[derive(Clone, Copy, Debug)]
struct Run {
    start: usize,
    end: usize,
    contact: Contact,
}

fn runs(contacts: &[Contact], jumps: &[usize]) -> Vec<Run> {
    let mut out: Vec<Run> = Vec::new();
    for (i, &c) in contacts.iter().enumerate() {
        match out.last_mut() {
            Some(r) if same_state(r.contact, c) && !jumps.contains(&i) => r.end = i + 1,
            _ => out.push(Run {
                start: i,
                end: i + 1,
                contact: c,
            }),
        }
    }
    out
}

/// Two contact states are one run when they are the same kind (and, on a wall, the same side
/// and wall).
fn same_state(a: Contact, b: Contact) -> bool {
    a == b
}

/// Merge contact runs shorter than `min_run` samples into a neighbour: a bounce off a wall or a
/// flicker of noise is not a critical event. Runs next to a re-placement are kept.
fn debounce(raw: &[Contact], min_run: usize, jumps: &[usize]) -> Vec<Contact> {
    let mut c = raw.to_vec();
    // Each pass removes the shortest runs first; a few passes settle it.
    for _ in 0..8 {
        let rs = runs(&c, jumps);
        if rs.len() < 2 {
            break;
        }
        let mut changed = false;
        for (k, r) in rs.iter().enumerate() {
            if r.end - r.start >= min_run {
                continue;
            }
            let prev = k
                .checked_sub(1)
                .map(|j| rs[j])
                .filter(|_| !jumps.contains(&r.start));
            let next = rs.get(k + 1).copied().filter(|n| !jumps.contains(&n.start));
            let fill = match (prev, next) {
                (Some(p), Some(n)) => {
                    if p.end - p.start >= n.end - n.start {
                        p.contact
                    } else {
                        n.contact
                    }
                }
                (Some(p), None) => p.contact,
                (None, Some(n)) => n.contact,
                (None, None) => continue,
            };
            if fill != r.contact {
                c[r.start..r.end].iter_mut().for_each(|x| *x = fill);
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    c
}

/// The direction from `p` toward the wall `w` (from the nearest point of its rectangle),
/// snapped to the four wall-parallel directions.
fn side_of(w: &Wall, p: Point2) -> Option<Direction4> {
    let len = w.length();
    if len.is_nan() || len <= 0.0 {
        return None;
    }
    let d = w.direction();
    let n = Vec2::new(-d.y, d.x);
    let r = p - w.a;
    let u = r.dot(&d).clamp(0.0, len);
    let v = r.dot(&n).clamp(-w.thickness / 2.0, w.thickness / 2.0);
    let nearest = w.a + d * u + n * v;
    let to_wall = nearest - p;
    if to_wall.norm() > 1e-12 {
        Direction4::nearest(to_wall)
    } else {
        // Inside the wall (noise): the wall is on the side of its centre line.
        Direction4::nearest(-n * r.dot(&n).signum())
    }
}

fn side_index(d: Direction4) -> usize {
    match d {
        Direction4::PosX => 0,
        Direction4::PosY => 1,
        Direction4::NegX => 2,
        Direction4::NegY => 3,
    }
}

fn after_jump_in(jumps: &[usize], i: usize) -> bool {
    jumps.contains(&i)
}

fn event_index(e: &CriticalEvent) -> usize {
    match *e {
        CriticalEvent::MeetsWall { at }
        | CriticalEvent::LeavesWall { at, .. }
        | CriticalEvent::TwoWalls { at }
        | CriticalEvent::Stops { at }
        | CriticalEvent::ReAims { at }
        | CriticalEvent::Replaced { at } => at,
    }
}

/// The observations' sample period, seconds (the median spacing; 1/60 s when unknown).
fn sample_period(obs: &[Observation]) -> f64 {
    let mut d: Vec<f64> = obs
        .windows(2)
        .map(|w| w[1].time - w[0].time)
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if d.is_empty() {
        return 1.0 / 60.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

fn samples(seconds: f64, dt: f64) -> usize {
    if seconds.is_finite() && seconds > 0.0 {
        (seconds / dt).round() as usize
    } else {
        0
    }
}

/// How well one labelling of a game's time agrees with another (the segmentation against the
/// teacher's own labels).
#[derive(Clone, Debug, PartialEq)]
pub struct Agreement {
    /// Seconds of game time by (reference label, segmentation label); index 5 is "no
    /// primitive" (between performances, or outside any).
    pub confusion: [[f64; 6]; 6],
}

impl Agreement {
    /// Fraction of the time the reference labels that the segmentation labels the same.
    pub fn fraction(&self) -> f64 {
        let labelled: f64 = self.confusion[..5].iter().flatten().sum();
        let same: f64 = (0..5).map(|i| self.confusion[i][i]).sum();
        if labelled > 0.0 { same / labelled } else { 0.0 }
    }

    /// Seconds the reference labels.
    pub fn labelled_time(&self) -> f64 {
        self.confusion[..5].iter().flatten().sum()
    }

    /// Add another game's confusion.
    pub fn add(&mut self, other: &Agreement) {
        for i in 0..6 {
            for j in 0..6 {
                self.confusion[i][j] += other.confusion[i][j];
            }
        }
    }

    /// No time at all.
    pub fn empty() -> Agreement {
        Agreement {
            confusion: [[0.0; 6]; 6],
        }
    }
}

impl fmt::Display for Agreement {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const NAMES: [&str; 6] = [
            "Roll To Corner",
            "Roll Off Wall",
            "Roll From Wall",
            "Guide",
            "Corner",
            "(none)",
        ];
        writeln!(
            f,
            "Seconds of game time, teacher's label (rows) by segmentation's label (columns); \
             agreement {:.1} % of {:.1} s labelled by the teacher",
            100.0 * self.fraction(),
            self.labelled_time()
        )?;
        write!(f, "{:<16}", "teacher \\ seg")?;
        for n in NAMES {
            write!(f, "{n:>15}")?;
        }
        writeln!(f, "{:>9}", "recall")?;
        for (i, row) in self.confusion.iter().enumerate() {
            let total: f64 = row.iter().sum();
            if i == 5 && total == 0.0 {
                continue;
            }
            write!(f, "{:<16}", NAMES[i])?;
            for v in row {
                write!(f, "{v:>15.2}")?;
            }
            if i < 5 && total > 0.0 {
                writeln!(f, "{:>8.1}%", 100.0 * row[i] / total)?;
            } else {
                writeln!(f)?;
            }
        }
        Ok(())
    }
}

/// Compare two labellings of the same samples (`times`, one per control period): the reference
/// (the teacher's performances) and the segmentation's. Each sample counts for one period.
pub fn compare(times: &[f64], reference: &[Performance], segmented: &[Performance]) -> Agreement {
    let mut a = Agreement::empty();
    let dt = if times.len() >= 2 {
        let mut d: Vec<f64> = times
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .collect();
        d.sort_by(f64::total_cmp);
        d.get(d.len() / 2).copied().unwrap_or(1.0 / 60.0)
    } else {
        1.0 / 60.0
    };
    let label = |ps: &[Performance], t: f64, hint: &mut usize| -> usize {
        // Performances are in time order: walk forward with the sample times.
        while *hint < ps.len() && ps[*hint].end_time < t {
            *hint += 1;
        }
        let mut k = *hint;
        while k < ps.len() && ps[k].start_time <= t {
            if t <= ps[k].end_time {
                return usize::from(ps[k].primitive.index());
            }
            k += 1;
        }
        5
    };
    let (mut hr, mut hs) = (0, 0);
    for &t in times {
        let r = label(reference, t, &mut hr);
        let s = label(segmented, t, &mut hs);
        a.confusion[r][s] += dt;
    }
    a
}

/// Counts per primitive beside the paper's (three observed games on its hardware board), with
/// the player's own counts when known (the teacher's labels).
pub fn counts_table(measured: [usize; 5], player: Option<[usize; 5]>, games: usize) -> String {
    const PAPER: [usize; 5] = [34, 36, 12, 105, 20];
    let mine = format!("segmented ({games} g.)");
    let mut s = format!("{:<16}{:>20}", "primitive", mine);
    if player.is_some() {
        s.push_str(&format!("{:>18}", "teacher's labels"));
    }
    s.push_str(&format!("{:>18}\n", "paper (3 games)"));
    let total = |c: [usize; 5]| c.iter().sum::<usize>();
    let rows = Primitive::ALL
        .into_iter()
        .enumerate()
        .map(|(i, p)| (p.name(), measured[i], player.map(|c| c[i]), PAPER[i]))
        .chain(std::iter::once((
            "total",
            total(measured),
            player.map(total),
            total(PAPER),
        )));
    for (name, m, t, paper) in rows {
        s.push_str(&format!("{name:<16}{m:>20}"));
        if let Some(t) = t {
            s.push_str(&format!("{t:>18}"));
        }
        s.push_str(&format!("{paper:>18}\n"));
    }
    s
}
