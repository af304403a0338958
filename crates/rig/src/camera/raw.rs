//! Raw frames over any byte stream (a file, a pipe, a TCP or Unix socket).
//!
//! Each frame is a 32-byte header followed by the pixels, all integers little-endian:
//!
//! | offset | size | field                                            |
//! |-------:|-----:|--------------------------------------------------|
//! | 0      | 4    | magic `MMFR`                                     |
//! | 4      | 2    | version, 1                                       |
//! | 6      | 2    | pixel format, 1 = RGB8                           |
//! | 8      | 4    | width, pixels (1–16384)                          |
//! | 12     | 4    | height, pixels (1–16384)                         |
//! | 16     | 8    | sequence number                                  |
//! | 24     | 8    | timestamp, nanoseconds since the source's epoch  |
//! | 32     | w·h·3| pixels, rows top to bottom, R G B, no padding    |
//!
//! A stream that ends exactly between two frames is a clean end ([`CameraError::EndOfStream`]);
//! one that ends inside a header or inside the pixels is truncated, and a header that does not
//! start with the magic or carries impossible values is corrupt. The reader does not try to
//! resynchronise: a frame link that loses bytes is broken, and saying so is more useful than
//! guessing at where the next frame starts.

use super::{Frame, FrameSource, PixelFormat};
use crate::error::{CameraError, Error, Result};
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read, Write};
use std::path::Path;
use std::time::Duration;

/// How long [`RawFrameReader::open`] waits for the stream's next bytes before calling the
/// camera stalled: a second is sixty frames of a 60 Hz loop, twice the watchdog's allowance for
/// a lost marble, and long enough for a producer to start.
pub const RAW_FRAME_TIMEOUT: Duration = Duration::from_secs(1);

/// A byte stream whose reads give up with [`ErrorKind::TimedOut`] when no byte arrives within
/// the timeout. A camera that stops sending (a hung producer, an unplugged device) must not
/// block the loop that keeps the board safe: the read fails, the rig's watchdog stops the game,
/// levels the board and turns the torque off. Unix only (it waits with `poll`).
#[cfg(unix)]
pub struct TimedReader<R> {
    inner: R,
    timeout: Duration,
}

#[cfg(unix)]
impl<R> TimedReader<R> {
    /// Reads of `inner` that wait at most `timeout` for data.
    pub fn new(inner: R, timeout: Duration) -> Self {
        TimedReader { inner, timeout }
    }

    /// The wrapped stream.
    pub fn into_inner(self) -> R {
        self.inner
    }
}

#[cfg(unix)]
impl<R: Read + std::os::fd::AsRawFd> Read for TimedReader<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let mut fd = libc::pollfd {
            fd: self.inner.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = libc::c_int::try_from(self.timeout.as_millis()).unwrap_or(libc::c_int::MAX);
        loop {
            // SAFETY: `fd` is one valid pollfd for the duration of the call.
            let ready = unsafe { libc::poll(&mut fd, 1, ms) };
            if ready > 0 {
                // Readable, at its end, or in error: the read says which.
                return self.inner.read(buf);
            }
            if ready == 0 {
                return Err(std::io::Error::new(
                    ErrorKind::TimedOut,
                    format!("no data for {:?}: the camera stalled", self.timeout),
                ));
            }
            let e = std::io::Error::last_os_error();
            if e.kind() != ErrorKind::Interrupted {
                return Err(e);
            }
        }
    }
}

/// First four bytes of every frame header.
pub const RAW_MAGIC: [u8; 4] = *b"MMFR";
/// Header format version this crate reads and writes.
pub const RAW_VERSION: u16 = 1;
/// Format code of RGB8 pixels.
pub const RAW_FORMAT_RGB8: u16 = 1;
/// Length of a frame header, bytes.
pub const RAW_HEADER_LEN: usize = 32;
/// Largest width or height accepted, pixels.
const MAX_SIDE: u32 = 16384;

