//! Learning from observation, step one: cutting observed play into primitive performances
//! (paper, Sections II and IV).
//!
//! The robot sees only what a camera and the board's encoders give it: the noisy, filtered
//! marble position, the velocity computed from it and the measured board angles, 60 times a
//! second, plus the maze it is watching. From these alone it finds the *critical events* of the
//! play — the marble meets a wall, leaves a wall, lies against two walls, stops — and cuts the
//! play at them into performances of the five primitives:
//!
//! - along a wall and into a corner: **Roll To Corner** (until the marble comes to rest there);
//! - along a wall and off the wall's end: **Roll Off Wall** (until the next critical event);
//! - along a wall and away from it while the wall goes on: **Roll From Wall** (likewise);
//! - in a corner while the board is brought back toward level: **Corner**;
//! - across open space without touching a wall: **Guide** (split where the marble stops).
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
    /// No primitive runs longer than this (the paper's 3 s), seconds.
    pub max_duration: f64,
    /// Free motion of at most this long just before a wall is the start of that wall's
    /// primitive, not a Guide of its own, seconds.
    pub approach: f64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            contact_enter: 0.0015,
            contact_leave: 0.003,
            min_run: 0.05,
            stop_speed: 0.01,
            stop_time: 0.1,
            speed_window: 5,
            end_margin: 0.004,
            jump: 0.02,
            max_duration: 3.0,
            approach: 0.0,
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
    /// The game put the marble back (a hole or no progress).
    Replaced {
        /// Sample index of the first sample after the jump.
        at: usize,
    },
}

/// The local state at a performance's start (paper, Section II): everything in the frame whose
/// forward axis is the desired direction of movement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalState {
    /// The desired movement direction from the distance table.
    pub forward: Direction4,
    /// The marble's velocity in the local frame (forward, left), m/s.
    pub velocity: Vec2,
    /// The board angles in the local frame (forward, left), radians: a positive forward angle
    /// rolls the marble forward.
    pub angles: Vec2,
}

impl LocalState {
    /// The local state of a marble state, with `forward` the desired direction.
    pub fn new(forward: Direction4, state: &MarbleState) -> LocalState {
        LocalState {
            forward,
            velocity: forward.to_local(state.velocity),
            angles: forward.to_local(state.angles.as_vec()),
        }
    }
}

/// One primitive performance cut from observed play.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservedPerformance {
    /// Type, times, global state at the start, outcome at the end, why it ended, progress.
    /// `subgoal` is `None`: observation only shows the outcome.
    pub performance: Performance,
    /// The local state at the start.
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
    table: DistanceTable,
    params: SegmentParams,
}

