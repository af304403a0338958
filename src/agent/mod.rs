//! The learning agent: the paper's memory-based policy playing the maze, learning from
//! observation and then from practice (Sections II-A, III and IV).
//!
//! One decision:
//! 1. observe the marble; build the query in the condition's representation
//!    ([`encode`]) and the Q-table state s;
//! 2. keep only the applicable data points: in the local representation (LG, LL) the primitives
//!    the marble's surroundings allow ([`Primitive::applicable`]; GG considers every label), and
//!    in every condition not the point used last, and no Corner points until the marble has
//!    been 2 cm from the last corner;
//! 3. `mbpolicy` picks the primitive of the nearest point and regresses the subgoal from the N
//!    nearest points of that primitive, every distance scaled by exp((C − Q)/β) (equation 2);
//! 4. the primitive runs on the board until it ends (Action Generation);
//! 5. the reward: +500 × cm of progress, −1000 × seconds; a hole −50 000 with Q of the hole state
//!    0 (learning restarts from the re-placed marble); the goal +10 000;
//!    - a stall (10 s without progress) is treated as the paper treats a hole: the marble is
//!      re-placed, so its state is terminal (future value 0) and learning restarts from the
//!      re-placed marble; the paper says this of the hole only, and a stall is its other
//!      failure with the same penalty and re-placement (a reading, not the paper's text);
//!    - the game's time cap (300 s, not in the paper) ends it with nothing to follow: the last
//!      primitive's update has future value 0 too;
//!    - "the robot can not use the same data points consecutively" is read as the chosen point
//!      (the one whose primitive is performed) being excluded from the next decision; the other
//!      neighbours of the regression may be used again;
//! 6. in practice, equation 3 updates Q of the points used, with the next decision's
//!    kernel-weighted Q as the future value.

pub mod encode;
pub mod stepwise;

use crate::env::{EnvError, Environment, GameObserver, Watched};
use crate::primitive::{
    ControlParams, EndReason, MarbleState, Performance, Performer, Plan, Primitive, Subgoal,
    Surroundings, perform,
};
use encode::{LocalState, OUTCOME_DIM, Representation};
use mazesim::distance::DistanceTable;
use mazesim::features::MazeGeometry;
use mazesim::game::{GameEvent, GameResult};
use mazesim::geometry::{Direction4, Point2};
use mazesim::maze::{MAX_BOARD_SIDE, Maze};
use mazesim::sim::{Observation, TrueState};
use mazesim::units::m_to_cm;
use mbpolicy::{
    DataPoint, Database, Decision, GridAxis, GridDiscretiser, LabelSet, Next, Params, PointId,
    Policy, Query, Schema, StateKey,
};
use thiserror::Error;

/// What can go wrong building or running an agent.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum AgentError {
    /// The memory rejected a point, a query or a parameter.
    #[error("memory-based policy: {0}")]
    Policy(#[from] mbpolicy::Error),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The observation database would be empty.
    #[error("no observed primitive performances to learn from")]
    NoObservations,
    /// A configuration field has a value the agent cannot use.
    #[error("agent configuration: field `{field}`: {fault}")]
    Config {
        /// The offending field, e.g. `corner_release` or `rewards.hole`.
        field: String,
        /// What is wrong with it.
        fault: String,
    },
}

/// The learning conditions of the paper's simulator study (Fig. 8).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Condition {
    /// Learning from observation with the global representation, Q over global states:
    /// "LFO-Global, LFP-Global".
    GG,
    /// Learning from observation with the local representation, Q over global states:
    /// "LFO-Local, LFP-Global". The paper's robot.
    LG,
    /// Local representation for both; Q in a table indexed by the local state:
    /// "LFO-Local, LFP-Local".
    LL,
}

impl Condition {
    /// All three, in the paper's order of Fig. 8.
    pub const ALL: [Condition; 3] = [Condition::GG, Condition::LG, Condition::LL];

    /// The representation of the data points and queries.
    pub fn representation(self) -> Representation {
        match self {
            Condition::GG => Representation::Global,
            Condition::LG | Condition::LL => Representation::Local,
        }
    }

