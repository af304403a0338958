//! The simulated camera: renders the current [`Scene`] at a fixed frame rate, with optional
//! dropped frames and timing jitter so the tracker's link checks see what a real camera does.

use super::{Frame, FrameSource};
use crate::error::{Error, Result};
use crate::render::{CameraModel, RenderStyle, Renderer, Scene};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Frame rate of the simulated camera unless set otherwise, frames per second.
pub const DEFAULT_FRAME_RATE: f64 = 60.0;

/// A camera that renders a [`Scene`] the caller keeps up to date (see [`Self::scene_mut`]).
///
/// Frame `n` is stamped `n / frame_rate` seconds (plus jitter when enabled) and carries sequence
/// number `n`; a dropped frame consumes its sequence number and its time slot without being
/// delivered, as when a USB camera's buffer overruns.
pub struct SimulatedCamera {
    renderer: Renderer,
    scene: Scene,
    frame_rate: f64,
    next_seq: u64,
    drop_probability: f64,
    jitter: Option<Normal<f64>>,
    pending_drops: u64,
    rng: ChaCha8Rng,
}

impl SimulatedCamera {
    /// A 60 fps camera rendering `scene` through `camera`; noise, drops and jitter all flow from
    /// `seed`.
    pub fn new(camera: CameraModel, style: RenderStyle, scene: Scene, seed: u64) -> Result<Self> {
        scene.validate()?;
        let mut seeds = ChaCha8Rng::seed_from_u64(seed);
        let renderer = Renderer::new(camera, style, seeds.random())?;
        Ok(SimulatedCamera {
            renderer,
            scene,
            frame_rate: DEFAULT_FRAME_RATE,
            next_seq: 0,
            drop_probability: 0.0,
            jitter: None,
            pending_drops: 0,
            rng: ChaCha8Rng::seed_from_u64(seeds.random()),
        })
    }

    /// Sets the frame rate, frames per second.
    pub fn with_frame_rate(mut self, frame_rate: f64) -> Result<Self> {
        if !(frame_rate > 0.0 && frame_rate.is_finite()) {
            return Err(Error::Config(format!(
                "camera frame rate {frame_rate} fps must be positive"
            )));
        }
        self.frame_rate = frame_rate;
        Ok(self)
    }

    /// Drops each frame with probability `p` (a gap in the sequence numbers and in time).
    pub fn with_drop_probability(mut self, p: f64) -> Result<Self> {
        if !(0.0..1.0).contains(&p) {
            return Err(Error::Config(format!(
                "frame drop probability {p} must be in [0, 1)"
            )));
        }
        self.drop_probability = p;
        Ok(self)
    }

    /// Adds Gaussian jitter of standard deviation `std` seconds to every timestamp.
    pub fn with_timestamp_jitter(mut self, std: f64) -> Result<Self> {
        let normal = Normal::new(0.0, std)
            .map_err(|_| Error::Config(format!("timestamp jitter {std} s must be >= 0")))?;
        self.jitter = Some(normal);
        Ok(self)
    }

    /// Drops the next `n` frames (deterministic fault injection).
    pub fn drop_next(&mut self, n: u64) {
        self.pending_drops += n;
    }

    /// The scene the next frame will show.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The scene, to move the marble or tilt the board before the next frame.
    pub fn scene_mut(&mut self) -> &mut Scene {
        &mut self.scene
    }

    /// Replaces the scene.
    pub fn set_scene(&mut self, scene: Scene) {
        self.scene = scene;
    }

    /// The camera model frames are rendered through.
    pub fn camera(&self) -> &CameraModel {
        self.renderer.camera()
    }

    /// Frames per second.
    pub fn frame_rate(&self) -> f64 {
        self.frame_rate
    }

    /// Capture time of the next frame slot, seconds (before jitter).
    pub fn next_time(&self) -> f64 {
        self.next_seq as f64 / self.frame_rate
    }
}

impl FrameSource for SimulatedCamera {
    fn read_frame(&mut self, frame: &mut Frame) -> Result<()> {
        while self.pending_drops > 0 {
            self.pending_drops -= 1;
            self.next_seq += 1;
        }
        if self.drop_probability > 0.0 {
            while self.rng.random::<f64>() < self.drop_probability {
                self.next_seq += 1;
            }
        }
        self.renderer.render_into(&self.scene, frame)?;
        frame.seq = self.next_seq;
        let mut t = self.next_seq as f64 / self.frame_rate;
        if let Some(j) = &self.jitter {
            // Jitter never reorders frames: at most 40 % of a period either way.
            let limit = 0.4 / self.frame_rate;
            t += j.sample(&mut self.rng).clamp(-limit, limit);
        }
        frame.timestamp = t.max(0.0);
        self.next_seq += 1;
        Ok(())
    }
}
