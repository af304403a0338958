//! The recorder: writes one game to MCAP as it is played.

use super::error::RecordError;
use super::wire::{
    self, EventKind, EventMsg, InfoMsg, LogLevel, LogMsg, ObservedMsg, PerformanceMsg, ResultMsg,
    Stamp, StepMsg, TruthMsg, nanos, schema_name, topic,
};
use super::{GameInfo, schema};
use crate::primitive::Performance;
use mazesim::Maze;
use mazesim::game::{GameEvent, GameResult};
use mazesim::geometry::BoardAngles;
use mazesim::sim::{Observation, TrueState};
use serde::Serialize;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

/// How a [`Recorder`] writes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecorderOptions {
    /// Game time between two flushes, seconds: at most this much of a game is lost when the
    /// process dies. Each flush closes an MCAP chunk, so a shorter period costs file size.
    pub flush_every: f64,
    /// Write the marble to `/scene` every this many steps (1 = every control period); the
    /// maze itself is written once. 0 writes no scene at all.
    pub scene_every: u32,
    /// Compress chunks with zstd.
    pub compress: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        RecorderOptions {
            flush_every: 0.25,
            scene_every: 2,
            compress: true,
        }
    }
}

struct Channels {
    info: u16,
    step: u16,
    event: u16,
    result: u16,
    performed: u16,
    segment: u16,
    log: u16,
    scene: u16,
    tf: u16,
}

/// Writes one game to MCAP, message by message, as it is played.
///
/// Call [`Recorder::step`] once per control period, [`Recorder::event`] for each game event,
/// [`Recorder::performed`] when a primitive ends, and [`Recorder::finish`] at the end. A
/// recorder dropped without `finish` still closes the file properly (when the process lives
/// on); one killed with the process leaves a file [`read_recovering`](super::read_recovering)
/// reads up to the last flush.
///
/// A recorder made by [`Recorder::create`] writes to [`Recorder::partial_path`] (`<path>.partial`)
/// and renames that over `path` only in [`Recorder::finish`], so a game that fails or is killed
/// never destroys an earlier recording at `path`: its own, unfinished log stays at
/// `<path>.partial`, where [`read_recovering`](super::read_recovering) finds it.
pub struct Recorder<W: Write + Seek> {
    writer: Option<mcap::Writer<W>>,
    channels: Channels,
    /// The file written, named in errors.
    path: PathBuf,
    /// Where [`Recorder::finish`] moves the finished file (`None`: the writer is the output).
    commit_to: Option<PathBuf>,
    options: RecorderOptions,
    marble_radius: f64,
    board_center: (f64, f64),
    steps: u64,
    sequence: u32,
    last_flush: f64,
}

impl Recorder<BufWriter<File>> {
    /// Start a recording that [`Recorder::finish`] puts at `path` (replacing the file there),
    /// writing the game's header at once, with the default [`RecorderOptions`]. Until `finish`
    /// the game goes to [`Recorder::partial_path`] and `path` is left alone.
    pub fn create(path: &Path, info: &GameInfo) -> Result<Self, RecordError> {
        Recorder::create_with(path, info, RecorderOptions::default())
    }

    /// Like [`Recorder::create`], with options.
    pub fn create_with(
        path: &Path,
        info: &GameInfo,
        options: RecorderOptions,
    ) -> Result<Self, RecordError> {
        let create_err = |path: &Path, source| RecordError::Io {
            path: path.to_path_buf(),
            action: "cannot create the recording",
            source,
        };
        // Renaming onto a directory fails only in `finish`: say so before the game, not after.
        if path.is_dir() {
            return Err(create_err(
                path,
                std::io::Error::from(std::io::ErrorKind::IsADirectory),
            ));
        }
        let partial = Recorder::partial_path(path);
        // A `.partial` file already there is the only log of a game that was killed: it is
        // kept, under the first free `.partial.<n>` name, not truncated.
        if partial.exists() {
            let kept = (1u32..)
                .map(|n| {
                    let mut name = partial.as_os_str().to_owned();
                    name.push(format!(".{n}"));
                    PathBuf::from(name)
                })
                .find(|p| !p.exists())
                .ok_or_else(|| create_err(&partial, std::io::ErrorKind::AlreadyExists.into()))?;
            std::fs::rename(&partial, &kept).map_err(|source| RecordError::Io {
                path: partial.clone(),
                action: "cannot keep the unfinished recording already there",
                source,
            })?;
        }
        let file = File::create(&partial).map_err(|source| create_err(&partial, source))?;
        match Recorder::new(BufWriter::new(file), &partial, info, options) {
            Ok(mut rec) => {
                rec.commit_to = Some(path.to_path_buf());
                Ok(rec)
            }
            Err(e) => {
                let _ = std::fs::remove_file(&partial);
                Err(e)
            }
        }
    }