    /// The short name used in tables ("GG", "LG", "LL").
    pub fn name(self) -> &'static str {
        match self {
            Condition::GG => "GG",
            Condition::LG => "LG",
            Condition::LL => "LL",
        }
    }

    /// Parses "GG", "LG" or "LL" (any case).
    pub fn parse(s: &str) -> Option<Condition> {
        Condition::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(s))
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The paper's rewards (Section IV-A), per primitive performance.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rewards {
    /// Per centimetre of progress along the path toward the goal (negative progress: negative).
    pub per_cm_progress: f64,
    /// Per second the primitive took (a cost: negative).
    pub per_second: f64,
    /// Falling into a hole (the performance's whole reward).
    pub hole: f64,
    /// Added when the primitive reaches the goal.
    pub goal: f64,
    /// Added when the game re-places the marble after 10 s without progress. The paper's time
    /// term charges "the time from the time the primitive started to the time it ended", and
    /// the game's clock, the one the paper scores, jumps by its 10 s penalty then: −1000 × 10 s.
    /// Without it a stall costs the learner only the last control period, and a loop of
    /// primitives that end at once is never unlearnt (see the README's Fig. 8 analysis).
    #[serde(default = "Rewards::paper_no_progress")]
    pub no_progress: f64,
}

impl Default for Rewards {
    fn default() -> Self {
        Rewards {
            per_cm_progress: 500.0,
            per_second: -1000.0,
            hole: -50_000.0,
            goal: 10_000.0,
            no_progress: Rewards::paper_no_progress(),
        }
    }
}

impl Rewards {
    /// Checks every reward is finite: a NaN or infinite reward would poison every Q value it
    /// reaches. Signs are left free, so experiments can change the task.
    pub fn check(&self) -> Result<(), InvalidReward> {
        let all = [
            ("per_cm_progress", self.per_cm_progress),
            ("per_second", self.per_second),
            ("hole", self.hole),
            ("goal", self.goal),
            ("no_progress", self.no_progress),
        ];
        match all.into_iter().find(|(_, v)| !v.is_finite()) {
            Some((name, value)) => Err(InvalidReward { name, value }),
            None => Ok(()),
        }
    }

    /// The game's 10 s no-progress penalty at the paper's −1000 per second.
    fn paper_no_progress() -> f64 {
        -10_000.0
    }

    /// The reward of one performance.
    pub fn of(&self, p: &Performance) -> f64 {
        let earned = self.per_cm_progress * m_to_cm(p.progress) + self.per_second * p.duration();
        self.ended(earned, p.end_reason)
    }

    /// The reward of a performance whose progress and time earned `earned` and that ended for
    /// `reason`: the flat hole reward for a hole, the goal's or the stall's charge added to
    /// `earned`. Also the charge of a failure met while the board was held just after it.
    pub fn ended(&self, earned: f64, reason: EndReason) -> f64 {
        match reason {
            EndReason::Hole => self.hole,
            EndReason::Goal => earned + self.goal,
            EndReason::NoProgress => earned + self.no_progress,
            _ => earned,
        }
    }
}

/// A reward that cannot be used.
#[derive(Debug, Error, PartialEq)]
#[error("reward `{name}` must be a finite number, got {value}")]
pub struct InvalidReward {
    /// Which reward ("per_cm_progress", "per_second", "hole", "goal" or "no_progress").
    pub name: &'static str,
    /// The value given.
    pub value: f64,
}

/// The grid on which Q's global state s is discretised (GG, LG) and the bins of the local state
/// (LL). Sizes in the query units of [`encode`] (cm, cm/s, degrees).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QStateGrid {
    /// Cell size of x and y, cm.
    pub position_cm: f64,
    /// Bin width of each velocity component, cm/s.
    pub velocity_cm_s: f64,
    /// Velocities beyond ± this fall in the outermost bins, cm/s.
    pub velocity_limit_cm_s: f64,
}