/// Reads raw frames (format in the module docs) from a byte stream.
pub struct RawFrameReader<R> {
    reader: R,
    frames: u64,
    offset: u64,
    /// The pixels being read; swapped with the frame's only once all have arrived.
    pixels: Vec<u8>,
}

#[cfg(unix)]
impl RawFrameReader<BufReader<TimedReader<File>>> {
    /// Opens a file or a named pipe of raw frames; a read that waits longer than
    /// [`RAW_FRAME_TIMEOUT`] for bytes fails ([`TimedReader`]).
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let timed = TimedReader::new(open_stream(path.as_ref())?, RAW_FRAME_TIMEOUT);
        Ok(RawFrameReader::new(BufReader::with_capacity(
            1 << 20,
            timed,
        )))
    }
}

#[cfg(not(unix))]
impl RawFrameReader<BufReader<File>> {
    /// Opens a file or a named pipe of raw frames (without a read timeout on this platform).
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let file = open_stream(path.as_ref())?;
        Ok(RawFrameReader::new(BufReader::with_capacity(1 << 20, file)))
    }
}

/// Opens the file or pipe at `path`, naming it in the error.
fn open_stream(path: &Path) -> Result<File> {
    File::open(path).map_err(|source| {
        Error::Camera(CameraError::Open {
            source_name: path.display().to_string(),
            source,
        })
    })
}

impl<R: Read> RawFrameReader<R> {
    /// A reader over any byte stream (wrap unbuffered streams in a `BufReader`).
    pub fn new(reader: R) -> Self {
        RawFrameReader {
            reader,
            frames: 0,
            offset: 0,
            pixels: Vec::new(),
        }
    }

    /// Frames read so far.
    pub fn frames_read(&self) -> u64 {
        self.frames
    }

    /// The underlying stream.
    pub fn into_inner(self) -> R {
        self.reader
    }

    /// Fills `buf` as far as the stream allows; returns how many bytes were read.
    fn fill(&mut self, buf: &mut [u8]) -> Result<usize> {
        let mut got = 0;
        while got < buf.len() {
            match self.reader.read(&mut buf[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(source) => {
                    return Err(Error::Camera(CameraError::Read {
                        frame: self.frames,
                        source,
                    }));
                }
            }
        }
        self.offset += got as u64;
        Ok(got)
    }
}

impl<R: Read> FrameSource for RawFrameReader<R> {
    fn read_frame(&mut self, frame: &mut Frame) -> Result<()> {
        let start = self.offset;
        let mut header = [0u8; RAW_HEADER_LEN];
        let got = self.fill(&mut header)?;
        if got == 0 {
            return Err(CameraError::EndOfStream {
                frames: self.frames,
            }
            .into());
        }
        if got < RAW_HEADER_LEN {
            return Err(CameraError::Truncated {
                frame: self.frames,
                offset: start,
                part: "header",
                wanted: RAW_HEADER_LEN,
                got,
            }
            .into());
        }
        let parsed = parse_header(&header).map_err(|what| CameraError::CorruptHeader {
            frame: self.frames,
            offset: start,
            what,
        })?;
        let len =
            parsed.width as usize * parsed.height as usize * PixelFormat::Rgb8.bytes_per_pixel();
        // The buffer grows with the bytes that arrive, so a damaged size field on a stream that
        // ends costs no more memory than the stream holds; the frame is left as it was until
        // every pixel is here.
        self.pixels.clear();
        let got = (&mut self.reader)
            .take(len as u64)
            .read_to_end(&mut self.pixels)
            .map_err(|source| CameraError::Read {
                frame: self.frames,
                source,
            })?;
        self.offset += got as u64;
        if got < len {
            return Err(CameraError::Truncated {
                frame: self.frames,
                offset: start,
                part: "pixels",
                wanted: len,
                got,
            }
            .into());
        }
        std::mem::swap(&mut frame.data, &mut self.pixels);
        frame.width = parsed.width;
        frame.height = parsed.height;
        frame.format = PixelFormat::Rgb8;
        frame.seq = parsed.seq;
        frame.timestamp = parsed.timestamp_ns as f64 * 1e-9;
        self.frames += 1;
        Ok(())
    }
}

struct Header {
    width: u32,
    height: u32,
    seq: u64,
    timestamp_ns: u64,
}

fn parse_header(h: &[u8; RAW_HEADER_LEN]) -> std::result::Result<Header, String> {
    let u16_at = |i: usize| u16::from_le_bytes([h[i], h[i + 1]]);
    let u32_at = |i: usize| u32::from_le_bytes([h[i], h[i + 1], h[i + 2], h[i + 3]]);
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&h[i..i + 8]);
        u64::from_le_bytes(b)
    };
    if h[..4] != RAW_MAGIC {
        return Err(format!(
            "magic is {:02x?}, not {:02x?} (\"MMFR\")",
            &h[..4],
            RAW_MAGIC
        ));
    }
    let version = u16_at(4);
    if version != RAW_VERSION {
        return Err(format!("version {version}, only {RAW_VERSION} is known"));
    }
    let format = u16_at(6);
    if format != RAW_FORMAT_RGB8 {
        return Err(format!(
            "pixel format code {format}, only {RAW_FORMAT_RGB8} (RGB8) is known"
        ));
    }
    let (width, height) = (u32_at(8), u32_at(12));
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(format!(
            "image size {width}x{height} outside 1..={MAX_SIDE} per side"
        ));
    }
    Ok(Header {
        width,
        height,
        seq: u64_at(16),
        timestamp_ns: u64_at(24),
    })
}

