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
//!
//! A live camera does not change its image size mid-stream, so a reader can be held to one
//! ([`RawFrameReader::with_frame_size`], or the first frame's:
//! [`RawFrameReader::with_size_from_first_frame`], the default of [`RawFrameReader::open`]): a
//! header naming another size is damaged ([`CameraError::UnexpectedSize`]), and is refused
//! before its pixels are read, where it would otherwise swallow up to 805 MB of the stream. And
//! every frame must arrive whole within a deadline ([`RawFrameReader::with_frame_deadline`],
//! [`CameraError::FrameDeadline`]), so a producer that trickles bytes cannot hold the loop
//! however quick each single read is.

use super::{Frame, FrameSource, PixelFormat};
use crate::error::{CameraError, Error, Result};
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// How long [`RawFrameReader::open`] waits for the stream's next bytes before calling the
/// camera stalled: a second is sixty frames of a 60 Hz loop, twice the watchdog's allowance for
/// a lost marble, and long enough for a producer to start. It is also every reader's default
/// deadline for one whole frame ([`RawFrameReader::with_frame_deadline`]).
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

/// Which image sizes a [`RawFrameReader`] accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum SizeRule {
    /// Whatever each header says (within 1..=[`MAX_SIDE`]).
    Any,
    /// The first frame's size, and from then on only that.
    First,
    /// Only this width and height, pixels.
    Fixed(u32, u32),
}

/// Bytes the pixel buffer first grows by; it doubles from there as bytes arrive.
const PIXEL_CHUNK: usize = 1 << 16;

/// Reads raw frames (format in the module docs) from a byte stream.
pub struct RawFrameReader<R> {
    reader: R,
    frames: u64,
    offset: u64,
    /// The pixels being read; swapped with the frame's only once all have arrived.
    pixels: Vec<u8>,
    size: SizeRule,
    /// Longest time one whole frame may take to arrive, from the start of its read.
    deadline: Duration,
}

#[cfg(unix)]
impl RawFrameReader<BufReader<TimedReader<File>>> {
    /// Opens a file or a named pipe of raw frames; a read that waits longer than
    /// [`RAW_FRAME_TIMEOUT`] for bytes fails ([`TimedReader`]), and so does a frame of another
    /// size than the first ([`Self::with_size_from_first_frame`]).
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let timed = TimedReader::new(open_stream(path.as_ref())?, RAW_FRAME_TIMEOUT);
        Ok(
            RawFrameReader::new(BufReader::with_capacity(1 << 20, timed))
                .with_size_from_first_frame(),
        )
    }
}

#[cfg(not(unix))]
impl RawFrameReader<BufReader<File>> {
    /// Opens a file or a named pipe of raw frames (without a read timeout on this platform);
    /// a frame of another size than the first fails ([`Self::with_size_from_first_frame`]).
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let file = open_stream(path.as_ref())?;
        Ok(RawFrameReader::new(BufReader::with_capacity(1 << 20, file))
            .with_size_from_first_frame())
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
    /// A reader over any byte stream (wrap unbuffered streams in a `BufReader`). It takes
    /// frames of any size, each whole within [`RAW_FRAME_TIMEOUT`]; a live camera should be held
    /// to its size ([`Self::with_frame_size`]).
    pub fn new(reader: R) -> Self {
        RawFrameReader {
            reader,
            frames: 0,
            offset: 0,
            pixels: Vec::new(),
            size: SizeRule::Any,
            deadline: RAW_FRAME_TIMEOUT,
        }
    }

    /// Accepts only frames of `width` × `height` pixels: any other size in a header fails the
    /// read with [`CameraError::UnexpectedSize`] before its pixels are read. Fails on a size
    /// outside 1..=16384 per side.
    pub fn with_frame_size(mut self, width: u32, height: u32) -> Result<Self> {
        let side = 1..=MAX_SIDE;
        if !side.contains(&width) || !side.contains(&height) {
            return Err(Error::Config(format!(
                "raw frame size {width}x{height} outside 1..={MAX_SIDE} per side"
            )));
        }
        self.size = SizeRule::Fixed(width, height);
        Ok(self)
    }

    /// Accepts only frames of the size of the first frame read (for a stream whose size is not
    /// known beforehand).
    pub fn with_size_from_first_frame(mut self) -> Self {
        self.size = SizeRule::First;
        self
    }

    /// Sets the longest time one whole frame may take, from the start of
    /// [`FrameSource::read_frame`] (waiting for its first byte included); a frame not whole by
    /// then fails with [`CameraError::FrameDeadline`]. The reader checks before each read of the
    /// stream, so a frame fails at most one read's wait past the deadline (with a
    /// [`TimedReader`], its timeout). Fails on a zero deadline, which no frame could meet.
    pub fn with_frame_deadline(mut self, deadline: Duration) -> Result<Self> {
        if deadline.is_zero() {
            return Err(Error::Config("raw frame deadline must be positive".into()));
        }
        self.deadline = deadline;
        Ok(self)
    }

