//! Reading a recording back into the types it was recorded from.

use super::error::RecordError;
use super::wire::{self, EventKind, EventMsg, InfoMsg, PerformanceMsg, ResultMsg, StepMsg, topic};
use super::{GameInfo, GameRecording, StepSample, TimedEvent, trajectory_sample};
use mazesim::Maze;
use mazesim::game::{GameEvent, GameResult};
use mazesim::sim::{Observation, TrueState};
use serde::de::DeserializeOwned;
use std::collections::HashMap;
use std::path::Path;

/// What [`read_recovering`] could read from a file that may be damaged.
#[derive(Debug)]
pub struct Recovered {
    /// Everything up to the last whole chunk before the damage (all of it for a sound file).
    pub recording: GameRecording,
    /// Why reading stopped early: [`RecordError::Truncated`] or [`RecordError::Corrupt`]
    /// (`None` for a sound, finished file).
    pub damage: Option<RecordError>,
}

/// Read a finished recording. A file that stops early gives [`RecordError::Truncated`], damaged
/// bytes [`RecordError::Corrupt`] (use [`read_recovering`] to get what such a file holds).
pub fn read_recording(path: &Path) -> Result<GameRecording, RecordError> {
    let bytes = read_file(path)?;
    read_recording_bytes(&bytes, path)
}

/// Like [`read_recording`], from the bytes of a file; `name` stands for the file in errors.
pub fn read_recording_bytes(
    bytes: &[u8],
    name: impl AsRef<Path>,
) -> Result<GameRecording, RecordError> {
    let (recording, damage) = decode(bytes, name.as_ref())?;
    match damage {
        Some(e) => Err(e),
        None => Ok(recording),
    }
}

/// Read as much of a recording as is whole: all of a sound file, and everything up to the last
/// whole chunk of a truncated (the writer was killed) or damaged one. Fails only when not even
/// the game's header can be read.
pub fn read_recovering(path: &Path) -> Result<Recovered, RecordError> {
    let bytes = read_file(path)?;
    read_recovering_bytes(&bytes, path)
}

/// Like [`read_recovering`], from the bytes of a file; `name` stands for the file in errors.
pub fn read_recovering_bytes(
    bytes: &[u8],
    name: impl AsRef<Path>,
) -> Result<Recovered, RecordError> {
    let (recording, damage) = decode(bytes, name.as_ref())?;
    Ok(Recovered { recording, damage })
}

fn read_file(path: &Path) -> Result<Vec<u8>, RecordError> {
    mbpolicy::read_file(path).map_err(|source| RecordError::Io {
        path: path.to_path_buf(),
        action: "cannot read the recording",
        source,
    })
}

/// The game so far while decoding.
struct Partial {
    info: Option<GameInfo>,
    steps: Vec<StepSample>,
    events: Vec<TimedEvent>,
    performed: Vec<crate::primitive::Performance>,
    segments: Vec<crate::primitive::Performance>,
    result: Option<ResultMsg>,
    messages: usize,
}

impl Partial {
    fn last_time(&self) -> f64 {
        self.steps.last().map_or(0.0, |s| s.truth.time)
    }
}

/// Decode every whole message; the error that stopped decoding comes back beside what was read.
/// Only a file without a readable game header is an error by itself.
fn decode(bytes: &[u8], path: &Path) -> Result<(GameRecording, Option<RecordError>), RecordError> {
    let mut g = Partial {
        info: None,
        steps: Vec::new(),
        events: Vec::new(),
        performed: Vec::new(),
        segments: Vec::new(),
        result: None,
        messages: 0,
    };
    let damage = decode_into(bytes, path, &mut g).err();
    let Some(info) = g.info else {
        // Nothing is usable without the header; say why it is missing.
        return Err(damage.unwrap_or_else(|| RecordError::NotAGame {
            path: path.to_path_buf(),
            detail: format!("no `{}` message", topic::INFO),
        }));
    };
    let mut recording = GameRecording {
        info,
        steps: g.steps,
        events: g.events,
        performed: g.performed,
        segments: g.segments,
        result: None,
    };
    recording.result = g.result.map(|r| GameResult {
        reached_goal: r.reached_goal,
        time_s: r.time_s,
        failures: r.failures,
        path_length_m: r.path_length_m,
        avg_velocity_m_s: r.avg_velocity_m_s,
        trajectory: recording.steps.iter().map(trajectory_sample).collect(),
    });
    Ok((recording, damage))
}