impl Segmenter {
    /// A segmenter for `maze`, using `table` for the desired direction and the progress.
    pub fn new(maze: &Maze, table: DistanceTable, params: SegmentParams) -> Segmenter {
        Segmenter {
            maze: maze.clone(),
            walls: maze.all_walls(),
            table,
            params,
        }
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
        if obs.is_empty() {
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
        let contacts = debounce(&raw, min_run, &jumps);
        let stopped = self.stops(obs, dt);

        // Pieces: maximal runs of one contact state, also cut at re-placements.
        let runs = runs(&contacts, &jumps);
        let mut labelled: Vec<Piece> = Vec::new();
        let mut events = Vec::new();
        for (k, run) in runs.iter().enumerate() {
            let next = runs.get(k + 1).filter(|n| !jumps.contains(&n.start));
            let prev = if jumps.contains(&run.start) {
                None
            } else {
                k.checked_sub(1).map(|j| &runs[j])
            };
            if jumps.contains(&run.start) && run.start > 0 {
                events.push(CriticalEvent::Replaced { at: run.start });
            }
            match run.contact {
                Contact::Wall { side, wall } => {
                    if prev.is_none_or(|p| p.contact == Contact::Free) {
                        events.push(CriticalEvent::MeetsWall { at: run.start });
                    }
                    let primitive = match next.map(|n| n.contact) {
                        Some(Contact::Corner) => Primitive::RollToCorner,
                        Some(Contact::Free) | Some(Contact::Wall { .. }) => {
                            let off_end = self.left_off_end(obs, run.end - 1, side, wall);
                            if next.is_some_and(|n| n.contact == Contact::Free) {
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
                    labelled.push(Piece::new(run.start, run.end, primitive, true));
                }
                Contact::Corner => {
                    events.push(CriticalEvent::TwoWalls { at: run.start });
                    // The Roll To Corner that brought the marble here lasts until it rests.
                    let mut start = run.start;
                    if let Some(last) = labelled.last_mut()
                        && last.primitive == Primitive::RollToCorner
                        && last.end == run.start
                    {
                        let rest = (run.start..run.end)
                            .find(|&i| stopped[i])
                            .unwrap_or(run.end);
                        last.end = rest;
                        start = rest;
                    }
                    if start < run.end {
                        labelled.push(Piece::new(start, run.end, Primitive::Corner, false));
                    }
                }
                Contact::Free => {
                    // The tail of a wall primitive that left the wall: up to the first stop.
                    let mut start = run.start;
                    if let Some(last) = labelled.last_mut()
                        && matches!(
                            last.primitive,
                            Primitive::RollOffWall | Primitive::RollFromWall
                        )
                        && last.end == run.start
                    {
                        let stop = (run.start..run.end)
                            .find(|&i| stopped[i])
                            .unwrap_or(run.end);
                        last.end = stop;
                        start = stop;
                    }
                    // Free motion just before a wall starts that wall's primitive.
                    let mut end = run.end;
                    let approach = samples(self.params.approach, dt);
                    if next.is_some_and(|n| matches!(n.contact, Contact::Wall { .. }))
                        && end - start <= approach
                    {
                        end = start;
                    }
                    // Guides, cut where the marble stops (and starts again).
                    let mut i = start;
                    while i < end {
                        // A stopped stretch belongs to the Guide that ends in it; the next starts
                        // when the marble moves again.
                        let mut j = i;
                        while j < end && stopped[j] {
                            j += 1;
                        }
                        while j < end && !stopped[j] {
                            j += 1;
                        }
                        if j < end {
                            events.push(CriticalEvent::Stops { at: j });
                        }
                        while j < end && stopped[j] {
                            j += 1;
                        }
                        labelled.push(Piece::new(i, j, Primitive::Guide, false));
                        i = j;
                    }
                    if end < run.end {
                        // Handed to the wall primitive that follows.
                        labelled.push(Piece::new(end, run.end, Primitive::Guide, true));
                    }
                }
            }
        }
        let labelled = self.absorb_approaches(labelled, &runs);
        let pieces = split_long(
            labelled,
            samples(self.params.max_duration, dt).max(1),
            &jumps,
        );
        let performances = pieces
            .iter()
            .filter(|p| p.end > p.start)
            .map(|p| self.performance(obs, p, &jumps))
            .collect();
        events.sort_by_key(event_index);
        Segmentation {
            performances,
            events,
            contacts,
        }
    }

    /// Free approaches marked for the wall primitive that follows take its type.
    fn absorb_approaches(&self, mut pieces: Vec<Piece>, _runs: &[Run]) -> Vec<Piece> {
        for k in (0..pieces.len()).rev() {
            if pieces[k].primitive == Primitive::Guide
                && pieces[k].joins_next
                && let Some(next) = pieces.get(k + 1).copied()
                && next.primitive.follows_wall()
                && next.start == pieces[k].end
            {
                pieces[k + 1].start = pieces[k].start;
                pieces[k].end = pieces[k].start;
            }
        }
        pieces.retain(|p| p.end > p.start);
        pieces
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
            local: LocalState::new(forward, &start),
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
    /// A free approach to be given to the wall primitive after it.
    joins_next: bool,
    /// Ended by the time limit.
    timeout: bool,
}

impl Piece {
    fn new(start: usize, end: usize, primitive: Primitive, joins_next: bool) -> Piece {
        Piece {
            start,
            end,
            primitive,
            joins_next: joins_next && primitive == Primitive::Guide,
            timeout: false,
        }
    }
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

/// Cut pieces longer than `max` samples into pieces of `max` (the earlier ones end by time out),
/// as a player's primitive ends after 3 s and the next one starts where it left off.
fn split_long(pieces: Vec<Piece>, max: usize, _jumps: &[usize]) -> Vec<Piece> {
    let mut out = Vec::with_capacity(pieces.len());
    for p in pieces {
        let mut s = p.start;
        while p.end - s > max {
            out.push(Piece {
                start: s,
                end: s + max,
                timeout: true,
                ..p
            });
            s += max;
        }
        out.push(Piece { start: s, ..p });
    }
    out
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

fn event_index(e: &CriticalEvent) -> usize {
    match *e {
        CriticalEvent::MeetsWall { at }
        | CriticalEvent::LeavesWall { at, .. }
        | CriticalEvent::TwoWalls { at }
        | CriticalEvent::Stops { at }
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

/// Counts per primitive beside the paper's (three observed games on its hardware board).
pub fn counts_table(measured: [usize; 5], games: usize) -> String {
    const PAPER: [usize; 5] = [34, 36, 12, 105, 20];
    let mut s = format!(
        "{:<16}{:>14}{:>18}\n",
        "primitive",
        format!("ours ({games} g.)"),
        "paper (3 games)"
    );
    for (i, p) in Primitive::ALL.into_iter().enumerate() {
        s.push_str(&format!(
            "{:<16}{:>14}{:>18}\n",
            p.name(),
            measured[i],
            PAPER[i]
        ));
    }
    s.push_str(&format!(
        "{:<16}{:>14}{:>18}\n",
        "total",
        measured.iter().sum::<usize>(),
        PAPER.iter().sum::<usize>()
    ));
    s
}
