//! The agent one step at a time, for analysis: what it would decide at a marble state without
//! playing or learning, its rewards changed between games, and the whole agent written to a file
//! and read back.
//!
//! [`Agent::play`] stays the one way a game is played; [`Agent::intention`] takes the same
//! decision at a state you give it (the selection, the regressed subgoal and the controller's
//! plan) and stops there, so a caller can map the policy over the board or check a decision by
//! hand. It changes nothing the agent has learnt: no Q value, no point of the memory.

use super::encode::{self, OUTCOME_DIM, Representation};
use super::{Agent, AgentConfig, AgentError, Board, InvalidReward, Rewards};
use crate::primitive::{ControlParams, MarbleState, Plan, Primitive, Subgoal};
use mazesim::distance::DistanceTable;
use mazesim::geometry::Direction4;
use mazesim::maze::Maze;
use mbpolicy::{Decision, PointId, Policy, StateKey};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The per-game state of the paper's two rules that a decision depends on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rules {
    /// The data point used by the previous decision (not to be used twice in a row).
    pub last_point: Option<u32>,
    /// True while Corner points are locked out (the marble is not yet 2 cm from the last
    /// corner).
    pub corner_locked: bool,
}

/// What the agent would do at one marble state: its decision taken apart.
#[derive(Clone, Debug, PartialEq)]
pub struct Intention {
    /// The primitive selected (the label of the nearest applicable point).
    pub primitive: Primitive,
    /// The data point that selected it.
    pub chosen: u32,
    /// The Q-table state s the decision was made in.
    pub state: StateKey,
    /// The desired movement direction at the marble (the local frame's forward axis).
    pub forward: Direction4,
    /// The subgoal regressed from the nearest points of that primitive (equation 1).
    pub subgoal: Subgoal,
    /// What the controller would run: in the local representation the end location of the wall
    /// primitives comes from the local features rather than from `subgoal`.
    pub plan: Plan,
    /// True when the rules left nothing to choose and were set aside, as in play.
    pub relaxed: bool,
    /// The memory's answer: the neighbours with their distances, scales and weights, and the
    /// regressed outcome in the condition's query units.
    pub decision: Decision,
}