impl QStateGrid {
    /// Checks every size is a finite number > 0 and that both grids ([`QStateGrid::global`],
    /// [`QStateGrid::local`]) fit the Q table's 64-bit keys, naming the field at fault.
    pub fn check(&self) -> Result<(), AgentError> {
        for (field, v) in [
            ("position_cm", self.position_cm),
            ("velocity_cm_s", self.velocity_cm_s),
            ("velocity_limit_cm_s", self.velocity_limit_cm_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(grid_fault(
                    field,
                    format!("{v} must be a finite number > 0"),
                ));
            }
        }
        self.global()?;
        self.local()?;
        Ok(())
    }

    /// The global state's grid (GG, LG): x and y in cells of `position_cm` from the board's
    /// corner out to [`MAX_BOARD_SIDE`], the same cells on every board, so that a key names one
    /// cell whichever board is played (and whichever the agent file was written on); vx and vy
    /// in bins of `velocity_cm_s` within ±`velocity_limit_cm_s`.
    pub fn global(&self) -> Result<GridDiscretiser, AgentError> {
        let side = m_to_cm(MAX_BOARD_SIDE);
        let position = GridAxis::with_width(0.0, side, self.position_cm)
            .map_err(|e| grid_fault("position_cm", format!("{e} (on a {side} cm board)")))?;
        let velocity = self.velocity_axis()?;
        GridDiscretiser::new(vec![position, position, velocity, velocity], 0)
            .map_err(|e| grid_fault("position_cm", format!("{e} (on a {side} cm board)")))
    }

    /// The local state's grid (LL): the local vx, vy bins and the four feature codes.
    pub fn local(&self) -> Result<GridDiscretiser, AgentError> {
        let velocity = self.velocity_axis()?;
        GridDiscretiser::new(vec![velocity, velocity], encode::LOCAL_FEATURES)
            .map_err(|e| grid_fault("velocity_cm_s", format!("{e} (with the feature codes)")))
    }

    fn velocity_axis(&self) -> Result<GridAxis, AgentError> {
        let lim = self.velocity_limit_cm_s;
        GridAxis::with_width(-lim, lim, self.velocity_cm_s)
            .map_err(|e| grid_fault("velocity_cm_s", e.to_string()))
    }
}

fn grid_fault(field: &str, fault: String) -> AgentError {
    AgentError::Config {
        field: format!("q_grid.{field}"),
        fault,
    }
}

impl Default for QStateGrid {
    fn default() -> Self {
        QStateGrid {
            position_cm: 2.0,
            velocity_cm_s: 10.0,
            velocity_limit_cm_s: 15.0,
        }
    }
}

/// Everything that sets an agent's behaviour.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentConfig {
    /// The learning condition.
    pub condition: Condition,
    /// C, β, γ, N, δ (the paper's defaults).
    pub params: Params,
    /// The rewards.
    pub rewards: Rewards,
    /// The Q-state grid.
    pub q_grid: QStateGrid,
    /// After a Corner primitive, Corner points are locked out until the marble is this far from
    /// that corner, metres (the paper's 2 cm).
    pub corner_release: f64,
}

impl AgentConfig {
    /// The paper's parameters for a condition.
    pub fn paper(condition: Condition) -> AgentConfig {
        AgentConfig {
            condition,
            params: Params::default(),
            rewards: Rewards::default(),
            q_grid: QStateGrid::default(),
            corner_release: 0.02,
        }
    }

    /// Check the fields no other part checks: the rewards ([`Rewards::check`]: a NaN reward
    /// would only surface at the first practice update) and the Corner release distance (a
    /// finite distance ≥ 0: a NaN one would lock Corner out for ever, as no distance is ≥ NaN).
    /// The learning parameters are checked by the policy; the Q grid by [`QStateGrid::check`].
    pub fn validate(&self) -> Result<(), AgentError> {
        self.q_grid.check()?;
        self.rewards.check().map_err(|e| AgentError::Config {
            field: format!("rewards.{}", e.name),
            fault: format!("{} must be a finite number", e.value),
        })?;
        if !(self.corner_release.is_finite() && self.corner_release >= 0.0) {
            return Err(AgentError::Config {
                field: "corner_release".to_string(),
                fault: format!("{} m must be a distance ≥ 0", self.corner_release),
            });
        }
        Ok(())
    }
}

/// The Corner rule's state during a game: the corner Corner points are locked out near, until
/// an observed position is `release` from it.
struct CornerLock {
    corner: Option<Point2>,
    release: f64,
}