    /// Where a recording bound for `path` is written until it is finished: `path` with
    /// `.partial` appended (`game.mcap.partial`). A process killed mid-game leaves its log
    /// there, for [`read_recovering`](super::read_recovering).
    pub fn partial_path(path: &Path) -> PathBuf {
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        PathBuf::from(partial)
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// Record into any seekable writer; `name` stands for the file in error messages.
    pub fn new(
        w: W,
        name: impl AsRef<Path>,
        info: &GameInfo,
        options: RecorderOptions,
    ) -> Result<Self, RecordError> {
        let path = name.as_ref().to_path_buf();
        if !(options.flush_every.is_finite() && options.flush_every > 0.0) {
            return Err(RecordError::Unrecordable {
                path,
                what: "with these options".to_string(),
                fault: format!(
                    "flush_every must be a positive number of seconds, got {}",
                    options.flush_every
                ),
            });
        }
        let mcap_err = |source| RecordError::Write {
            path: path.clone(),
            source,
        };
        let mut writer = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("marblemaze/", env!("CARGO_PKG_VERSION")))
            .compression(options.compress.then_some(mcap::Compression::Zstd))
            // One thread: games are recorded in parallel, one writer each.
            .compression_threads(0)
            // Chunks are closed by the flush period, not by size.
            .chunk_size(None)
            .create(w)
            .map_err(mcap_err)?;
        let mut channel = |name: &str, schema: Vec<u8>, topic: &str| -> Result<u16, RecordError> {
            let id = writer
                .add_schema(name, "jsonschema", &schema)
                .map_err(mcap_err)?;
            writer
                .add_channel(id, topic, "json", &BTreeMap::new())
                .map_err(mcap_err)
        };
        let perf_schema = schema::performance();
        let channels = Channels {
            info: channel(schema_name::INFO, schema::info(), topic::INFO)?,
            step: channel(schema_name::STEP, schema::step(), topic::STEP)?,
            event: channel(schema_name::EVENT, schema::event(), topic::EVENT)?,
            result: channel(schema_name::RESULT, schema::result(), topic::RESULT)?,
            performed: channel(
                schema_name::PERFORMANCE,
                perf_schema.clone(),
                topic::PERFORMED,
            )?,
            segment: channel(schema_name::PERFORMANCE, perf_schema, topic::SEGMENT)?,
            log: channel("foxglove.Log", schema::log(), topic::LOG)?,
            scene: channel("foxglove.SceneUpdate", schema::scene_update(), topic::SCENE)?,
            tf: channel(
                "foxglove.FrameTransform",
                schema::frame_transform(),
                topic::TF,
            )?,
        };
        let maze = &info.maze;
        let mut rec = Recorder {
            writer: Some(writer),
            channels,
            path,
            commit_to: None,
            options,
            marble_radius: maze.marble_radius,
            board_center: (maze.width / 2.0, maze.height / 2.0),
            steps: 0,
            sequence: 0,
            last_flush: 0.0,
        };
        let header = InfoMsg {
            timestamp: Stamp::from_secs(0.0),
            format: wire::FORMAT_NAME.to_string(),
            version: wire::FORMAT_VERSION,
            player: info.player.clone(),
            seed: info.seed,
            control_hz: info.control_hz,
            note: info.note.clone(),
            maze_name: maze.name.clone(),
            maze_toml: maze.to_toml_string(),
        };
        rec.write(rec.channels.info, 0.0, &header)?;
        if rec.options.scene_every > 0 {
            let scene = maze_scene(maze);
            rec.write(rec.channels.scene, 0.0, &scene)?;
        }
        // The header reaches the disk at once, so even a game killed in its first second leaves
        // a file that says what it was.
        rec.flush()?;
        Ok(rec)
    }

