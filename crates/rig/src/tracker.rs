//! Marble tracking: from a camera frame to the marble's position and velocity in board metres.
//!
//! Per frame, the [`Tracker`]:
//! 1. checks the link: a gap in sequence numbers counts dropped frames, a gap in time above 20 ms
//!    flags a late frame, a sequence number that goes back (or jumps further than frames are
//!    plausibly dropped) or a timestamp that goes back or leaps beyond the longest gap (2 s)
//!    marks a restarted stream; the first few frames after a (re)start are
//!    dropped, since cameras deliver them under-exposed or stale;
//! 2. finds the four corner markers by colour (in small windows around where they were, or over
//!    the whole frame when that fails) and calibrates board-to-image by a homography (DLT), so the
//!    board's tilt and any camera motion are followed frame by frame; four blobs that cannot be a
//!    camera's view of the board (a concave or self-intersecting quadrilateral, or one mirrored
//!    against the markers' order) are not markers, and the last calibration stays;
//! 3. looks for the marble by an HSV colour threshold in a window around the position the Kalman
//!    filter predicts, and over the whole frame when the window holds no marble (lost, or moved
//!    further than predicted);
//! 4. maps the marble's image centroid to the board through the homography of the plane of marble
//!    centres (one radius above the surface; see [`Homography::lifted`]) and feeds the
//!    constant-velocity Kalman filter, which only predicts when the marble is missing. A
//!    position further than [`TrackerConfig::off_board_margin`] outside the playing field is
//!    no measurement (a red object off the board, or a pixel near the horizon of a steep
//!    calibration), so the filter never takes a wild position.
//!
//! Marker order and image orientation follow [`crate::render`]: markers are listed lower-left,
//! lower-right, upper-right, upper-left on the board, and the camera sees the board's x axis to
//! the right and its y axis up (within ±45°).

use crate::camera::{Frame, PixelFormat};
use crate::error::{CameraError, Error, Result};
use crate::homography::Homography;
use crate::kalman::{ConstantVelocityKalman, KalmanConfig};
use crate::render::{CameraModel, Intrinsics, Rgb, Scene};
use nalgebra::{Point2, Vector2};

/// Default of [`TrackerConfig::off_board_margin`], metres: 5 cm, well beyond where the centre of
/// a marble on the board can appear (its radius, the parallax of a tilted board, the markers'
/// inset from the field corners), and far short of the metres a wild homography gives.
pub const OFF_BOARD_MARGIN: f64 = 0.05;

/// A colour class in HSV: hue within `hue_tolerance` of `hue`, saturation and value above their
/// minimums. HSV separates the painted marble from the board under changing light, because a
/// brightness change moves V but hardly H or S.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HsvRange {
    /// Centre hue, degrees in `[0, 360)`.
    pub hue: f32,
    /// Accepted distance from `hue`, degrees (wraps around 360).
    pub hue_tolerance: f32,
    /// Minimum saturation, `0..=1`.
    pub saturation_min: f32,
    /// Minimum value (brightness), `0..=1`.
    pub value_min: f32,
}

impl HsvRange {
    /// Default class of the red marble of [`crate::render::RenderStyle::default`].
    pub const RED_MARBLE: HsvRange = HsvRange {
        hue: 0.0,
        hue_tolerance: 18.0,
        saturation_min: 0.6,
        value_min: 0.3,
    };
    /// Default class of the blue corner markers of [`crate::render::RenderStyle::default`].
    pub const BLUE_MARKER: HsvRange = HsvRange {
        hue: 222.0,
        hue_tolerance: 20.0,
        saturation_min: 0.5,
        value_min: 0.3,
    };

    /// True when the colour belongs to the class.
    #[inline]
    pub fn contains(&self, rgb: Rgb) -> bool {
        let [r, g, b] = rgb.map(f32::from);
        let max = r.max(g).max(b);
        let min = r.min(g).min(b);
        if max < self.value_min * 255.0 {
            return false;
        }
        let delta = max - min;
        if delta <= 0.0 || delta < self.saturation_min * max {
            return false;
        }
        let hue = if max == r {
            60.0 * (g - b) / delta
        } else if max == g {
            120.0 + 60.0 * (b - r) / delta
        } else {
            240.0 + 60.0 * (r - g) / delta
        };
        let mut d = (hue - self.hue).abs() % 360.0;
        if d > 180.0 {
            d = 360.0 - d;
        }
        d <= self.hue_tolerance
    }
}