impl GameObserver for CornerLock {
    fn step(
        &mut self,
        observation: &Observation,
        _truth: Option<&TrueState>,
        _events: &[GameEvent],
    ) -> Result<(), EnvError> {
        if self
            .corner
            .is_some_and(|c| (observation.position - c).norm() >= self.release)
        {
            self.corner = None;
        }
        Ok(())
    }

    fn performed(&mut self, _performance: &Performance) -> Result<(), EnvError> {
        Ok(())
    }
}

/// One decision of the agent, for logs and analysis.
#[derive(Clone, Debug, PartialEq)]
pub struct DecisionRecord {
    /// The primitive chosen.
    pub primitive: Primitive,
    /// The data point that chose it.
    pub chosen: u32,
    /// How it went.
    pub performance: Performance,
    /// The reward it earned.
    pub reward: f64,
    /// True when the rules (no point twice in a row, the Corner lock-out) left nothing to choose
    /// and were set aside for this decision.
    pub relaxed: bool,
    /// True when Corner points were locked out for this decision: a Corner was performed and no
    /// observed position since has been `corner_release` from where it ended (a failure lifts
    /// the lock).
    pub corner_locked: bool,
}

/// A game the agent played.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentGame {
    /// The game's result (time with penalties, failures, velocity, trajectory if recorded).
    pub result: GameResult,
    /// Every decision in order.
    pub decisions: Vec<DecisionRecord>,
}

/// The agent: its memory of observed primitives, its Q values and its rules.
#[derive(Debug, Clone)]
pub struct Agent {
    config: AgentConfig,
    policy: Policy,
    global_grid: GridDiscretiser,
    local_grid: GridDiscretiser,
    /// The board being played: the maze and its marble-sized surroundings, whose parry2d
    /// geometry answers both the local features and the primitives' queries (applicability, end
    /// points). Rebuilt when the maze changes (see [`Agent::play_on`]); the Q grids span every
    /// board up to the largest, so they stay.
    board: Option<Board>,
    /// The controllers' numbers.
    control: ControlParams,
}

/// The failure (a hole or a stall) a step's events re-placed the marble for, if any.
fn failure_in(events: &[GameEvent]) -> Option<EndReason> {
    Performer::end_for_events(events).filter(|r| r.is_failure())
}

impl Agent {
    /// An agent that has observed `observed` performances on `maze` (learning from observation).
    pub fn from_observation(
        config: AgentConfig,
        maze: &Maze,
        distance: &DistanceTable,
        observed: &[Performance],
    ) -> Result<Agent, AgentError> {
        config.validate()?;
        let rep = config.condition.representation();
        let board = Board::new(maze);
        let schema = match rep {
            Representation::Global => Schema::paper_global(OUTCOME_DIM),
            Representation::Local => Schema::paper_local(OUTCOME_DIM),
        };
        let mut db = Database::new(schema);
        for p in observed {
            let forward = distance.desired_direction(p.start.position);
            let y = encode::outcome(rep, &p.start, forward, &p.end);
            let label = p.primitive.index();
            match rep {
                Representation::Global => {
                    let q = encode::global_query(&p.start);
                    db.push(DataPoint {
                        continuous: &q,
                        features: &[],
                        label,
                        outcome: &y,
                    })?;
                }
                Representation::Local => {
                    let l = LocalState::of(board.geometry(), distance, &p.start);
                    let q = l.continuous();
                    db.push(DataPoint {
                        continuous: &q,
                        features: &l.feature_codes(),
                        label,
                        outcome: &y,
                    })?;
                }
            }
        }
        if db.is_empty() {
            return Err(AgentError::NoObservations);
        }
        let policy = Policy::new(db, config.params)?;
        let (global_grid, local_grid) = (config.q_grid.global()?, config.q_grid.local()?);
        Ok(Agent {
            config,
            policy,
            global_grid,
            local_grid,
            board: Some(board),
            control: ControlParams::default(),
        })
    }