    /// Record one control period. Flushes when [`RecorderOptions::flush_every`] has passed.
    pub fn step(
        &mut self,
        observation: &Observation,
        truth: &TrueState,
    ) -> Result<(), RecordError> {
        let t = truth.time;
        let msg = StepMsg {
            timestamp: Stamp::from_secs(t),
            step: self.steps,
            observed: ObservedMsg {
                time: observation.time,
                position: observation.position.into(),
                velocity: observation.velocity.into(),
                angles: observation.angles.into(),
            },
            truth: TruthMsg {
                time: truth.time,
                position: truth.position.into(),
                velocity: truth.velocity.into(),
                angles: truth.angles.into(),
                command: truth.command.into(),
            },
        };
        self.write(self.channels.step, t, &msg)?;
        self.write(self.channels.tf, t, &self.board_transform(t, truth.angles))?;
        let every = u64::from(self.options.scene_every);
        if every > 0 && self.steps.is_multiple_of(every) {
            let scene = self.marble_scene(t, observation, truth);
            self.write(self.channels.scene, t, &scene)?;
        }
        self.steps += 1;
        // A NaN time or one that went back (a clock that went wrong) flushes too, rather than
        // never again until the clock caught up.
        let since = t - self.last_flush;
        let due = since.partial_cmp(&self.options.flush_every);
        if since < 0.0 || !matches!(due, Some(std::cmp::Ordering::Less)) {
            self.last_flush = t;
            self.flush()?;
        }
        Ok(())
    }

    /// Record a game event that happened at game time `time`. Flushes, so a penalty or the goal
    /// is on disk at once.
    pub fn event(&mut self, time: f64, event: &GameEvent) -> Result<(), RecordError> {
        let (kind, level, text) = match *event {
            GameEvent::FellInHole {
                hole,
                at,
                replaced_at,
            } => (
                EventKind::FellInHole {
                    hole: hole as u64,
                    at: at.into(),
                    replaced_at: replaced_at.into(),
                },
                LogLevel::Warning,
                format!(
                    "fell in hole {hole} at ({:.3}, {:.3}) m; +10 s penalty, marble put back at ({:.3}, {:.3}) m",
                    at.x, at.y, replaced_at.x, replaced_at.y
                ),
            ),
            GameEvent::NoProgress { at, replaced_at } => (
                EventKind::NoProgress {
                    at: at.into(),
                    replaced_at: replaced_at.into(),
                },
                LogLevel::Warning,
                format!(
                    "no progress for 10 s at ({:.3}, {:.3}) m; +10 s penalty, marble moved on to ({:.3}, {:.3}) m",
                    at.x, at.y, replaced_at.x, replaced_at.y
                ),
            ),
            GameEvent::ReachedGoal => (
                EventKind::ReachedGoal,
                LogLevel::Info,
                "reached the goal".to_string(),
            ),
            GameEvent::TimeLimit => (
                EventKind::TimeLimit,
                LogLevel::Warning,
                "time limit".to_string(),
            ),
        };
        let msg = EventMsg {
            timestamp: Stamp::from_secs(time),
            time,
            event: kind,
        };
        self.write(self.channels.event, time, &msg)?;
        self.write(
            self.channels.log,
            time,
            &LogMsg::new(time, level, "game", text),
        )?;
        self.flush()
    }

    /// Record a primitive the player performed (the teacher's label, the robot's choice), when
    /// it ends.
    pub fn performed(&mut self, p: &Performance) -> Result<(), RecordError> {
        self.performance(self.channels.performed, "player", p)
    }

    /// Record a primitive performance cut from observed play by segmentation.
    pub fn segment(&mut self, p: &Performance) -> Result<(), RecordError> {
        self.performance(self.channels.segment, "segmentation", p)
    }