/// Settings of the [`Tracker`].
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Board positions of the marker centres (lower-left, lower-right, upper-right, upper-left),
    /// metres.
    pub board_markers: [Point2<f64>; 4],
    /// Lower-left and upper-right corners of the playing field, board metres. A measured marble
    /// position further than [`Self::off_board_margin`] outside this rectangle is no
    /// measurement.
    pub field: [Point2<f64>; 2],
    /// How far outside [`Self::field`] a measured marble position may lie and still be taken,
    /// metres (default [`OFF_BOARD_MARGIN`]).
    pub off_board_margin: f64,
    /// Height of the marker faces above the board surface, metres.
    pub marker_height: f64,
    /// Radius of the marble, metres: its centre rides this high above the surface.
    pub marble_radius: f64,
    /// Camera intrinsics, when known: they let the tracker remove the parallax of the raised
    /// marble centre. Without them positions carry that parallax (up to ~1.5 mm at the corners).
    pub intrinsics: Option<Intrinsics>,
    /// Colour class of the marble.
    pub marble_colour: HsvRange,
    /// Colour class of the markers.
    pub marker_colour: HsvRange,
    /// Frames dropped after the stream starts or restarts.
    pub warmup_frames: u32,
    /// A gap between frame timestamps above this is a late frame, seconds.
    pub late_gap: f64,
    /// Most frames a gap in sequence numbers may drop; a longer jump restarts the stream, as a
    /// sequence number that goes back does.
    pub max_dropped: u64,
    /// Longest time between consecutive frames, seconds: a timestamp that leaps further (or
    /// goes back) restarts the stream, as a clock reset or a corrupt header would give.
    pub max_gap: f64,
    /// Consecutive frames without a marble after which it is lost (filter reset).
    pub lost_after: u32,
    /// Fraction of the expected marble disc that must match the colour for a detection.
    pub min_fill: f64,
    /// Kalman filter noise levels.
    pub kalman: KalmanConfig,
}

impl TrackerConfig {
    /// Defaults for markers at `board_markers` and a marble of `marble_radius` metres: 3 warm-up
    /// frames, 20 ms late gap, at most 60 dropped frames (a second at 60 Hz) and a 2 s longest
    /// gap, lost after 10 frames, the default colours, no intrinsics. The field is the markers'
    /// bounding box (the markers sit on the board, so the field is at least that large; the
    /// margin, [`OFF_BOARD_MARGIN`], covers their inset from its corners).
    pub fn new(board_markers: [Point2<f64>; 4], marble_radius: f64) -> Self {
        let (mut lo, mut hi) = (board_markers[0], board_markers[0]);
        for m in &board_markers[1..] {
            lo = Point2::new(lo.x.min(m.x), lo.y.min(m.y));
            hi = Point2::new(hi.x.max(m.x), hi.y.max(m.y));
        }
        TrackerConfig {
            board_markers,
            field: [lo, hi],
            off_board_margin: OFF_BOARD_MARGIN,
            marker_height: 0.0,
            marble_radius,
            intrinsics: None,
            marble_colour: HsvRange::RED_MARBLE,
            marker_colour: HsvRange::BLUE_MARKER,
            warmup_frames: 3,
            late_gap: 0.020,
            max_dropped: 60,
            max_gap: 2.0,
            lost_after: 10,
            min_fill: 0.3,
            kalman: KalmanConfig::default(),
        }
    }

    /// Defaults for a scene seen by a known camera (markers, field and intrinsics from them; the
    /// marble radius from the scene's marble, else 6 mm).
    pub fn for_scene(scene: &Scene, camera: Option<&CameraModel>) -> Self {
        let radius = scene.marble.map_or(0.006, |m| m.radius);
        let mut config = TrackerConfig::new(scene.markers, radius);
        config.field = [Point2::origin(), Point2::from(scene.board_size)];
        config.intrinsics = camera.map(|c| c.intrinsics);
        config
    }

    fn validate(&self) -> Result<()> {
        let bad = |what: String| Err(Error::Config(format!("tracker: {what}")));
        if !(self.marble_radius > 0.0 && self.marble_radius.is_finite()) {
            return bad(format!("marble radius {} m", self.marble_radius));
        }
        if !self.marker_height.is_finite() {
            return bad("marker height is not finite".into());
        }
        if self.late_gap.is_nan() || self.late_gap <= 0.0 {
            return bad(format!("late gap {} s must be positive", self.late_gap));
        }
        if self.max_gap.is_nan() || self.max_gap <= 0.0 {
            return bad(format!("max gap {} s must be positive", self.max_gap));
        }
        if !(self.min_fill > 0.0 && self.min_fill <= 1.0) {
            return bad(format!("min fill {} must be in (0, 1]", self.min_fill));
        }
        if self.lost_after == 0 {
            return bad("lost_after must be at least 1".into());
        }
        let k = &self.kalman;
        if !(k.acceleration_std > 0.0 && k.measurement_std > 0.0 && k.initial_velocity_std > 0.0) {
            return bad("Kalman noise levels must be positive".into());
        }
        let [lo, hi] = self.field;
        if ![lo.x, lo.y, hi.x, hi.y].iter().all(|v| v.is_finite()) || lo.x > hi.x || lo.y > hi.y {
            return bad(format!("field from {lo} to {hi} m is not a rectangle"));
        }
        if !(self.off_board_margin >= 0.0 && self.off_board_margin.is_finite()) {
            return bad(format!(
                "off-board margin {} m must be finite and not negative",
                self.off_board_margin
            ));
        }
        // The marker layout must give a homography (no three markers on a line).
        let unit: Vec<Point2<f64>> = self.board_markers.to_vec();
        Homography::from_correspondences(&unit, &unit)
            .map_err(|e| Error::Config(format!("tracker: board markers unusable: {e}")))?;
        // The check of the markers found in a frame compares their turning with the layout's,
        // and the whole-frame search returns them in the order the layout must have.
        if turning(&self.board_markers) != 1 {
            return bad(
                "board markers must make a convex quadrilateral listed counter-clockwise: \
                 lower-left, lower-right, upper-right, upper-left"
                    .into(),
            );
        }
        Ok(())
    }
}