    /// The agent's configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// The memory-based policy (database, Q table, parameters).
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Makes `maze` the board being played, when it is not already (its surroundings answer
    /// the features and the primitives; the Q grid is the same on every board).
    fn play_on(&mut self, maze: &Maze) {
        if !matches!(&self.board, Some(b) if b.maze == *maze) {
            self.board = Some(Board::new(maze));
        }
    }

    /// Plays one game in `env`. With `practice` the Q values learn from it (equation 3);
    /// without, the policy is the fixed one of learning from observation.
    pub fn play(
        &mut self,
        env: &mut dyn Environment,
        seed: u64,
        practice: bool,
    ) -> Result<AgentGame, AgentError> {
        env.new_game(seed)?;
        self.play_on(env.maze());
        // Every step is watched for the Corner rule: the paper's "until the marble has moved at
        // least 2 cm away from the corner" holds from the first moment it has, mid-primitive too.
        let mut env = Watched {
            env,
            observer: CornerLock {
                corner: None,
                release: self.config.corner_release,
            },
        };
        let mut decisions = Vec::new();
        let mut last_point: Option<PointId> = None;
        // The previous decision and its reward, waiting for the next decision's value (eq. 3).
        let mut pending: Option<(Decision, f64)> = None;

        while !env.is_done() {
            let obs = env.observe();
            let now = MarbleState {
                position: obs.position,
                velocity: obs.velocity,
                angles: obs.angles,
            };
            let corner_locked = env.observer.corner.is_some();
            let Some((decision, forward, relaxed)) =
                self.decide(env.distance_table(), &now, last_point, corner_locked)?
            else {
                // Nothing applicable at all: hold the board level for one period and look again.
                // Held long enough, the marble stalls, and the game re-places it.
                let events = env.step(mazesim::BoardAngles::LEVEL)?;
                if let Some(failure) = failure_in(&events) {
                    self.restart_after_failure(practice, &mut pending, &mut last_point, failure)?;
                    env.observer.corner = None;
                }
                continue;
            };
            if let (true, Some((prev, r))) = (practice, pending.take()) {
                self.policy.update(&prev, r, Next::Decision(&decision))?;
            }
            let (primitive, _, plan) = self.plan_decision(&decision, &now, forward);
            let performance = perform(&mut env, &plan, &self.control)?.performance;
            let mut reward = self.config.rewards.of(&performance);
            let mut held_into_failure = false;
            if performance.duration() < 0.5 * env.control_dt() && !env.is_done() {
                // The primitive ended before it acted (its subgoal was already met, or the marble
                // already stood outside its box): hold the board one period so that time, and the
                // rules with it, move on; otherwise two points could alternate forever.
                let events = env.step(now.angles)?;
                if let Some(failure) = failure_in(&events) {
                    // The hold right after the primitive met the failure: the primitive pays
                    // for it, as if it had lasted one more period, and learning restarts at
                    // the re-placement.
                    held_into_failure = true;
                    reward = self.config.rewards.ended(reward, failure);
                }
            }
            env.note_performance(&performance)?;
            last_point = Some(decision.chosen);
            if primitive == Primitive::Corner {
                env.observer.corner = Some(performance.end.position);
            }
            let terminal = matches!(
                performance.end_reason,
                EndReason::Hole | EndReason::Goal | EndReason::NoProgress
            );
            if practice {
                if terminal || held_into_failure {
                    self.policy.update(&decision, reward, Next::Terminal)?;
                } else {
                    pending = Some((decision.clone(), reward));
                }
            }
            if performance.end_reason.is_failure() || held_into_failure {
                // The marble was re-placed: learning restarts there, and the rules restart.
                last_point = None;
                env.observer.corner = None;
            }
            decisions.push(DecisionRecord {
                primitive,
                chosen: decision.chosen.0,
                performance,
                reward,
                relaxed,
                corner_locked,
            });
        }
        if let (true, Some((prev, r))) = (practice, pending.take()) {
            // The game ended another way (its time cap): nothing follows the last primitive.
            self.policy.update(&prev, r, Next::Terminal)?;
        }
        Ok(AgentGame {
            result: env.result(),
            decisions,
        })
    }

    /// A failure met outside any primitive (while the board was held level for want of an
    /// applicable point): the decision waiting for its next state pays for the failure and gets
    /// no next state (the marble was re-placed), and no point is barred any more.
    fn restart_after_failure(
        &mut self,
        practice: bool,
        pending: &mut Option<(Decision, f64)>,
        last_point: &mut Option<PointId>,
        failure: EndReason,
    ) -> Result<(), AgentError> {
        if let (true, Some((prev, r))) = (practice, pending.take()) {
            let r = self.config.rewards.ended(r, failure);
            self.policy.update(&prev, r, Next::Terminal)?;
        }
        *last_point = None;
        Ok(())
    }

    /// What a decision at `now` means on the board: the primitive of its label, the subgoal
    /// decoded from its regressed outcome, and the controller's plan for them.
    fn plan_decision(
        &self,
        decision: &Decision,
        now: &MarbleState,
        forward: Direction4,
    ) -> (Primitive, Subgoal, Plan) {
        // Every label names a primitive: the memory holds observed primitives, and a memory read
        // from a file is checked for it (`from_policy`).
        let primitive = Primitive::from_index(decision.label).unwrap_or(Primitive::Guide);
        let mut y = [0.0; OUTCOME_DIM];
        for (dst, src) in y.iter_mut().zip(&decision.outcome) {
            *dst = *src;
        }
        let rep = self.config.condition.representation();
        let subgoal = encode::subgoal(rep, now, forward, &y);
        let plan = match &self.board {
            Some(board) => board.plan(primitive, subgoal, now, forward, rep),
            None => Plan::guide(subgoal),
        };
        (primitive, subgoal, plan)
    }

    /// The decision at marble state `now`: `None` when no point is applicable.
    fn decide(
        &mut self,
        distance: &DistanceTable,
        now: &MarbleState,
        last_point: Option<PointId>,
        corner_locked: bool,
    ) -> Result<Option<(Decision, Direction4, bool)>, AgentError> {
        let Some(board) = &self.board else {
            return Ok(None);
        };
        let local = LocalState::of(board.geometry(), distance, now);
        let global = encode::global_query(now);
        let state = match self.config.condition {
            Condition::GG | Condition::LG => self.global_grid.key(&global[..4])?,
            Condition::LL => {
                let v = [local.continuous()[0], local.continuous()[1]];
                self.local_grid.key_with_codes(&v, &local.feature_codes())?
            }
        };
        let applicable = match self.config.condition.representation() {
            Representation::Global => LabelSet::ALL,
            Representation::Local => {
                let mut set = LabelSet::default();
                for p in Primitive::ALL {
                    if p.applicable(&board.surroundings, now.position, local.forward) {
                        set = set.with(p.index())?;
                    }
                }
                set
            }
        };
        let excluded: Vec<PointId> = last_point.into_iter().collect();
        let locked = corner_locked.then_some(Primitive::Corner.index());
        let codes = local.feature_codes();
        let continuous_local = local.continuous();
        let query = match self.config.condition.representation() {
            Representation::Global => Query::new(&global, &[], state),
            Representation::Local => Query::new(&continuous_local, &codes, state),
        }
        .applicable(applicable)
        .locked_out(locked)
        .excluding(&excluded);
        let mut decision = self.policy.decide(&query)?;
        let relaxed = decision.is_none();
        if relaxed {
            // The lock-outs can leave nothing: relax them before giving up (the paper's rules
            // are there to stop loops, not to stop play).
            let relaxed = query.locked_out(None).excluding(&[]);
            decision = self.policy.decide(&relaxed)?;
        }
        Ok(decision.map(|d| (d, local.forward, relaxed)))
    }

    /// The Q-table state key the agent would use at `now` (for analysis).
    pub fn state_key(
        &self,
        distance: &DistanceTable,
        now: &MarbleState,
    ) -> Result<StateKey, AgentError> {
        let global = encode::global_query(now);
        match (self.config.condition, &self.board) {
            (Condition::LL, Some(b)) => {
                let local = LocalState::of(b.geometry(), distance, now);
                let c = local.continuous();
                Ok(self
                    .local_grid
                    .key_with_codes(&[c[0], c[1]], &local.feature_codes())?)
            }
            _ => Ok(self.global_grid.key(&global[..4])?),
        }
    }
}

/// The board the agent plays, with what it needs to know of its geometry.
#[derive(Debug, Clone)]
struct Board {
    maze: Maze,
    surroundings: Surroundings,
}

impl Board {
    fn new(maze: &Maze) -> Board {
        Board {
            maze: maze.clone(),
            surroundings: Surroundings::new(maze),
        }
    }

