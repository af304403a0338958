//! Camera links: the [`FrameSource`] trait and its sources — raw frames from any byte stream
//! ([`RawFrameReader`]), the simulated camera ([`SimulatedCamera`]) and, with the `v4l2` feature,
//! V4L2 capture (`V4l2Camera`).
//!
//! Every source hands out [`Frame`]s carrying a timestamp and a sequence number, so that the
//! tracker can tell dropped frames (a gap in the sequence) and late frames (a gap in time) apart
//! whatever the source.

mod raw;
mod simulated;
#[cfg(feature = "v4l2")]
mod v4l2;

#[cfg(unix)]
pub use raw::TimedReader;
pub use raw::{
    RAW_FORMAT_RGB8, RAW_FRAME_TIMEOUT, RAW_HEADER_LEN, RAW_MAGIC, RAW_VERSION, RawFrameReader,
    RawFrameWriter,
};
pub use simulated::SimulatedCamera;
#[cfg(feature = "v4l2")]
pub use v4l2::V4l2Camera;

use crate::error::Result;

/// Pixel layout of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum PixelFormat {
    /// Three bytes per pixel, R G B, rows top to bottom, no padding.
    #[default]
    Rgb8,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Rgb8 => 3,
        }
    }
}

/// One image with its capture time and sequence number.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Frame {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Pixel layout of `data`.
    pub format: PixelFormat,
    /// Capture time, seconds since the source's epoch (its own clock, monotonic).
    pub timestamp: f64,
    /// Sequence number given by the source; consecutive frames differ by one, so a larger step
    /// means frames were dropped.
    pub seq: u64,
    /// Pixel bytes, `width * height * bytes_per_pixel` of them.
    pub data: Vec<u8>,
}

impl Frame {
    /// A black RGB8 frame.
    pub fn new(width: u32, height: u32) -> Frame {
        Frame {
            width,
            height,
            format: PixelFormat::Rgb8,
            timestamp: 0.0,
            seq: 0,
            data: vec![0; width as usize * height as usize * 3],
        }
    }

    /// Number of bytes `data` must hold.
    pub fn expected_len(&self) -> usize {
        self.width as usize * self.height as usize * self.format.bytes_per_pixel()
    }

    /// The RGB triple at pixel `(i, j)`, `None` outside the image.
    pub fn pixel(&self, i: u32, j: u32) -> Option<[u8; 3]> {
        if i >= self.width || j >= self.height {
            return None;
        }
        let idx = (j as usize * self.width as usize + i as usize) * 3;
        let p = self.data.get(idx..idx + 3)?;
        Some([p[0], p[1], p[2]])
    }
}

/// A stream of frames: a camera, a recording or a simulation.
pub trait FrameSource {
    /// Reads the next frame into `frame`, reusing its buffer. Fails with
    /// [`CameraError::EndOfStream`](crate::error::CameraError::EndOfStream) when the stream ended
    /// cleanly between frames, and with a specific error for a damaged frame or a failed device.
    fn read_frame(&mut self, frame: &mut Frame) -> Result<()>;

    /// The next frame in a new buffer.
    fn next_frame(&mut self) -> Result<Frame> {
        let mut frame = Frame::default();
        self.read_frame(&mut frame)?;
        Ok(frame)
    }
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn read_frame(&mut self, frame: &mut Frame) -> Result<()> {
        (**self).read_frame(frame)
    }
}
