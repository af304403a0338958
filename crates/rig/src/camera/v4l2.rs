//! V4L2 capture (Linux), behind the `v4l2` cargo feature: the `v4l` crate builds its bindings
//! with bindgen, which needs `libclang-dev` on the build machine.
//!
//! The camera is asked for RGB24 at the requested size; drivers that only offer YUYV (most USB
//! webcams) are converted to RGB8 here (BT.601, limited range). Frames carry the driver's
//! sequence number and its capture timestamp, so the tracker sees the camera's own drops and
//! timing rather than this process's scheduling.

use super::{Frame, FrameSource, PixelFormat};
use crate::error::{CameraError, Result};
use std::time::Duration;
use v4l::buffer::Type;
use v4l::io::mmap::Stream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, Format, FourCC};

/// Buffers queued in the driver: enough to ride out a late read without the driver overwriting
/// a frame being read.
const BUFFERS: u32 = 4;

/// How long a capture waits for the driver's next frame before calling the camera stalled (the
/// same second as [`super::RAW_FRAME_TIMEOUT`]): without it a camera that stops delivering
/// blocks the loop for ever with the board tilted and powered.
pub const CAPTURE_TIMEOUT: Duration = Duration::from_secs(1);

/// Frame rates within this fraction of the one asked for are accepted.
const RATE_TOLERANCE: f64 = 0.05;

enum Layout {
    Rgb3,
    Yuyv,
}

/// A V4L2 capture device as a [`FrameSource`].
pub struct V4l2Camera {
    device: String,
    stream: Stream<'static>,
    width: u32,
    height: u32,
    stride: usize,
    layout: Layout,
    _handle: Device,
}

impl V4l2Camera {
    /// Opens `path` (e.g. `/dev/video0`) and asks for `width × height` frames at `fps` frames a
    /// second; fails if the driver agrees to an empty size instead, or grants another rate (many
    /// cameras default to 30 fps, which a 60 Hz loop would take for lateness and stop on). A
    /// driver that cannot set its rate at all is taken at its own. A capture that waits longer
    /// than [`CAPTURE_TIMEOUT`] for a frame fails.
    pub fn open(path: &str, width: u32, height: u32, fps: u32) -> Result<Self> {
        let err = |what: String| CameraError::Device {
            device: path.to_string(),
            what,
        };
        let dev = Device::with_path(path).map_err(|e| err(format!("cannot open: {e}")))?;
        let mut format = Format::new(width, height, FourCC::new(b"RGB3"));
        format = dev
            .set_format(&format)
            .map_err(|e| err(format!("cannot set RGB24 {width}x{height}: {e}")))?;
        if &format.fourcc.repr != b"RGB3" {
            format = Format::new(width, height, FourCC::new(b"YUYV"));
            format = dev
                .set_format(&format)
                .map_err(|e| err(format!("cannot set YUYV {width}x{height}: {e}")))?;
        }
        let layout = match &format.fourcc.repr {
            b"RGB3" => Layout::Rgb3,
            b"YUYV" => Layout::Yuyv,
            other => {
                return Err(err(format!(
                    "offers neither RGB24 nor YUYV (got {})",
                    String::from_utf8_lossy(other)
                ))
                .into());
            }
        };
        check_size(&format).map_err(err)?;
        let bpp = match layout {
            Layout::Rgb3 => 3,
            Layout::Yuyv => 2,
        };
        let stride = (format.stride as usize).max(format.width as usize * bpp);
        if fps > 0
            && let Ok(granted) = dev.set_params(&v4l::video::capture::Parameters::with_fps(fps))
        {
            let (num, den) = (granted.interval.numerator, granted.interval.denominator);
            // A zero interval is a driver that keeps no frame interval: taken at its own rate.
            let rate = f64::from(den) / f64::from(num);
            if num != 0
                && den != 0
                && (rate - f64::from(fps)).abs() > RATE_TOLERANCE * f64::from(fps)
            {
                return Err(err(format!(
                    "grants {rate:.1} frames/s at {}x{}, the loop needs {fps}",
                    format.width, format.height
                ))
                .into());
            }
        }
        let mut stream = Stream::with_buffers(&dev, Type::VideoCapture, BUFFERS)
            .map_err(|e| err(format!("cannot start streaming: {e}")))?;
        stream.set_timeout(CAPTURE_TIMEOUT);
        Ok(V4l2Camera {
            device: path.to_string(),
            stream,
            width: format.width,
            height: format.height,
            stride,
            layout,
            _handle: dev,
        })
    }

    /// Frame size the driver agreed to, pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }
}

impl FrameSource for V4l2Camera {
    fn read_frame(&mut self, frame: &mut Frame) -> Result<()> {
        let (w, h, stride) = (self.width as usize, self.height as usize, self.stride);
        let (buf, meta) = self.stream.next().map_err(|e| CameraError::Device {
            device: self.device.clone(),
            what: format!("capture failed: {e}"),
        })?;
        let used = (meta.bytesused as usize).min(buf.len());
        let row_bytes = match self.layout {
            Layout::Rgb3 => w * 3,
            Layout::Yuyv => w * 2,
        };
        if used < stride * (h - 1) + row_bytes {
            return Err(CameraError::BadFrame(format!(
                "{}: frame {} holds {used} bytes, {w}x{h} needs {}",
                self.device,
                meta.sequence,
                stride * (h - 1) + row_bytes
            ))
            .into());
        }
        frame.width = self.width;
        frame.height = self.height;
        frame.format = PixelFormat::Rgb8;
        frame.seq = u64::from(meta.sequence);
        frame.timestamp = meta.timestamp.sec as f64 + meta.timestamp.usec as f64 * 1e-6;
        frame.data.resize(w * h * 3, 0);
        for j in 0..h {
            let src = &buf[j * stride..j * stride + row_bytes];
            let dst = &mut frame.data[j * w * 3..(j + 1) * w * 3];
            match self.layout {
                Layout::Rgb3 => dst.copy_from_slice(src),
                Layout::Yuyv => yuyv_row_to_rgb(src, dst),
            }
        }
        Ok(())
    }
}

/// Refuses an empty frame size: a driver bug, but `read_frame` counts the rows of a frame and
/// would underflow on zero.
fn check_size(format: &Format) -> std::result::Result<(), String> {
    if format.width == 0 || format.height == 0 {
        return Err(format!(
            "driver agreed to an empty {}x{} frame",
            format.width, format.height
        ));
    }
    Ok(())
}

/// One row of YUYV (Y0 U Y1 V per pixel pair) to RGB8, BT.601 limited range.
fn yuyv_row_to_rgb(src: &[u8], dst: &mut [u8]) {
    for (pair, out) in src.chunks_exact(4).zip(dst.chunks_exact_mut(6)) {
        let (u, v) = (f32::from(pair[1]) - 128.0, f32::from(pair[3]) - 128.0);
        for (k, y) in [pair[0], pair[2]].into_iter().enumerate() {
            let y = 1.164 * (f32::from(y) - 16.0);
            let rgb = [y + 1.596 * v, y - 0.392 * u - 0.813 * v, y + 2.017 * u];
            for ch in 0..3 {
                out[k * 3 + ch] = rgb[ch].clamp(0.0, 255.0) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_frame_size_is_refused() {
        for (w, h) in [(640, 0), (0, 360), (0, 0)] {
            let error = check_size(&Format::new(w, h, FourCC::new(b"RGB3"))).unwrap_err();
            assert!(error.contains(&format!("{w}x{h}")), "{error}");
        }
        assert!(check_size(&Format::new(640, 360, FourCC::new(b"YUYV"))).is_ok());
    }
}