/// Writes frames in the raw format (module docs) to a byte stream.
pub struct RawFrameWriter<W> {
    writer: W,
}

impl<W: Write> RawFrameWriter<W> {
    /// A writer over any byte stream.
    pub fn new(writer: W) -> Self {
        RawFrameWriter { writer }
    }

    /// Writes one frame; fails if its data does not match its size, or its timestamp is negative.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<()> {
        let header = encode_header(frame)?;
        let io = |source| Error::Camera(CameraError::Write { source });
        self.writer.write_all(&header).map_err(io)?;
        self.writer.write_all(&frame.data).map_err(io)?;
        Ok(())
    }

    /// Flushes the stream.
    pub fn flush(&mut self) -> Result<()> {
        self.writer
            .flush()
            .map_err(|source| Error::Camera(CameraError::Write { source }))
    }

    /// The underlying stream.
    pub fn into_inner(self) -> W {
        self.writer
    }
}

/// The 32-byte header of `frame`.
fn encode_header(frame: &Frame) -> Result<[u8; RAW_HEADER_LEN]> {
    if frame.data.len() != frame.expected_len() {
        return Err(CameraError::BadFrame(format!(
            "{}x{} RGB8 frame holds {} bytes, not {}",
            frame.width,
            frame.height,
            frame.data.len(),
            frame.expected_len()
        ))
        .into());
    }
    if frame.width == 0 || frame.height == 0 || frame.width > MAX_SIDE || frame.height > MAX_SIDE {
        return Err(CameraError::BadFrame(format!(
            "image size {}x{} outside 1..={MAX_SIDE} per side",
            frame.width, frame.height
        ))
        .into());
    }
    if !(frame.timestamp >= 0.0 && frame.timestamp.is_finite()) {
        return Err(CameraError::BadFrame(format!(
            "timestamp {} s is negative or not finite",
            frame.timestamp
        ))
        .into());
    }
    let mut h = [0u8; RAW_HEADER_LEN];
    h[..4].copy_from_slice(&RAW_MAGIC);
    h[4..6].copy_from_slice(&RAW_VERSION.to_le_bytes());
    h[6..8].copy_from_slice(&RAW_FORMAT_RGB8.to_le_bytes());
    h[8..12].copy_from_slice(&frame.width.to_le_bytes());
    h[12..16].copy_from_slice(&frame.height.to_le_bytes());
    h[16..24].copy_from_slice(&frame.seq.to_le_bytes());
    let ns = (frame.timestamp * 1e9).round() as u64;
    h[24..32].copy_from_slice(&ns.to_le_bytes());
    Ok(h)
}
