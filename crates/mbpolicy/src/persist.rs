//! Saving and loading a policy (database, parameters and Q table) in a versioned binary file.
//!
//! Layout, little-endian: the magic `MBPOLICY`, the format version (u32), the payload length
//! (u64), an FNV-1a 64-bit checksum of the payload (u64), then the payload: parameters, schema,
//! points (structure of arrays) and the Q rows in ascending state order. The checksum and the
//! explicit length turn a corrupt or truncated file into an error; every read is bounds-checked
//! so no file can make loading panic. Files are written to a temporary sibling and renamed, so
//! a crash mid-write leaves the previous file intact.

use std::path::Path;

use crate::database::{DataPoint, Database, Schema};
use crate::error::{Error, Result};
use crate::params::Params;
use crate::policy::Policy;
use crate::qtable::{QTable, StateKey};

/// The magic bytes opening every policy file.
pub const MAGIC: [u8; 8] = *b"MBPOLICY";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;
const HEADER_LEN: usize = 8 + 4 + 8 + 8;

fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

struct Writer(Vec<u8>);

impl Writer {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        match end {
            Some(end) => {
                let s = &self.bytes[self.at..end];
                self.at = end;
                Ok(s)
            }
            None => Err(Error::Truncated {
                offset: self.at,
                needed: n.saturating_sub(self.bytes.len() - self.at),
            }),
        }
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn u8(&mut self) -> Result<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_le_bytes(self.array()?))
    }
    /// A count of items of `item_size` bytes each, refused if the rest of the input cannot hold
    /// them (so a corrupt count never triggers a huge allocation).
    fn count(&mut self, item_size: usize) -> Result<usize> {
        let c = self.u64()?;
        let left = (self.bytes.len() - self.at) as u64;
        match c.checked_mul(item_size.max(1) as u64) {
            Some(total) if total <= left => Ok(c as usize),
            _ => Err(Error::Corrupt {
                reason: format!("count {c} at offset {} exceeds the data left", self.at - 8),
            }),
        }
    }
}

fn corrupt(reason: impl Into<String>) -> Error {
    Error::Corrupt {
        reason: reason.into(),
    }
}

impl Policy {
    /// The policy as the bytes of a policy file. Fails if the Q table (edited through
    /// [`Policy::q_table_mut`]) names a point the database does not hold.
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let (db, params, q) = self.parts();
        for st in q.states() {
            for e in q.row(st) {
                db.check_point(e.point)?;
            }
        }
        let s = db.schema();
        let mut w = Writer(Vec::new());
        w.f64(params.initial_q);
        w.f64(params.beta);
        w.f64(params.gamma);
        w.u64(params.neighbours as u64);
        w.f64(params.delta);
        w.u64(s.dim() as u64);
        for &x in s.weights() {
            w.f64(x);
        }
        w.u64(s.feature_count() as u64);
        w.f64(s.feature_weight());
        w.u64(s.outcome_dim() as u64);
        w.u64(db.len() as u64);
        for id in db.ids() {
            for &x in db.continuous(id) {
                w.f64(x);
            }
            for &c in db.features(id) {
                w.u8(c);
            }
            w.u8(db.label(id));
            for &y in db.outcome(id) {
                w.f64(y);
            }
        }
        let states = q.states();
        w.u64(states.len() as u64);
        for st in states {
            let row = q.row(st);
            w.u64(st.0);
            w.u64(row.len() as u64);
            for e in row {
                w.u32(e.point.0);
                w.f64(e.value);
            }
        }
        let payload = w.0;
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&fnv1a(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        Ok(out)
    }