    fn performance(&mut self, channel: u16, who: &str, p: &Performance) -> Result<(), RecordError> {
        // Its message carries plain numbers (a NaN would be written as null and not read back):
        // a non-finite one is refused here, by name, rather than make a file the reader refuses.
        if let Some((field, value)) = first_non_finite(p) {
            return Err(RecordError::Unrecordable {
                path: self.path.clone(),
                what: format!(
                    "the {who}'s {} ending at t = {:.3} s",
                    p.primitive, p.end_time
                ),
                fault: format!("`{field}` is {value}, not a finite number"),
            });
        }
        let msg = PerformanceMsg {
            timestamp: Stamp::from_secs(p.start_time),
            name: p.primitive.name().to_string(),
            performance: p.clone(),
        };
        // Logged when it ends, which is when a live player knows it.
        self.write(channel, p.end_time, &msg)?;
        let text = format!(
            "{}: {} from {:.2} s to {:.2} s ({}), progress {:.1} cm",
            who,
            p.primitive,
            p.start_time,
            p.end_time,
            p.end_reason,
            mazesim::units::m_to_cm(p.progress)
        );
        self.write(
            self.channels.log,
            p.end_time,
            &LogMsg::new(p.end_time, LogLevel::Info, "primitive", text),
        )
    }

    /// Close the current chunk and hand everything written so far to the operating system.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let writer = self.writer.as_mut().ok_or_else(|| RecordError::Closed {
            path: self.path.clone(),
        })?;
        let res = writer.flush();
        self.check(res)
    }

    /// Write the game's outcome (when the game ended) and close the file properly; a recorder
    /// from [`Recorder::create`] then moves it from [`Recorder::partial_path`] to its path.
    /// Returns the underlying writer.
    pub fn finish(self, result: Option<&GameResult>) -> Result<W, RecordError> {
        self.close(result)
    }

    /// Close the log of a game that was stopped before its end (no result), and say where it
    /// is. It takes its name only when no file is there: the log of a stop explains the stop,
    /// but it never replaces an earlier recording, and otherwise stays, complete, at
    /// [`Recorder::partial_path`].
    pub fn finish_stopped(mut self) -> Result<PathBuf, RecordError> {
        let keep_earlier = self
            .commit_to
            .as_ref()
            .is_some_and(|target| target.symlink_metadata().is_ok());
        if !keep_earlier {
            let at = self.target().to_path_buf();
            self.close(None)?;
            return Ok(at);
        }
        self.commit_to = None;
        let at = self.path.clone();
        self.close(None)?;
        // A stop may come of a power or servo fault: the log must be on the disk, as the
        // renamed one is.
        sync_to_disk(&at)?;
        Ok(at)
    }

    fn close(mut self, result: Option<&GameResult>) -> Result<W, RecordError> {
        if let Some(r) = result {
            let t = r.trajectory.last().map_or(r.time_s, |s| s.time);
            let msg = ResultMsg {
                timestamp: Stamp::from_secs(t),
                reached_goal: r.reached_goal,
                time_s: r.time_s,
                failures: r.failures,
                path_length_m: r.path_length_m,
                avg_velocity_m_s: r.avg_velocity_m_s,
            };
            self.write(self.channels.result, t, &msg)?;
        }
        let mut writer = self.writer.take().ok_or_else(|| RecordError::Closed {
            path: self.path.clone(),
        })?;
        writer.finish().map_err(|source| RecordError::Write {
            path: self.path.clone(),
            source,
        })?;
        let mut inner = writer.into_inner();
        inner.flush().map_err(|source| RecordError::Io {
            path: self.path.clone(),
            action: "cannot write the recording",
            source,
        })?;
        if let Some(target) = self.commit_to.take() {
            // On the disk before the rename, so a crash leaves the old file or the whole new one.
            sync_to_disk(&self.path)?;
            std::fs::rename(&self.path, &target).map_err(|source| RecordError::Io {
                path: target,
                action: "cannot move the finished recording into place",
                source,
            })?;
        }
        Ok(inner)
    }

    /// Where [`Recorder::finish`] puts the recording.
    pub fn target(&self) -> &Path {
        self.commit_to.as_deref().unwrap_or(&self.path)
    }

    /// Steps recorded so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    fn write<T: Serialize>(&mut self, channel: u16, time: f64, msg: &T) -> Result<(), RecordError> {
        let data = serde_json::to_vec(msg).map_err(|e| RecordError::Unrecordable {
            path: self.path.clone(),
            what: format!("a message at t = {time:.3} s"),
            fault: e.to_string(),
        })?;
        let writer = self.writer.as_mut().ok_or_else(|| RecordError::Closed {
            path: self.path.clone(),
        })?;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: nanos(time),
            publish_time: nanos(time),
        };
        self.sequence = self.sequence.wrapping_add(1);
        let res = writer.write_to_known_channel(&header, &data);
        self.check(res)
    }

    /// A failed write leaves the MCAP writer unusable: drop it, so later calls say "closed"
    /// instead of writing garbage after a hole.
    fn check(&mut self, res: mcap::McapResult<()>) -> Result<(), RecordError> {
        res.map_err(|source| {
            self.writer = None;
            RecordError::Write {
                path: self.path.clone(),
                source,
            }
        })
    }

    /// World → board: the board tilts about its centre. A positive `angles.x` lowers the +x
    /// side (the marble rolls toward +x): a rotation about +y by `angles.x`; a positive
    /// `angles.y` lowers the +y side: a rotation about +x by `-angles.y`.
    fn board_transform(&self, t: f64, angles: BoardAngles) -> Value {
        let (ax, ay) = if angles.is_finite() {
            (angles.x, angles.y)
        } else {
            (0.0, 0.0)
        };
        let q = nalgebra::UnitQuaternion::from_euler_angles(-ay, ax, 0.0);
        let c = nalgebra::Vector3::new(self.board_center.0, self.board_center.1, 0.0);
        let tr = c - q * c;
        json!({
            "timestamp": Stamp::from_secs(t),
            "parent_frame_id": "world",
            "child_frame_id": "board",
            "translation": { "x": tr.x, "y": tr.y, "z": tr.z },
            "rotation": { "x": q.i, "y": q.j, "z": q.k, "w": q.w }
        })
    }

    fn marble_scene(&self, t: f64, observation: &Observation, truth: &TrueState) -> Value {
        let r = self.marble_radius;
        let sphere = |x: f64, y: f64, color: Value| {
            json!({
                "pose": pose(x, y, r, 0.0),
                "size": { "x": 2.0 * r, "y": 2.0 * r, "z": 2.0 * r },
                "color": color
            })
        };
        let mut spheres = vec![sphere(
            truth.position.x,
            truth.position.y,
            rgba(0.75, 0.75, 0.8, 1.0),
        )];
        if observation.position.x.is_finite() && observation.position.y.is_finite() {
            spheres.push(sphere(
                observation.position.x,
                observation.position.y,
                rgba(0.1, 0.4, 1.0, 0.5),
            ));
        }
        json!({
            "deletions": [],
            "entities": [{
                "timestamp": Stamp::from_secs(t),
                "frame_id": "board",
                "id": "marble",
                "lifetime": { "sec": 0, "nsec": 0 },
                "frame_locked": true,
                "metadata": [
                    { "key": "true", "value": "grey sphere" },
                    { "key": "observed", "value": "blue sphere" }
                ],
                "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [],
                "lines": [], "triangles": [], "texts": [], "models": []
            }]
        })
    }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Value {
    let (s, c) = (yaw / 2.0).sin_cos();
    json!({
        "position": { "x": x, "y": y, "z": z },
        "orientation": { "x": 0.0, "y": 0.0, "z": s, "w": c }
    })
}