/// What can go wrong writing or reading an agent file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum AgentFileError {
    /// The file could not be read or written.
    #[error("agent file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The failure.
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not an agent file, or its parts do not fit together.
    #[error("agent file: {0}")]
    Corrupt(String),
    /// The maze stored in the file is invalid.
    #[error("agent file: {0}")]
    Maze(#[from] mazesim::error::MazeError),
    /// The policy stored in the file is invalid.
    #[error("agent file: {0}")]
    Policy(#[from] mbpolicy::Error),
}

/// The first bytes of an agent file.
pub const AGENT_MAGIC: &[u8; 17] = b"marblemaze-agent\n";
/// The version of the agent file's layout this code writes and reads.
/// 2: the global Q grid spans the largest board ([`crate::agent::QStateGrid::global`]), not
/// the board played, so version 1's state keys would name other cells.
pub const AGENT_FORMAT_VERSION: u32 = 2;

/// The agent file's header, JSON between the magic and the policy's own bytes.
#[derive(serde::Serialize, serde::Deserialize)]
struct Header {
    version: u32,
    config: AgentConfig,
    /// The board the agent plays, in the maze file format so that reading it back checks it
    /// like any maze file.
    maze_toml: String,
}

impl Agent {
    /// What the agent would decide at `now` on `maze` (with its distance table `distance`) under
    /// the rules' state `rules`: `None` when no point is applicable at all. Playing goes through
    /// [`Agent::play`]; this changes nothing the agent has learnt (only its caches, and the board
    /// it plays when `maze` differs from it).
    pub fn intention(
        &mut self,
        maze: &Maze,
        distance: &DistanceTable,
        now: &MarbleState,
        rules: Rules,
    ) -> Result<Option<Intention>, AgentError> {
        self.play_on(maze);
        let last = rules.last_point.map(PointId);
        if let Some(p) = last {
            self.policy.database().check_point(p)?;
        }
        let Some((decision, forward, relaxed)) =
            self.decide(distance, now, last, rules.corner_locked)?
        else {
            return Ok(None);
        };
        let (primitive, subgoal, plan) = self.plan_decision(&decision, now, forward);
        Ok(Some(Intention {
            primitive,
            chosen: decision.chosen.0,
            state: decision.state,
            forward,
            subgoal,
            plan,
            relaxed,
            decision,
        }))
    }

    /// Replaces the rewards (from the next performance on). Q values learnt under the old
    /// rewards stay as they are.
    pub fn set_rewards(&mut self, rewards: Rewards) -> Result<(), InvalidReward> {
        rewards.check()?;
        self.config.rewards = rewards;
        Ok(())
    }

    /// The maze the agent plays now (the one it observed until it plays another).
    pub fn maze(&self) -> Option<&Maze> {
        self.board.as_ref().map(|b| &b.maze)
    }

    /// The whole agent (configuration, the board it plays, its memory and Q table) as the bytes
    /// of an agent file: [`AGENT_MAGIC`], a little-endian u64 length, a JSON header, then the
    /// policy file's bytes.
    pub fn to_bytes(&self) -> Result<Vec<u8>, AgentFileError> {
        let maze = self
            .maze()
            .ok_or_else(|| AgentFileError::Corrupt("the agent has no board to save".into()))?;
        let header = Header {
            version: AGENT_FORMAT_VERSION,
            config: self.config,
            maze_toml: maze.to_toml_string(),
        };
        let json = serde_json::to_vec(&header)
            .map_err(|e| AgentFileError::Corrupt(format!("header: {e}")))?;
        let policy = self.policy.to_bytes()?;
        let mut out = Vec::with_capacity(AGENT_MAGIC.len() + 8 + json.len() + policy.len());
        out.extend_from_slice(AGENT_MAGIC);
        out.extend_from_slice(&(json.len() as u64).to_le_bytes());
        out.extend_from_slice(&json);
        out.extend_from_slice(&policy);
        Ok(out)
    }

    /// Reads an agent from the bytes of [`Agent::to_bytes`], checking that the memory fits the
    /// condition's representation.
    pub fn from_bytes(bytes: &[u8]) -> Result<Agent, AgentFileError> {
        let corrupt = |m: &str| AgentFileError::Corrupt(m.to_string());
        let rest = bytes
            .strip_prefix(AGENT_MAGIC.as_slice())
            .ok_or_else(|| corrupt("not an agent file (bad magic)"))?;
        let (len, rest) = rest
            .split_first_chunk::<8>()
            .ok_or_else(|| corrupt("truncated before the header length"))?;
        let len = usize::try_from(u64::from_le_bytes(*len))
            .ok()
            .filter(|&n| n <= rest.len())
            .ok_or_else(|| corrupt("the header length exceeds the file"))?;
        let (json, policy) = rest.split_at(len);
        let header: Header = serde_json::from_slice(json)
            .map_err(|e| AgentFileError::Corrupt(format!("header: {e}")))?;
        if header.version != AGENT_FORMAT_VERSION {
            return Err(AgentFileError::Corrupt(format!(
                "format version {} (this code reads {AGENT_FORMAT_VERSION})",
                header.version
            )));
        }
        let maze = Maze::from_toml_str(&header.maze_toml, "agent file")?;
        let policy = Policy::from_bytes(policy)?;
        Agent::from_policy(header.config, &maze, policy)
    }

    /// Writes the agent to `path` (see [`Agent::to_bytes`]) through a temporary file renamed
    /// over it, so a crash never leaves half a file.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), AgentFileError> {
        let path = path.as_ref();
        let io = |source| AgentFileError::Io {
            path: path.to_path_buf(),
            source,
        };
        let bytes = self.to_bytes()?;
        mbpolicy::write_atomic(path, &bytes).map_err(io)
    }

    /// Reads an agent written by [`Agent::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<Agent, AgentFileError> {
        let path = path.as_ref();
        let bytes = mbpolicy::read_file(path).map_err(|source| AgentFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Agent::from_bytes(&bytes)
    }

    /// An agent around an existing memory (read from a file), playing `maze`.
    fn from_policy(
        config: AgentConfig,
        maze: &Maze,
        policy: Policy,
    ) -> Result<Agent, AgentFileError> {
        config
            .validate()
            .map_err(|e| AgentFileError::Corrupt(e.to_string()))?;
        let schema = policy.database().schema();
        let (dim, features) = match config.condition.representation() {
            Representation::Global => (encode::GLOBAL_DIM, 0),
            Representation::Local => (encode::LOCAL_DIM, encode::LOCAL_FEATURES),
        };
        if schema.dim() != dim
            || schema.feature_count() != features
            || schema.outcome_dim() != OUTCOME_DIM
        {
            return Err(AgentFileError::Corrupt(format!(
                "a {} agent needs points of {dim} numbers and {features} features with outcomes of \
                 {OUTCOME_DIM}; the memory holds {}, {} and {}",
                config.condition,
                schema.dim(),
                schema.feature_count(),
                schema.outcome_dim()
            )));
        }
        if *policy.params() != config.params {
            return Err(AgentFileError::Corrupt(
                "the configuration's learning parameters differ from the memory's".into(),
            ));
        }
        // mbpolicy takes any label below 64; playing needs each to name a primitive, else a
        // decision would run a primitive the memory never recorded.
        if let Some(label) = policy
            .database()
            .label_set()
            .iter()
            .find(|&l| Primitive::from_index(l).is_none())
        {
            return Err(AgentFileError::Corrupt(format!(
                "the memory holds label {label}, which names no primitive (labels 0 to {} do)",
                Primitive::ALL.len() - 1
            )));
        }
        let grid = |e: AgentError| AgentFileError::Corrupt(format!("the configuration: {e}"));
        let global_grid = config.q_grid.global().map_err(grid)?;
        let local_grid = config.q_grid.local().map_err(grid)?;
        Ok(Agent {
            config,
            policy,
            global_grid,
            local_grid,
            board: Some(Board::new(maze)),
            control: ControlParams::default(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::Condition;
    use crate::env::Environment;
    use crate::experiment::{ExperimentSpec, observe_teacher};
    use mazesim::geometry::{BoardAngles, Point2, Vec2};
    use mazesim::sim::{SimConfig, Simulator};

    fn agent(condition: Condition) -> (Agent, Simulator) {
        agent_on("A", condition)
    }

    /// An agent that observed two teacher games on built-in board `name`, and its simulator.
    fn agent_on(name: &str, condition: Condition) -> (Agent, Simulator) {
        let maze = Maze::builtin(name).expect("built-in maze");
        let mut spec = ExperimentSpec::fig8(maze.clone());
        spec.teacher_games = 2;
        spec.seed = 3;
        let pool = observe_teacher(&spec).expect("teacher games");
        let observed: Vec<_> = pool.games.into_iter().flatten().collect();
        let sim = Simulator::new(maze.clone(), SimConfig::for_maze(&maze), 3).expect("simulator");
        let agent = Agent::from_observation(
            AgentConfig::paper(condition),
            &maze,
            sim.distance_table(),
            &observed,
        )
        .expect("agent");
        (agent, sim)
    }

    fn state_at(sim: &Simulator) -> MarbleState {
        let o = sim.observe();
        MarbleState {
            position: o.position,
            velocity: o.velocity,
            angles: o.angles,
        }
    }

    #[test]
    fn the_intention_at_the_start_is_the_first_decision_of_play() {
        for condition in Condition::ALL {
            let (mut agent, mut sim) = agent(condition);
            sim.new_game(11).expect("new game");
            let maze = sim.maze().clone();
            let now = state_at(&sim);
            let intended = agent
                .intention(&maze, sim.distance_table(), &now, Rules::default())
                .expect("intention")
                .expect("a point applies at the start");
            let entries = agent.policy().q_table().entry_count();
            let game = agent.play(&mut sim, 11, false).expect("game");
            let first = &game.decisions[0];
            assert_eq!(first.primitive, intended.primitive, "{condition}");
            assert_eq!(first.chosen, intended.chosen, "{condition}");
            assert_eq!(first.performance.subgoal, Some(intended.plan.subgoal));
            assert_eq!(agent.policy().q_table().entry_count(), entries);
        }
    }

    #[test]
    fn the_rules_exclude_the_last_point() {
        let (mut agent, sim) = agent(Condition::LG);
        let maze = sim.maze().clone();
        let now = state_at(&sim);
        let first = agent
            .intention(&maze, sim.distance_table(), &now, Rules::default())
            .expect("intention")
            .expect("decision");
        let rules = Rules {
            last_point: Some(first.chosen),
            corner_locked: false,
        };
        let second = agent
            .intention(&maze, sim.distance_table(), &now, rules)
            .expect("intention")
            .expect("decision");
        assert_ne!(second.chosen, first.chosen);
        let bad = Rules {
            last_point: Some(u32::MAX),
            corner_locked: false,
        };
        assert!(
            agent
                .intention(&maze, sim.distance_table(), &now, bad)
                .is_err()
        );
    }

    #[test]
    fn rewards_must_be_finite() {
        let (mut agent, _) = agent(Condition::GG);
        let bad = Rewards {
            hole: f64::NAN,
            ..Rewards::default()
        };
        let err = agent.set_rewards(bad).expect_err("NaN hole reward");
        assert_eq!(err.name, "hole");
        assert_eq!(agent.config().rewards, Rewards::default());
        let changed = Rewards {
            goal: 20_000.0,
            ..Rewards::default()
        };
        agent.set_rewards(changed).expect("finite rewards");
        assert_eq!(agent.config().rewards.goal, 20_000.0);
    }

    #[test]
    fn a_saved_agent_reads_back_and_plays_alike() {
        for condition in Condition::ALL {
            let (mut agent, mut sim) = agent(condition);
            agent.play(&mut sim, 5, true).expect("practice game");
            let bytes = agent.to_bytes().expect("bytes");
            let mut back = Agent::from_bytes(&bytes).expect("read back");
            assert_eq!(back.config(), agent.config());
            assert_eq!(
                back.policy().q_table().entry_count(),
                agent.policy().q_table().entry_count()
            );
            let table = sim.distance_table().clone();
            for (x, y, vx) in [(0.03, 0.03, 0.0), (0.12, 0.1, 0.05), (0.2, 0.18, -0.12)] {
                let s = MarbleState {
                    position: Point2::new(x, y),
                    velocity: Vec2::new(vx, -vx),
                    angles: BoardAngles::new(0.01, -0.02),
                };
                assert_eq!(
                    back.state_key(&table, &s).expect("key"),
                    agent.state_key(&table, &s).expect("key"),
                    "{condition}"
                );
            }
            let a = agent.play(&mut sim, 9, true).expect("game");
            let b = back.play(&mut sim, 9, true).expect("game");
            assert_eq!(a, b, "{condition}");
        }
    }

    #[test]
    fn a_q_state_names_the_same_cell_on_every_board() {
        // Observed on the small tutorial board, practised on board A (wider and taller).
        let (mut agent, small) = agent_on("tutorial", Condition::LG);
        let at = |x: f64, y: f64| MarbleState {
            position: Point2::new(x, y),
            velocity: Vec2::new(0.0, 0.0),
            angles: BoardAngles::new(0.0, 0.0),
        };
        let inside = at(0.05, 0.07);
        let on_tutorial = agent
            .state_key(small.distance_table(), &inside)
            .expect("key");
        let (_, mut sim) = self::agent(Condition::LG);
        sim.new_game(4).expect("new game");
        let maze = sim.maze().clone();
        let table = sim.distance_table().clone();
        agent
            .intention(&maze, &table, &state_at(&sim), Rules::default())
            .expect("intention");
        let key = |a: &Agent, s: &MarbleState| a.state_key(&table, s).expect("key");
        // The same cell, the same key, on the other board.
        assert_eq!(key(&agent, &inside), on_tutorial);
        // Both beyond the tutorial board's 16 cm × 12 cm, in different 2 cm cells of board A.
        let (near, far) = (at(0.19, 0.15), at(0.25, 0.21));
        assert_ne!(key(&agent, &near), key(&agent, &far));
        let back = Agent::from_bytes(&agent.to_bytes().expect("bytes")).expect("read back");
        assert_eq!(key(&back, &near), key(&agent, &near));
        assert_eq!(key(&back, &far), key(&agent, &far));
    }

    #[test]
    fn damaged_agent_files_are_refused() {
        let (agent, _) = agent(Condition::LL);
        let bytes = agent.to_bytes().expect("bytes");
        assert!(matches!(
            Agent::from_bytes(&bytes[..10]),
            Err(AgentFileError::Corrupt(_))
        ));
        assert!(Agent::from_bytes(&bytes[..bytes.len() - 3]).is_err());
        let mut other = bytes.clone();
        other[0] = b'X';
        assert!(matches!(
            Agent::from_bytes(&other),
            Err(AgentFileError::Corrupt(_))
        ));
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("agent.bin");
        agent.save(&path).expect("save");
        let back = Agent::load(&path).expect("load");
        assert_eq!(back.config(), agent.config());
        assert!(matches!(
            Agent::load(dir.path().join("missing.bin")),
            Err(AgentFileError::Io { .. })
        ));
        // A device would be read forever.
        if Path::new("/dev/zero").exists() {
            match Agent::load("/dev/zero") {
                Err(AgentFileError::Io { source, .. }) => {
                    assert_eq!(source.kind(), std::io::ErrorKind::InvalidInput)
                }
                other => panic!("expected an I/O error, got {:?}", other.map(|_| ())),
            }
        }
    }

    #[test]
    fn an_agent_file_with_a_label_naming_no_primitive_is_refused() {
        let (agent, _) = agent(Condition::LG);
        let bytes = agent.to_bytes().expect("bytes");
        let db = agent.policy().database();
        let first = PointId(0);
        for label in [5, 63] {
            let mut bad = db.clone();
            bad.push(mbpolicy::DataPoint {
                continuous: db.continuous(first),
                features: db.features(first),
                // Valid for mbpolicy (below 64), but no primitive has it.
                label,
                outcome: db.outcome(first),
            })
            .expect("mbpolicy takes the label");
            let policy = Policy::new(bad, agent.config().params).expect("policy");
            let header_end = AGENT_MAGIC.len()
                + 8
                + usize::try_from(u64::from_le_bytes(
                    bytes[AGENT_MAGIC.len()..AGENT_MAGIC.len() + 8]
                        .try_into()
                        .expect("8 bytes"),
                ))
                .expect("header length");
            let mut file = bytes[..header_end].to_vec();
            file.extend_from_slice(&policy.to_bytes().expect("policy bytes"));
            match Agent::from_bytes(&file) {
                Err(AgentFileError::Corrupt(m)) => {
                    assert!(m.contains(&format!("label {label}")), "{m}")
                }
                Err(other) => panic!("label {label}: expected a corrupt file, got {other}"),
                Ok(_) => panic!("label {label}: the agent file was accepted"),
            }
        }
    }
}