fn decode_into(bytes: &[u8], path: &Path, g: &mut Partial) -> Result<(), RecordError> {
    if bytes.len() < mcap::MAGIC.len() {
        return Err(if mcap::MAGIC.starts_with(bytes) {
            RecordError::Truncated {
                path: path.to_path_buf(),
                messages: 0,
                last_time: 0.0,
                detail: format!("the file holds only {} bytes", bytes.len()),
            }
        } else {
            not_mcap(path)
        });
    }
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(not_mcap(path));
    }
    // The sans-io reader with a length limit and chunk checksums checked before any of a chunk's
    // messages are used: a damaged length field then gives an error instead of a huge
    // allocation, and a damaged chunk gives none of its messages.
    let limit = bytes.len().max(MIN_RECORD_LIMIT);
    // A writer that finishes ends the file with the magic bytes; one that was killed leaves it
    // ending anywhere, often inside a chunk it had begun.
    let finished = bytes.len() >= 2 * mcap::MAGIC.len() && bytes.ends_with(mcap::MAGIC);
    let mut reader = mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            // A damaged record type or length outside any chunk (which would make a whole
            // chunk vanish unnoticed) fails the data section's checksum at its end.
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(limit),
    );
    let mut rest = bytes;
    let mut topics: HashMap<u16, String> = HashMap::new();
    let mut index = 0usize;
    let mut past_data_end = false;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event.map_err(|e| classify(e, path, g, finished))? {
            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
                continue;
            }
            mcap::sans_io::LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let record =
            mcap::parse_record(opcode, data).map_err(|e| classify(e, path, g, finished))?;
        let (channel, data) = match record {
            // The summary repeats the channels; it is read to the end only to check it is whole.
            _ if past_data_end => continue,
            mcap::records::Record::DataEnd(_) => {
                past_data_end = true;
                continue;
            }
            mcap::records::Record::Channel(c) => {
                topics.insert(c.id, c.topic);
                continue;
            }
            mcap::records::Record::Message { header, data } => (header.channel_id, data),
            // Schemas (only Foxglove needs them), indexes, the summary: nothing to rebuild from.
            _ => continue,
        };
        let Some(topic) = topics.get(&channel).map(String::as_str) else {
            return Err(RecordError::Corrupt {
                path: path.to_path_buf(),
                messages: g.messages,
                last_time: g.last_time(),
                detail: format!(
                    "message {index} is on channel {channel}, which the file never declared"
                ),
            });
        };
        decode_message(topic, &data, path, index, g)?;
        index += 1;
        g.messages += 1;
    }
    Ok(())
}

/// Larger than any record a game recording holds (its chunks close every fraction of a second).
const MIN_RECORD_LIMIT: usize = 64 << 20;

fn decode_message(
    topic: &str,
    data: &[u8],
    path: &Path,
    index: usize,
    g: &mut Partial,
) -> Result<(), RecordError> {
    if g.info.is_none() && topic != topic::INFO {
        return Err(RecordError::NotAGame {
            path: path.to_path_buf(),
            detail: format!("the first message is on `{topic}`, not `{}`", topic::INFO),
        });
    }
    match topic {
        topic::INFO => {
            let m: InfoMsg = parse(data, path, topic, index)?;
            g.info = Some(info_from(m, path)?);
        }
        topic::STEP => {
            let m: StepMsg = parse(data, path, topic, index)?;
            if m.step != g.steps.len() as u64 {
                return Err(RecordError::Corrupt {
                    path: path.to_path_buf(),
                    messages: g.messages,
                    last_time: g.last_time(),
                    detail: format!(
                        "step {} follows step {}: steps are missing",
                        m.step,
                        g.steps.len() as i64 - 1
                    ),
                });
            }
            g.steps.push(step_from(m));
        }
        topic::EVENT => {
            let m: EventMsg = parse(data, path, topic, index)?;
            g.events.push(TimedEvent {
                time: m.time,
                event: event_from(m.event),
            });
        }
        topic::PERFORMED => {
            let m: PerformanceMsg = parse(data, path, topic, index)?;
            g.performed.push(m.performance);
        }
        topic::SEGMENT => {
            let m: PerformanceMsg = parse(data, path, topic, index)?;
            g.segments.push(m.performance);
        }
        topic::RESULT => {
            g.result = Some(parse(data, path, topic, index)?);
        }
        // Viewing channels (`/scene`, `/tf`, `/log`) repeat what the data channels hold, and
        // a later version may add channels: neither is needed to rebuild the game.
        _ => {}
    }
    Ok(())
}