/// The maze as a scene entity in the board frame: the floor, the walls, the holes, the goal and
/// the printed path. Written once; it stays until replaced.
fn maze_scene(maze: &Maze) -> Value {
    const WALL_HEIGHT: f64 = 0.015;
    let mut cubes = vec![json!({
        "pose": pose(maze.width / 2.0, maze.height / 2.0, -0.001, 0.0),
        "size": { "x": maze.width, "y": maze.height, "z": 0.002 },
        "color": rgba(0.85, 0.7, 0.5, 1.0)
    })];
    for w in maze.all_walls() {
        let c = w.center();
        let d = w.b - w.a;
        cubes.push(json!({
            "pose": pose(c.x, c.y, WALL_HEIGHT / 2.0, d.y.atan2(d.x)),
            "size": { "x": w.length(), "y": w.thickness, "z": WALL_HEIGHT },
            "color": rgba(0.55, 0.35, 0.2, 1.0)
        }));
    }
    let disc = |x: f64, y: f64, radius: f64, color: Value| {
        json!({
            "pose": pose(x, y, 0.0005, 0.0),
            "size": { "x": 2.0 * radius, "y": 2.0 * radius, "z": 0.001 },
            "bottom_scale": 1.0, "top_scale": 1.0,
            "color": color
        })
    };
    let mut cylinders: Vec<Value> = maze
        .holes
        .iter()
        .map(|h| {
            disc(
                h.center.x,
                h.center.y,
                h.radius,
                rgba(0.05, 0.05, 0.05, 1.0),
            )
        })
        .collect();
    cylinders.push(disc(
        maze.goal.center.x,
        maze.goal.center.y,
        maze.goal.radius,
        rgba(0.1, 0.7, 0.2, 0.8),
    ));
    let points: Vec<Value> = maze
        .path
        .iter()
        .map(|p| json!({ "x": p.x, "y": p.y, "z": 0.001 }))
        .collect();
    json!({
        "deletions": [],
        "entities": [{
            "timestamp": Stamp::from_secs(0.0),
            "frame_id": "board",
            "id": "maze",
            "lifetime": { "sec": 0, "nsec": 0 },
            "frame_locked": true,
            "metadata": [{ "key": "maze", "value": maze.name }],
            "arrows": [], "cubes": cubes, "spheres": [], "cylinders": cylinders,
            "lines": [{
                "type": 0,
                "pose": pose(0.0, 0.0, 0.0, 0.0),
                "thickness": 0.002,
                "scale_invariant": false,
                "points": points,
                "color": rgba(0.9, 0.1, 0.1, 0.8),
                "colors": [],
                "indices": []
            }],
            "triangles": [], "texts": [], "models": []
        }]
    })
}