/// What the tracker knows after a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TrackStatus {
    /// One of the first frames after the stream (re)started: ignored.
    Warmup,
    /// The markers have never been found: no board calibration yet.
    Uncalibrated,
    /// The marble was found in this frame.
    Tracking,
    /// The marble was not found; the filter predicts where it is.
    Missing,
    /// The marble has been missing for too long; no estimate.
    Lost,
}

/// Link checks for one frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FrameTiming {
    /// Time since the previous frame, seconds (0 for the first frame of a stream).
    pub dt: f64,
    /// Frames missing in the sequence numbers before this one.
    pub dropped: u64,
    /// The gap since the previous frame exceeds the late gap.
    pub late: bool,
    /// The stream started or restarted at this frame (the sequence number went back or repeated,
    /// or jumped by more than [`TrackerConfig::max_dropped`]; or the timestamp went back, or leapt
    /// further than [`TrackerConfig::max_gap`]).
    pub restarted: bool,
}

/// The tracker's result for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackEstimate {
    /// Sequence number of the frame.
    pub seq: u64,
    /// Timestamp of the frame, seconds.
    pub timestamp: f64,
    /// What the tracker knows.
    pub status: TrackStatus,
    /// Link checks.
    pub timing: FrameTiming,
    /// All four markers were found in this frame (else the last calibration was reused).
    pub markers_found: bool,
    /// Marble centroid in the image, pixels, when found.
    pub marble_pixel: Option<Point2<f64>>,
    /// Measured marble position, board metres, when found.
    pub measured: Option<Point2<f64>>,
    /// Filtered position, board metres (during `Tracking` and `Missing`).
    pub position: Option<Point2<f64>>,
    /// Filtered velocity, m/s (during `Tracking` and `Missing`).
    pub velocity: Option<Vector2<f64>>,
    /// Standard deviation of the filtered position, metres.
    pub position_std: Option<f64>,
    /// Consecutive frames without a marble, this one included.
    pub missing_frames: u32,
}

/// Counters since the tracker was made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct TrackerStats {
    /// Frames processed.
    pub frames: u64,
    /// Frames ignored as warm-up.
    pub warmup: u64,
    /// Frames missing from the sequence.
    pub dropped: u64,
    /// Late frames.
    pub late: u64,
    /// Stream restarts seen (not counting the first start).
    pub restarts: u64,
    /// Frames without a marble.
    pub missing: u64,
    /// Whole-frame searches for the marble.
    pub wide_searches: u64,
    /// Frames in which the markers had to be searched over the whole frame.
    pub marker_searches: u64,
    /// Marker quadrilaterals refused as no view of the board (concave, self-intersecting or
    /// mirrored), from either search.
    pub markers_refused: u64,
    /// Marble detections refused because they map outside the field plus the off-board margin.
    pub off_board: u64,
}

#[derive(Clone, Copy, Debug)]
struct Blob {
    centroid: Point2<f64>,
    count: usize,
}

#[derive(Clone, Copy, Debug)]
struct Calibration {
    /// Board (marker plane) to image.
    board_to_image: Homography,
    /// Plane of marble centres to image.
    marble_to_image: Homography,
    /// Image to plane of marble centres.
    image_to_marble: Homography,
    /// Sign of [`Homography::weight`] under `image_to_marble` of the field centre's image: a
    /// pixel of the other sign lies beyond the horizon, and its board position (behind the
    /// camera, mirrored) is no measurement.
    front: f64,
}

/// The marble tracker; see the module docs.
pub struct Tracker {
    config: TrackerConfig,
    last: Option<(u64, f64)>,
    since_start: u32,
    markers: Option<[Blob; 4]>,
    calibration: Option<Calibration>,
    filter: Option<ConstantVelocityKalman>,
    missing: u32,
    stats: TrackerStats,
}