    /// The parry2d geometry the local features and the primitives' queries share.
    fn geometry(&self) -> &MazeGeometry {
        self.surroundings.geometry()
    }

    /// The wall beside the marble the wall primitives roll along: the nearer of the two sides,
    /// preferring one along which `want` finds what the primitive needs.
    fn side(
        &self,
        p: Point2,
        forward: Direction4,
        want: impl Fn(Direction4) -> bool,
    ) -> Option<Direction4> {
        let mut sides: Vec<(f64, Direction4)> = [forward.left(), forward.right()]
            .into_iter()
            .filter_map(|side| {
                self.surroundings
                    .wall_beside(p, side)
                    .map(|gap| (gap, side))
            })
            .collect();
        sides.sort_by(|a, b| a.0.total_cmp(&b.0));
        sides
            .iter()
            .find(|(_, s)| want(*s))
            .or(sides.first())
            .map(|(_, s)| *s)
    }

    /// The controller's plan for a selected primitive and a regressed subgoal. In the local
    /// representation the end location of Roll To Corner and Roll Off Wall comes from the local
    /// features (the corner, the wall end), as the paper says; the global representation keeps
    /// the regressed location.
    fn plan(
        &self,
        primitive: Primitive,
        subgoal: Subgoal,
        now: &MarbleState,
        forward: Direction4,
        rep: Representation,
    ) -> Plan {
        let p = now.position;
        let s = &self.surroundings;
        let from_features = rep == Representation::Local;
        // Roll along the wall beside the marble (preferring one along which `find` finds the
        // end location) and end where `find` says, or at the regressed position.
        let along = |find: &dyn Fn(Direction4) -> Option<Point2>| {
            let side = self.side(p, forward, |side| find(side).is_some());
            let position = match side.and_then(find) {
                Some(at) if from_features => at,
                _ => subgoal.position,
            };
            Plan {
                primitive,
                subgoal: Subgoal {
                    position,
                    ..subgoal
                },
                forward,
                wall: side,
            }
        };
        match primitive {
            Primitive::Guide => Plan {
                primitive,
                subgoal,
                forward,
                wall: None,
            },
            Primitive::Corner => match s.corner_at(p, 0.002) {
                // Already in the corner: lean into it (the regressed angles), then level.
                Some((dx, dy)) => Plan {
                    primitive,
                    subgoal: Subgoal {
                        position: p,
                        ..subgoal
                    },
                    forward: dx,
                    wall: Some(dy),
                },
                None => along(&|side| s.corner_ahead(p, forward, side)),
            },
            Primitive::RollToCorner => along(&|side| s.corner_ahead(p, forward, side)),
            // Just past the end face, so the marble has rolled off when it gets there.
            Primitive::RollOffWall => along(&|side| {
                s.wall_end_ahead(p, forward, side)
                    .map(|e| e + forward.unit() * 0.003)
            }),
            Primitive::RollFromWall => Plan {
                primitive,
                subgoal,
                forward,
                wall: self.side(p, forward, |_| true),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mazesim::geometry::{BoardAngles, Vec2};

    fn at(x: f64, y: f64) -> Observation {
        Observation {
            time: 0.0,
            position: Point2::new(x, y),
            velocity: Vec2::zeros(),
            angles: BoardAngles::LEVEL,
        }
    }

    #[test]
    fn the_corner_lock_lifts_at_the_first_step_two_cm_away_and_stays_lifted() {
        let mut lock = CornerLock {
            corner: Some(Point2::new(0.10, 0.10)),
            release: 0.02,
        };
        for (x, locked) in [(0.105, true), (0.119, true), (0.121, false), (0.10, false)] {
            lock.step(&at(x, 0.10), None, &[]).expect("step");
            assert_eq!(lock.corner.is_some(), locked, "at x = {x}");
        }
    }
}