/// A recorder watches a game as it is played: wrap an environment in
/// [`Watched`](crate::env::Watched) with a recorder as the observer and every step, event and
/// performed primitive goes to the file. A step without a true state (a real board) records
/// nothing, since a step sample holds both.
impl<W: Write + Seek> crate::env::GameObserver for Recorder<W> {
    fn step(
        &mut self,
        observation: &Observation,
        truth: Option<&TrueState>,
        events: &[GameEvent],
    ) -> Result<(), crate::env::EnvError> {
        let fail = |e: RecordError| crate::env::EnvError::Observer(Box::new(e));
        if let Some(truth) = truth {
            Recorder::step(self, observation, truth).map_err(fail)?;
        }
        for e in events {
            self.event(observation.time, e).map_err(fail)?;
        }
        Ok(())
    }

    fn performed(&mut self, performance: &Performance) -> Result<(), crate::env::EnvError> {
        Recorder::performed(self, performance)
            .map_err(|e| crate::env::EnvError::Observer(Box::new(e)))
    }
}

/// The first field of a performance that is NaN or infinite, by its path in the message.
fn first_non_finite(p: &Performance) -> Option<(&'static str, f64)> {
    const START: [&str; 6] = [
        "start.position.x",
        "start.position.y",
        "start.velocity.x",
        "start.velocity.y",
        "start.angles.x",
        "start.angles.y",
    ];
    const END: [&str; 6] = [
        "end.position.x",
        "end.position.y",
        "end.velocity.x",
        "end.velocity.y",
        "end.angles.x",
        "end.angles.y",
    ];
    const SUBGOAL: [&str; 6] = [
        "subgoal.position.x",
        "subgoal.position.y",
        "subgoal.velocity.x",
        "subgoal.velocity.y",
        "subgoal.angles.x",
        "subgoal.angles.y",
    ];
    let times = [
        ("start_time", p.start_time),
        ("end_time", p.end_time),
        ("progress", p.progress),
    ];
    let subgoal = p.subgoal.map(|g| g.to_array());
    times
        .into_iter()
        .chain(START.into_iter().zip(p.start.to_array()))
        .chain(END.into_iter().zip(p.end.to_array()))
        .chain(subgoal.into_iter().flat_map(|g| SUBGOAL.into_iter().zip(g)))
        .find(|(_, v)| !v.is_finite())
}

/// Flushes the file at `path` to the disk.
fn sync_to_disk(path: &Path) -> Result<(), RecordError> {
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .and_then(|f| f.sync_all())
        .map_err(|source| RecordError::Io {
            path: path.to_path_buf(),
            action: "cannot write the recording",
            source,
        })
}