impl Tracker {
    /// A tracker; fails on a configuration that cannot work.
    pub fn new(config: TrackerConfig) -> Result<Self> {
        config.validate()?;
        Ok(Tracker {
            config,
            last: None,
            since_start: 0,
            markers: None,
            calibration: None,
            filter: None,
            missing: 0,
            stats: TrackerStats::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Counters since the tracker was made.
    pub fn stats(&self) -> &TrackerStats {
        &self.stats
    }

    /// The current board-to-image homography (marker plane), once the markers were found.
    pub fn board_to_image(&self) -> Option<&Homography> {
        self.calibration.as_ref().map(|c| &c.board_to_image)
    }

    /// Forgets the stream: the next frame starts a new one (warm-up, new filter).
    pub fn reset(&mut self) {
        self.last = None;
        self.since_start = 0;
        self.filter = None;
        self.missing = 0;
    }

    /// Processes one frame. Fails only on a frame that is not a well-formed RGB8 image; a frame
    /// without markers or marble is a normal result (see [`TrackEstimate::status`]).
    pub fn process(&mut self, frame: &Frame) -> Result<TrackEstimate> {
        if frame.format != PixelFormat::Rgb8
            || frame.width == 0
            || frame.height == 0
            || frame.data.len() != frame.expected_len()
        {
            return Err(CameraError::BadFrame(format!(
                "{}x{} frame with {} bytes is not a complete RGB8 image",
                frame.width,
                frame.height,
                frame.data.len()
            ))
            .into());
        }
        if !frame.timestamp.is_finite() {
            return Err(CameraError::BadFrame(format!(
                "frame {} has timestamp {}",
                frame.seq, frame.timestamp
            ))
            .into());
        }
        self.stats.frames += 1;
        let timing = self.check_link(frame);
        let mut estimate = TrackEstimate {
            seq: frame.seq,
            timestamp: frame.timestamp,
            status: TrackStatus::Warmup,
            timing,
            markers_found: false,
            marble_pixel: None,
            measured: None,
            position: None,
            velocity: None,
            position_std: None,
            missing_frames: self.missing,
        };
        self.since_start = self.since_start.saturating_add(1);
        if self.since_start <= self.config.warmup_frames {
            self.stats.warmup += 1;
            return Ok(estimate);
        }

        estimate.markers_found = self.locate_markers(frame);
        let Some(cal) = self.calibration else {
            estimate.status = TrackStatus::Uncalibrated;
            return Ok(estimate);
        };

        if let Some(f) = self.filter.as_mut() {
            f.predict(timing.dt);
        }
        let found = self.locate_marble(frame, &cal);
        let measured = found.and_then(|b| {
            let board = cal.image_to_marble.apply(b.centroid)?;
            let in_front = cal.image_to_marble.weight(b.centroid).signum() == cal.front;
            if in_front && self.on_board(board) {
                Some((b, board))
            } else {
                self.stats.off_board += 1;
                None
            }
        });
        match measured {
            Some((blob, board)) => {
                self.missing = 0;
                match self.filter.as_mut() {
                    Some(f) => f.update(board),
                    None => {
                        self.filter = Some(ConstantVelocityKalman::new(self.config.kalman, board))
                    }
                }
                estimate.marble_pixel = Some(blob.centroid);
                estimate.measured = Some(board);
                estimate.status = TrackStatus::Tracking;
            }
            None => {
                self.stats.missing += 1;
                self.missing = self.missing.saturating_add(1);
                if self.missing >= self.config.lost_after {
                    self.filter = None;
                }
                estimate.status = if self.filter.is_some() {
                    TrackStatus::Missing
                } else {
                    TrackStatus::Lost
                };
            }
        }
        estimate.missing_frames = self.missing;
        if let Some(f) = &self.filter {
            estimate.position = Some(f.position());
            estimate.velocity = Some(f.velocity());
            estimate.position_std = Some(f.position_std());
        }
        Ok(estimate)
    }

    fn check_link(&mut self, frame: &Frame) -> FrameTiming {
        let mut timing = FrameTiming::default();
        match self.last {
            None => timing.restarted = true,
            Some((seq, t)) => match frame.seq.checked_sub(seq).and_then(|d| d.checked_sub(1)) {
                Some(dropped)
                    if dropped <= self.config.max_dropped
                        && (0.0..=self.config.max_gap).contains(&(frame.timestamp - t)) =>
                {
                    timing.dropped = dropped;
                    timing.dt = frame.timestamp - t;
                    timing.late = timing.dt > self.config.late_gap;
                }
                // A long jump is a reset or corrupt counter rather than drops, and even real drops
                // that long leave the filter's prediction worthless: either way, start over. So
                // is a timestamp that goes back or leaps (a clock reset, a corrupt header): the
                // game's clock is read from the timestamps.
                _ => {
                    timing.restarted = true;
                    self.stats.restarts += 1;
                    self.since_start = 0;
                    self.filter = None;
                    self.missing = 0;
                }
            },
        }
        self.stats.dropped = self.stats.dropped.saturating_add(timing.dropped);
        self.stats.late += u64::from(timing.late);
        self.last = Some((frame.seq, frame.timestamp));
        timing
    }

    /// True when a measured position lies within the field plus the off-board margin (false
    /// for a position that is not finite).
    fn on_board(&self, p: Point2<f64>) -> bool {
        let [lo, hi] = self.config.field;
        let m = self.config.off_board_margin;
        (lo.x - m..=hi.x + m).contains(&p.x) && (lo.y - m..=hi.y + m).contains(&p.y)
    }

    /// True when four marker blobs, in board order, can be a camera's view of the board.
    fn plausible(&mut self, blobs: &[Blob; 4]) -> bool {
        let ok = quad_matches_board(&self.config.board_markers, &blobs.map(|b| b.centroid));
        self.stats.markers_refused += u64::from(!ok);
        ok
    }

    /// Updates the calibration from the markers; true when all four were found in this frame.
    fn locate_markers(&mut self, frame: &Frame) -> bool {
        let range = self.config.marker_colour;
        let mut found = None;
        if let Some(prev) = self.markers {
            let mut next = [prev[0]; 4];
            let mut ok = true;
            for (slot, p) in next.iter_mut().zip(prev) {
                let r = (p.count as f64 / std::f64::consts::PI).sqrt();
                let half = (2.5 * r + 6.0).ceil() as i64;
                match refine(frame, &range, p.centroid, half) {
                    Some(b) if b.count as f64 >= 0.5 * p.count as f64 => *slot = b,
                    _ => {
                        ok = false;
                        break;
                    }
                }
            }
            // Windows that lost their order (two markers swapped, one caught by another's
            // window) fall back on the whole-frame search, which sorts them by quadrant.
            if ok && self.plausible(&next) {
                found = Some(next);
            }
        }
        if found.is_none() {
            self.stats.marker_searches += 1;
            found = wide_marker_search(frame, &range);
        }
        let Some(blobs) = found else {
            return false;
        };
        // A homography fits any four points in general position, so a fit alone does not make
        // these the markers; a quadrilateral no camera could see would calibrate the board to
        // positions metres off it.
        if !self.plausible(&blobs) {
            return false;
        }
        let image: Vec<Point2<f64>> = blobs.iter().map(|b| b.centroid).collect();
        let Ok(board_to_image) =
            Homography::from_correspondences(&self.config.board_markers, &image)
        else {
            return false;
        };
        let Some(cal) = self.calibrate(board_to_image) else {
            return false;
        };
        self.markers = Some(blobs);
        self.calibration = Some(cal);
        true
    }

    fn calibrate(&self, board_to_image: Homography) -> Option<Calibration> {
        let lift = self.config.marble_radius - self.config.marker_height;
        let marble_to_image = match &self.config.intrinsics {
            Some(k) => board_to_image.lifted(&k.matrix(), lift).ok()?,
            None => board_to_image,
        };
        let image_to_marble = marble_to_image.inverse().ok()?;
        let [lo, hi] = self.config.field;
        let centre = marble_to_image.apply(nalgebra::center(&lo, &hi))?;
        let front = image_to_marble.weight(centre).signum();
        Some(Calibration {
            board_to_image,
            marble_to_image,
            image_to_marble,
            front,
        })
    }

    fn locate_marble(&mut self, frame: &Frame, cal: &Calibration) -> Option<Blob> {
        let range = self.config.marble_colour;
        let predicted = self
            .filter
            .as_ref()
            .map(|f| (f.position(), f.position_std()));
        let centre = predicted
            .map(|(p, _)| p)
            .unwrap_or_else(|| centroid_of(&self.config.board_markers));
        let scale = cal.marble_to_image.local_scale(centre);
        let r_px = self.config.marble_radius * scale;
        let min_count = (self.config.min_fill * std::f64::consts::PI * r_px * r_px).max(4.0);
        if let Some((p, std)) = predicted
            && let Some(px) = cal.marble_to_image.apply(p)
        {
            let half = (2.0 * r_px + 3.0 * std * scale + 4.0)
                .clamp(8.0, 160.0)
                .ceil() as i64;
            if let Some(b) = refine(frame, &range, px, half)
                && b.count as f64 >= min_count
            {
                return Some(b);
            }
        }
        self.stats.wide_searches += 1;
        let seed = densest_cell(frame, &range)?;
        let b = refine(frame, &range, seed, (2.0 * r_px + 6.0).ceil() as i64)?;
        (b.count as f64 >= min_count).then_some(b)
    }
}

/// Turning of the closed polygon `p`: 1 when every corner turns left (a convex polygon,
/// counter-clockwise in a y-up frame), -1 when every corner turns right, 0 otherwise (concave,
/// self-intersecting, three corners on a line, or not finite).
fn turning(p: &[Point2<f64>; 4]) -> i8 {
    let mut sign = 0i8;
    for i in 0..4 {
        let (a, b, c) = (p[i], p[(i + 1) % 4], p[(i + 2) % 4]);
        let cross = (b - a).perp(&(c - b));
        let s = if cross > 0.0 {
            1
        } else if cross < 0.0 {
            -1
        } else {
            // Zero or NaN.
            return 0;
        };
        if sign != 0 && s != sign {
            return 0;
        }
        sign = s;
    }
    sign
}

/// True when `image` (pixels, in the order of `board`) is convex and turns the opposite way to
/// `board` (metres): the image's v axis points down the board's y axis, so a camera in front of
/// the board sees its corner order reversed in (u, v), and a same-way turning is a mirror image.
fn quad_matches_board(board: &[Point2<f64>; 4], image: &[Point2<f64>; 4]) -> bool {
    let (b, i) = (turning(board), turning(image));
    b != 0 && i == -b
}

fn centroid_of(points: &[Point2<f64>]) -> Point2<f64> {
    let n = points.len().max(1) as f64;
    Point2::from(points.iter().map(|p| p.coords).sum::<Vector2<f64>>() / n)
}

/// Centroid of the matching pixels in the square window of half-size `half` around `centre`,
/// and whether the matches touch the window's border.
fn window_blob(
    frame: &Frame,
    range: &HsvRange,
    centre: Point2<f64>,
    half: i64,
) -> Option<(Blob, bool)> {
    let (w, h) = (frame.width as i64, frame.height as i64);
    let (cu, cv) = (centre.x.round() as i64, centre.y.round() as i64);
    // Saturating: a centre or a window from a wild local scale may be near i64's ends.
    let (i0, i1) = (
        cu.saturating_sub(half).max(0),
        cu.saturating_add(half).saturating_add(1).min(w),
    );
    let (j0, j1) = (
        cv.saturating_sub(half).max(0),
        cv.saturating_add(half).saturating_add(1).min(h),
    );
    if i0 >= i1 || j0 >= j1 {
        return None;
    }
    let (mut n, mut su, mut sv) = (0usize, 0u64, 0u64);
    let mut touches = false;
    let stride = frame.width as usize * 3;
    for j in j0..j1 {
        let row = &frame.data[j as usize * stride..(j as usize + 1) * stride];
        let mut row_n = 0usize;
        for i in i0..i1 {
            let k = i as usize * 3;
            if range.contains([row[k], row[k + 1], row[k + 2]]) {
                row_n += 1;
                su += i as u64;
                if i == i0 || i == i1 - 1 {
                    touches = true;
                }
            }
        }
        if row_n > 0 && (j == j0 || j == j1 - 1) {
            touches = true;
        }
        n += row_n;
        sv += j as u64 * row_n as u64;
    }
    if n == 0 {
        return None;
    }
    let centroid = Point2::new(su as f64 / n as f64, sv as f64 / n as f64);
    Some((Blob { centroid, count: n }, touches))
}

/// The blob near `centre`: re-centres and widens the window until the blob lies inside it.
fn refine(frame: &Frame, range: &HsvRange, centre: Point2<f64>, half: i64) -> Option<Blob> {
    let (mut centre, mut half) = (centre, half.max(3));
    let mut last = None;
    for _ in 0..4 {
        let (blob, touches) = window_blob(frame, range, centre, half)?;
        last = Some(blob);
        if !touches {
            return last;
        }
        let r = (blob.count as f64 / std::f64::consts::PI).sqrt();
        centre = blob.centroid;
        half = half.max((2.5 * r + 4.0).ceil() as i64).min(200);
    }
    last
}

/// Cell size of the whole-frame search, pixels.
const CELL: usize = 8;

/// Centre of the 3×3-cell neighbourhood holding the most matching pixels (sampled every second
/// pixel).
fn densest_cell(frame: &Frame, range: &HsvRange) -> Option<Point2<f64>> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let (cw, ch) = (w.div_ceil(CELL), h.div_ceil(CELL));
    let mut cells = vec![0u32; cw * ch];
    let stride = w * 3;
    for j in (0..h).step_by(2) {
        let row = &frame.data[j * stride..(j + 1) * stride];
        for i in (0..w).step_by(2) {
            let k = i * 3;
            if range.contains([row[k], row[k + 1], row[k + 2]]) {
                cells[(j / CELL) * cw + i / CELL] += 1;
            }
        }
    }
    best_neighbourhood(&cells, cw, ch, None)
}

fn best_neighbourhood(
    cells: &[u32],
    cw: usize,
    ch: usize,
    mask: Option<&dyn Fn(usize, usize) -> bool>,
) -> Option<Point2<f64>> {
    let mut best = (0u32, 0usize, 0usize);
    for cj in 0..ch {
        for ci in 0..cw {
            if cells[cj * cw + ci] == 0 || mask.is_some_and(|m| !m(ci, cj)) {
                continue;
            }
            let mut sum = 0;
            for dj in cj.saturating_sub(1)..(cj + 2).min(ch) {
                for di in ci.saturating_sub(1)..(ci + 2).min(cw) {
                    sum += cells[dj * cw + di];
                }
            }
            if sum > best.0 {
                best = (sum, ci, cj);
            }
        }
    }
    // A couple of stray pixels is noise, not a blob.
    (best.0 >= 3).then(|| {
        Point2::new(
            (best.1 * CELL + CELL / 2) as f64,
            (best.2 * CELL + CELL / 2) as f64,
        )
    })
}

/// Finds the four markers over the whole frame: one blob per quadrant around the centroid of all
/// marker-coloured pixels, returned in board order (lower-left, lower-right, upper-right,
/// upper-left; the image's v axis points down the board's y axis).
fn wide_marker_search(frame: &Frame, range: &HsvRange) -> Option<[Blob; 4]> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let (cw, ch) = (w.div_ceil(CELL), h.div_ceil(CELL));
    let mut cells = vec![0u32; cw * ch];
    let stride = w * 3;
    let (mut n, mut su, mut sv) = (0u64, 0u64, 0u64);
    for j in (0..h).step_by(2) {
        let row = &frame.data[j * stride..(j + 1) * stride];
        for i in (0..w).step_by(2) {
            let k = i * 3;
            if range.contains([row[k], row[k + 1], row[k + 2]]) {
                cells[(j / CELL) * cw + i / CELL] += 1;
                n += 1;
                su += i as u64;
                sv += j as u64;
            }
        }
    }
    if n < 12 {
        return None;
    }
    let (mu, mv) = (su as f64 / n as f64, sv as f64 / n as f64);
    // Quadrants in board order: (left, bottom), (right, bottom), (right, top), (left, top).
    let quads = [(false, true), (true, true), (true, false), (false, false)];
    let mut out = [Blob {
        centroid: Point2::origin(),
        count: 0,
    }; 4];
    for (slot, (right, bottom)) in out.iter_mut().zip(quads) {
        let in_quad = move |ci: usize, cj: usize| {
            let u = (ci * CELL + CELL / 2) as f64;
            let v = (cj * CELL + CELL / 2) as f64;
            (u >= mu) == right && (v >= mv) == bottom
        };
        let seed = best_neighbourhood(&cells, cw, ch, Some(&in_quad))?;
        let blob = refine(frame, range, seed, 12)?;
        if (blob.centroid.x >= mu) != right || (blob.centroid.y >= mv) != bottom {
            return None;
        }
        *slot = blob;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Board markers of the synthetic frames: a 0.2 m × 0.1 m rectangle.
    const BOARD: [Point2<f64>; 4] = [
        Point2::new(0.0, 0.0),
        Point2::new(0.2, 0.0),
        Point2::new(0.2, 0.1),
        Point2::new(0.0, 0.1),
    ];
    /// The board seen square-on at 2000 px/m (lower-left, lower-right, upper-right, upper-left).
    const SQUARE_ON: [(f64, f64); 4] = [
        (120.0, 300.0),
        (520.0, 300.0),
        (520.0, 100.0),
        (120.0, 100.0),
    ];
    const BLUE: Rgb = [20, 70, 200];
    const RED: Rgb = [220, 20, 20];

    fn disc(frame: &mut Frame, (cu, cv): (f64, f64), r: f64, colour: Rgb) {
        for j in 0..frame.height {
            for i in 0..frame.width {
                if (i as f64 - cu).powi(2) + (j as f64 - cv).powi(2) <= r * r {
                    let k = (j as usize * frame.width as usize + i as usize) * 3;
                    frame.data[k..k + 3].copy_from_slice(&colour);
                }
            }
        }
    }

    /// A grey 640×360 frame with blue markers at `markers` and, if given, a red marble.
    fn frame(seq: u64, markers: &[(f64, f64)], marble: Option<(f64, f64)>) -> Frame {
        let mut f = Frame::new(640, 360);
        f.data.fill(90);
        for &m in markers {
            disc(&mut f, m, 6.0, BLUE);
        }
        if let Some(m) = marble {
            disc(&mut f, m, 8.0, RED);
        }
        f.seq = seq;
        f.timestamp = seq as f64 / 60.0;
        f
    }

    fn tracker() -> Tracker {
        let mut config = TrackerConfig::new(BOARD, 0.006);
        config.warmup_frames = 0;
        Tracker::new(config).unwrap()
    }

    fn near(a: Point2<f64>, (u, v): (f64, f64)) -> bool {
        (a - Point2::new(u, v)).norm() < 1.0
    }

    #[test]
    fn the_synthetic_board_calibrates_and_tracks() {
        let mut t = tracker();
        let est = t
            .process(&frame(0, &SQUARE_ON, Some((320.0, 200.0))))
            .unwrap();
        assert!(est.markers_found);
        assert_eq!(est.status, TrackStatus::Tracking);
        let p = est.measured.unwrap();
        assert!((p - Point2::new(0.1, 0.05)).norm() < 1e-3, "{p}");
    }

    #[test]
    fn a_concave_marker_quadrilateral_is_refused() {
        // The upper-left marker pulled in towards the middle: each marker still lies in its own
        // quadrant of the image, but the four make a dart, not a view of a flat rectangle.
        let concave = [
            (100.0, 300.0),
            (500.0, 300.0),
            (500.0, 50.0),
            (330.0, 200.0),
        ];
        let mut t = tracker();
        let est = t
            .process(&frame(0, &concave, Some((400.0, 250.0))))
            .unwrap();
        assert!(
            !est.markers_found,
            "a concave quadrilateral calibrated the board"
        );
        assert_eq!(est.status, TrackStatus::Uncalibrated);
        assert!(t.board_to_image().is_none());
        assert_eq!(est.measured, None);
        assert_eq!(t.stats().markers_refused, 1);
    }

    #[test]
    fn a_flipped_marker_quadrilateral_is_refused_and_the_wide_search_recovers() {
        // The markers were last seen mirrored (lower-left where the lower-right is): the windowed
        // search finds each again where it was, a quadrilateral of the wrong orientation, which
        // would mirror the board's x axis. The whole-frame search then finds them in board order.
        let mut t = tracker();
        let mirrored = [SQUARE_ON[1], SQUARE_ON[0], SQUARE_ON[3], SQUARE_ON[2]];
        let blob = |(u, v): (f64, f64)| Blob {
            centroid: Point2::new(u, v),
            count: 113,
        };
        t.markers = Some(mirrored.map(blob));
        let est = t.process(&frame(0, &SQUARE_ON, None)).unwrap();
        assert!(est.markers_found);
        let h = t.board_to_image().unwrap();
        for (b, px) in BOARD.iter().zip(SQUARE_ON) {
            let got = h.apply(*b).unwrap();
            assert!(near(got, px), "board {b} maps to {got}, not {px:?}");
        }
        assert_eq!(t.stats().markers_refused, 1, "the windowed quadrilateral");
        assert_eq!(t.stats().marker_searches, 1);
    }

    #[test]
    fn the_quadrilateral_check_wants_convex_and_the_board_orientation() {
        let pts = |q: [(f64, f64); 4]| q.map(|(u, v)| Point2::new(u, v));
        let good = pts(SQUARE_ON);
        assert!(quad_matches_board(&BOARD, &good));
        // Any rotation of the camera keeps the orientation (start anywhere in the cycle).
        let rotated = pts([SQUARE_ON[1], SQUARE_ON[2], SQUARE_ON[3], SQUARE_ON[0]]);
        assert!(quad_matches_board(&BOARD, &rotated));
        let mirrored = pts([SQUARE_ON[1], SQUARE_ON[0], SQUARE_ON[3], SQUARE_ON[2]]);
        assert!(!quad_matches_board(&BOARD, &mirrored), "mirror image");
        let bowtie = pts([SQUARE_ON[0], SQUARE_ON[1], SQUARE_ON[3], SQUARE_ON[2]]);
        assert!(!quad_matches_board(&BOARD, &bowtie), "self-intersecting");
        let dart = pts([
            (100.0, 300.0),
            (500.0, 300.0),
            (500.0, 50.0),
            (330.0, 200.0),
        ]);
        assert!(!quad_matches_board(&BOARD, &dart), "concave");
        let flat = pts([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (0.0, -1.0)]);
        assert!(!quad_matches_board(&BOARD, &flat), "three on a line");
        let nan = pts([(f64::NAN, 0.0), SQUARE_ON[1], SQUARE_ON[2], SQUARE_ON[3]]);
        assert!(!quad_matches_board(&BOARD, &nan));
    }

    #[test]
    fn a_marble_pixel_that_maps_far_off_the_board_is_no_measurement() {
        // A steep but valid perspective: the side edges meet at (320, 76), the image of the
        // board plane's horizon. A red blob just below it maps over a metre off the board.
        let steep = [
            (100.0, 340.0),
            (540.0, 340.0),
            (340.0, 100.0),
            (300.0, 100.0),
        ];
        let wild = (320.0, 78.0);
        let mut t = tracker();
        let est = t.process(&frame(0, &steep, Some(wild))).unwrap();
        assert!(est.markers_found);
        let mapped = t
            .calibration
            .unwrap()
            .image_to_marble
            .apply(Point2::new(wild.0, wild.1))
            .unwrap();
        assert!(mapped.y > 1.0, "the test's pixel maps to {mapped}");
        assert_eq!(est.measured, None, "took a marble at {mapped}");
        assert_eq!(est.status, TrackStatus::Lost, "no filter was started");
        assert_eq!(est.position, None);

        // On the board the same calibration measures; a later wild blob leaves the filter to
        // predict rather than jump. (Mid-board, where the marble's expected size in the image
        // is about the blob's, so the later wild blob passes the size test and is refused only
        // for where it maps.)
        let est = t.process(&frame(1, &steep, Some((320.0, 150.0)))).unwrap();
        assert_eq!(est.status, TrackStatus::Tracking);
        let on_board = est.measured.unwrap();
        let est = t.process(&frame(2, &steep, Some(wild))).unwrap();
        assert_eq!(est.status, TrackStatus::Missing);
        assert_eq!(est.measured, None);
        let p = est.position.unwrap();
        assert!((p - on_board).norm() < 0.01, "filter moved to {p}");
        assert_eq!(t.stats().off_board, 2);

        // Beyond the horizon (above row 76) the plane is behind the camera: this pixel maps,
        // mirrored, to a point just off the field's edge, within the margin, and is refused
        // for the side of the horizon it lies on.
        let behind = (320.0, 5.0);
        let mapped = t
            .calibration
            .unwrap()
            .image_to_marble
            .apply(Point2::new(behind.0, behind.1))
            .unwrap();
        assert!(t.on_board(mapped), "the test's pixel maps to {mapped}");
        let est = t.process(&frame(3, &steep, Some(behind))).unwrap();
        assert_eq!(est.measured, None, "took a marble at {mapped}");
        assert_eq!(t.stats().off_board, 3);
    }

    #[test]
    fn the_field_margin_and_marker_layout_are_checked() {
        let config = TrackerConfig::new(BOARD, 0.006);
        assert_eq!(config.field, [Point2::new(0.0, 0.0), Point2::new(0.2, 0.1)]);
        assert_eq!(config.off_board_margin, OFF_BOARD_MARGIN);
        let scene = crate::render::demo_scene(None);
        let config = TrackerConfig::for_scene(&scene, None);
        assert_eq!(config.field[1], Point2::from(scene.board_size));

        let with = |f: &dyn Fn(&mut TrackerConfig)| {
            let mut c = TrackerConfig::new(BOARD, 0.006);
            f(&mut c);
            Tracker::new(c).err().map(|e| e.to_string())
        };
        assert_eq!(with(&|_| {}), None);
        let e = with(&|c| c.off_board_margin = -0.01).unwrap();
        assert!(e.contains("off-board margin"), "{e}");
        assert!(with(&|c| c.off_board_margin = f64::NAN).is_some());
        let e = with(&|c| c.field = [Point2::new(0.2, 0.0), Point2::new(0.0, 0.1)]).unwrap();
        assert!(e.contains("field"), "{e}");
        assert!(with(&|c| c.field[1].x = f64::INFINITY).is_some());
        // Corner order crossed over: a bow-tie is no board.
        let e = with(&|c| c.board_markers.swap(2, 3)).unwrap();
        assert!(e.contains("convex"), "{e}");
        // Listed clockwise: convex, but the whole-frame search could never match it.
        let e = with(&|c| c.board_markers.reverse()).unwrap();
        assert!(e.contains("counter-clockwise"), "{e}");
    }
}