    /// A policy from the bytes of a policy file; any defect gives an error.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
            return Err(Error::Truncated {
                offset: bytes.len(),
                needed: HEADER_LEN - bytes.len(),
            });
        }
        let mut h = Reader { bytes, at: 0 };
        if h.take(8).map_err(|_| Error::NotAPolicyFile)? != MAGIC {
            return Err(Error::NotAPolicyFile);
        }
        let version = h.u32()?;
        if version != FORMAT_VERSION {
            return Err(Error::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let len = h.u64()?;
        let sum = h.u64()?;
        let rest = (bytes.len() - HEADER_LEN) as u64;
        if len > rest {
            return Err(Error::Truncated {
                offset: bytes.len(),
                needed: (len - rest) as usize,
            });
        }
        if len < rest {
            return Err(corrupt(format!("{} bytes after the payload", rest - len)));
        }
        let payload = &bytes[HEADER_LEN..];
        if fnv1a(payload) != sum {
            return Err(corrupt("checksum mismatch"));
        }
        let mut r = Reader {
            bytes: payload,
            at: 0,
        };
        let initial_q = r.f64()?;
        let beta = r.f64()?;
        let gamma = r.f64()?;
        let neighbours = usize::try_from(r.u64()?).map_err(|_| corrupt("neighbours overflow"))?;
        let delta = r.f64()?;
        let params = Params {
            initial_q,
            beta,
            gamma,
            neighbours,
            delta,
        };
        params.validate()?;
        let dim = r.count(8)?;
        let mut weights = Vec::with_capacity(dim);
        for _ in 0..dim {
            weights.push(r.f64()?);
        }
        let feature_count = usize::try_from(r.u64()?).map_err(|_| corrupt("feature count"))?;
        let feature_weight = r.f64()?;
        // No values follow the count itself (they are per point): bounded by the schema.
        let outcome_dim = usize::try_from(r.u64()?).map_err(|_| corrupt("outcome size"))?;
        let schema = Schema::new(weights, feature_count, feature_weight, outcome_dim)?;
        let point_size = 8 * dim + feature_count + 1 + 8 * outcome_dim;
        let n = r.count(point_size)?;
        let mut db = Database::new(schema);
        let mut x = vec![0.0; dim];
        let mut f = vec![0u8; feature_count];
        let mut y = vec![0.0; outcome_dim];
        for _ in 0..n {
            for v in x.iter_mut() {
                *v = r.f64()?;
            }
            for c in f.iter_mut() {
                *c = r.u8()?;
            }
            let label = r.u8()?;
            for v in y.iter_mut() {
                *v = r.f64()?;
            }
            db.push(DataPoint {
                continuous: &x,
                features: &f,
                label,
                outcome: &y,
            })?;
        }
        let states = r.count(16)?;
        let mut q = QTable::new(&params);
        let mut last: Option<u64> = None;
        for _ in 0..states {
            let key = r.u64()?;
            if last.is_some_and(|l| l >= key) {
                return Err(corrupt(format!("state {key} out of order")));
            }
            last = Some(key);
            let len = r.count(12)?;
            let mut last_point: Option<u32> = None;
            for _ in 0..len {
                let p = r.u32()?;
                let v = r.f64()?;
                if last_point.is_some_and(|lp| lp >= p) {
                    return Err(corrupt(format!("point {p} out of order in state {key}")));
                }
                last_point = Some(p);
                if !v.is_finite() {
                    return Err(corrupt(format!("Q value {v} in state {key}")));
                }
                if p as usize >= n {
                    return Err(Error::UnknownPoint { point: p, len: n });
                }
                q.set(StateKey(key), crate::PointId(p), v)?;
            }
        }
        if r.at != payload.len() {
            return Err(corrupt("trailing bytes inside the payload"));
        }
        Policy::with_q_table(db, params, q)
    }

    /// Writes the policy to `path` atomically: a temporary file beside it, flushed to disk,
    /// then renamed over `path`.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let io = |source| Error::Io {
            path: path.to_path_buf(),
            source,
        };
        let bytes = self.to_bytes()?;
        write_atomic(path, &bytes).map_err(io)
    }

    /// Reads a policy written by [`Policy::save`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let bytes = read_file(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes)
    }
}

/// Reads the whole of a regular file, the counterpart of [`write_atomic`]: anything else (a
/// FIFO, which would block until a writer came, or a device such as /dev/zero, which never
/// ends) is refused with [`std::io::ErrorKind::InvalidInput`] before it is opened.
pub fn read_file(path: &Path) -> std::io::Result<Vec<u8>> {
    if !std::fs::metadata(path)?.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    std::fs::read(path)
}

/// Writes `bytes` to `path` through a temporary sibling that is synced and then renamed over
/// `path`, so a crash leaves either the old file or the new one, never half of one. The policy
/// files use it; so may any caller that keeps a policy inside a file of its own.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    // create_new: a file (or a link) already at the temporary name is an error, not written
    // through.
    replace_file(path, |tmp| {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(tmp)?
            .write_all(bytes)
    })
}

/// Makes the file at `path` with `make`, which writes a temporary sibling instead; that is
/// synced and renamed over `path` (and, on Unix, the directory synced after the rename), or
/// removed when anything fails, so `path` holds the old file or the whole new one. The sibling's name ends with `path`'s, so a writer that picks
/// its format from the extension (an image backend) still sees it.
pub fn replace_file<E: From<std::io::Error>>(
    path: &Path,
    make: impl FnOnce(&Path) -> std::result::Result<(), E>,
) -> std::result::Result<(), E> {
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other("the path has no file name"))?;
    // Process id and a counter keep concurrent saves (threads, processes) off each other's
    // temporary files.
    static SAVES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let nth = SAVES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(format!(".tmp-{}-{nth}-", std::process::id()));
    tmp_name.push(name);
    let tmp = path.with_file_name(tmp_name);
    // Something already at the temporary name is not ours to write through or to remove.
    if std::fs::symlink_metadata(&tmp).is_ok() {
        return Err(E::from(std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            format!("the temporary name {} is taken", tmp.display()),
        )));
    }
    let result = make(&tmp).and_then(|()| {
        std::fs::OpenOptions::new()
            .write(true)
            .open(&tmp)
            .and_then(|f| f.sync_all())
            .and_then(|()| std::fs::rename(&tmp, path))
            .map_err(E::from)
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
        return result;
    }
    // The rename is an entry of the directory: until the directory is synced too, a power cut
    // may bring the old file back after the save reported success.
    // A file system that cannot sync a directory (EINVAL) has still replaced the file.
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        match std::fs::File::open(dir).and_then(|d| d.sync_all()) {
            Err(e)
                if !matches!(
                    e.kind(),
                    std::io::ErrorKind::InvalidInput | std::io::ErrorKind::Unsupported
                ) =>
            {
                return Err(E::from(e));
            }
            _ => {}
        }
    }
    result
}
