//! What can go wrong writing or reading a recording.
//!
//! A recording that stops early (the writer was killed, the disk filled up) and one whose bytes
//! were damaged are told apart, because the first is normal after a crash and can be recovered
//! up to its last whole chunk with [`read_recovering`](super::read_recovering), while the second
//! points at a bad copy or a bad disk.

use std::path::PathBuf;
use thiserror::Error;

/// An error writing or reading an MCAP game recording. Every variant names the file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The file could not be created, written or read.
    #[error("{}: {action}: {source}", path.display())]
    Io {
        /// The recording.
        path: PathBuf,
        /// What was being done ("cannot create the recording", ...).
        action: &'static str,
        /// The operating system's reason.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed (usually an I/O failure underneath).
    #[error("{}: cannot write the recording: {source}", path.display())]
    Write {
        /// The recording.
        path: PathBuf,
        /// The MCAP library's reason.
        #[source]
        source: mcap::McapError,
    },
    /// A value handed to the recorder cannot be recorded.
    #[error("{}: cannot record {what}: {fault}", path.display())]
    Unrecordable {
        /// The recording.
        path: PathBuf,
        /// What was to be recorded ("a step at t = 1.25 s", ...).
        what: String,
        /// Why not.
        fault: String,
    },
    /// The recorder was used after [`Recorder::finish`](super::Recorder::finish) or after a
    /// failed write.
    #[error("{}: the recorder is closed (finished, or a write failed before)", path.display())]
    Closed {
        /// The recording.
        path: PathBuf,
    },
    /// The file is not an MCAP file at all.
    #[error("{}: not an MCAP recording ({detail})", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        detail: String,
    },
    /// The file stops before its end: the writer did not finish it (it was killed, crashed or is
    /// still writing). Everything up to `last_time` can be read with
    /// [`read_recovering`](super::read_recovering).
    #[error(
        "{}: the recording is truncated: it stops after {messages} whole messages \
         (game time {last_time:.3} s); the writer did not finish it ({detail})",
        path.display()
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Whole messages read before the end.
        messages: usize,
        /// Game time of the last whole step read, seconds (0 when none).
        last_time: f64,
        /// The MCAP reader's description of where it stopped.
        detail: String,
    },
    /// The file's bytes are damaged: a checksum, a record or a compressed chunk does not decode.
    #[error(
        "{}: the recording is corrupt after {messages} whole messages (game time {last_time:.3} s): {detail}",
        path.display()
    )]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Whole messages read before the damage.
        messages: usize,
        /// Game time of the last whole step read before the damage, seconds (0 when none).
        last_time: f64,
        /// What is damaged.
        detail: String,
    },
    /// A message decodes as MCAP but its JSON does not fit the channel's schema.
    #[error("{}: message {index} on `{topic}` does not decode: {detail}", path.display())]
    BadMessage {
        /// The file.
        path: PathBuf,
        /// The channel's topic.
        topic: String,
        /// The message's position in the file (0-based, over all channels).
        index: usize,
        /// What does not fit.
        detail: String,
    },
    /// The file is readable but not a marblemaze game (no game header, an unknown format version).
    #[error("{}: not a marblemaze game recording: {detail}", path.display())]
    NotAGame {
        /// The file.
        path: PathBuf,
        /// What is missing or unexpected.
        detail: String,
    },
}

impl RecordError {
    /// True for [`RecordError::Truncated`]: the file stops early, and
    /// [`read_recovering`](super::read_recovering) returns what it holds.
    pub fn is_truncated(&self) -> bool {
        matches!(self, RecordError::Truncated { .. })
    }

    /// True for [`RecordError::Corrupt`] and [`RecordError::BadMessage`]: bytes are damaged.
    pub fn is_corrupt(&self) -> bool {
        matches!(
            self,
            RecordError::Corrupt { .. } | RecordError::BadMessage { .. }
        )
    }
}