fn not_mcap(path: &Path) -> RecordError {
    RecordError::NotMcap {
        path: path.to_path_buf(),
        detail: "the file does not start with the MCAP magic bytes".to_string(),
    }
}

/// Tell "the writer stopped" from "the bytes are damaged": a file without the end magic was
/// never finished, whatever the point it stops at; in a finished file anything that does not
/// decode is damage.
fn classify(e: mcap::McapError, path: &Path, g: &Partial, finished: bool) -> RecordError {
    let path = path.to_path_buf();
    let (messages, last_time) = (g.messages, g.last_time());
    if !finished {
        return RecordError::Truncated {
            path,
            messages,
            last_time,
            detail: format!("no end magic; reading stopped at: {e}"),
        };
    }
    let detail = match e {
        mcap::McapError::UnexpectedEof => "a record runs past the end of the file".to_string(),
        // The start magic was checked before reading, so this is the end magic.
        mcap::McapError::BadMagic => {
            "the magic bytes at the end of the file are damaged".to_string()
        }
        e => e.to_string(),
    };
    RecordError::Corrupt {
        path,
        messages,
        last_time,
        detail,
    }
}

fn parse<T: DeserializeOwned>(
    data: &[u8],
    path: &Path,
    topic: &str,
    index: usize,
) -> Result<T, RecordError> {
    serde_json::from_slice(data).map_err(|e| RecordError::BadMessage {
        path: path.to_path_buf(),
        topic: topic.to_string(),
        index,
        detail: e.to_string(),
    })
}

fn info_from(m: InfoMsg, path: &Path) -> Result<GameInfo, RecordError> {
    let not_a_game = |detail: String| RecordError::NotAGame {
        path: path.to_path_buf(),
        detail,
    };
    if m.format != wire::FORMAT_NAME {
        return Err(not_a_game(format!(
            "format `{}`, expected `{}`",
            m.format,
            wire::FORMAT_NAME
        )));
    }
    if m.version != wire::FORMAT_VERSION {
        return Err(not_a_game(format!(
            "format version {} (this build reads version {})",
            m.version,
            wire::FORMAT_VERSION
        )));
    }
    let origin = format!(
        "{} (maze `{}` stored in the recording)",
        path.display(),
        m.maze_name
    );
    let maze = Maze::from_toml_str(&m.maze_toml, &origin).map_err(|e| not_a_game(e.to_string()))?;
    Ok(GameInfo {
        player: m.player,
        maze,
        seed: m.seed,
        control_hz: m.control_hz,
        note: m.note,
    })
}

fn step_from(m: StepMsg) -> StepSample {
    let o = m.observed;
    let t = m.truth;
    StepSample {
        observation: Observation {
            time: o.time,
            position: o.position.point(),
            velocity: o.velocity.vec(),
            angles: o.angles.angles(),
        },
        truth: TrueState {
            time: t.time,
            position: t.position.point(),
            velocity: t.velocity.vec(),
            angles: t.angles.angles(),
            command: t.command.angles(),
        },
    }
}

fn event_from(k: EventKind) -> GameEvent {
    match k {
        EventKind::FellInHole {
            hole,
            at,
            replaced_at,
        } => GameEvent::FellInHole {
            // A hole index beyond usize cannot come from this writer; saturate rather than wrap.
            hole: usize::try_from(hole).unwrap_or(usize::MAX),
            at: at.point(),
            replaced_at: replaced_at.point(),
        },
        EventKind::NoProgress { at, replaced_at } => GameEvent::NoProgress {
            at: at.point(),
            replaced_at: replaced_at.point(),
        },
        EventKind::ReachedGoal => GameEvent::ReachedGoal,
        EventKind::TimeLimit => GameEvent::TimeLimit,
    }
}