    /// The size every frame must have, once known: the one given, or the first frame's.
    pub fn frame_size(&self) -> Option<(u32, u32)> {
        match self.size {
            SizeRule::Fixed(w, h) => Some((w, h)),
            SizeRule::Any | SizeRule::First => None,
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

    /// Fails when the frame whose read began at `started` is past its deadline, with `got` of
    /// its `wanted` bytes in.
    fn check_deadline(&self, started: Instant, got: usize, wanted: usize) -> Result<()> {
        if started.elapsed() > self.deadline {
            return Err(CameraError::FrameDeadline {
                frame: self.frames,
                deadline: self.deadline,
                got,
                wanted,
            }
            .into());
        }
        Ok(())
    }

    /// Fills `buf` (the header of the frame begun at `started`) as far as the stream allows;
    /// returns how many bytes were read.
    fn fill(&mut self, buf: &mut [u8], started: Instant) -> Result<usize> {
        let mut got = 0;
        while got < buf.len() {
            self.check_deadline(started, got, buf.len())?;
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

    /// Reads up to `len` pixel bytes of the frame begun at `started` into `self.pixels`;
    /// returns how many arrived. The buffer grows with the bytes that arrive (doubling from
    /// [`PIXEL_CHUNK`]), so a damaged size field on a stream that ends costs no more memory
    /// than the stream holds.
    fn read_pixels(&mut self, len: usize, started: Instant) -> Result<usize> {
        self.pixels.clear();
        let mut got = 0;
        while got < len {
            self.check_deadline(started, RAW_HEADER_LEN + got, RAW_HEADER_LEN + len)?;
            if got == self.pixels.len() {
                let grow = (len - got).min(got.max(PIXEL_CHUNK));
                self.pixels.resize(got + grow, 0);
            }
            match self.reader.read(&mut self.pixels[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(source) => {
                    return Err(CameraError::Read {
                        frame: self.frames,
                        source,
                    }
                    .into());
                }
            }
        }
        self.pixels.truncate(got);
        self.offset += got as u64;
        Ok(got)
    }
}

impl<R: Read> FrameSource for RawFrameReader<R> {
    fn read_frame(&mut self, frame: &mut Frame) -> Result<()> {
        let started = Instant::now();
        let start = self.offset;
        let mut header = [0u8; RAW_HEADER_LEN];
        let got = self.fill(&mut header, started)?;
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
        if let SizeRule::Fixed(w, h) = self.size
            && (w, h) != (parsed.width, parsed.height)
        {
            return Err(CameraError::UnexpectedSize {
                frame: self.frames,
                offset: start,
                width: parsed.width,
                height: parsed.height,
                expected_width: w,
                expected_height: h,
            }
            .into());
        }
        let len =
            parsed.width as usize * parsed.height as usize * PixelFormat::Rgb8.bytes_per_pixel();
        // The frame is left as it was until every pixel is here.
        let got = self.read_pixels(len, started)?;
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
        if self.size == SizeRule::First {
            self.size = SizeRule::Fixed(parsed.width, parsed.height);
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;
    use std::time::Instant;

    fn frame(seq: u64, w: u32, h: u32) -> Frame {
        let mut f = Frame::new(w, h);
        for (i, b) in f.data.iter_mut().enumerate() {
            *b = (i as u64 * 7 + seq) as u8;
        }
        f.seq = seq;
        f.timestamp = seq as f64 / 60.0;
        f
    }

    fn stream(frames: &[Frame]) -> Vec<u8> {
        let mut w = RawFrameWriter::new(Vec::new());
        for f in frames {
            w.write_frame(f).unwrap();
        }
        w.into_inner()
    }

    fn camera_error(r: Result<()>) -> CameraError {
        match r {
            Err(Error::Camera(c)) => c,
            other => panic!("not a camera error: {other:?}"),
        }
    }

    #[test]
    fn a_frame_of_another_size_than_the_first_is_refused() {
        let first = frame(0, 4, 3);
        let bytes = stream(&[first.clone(), frame(1, 5, 2)]);
        let mut r = RawFrameReader::new(Cursor::new(bytes.clone())).with_size_from_first_frame();
        let mut f = Frame::default();
        r.read_frame(&mut f).unwrap();
        let e = camera_error(r.read_frame(&mut f));
        match &e {
            CameraError::UnexpectedSize {
                frame,
                offset,
                width,
                height,
                expected_width,
                expected_height,
            } => {
                assert_eq!((*frame, *offset), (1, (RAW_HEADER_LEN + 36) as u64));
                assert_eq!((*width, *height), (5, 2));
                assert_eq!((*expected_width, *expected_height), (4, 3));
            }
            other => panic!("{other}"),
        }
        let text = e.to_string();
        assert!(text.contains("5x2") && text.contains("4x3"), "{text}");
        assert_eq!(f, first, "the last whole frame is left as it was");
        assert_eq!(r.frames_read(), 1);
        assert_eq!(r.frame_size(), Some((4, 3)));

        // A file or pipe opened by path is held to its first frame's size too.
        let mut file = tempfile::NamedTempFile::new().unwrap();
        file.write_all(&bytes).unwrap();
        file.flush().unwrap();
        let mut r = RawFrameReader::open(file.path()).unwrap();
        assert_eq!(r.frame_size(), None);
        r.read_frame(&mut f).unwrap();
        let e = camera_error(r.read_frame(&mut f));
        assert!(
            matches!(e, CameraError::UnexpectedSize { frame: 1, .. }),
            "{e}"
        );
    }

    #[test]
    fn a_header_naming_another_size_than_the_given_one_reads_no_pixels() {
        // A live 640x360 stream whose header is damaged to the largest size: refused at the
        // header, where it used to swallow the next 805 MB of the stream as pixels.
        let mut bytes = stream(&[frame(0, 1, 1)]);
        bytes.truncate(RAW_HEADER_LEN);
        bytes[8..12].copy_from_slice(&16384u32.to_le_bytes());
        bytes[12..16].copy_from_slice(&16384u32.to_le_bytes());
        bytes.extend_from_slice(&[0; 1000]);
        let mut r = RawFrameReader::new(Cursor::new(bytes))
            .with_frame_size(640, 360)
            .unwrap();
        let e = camera_error(r.read_frame(&mut Frame::default()));
        assert!(
            matches!(
                e,
                CameraError::UnexpectedSize {
                    frame: 0,
                    width: 16384,
                    height: 16384,
                    expected_width: 640,
                    expected_height: 360,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(r.into_inner().position(), RAW_HEADER_LEN as u64);

        // The given size holds from the first frame on; frames of that size pass.
        let bytes = stream(&[frame(0, 4, 3), frame(1, 4, 3)]);
        let mut r = RawFrameReader::new(Cursor::new(bytes.clone()))
            .with_frame_size(4, 3)
            .unwrap();
        r.next_frame().unwrap();
        r.next_frame().unwrap();
        let mut r = RawFrameReader::new(Cursor::new(bytes))
            .with_frame_size(3, 4)
            .unwrap();
        let e = camera_error(r.read_frame(&mut Frame::default()));
        assert!(
            matches!(e, CameraError::UnexpectedSize { frame: 0, .. }),
            "{e}"
        );
    }

    #[test]
    fn an_impossible_frame_size_or_deadline_is_a_configuration_error() {
        let r = || RawFrameReader::new(Cursor::new(Vec::<u8>::new()));
        for (w, h) in [(0, 360), (640, 0), (MAX_SIDE + 1, 360)] {
            match r().with_frame_size(w, h) {
                Err(Error::Config(what)) => assert!(what.contains(&format!("{w}x{h}")), "{what}"),
                other => panic!("{w}x{h}: {:?}", other.err()),
            }
        }
        assert!(matches!(
            r().with_frame_deadline(Duration::ZERO),
            Err(Error::Config(_))
        ));
    }

    /// A producer that sends one byte per read, each after `delay`: every read is quick, the
    /// frame is not.
    struct Trickle {
        bytes: Cursor<Vec<u8>>,
        delay: Duration,
    }

    impl Read for Trickle {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            std::thread::sleep(self.delay);
            let n = buf.len().min(1);
            self.bytes.read(&mut buf[..n])
        }
    }

    #[test]
    fn a_trickling_producer_hits_the_frame_deadline() {
        // 32 + 24 bytes at 2 ms each take over 100 ms; the deadline is 20 ms.
        let bytes = stream(&[frame(0, 4, 2)]);
        let trickle = Trickle {
            bytes: Cursor::new(bytes.clone()),
            delay: Duration::from_millis(2),
        };
        let deadline = Duration::from_millis(20);
        let mut r = RawFrameReader::new(trickle)
            .with_frame_deadline(deadline)
            .unwrap();
        let t0 = Instant::now();
        let e = camera_error(r.read_frame(&mut Frame::default()));
        let took = t0.elapsed();
        match &e {
            CameraError::FrameDeadline {
                frame: 0,
                deadline: d,
                got,
                wanted,
            } => {
                assert_eq!(*d, deadline);
                assert!(*got < bytes.len(), "{got}");
                assert!(
                    *wanted == RAW_HEADER_LEN || *wanted == bytes.len(),
                    "{wanted}"
                );
            }
            other => panic!("{other}"),
        }
        assert!(e.to_string().contains("deadline"), "{e}");
        // One read's wait past the deadline at most (plus scheduling slack).
        assert!(took < Duration::from_millis(80), "took {took:?}");

        // The same frame all at once is well within the deadline.
        let mut r = RawFrameReader::new(Cursor::new(bytes))
            .with_frame_deadline(deadline)
            .unwrap();
        assert_eq!(r.next_frame().unwrap(), frame(0, 4, 2));
    }
}
