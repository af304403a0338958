//! Renders the board and the marble as a camera above the board sees them.
//!
//! The scene is described in this crate's own terms ([`Scene`]: board size, wall rectangles, hole
//! circles, the four corner markers, the marble and the board's tilt), so rig does not depend on
//! the simulator; the caller fills it from its own model.
//!
//! Coordinates. Board coordinates are metres with the origin at the lower-left corner of the
//! playing field, x to the right, y up, z out of the board surface. The world frame is the board
//! frame of the *level* board; the board tilts about its centre. The camera is a pinhole above the
//! board looking down, with image `u` growing along +x and image `v` growing along −y (the board's
//! y axis points up in the image). Pixel `(i, j)` is sampled at `(u, v) = (i, j)`.
//!
//! Rendering. The static part of the scene (field, walls, holes, markers) is rasterised once into
//! a board texture with anti-aliased edges; each frame maps every pixel through the board-plane
//! homography into that texture (bilinear), ray-traces the marble as a shaded sphere with 4×4
//! samples per pixel, blurs with a 3×3 binomial kernel (focus and motion), and applies lighting:
//! vignetting, a per-frame brightness flicker and per-pixel sensor noise, all from one seed.

use crate::camera::{Frame, PixelFormat};
use crate::error::{CameraError, Result};
use crate::homography::Homography;
use nalgebra::{Matrix3, Point2, Rotation3, Vector2, Vector3};
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// An sRGB colour, 8 bits per channel.
pub type Rgb = [u8; 3];

/// The board's two tilt angles, radians, in the simulator's convention: a positive `x` makes the
/// marble roll toward +x (the +x edge is lower), a positive `y` toward +y.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BoardTilt {
    /// Slope along x, radians.
    pub x: f64,
    /// Slope along y, radians.
    pub y: f64,
}

impl BoardTilt {
    /// The rotation taking level-board coordinates (relative to the board centre) to tilted ones:
    /// a rotation by `x` about the y axis (lowering +x) after a rotation by `−y` about the x axis
    /// (lowering +y).
    pub fn rotation(self) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::y_axis(), self.x)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), -self.y)
    }
}

/// A straight wall seen from above: the centre line from `a` to `b` and its full thickness; the
/// rectangle extends `thickness / 2` to each side and past each end (square ends).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneWall {
    /// One end of the centre line, board metres.
    pub a: Point2<f64>,
    /// The other end of the centre line, board metres.
    pub b: Point2<f64>,
    /// Full thickness, metres.
    pub thickness: f64,
}

/// A hole in the board.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneHole {
    /// Centre, board metres.
    pub center: Point2<f64>,
    /// Radius of the rim, metres.
    pub radius: f64,
}

/// The marble: a sphere resting on the board surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneMarble {
    /// Board position of the marble's centre (its contact point), metres.
    pub position: Point2<f64>,
    /// Radius, metres.
    pub radius: f64,
}

/// Everything the simulated camera draws.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Playing field width (x) and height (y), metres.
    pub board_size: Vector2<f64>,
    /// Walls, including the border if it should be drawn.
    pub walls: Vec<SceneWall>,
    /// Holes.
    pub holes: Vec<SceneHole>,
    /// Centres of the four corner markers on the board surface, board metres, in the order
    /// lower-left, lower-right, upper-right, upper-left (counter-clockwise from the origin).
    pub markers: [Point2<f64>; 4],
    /// Radius of each (disc-shaped) marker, metres.
    pub marker_radius: f64,
    /// The marble, or `None` when it is out of sight (fallen into a hole, lifted off).
    pub marble: Option<SceneMarble>,
    /// The board's tilt.
    pub tilt: BoardTilt,
}

/// Inset of the default corner markers from the field corners, metres.
pub const DEFAULT_MARKER_INSET: f64 = 0.012;
/// Radius of the default corner markers, metres.
pub const DEFAULT_MARKER_RADIUS: f64 = 0.005;

impl Scene {
    /// An empty, level board of the given size (metres) with the default corner markers and no
    /// marble.
    pub fn empty_board(width: f64, height: f64) -> Scene {
        Scene {
            board_size: Vector2::new(width, height),
            walls: Vec::new(),
            holes: Vec::new(),
            markers: default_markers(width, height),
            marker_radius: DEFAULT_MARKER_RADIUS,
            marble: None,
            tilt: BoardTilt::default(),
        }
    }

    /// Checks that every length is finite and positive where it must be.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: String| Err(CameraError::Scene(what).into());
        let (w, h) = (self.board_size.x, self.board_size.y);
        if !(w > 0.0 && h > 0.0 && w.is_finite() && h.is_finite()) {
            return bad(format!("board size {w} x {h} m is not positive and finite"));
        }
        if !(self.marker_radius > 0.0 && self.marker_radius.is_finite()) {
            return bad(format!("marker radius {} m", self.marker_radius));
        }
        if !(self.tilt.x.is_finite() && self.tilt.y.is_finite()) {
            return bad(format!("tilt ({}, {}) rad", self.tilt.x, self.tilt.y));
        }
        for (i, wall) in self.walls.iter().enumerate() {
            let finite = [wall.a.x, wall.a.y, wall.b.x, wall.b.y, wall.thickness]
                .iter()
                .all(|v| v.is_finite());
            if !finite || wall.thickness <= 0.0 {
                return bad(format!("wall {i} is not finite or has no thickness"));
            }
        }
        for (i, hole) in self.holes.iter().enumerate() {
            if !(hole.radius > 0.0 && hole.center.x.is_finite() && hole.center.y.is_finite()) {
                return bad(format!("hole {i} has a bad centre or radius"));
            }
        }
        if let Some(m) = &self.marble {
            if !(m.radius > 0.0 && m.radius.is_finite()) {
                return bad(format!("marble radius {} m", m.radius));
            }
            if !(m.position.x.is_finite() && m.position.y.is_finite()) {
                return bad("marble position is not finite".to_string());
            }
        }
        Ok(())
    }

    /// The board centre, the pivot of the tilt.
    pub fn center(&self) -> Point2<f64> {
        Point2::new(self.board_size.x / 2.0, self.board_size.y / 2.0)
    }

    /// True when the static part (everything but marble and tilt) equals `other`'s.
    fn same_layout(&self, other: &Scene) -> bool {
        self.board_size == other.board_size
            && self.walls == other.walls
            && self.holes == other.holes
            && self.markers == other.markers
            && self.marker_radius == other.marker_radius
    }
}

/// A BRIO-size field (0.276 m × 0.231 m) with its border, a few interior walls and holes and the
/// default markers, level, with a 6 mm marble at `marble`: a fixed scene for tests, benches and
/// demonstrations of the camera without a simulator.
pub fn demo_scene(marble: Option<Point2<f64>>) -> Scene {
    let (w, h, t) = (0.276, 0.231, 0.005);
    let wall = |ax: f64, ay: f64, bx: f64, by: f64| SceneWall {
        a: Point2::new(ax, ay),
        b: Point2::new(bx, by),
        thickness: t,
    };
    let mut scene = Scene::empty_board(w, h);
    // The border: centre lines half a thickness inside the field edges.
    scene.walls = vec![
        wall(t / 2.0, t / 2.0, w - t / 2.0, t / 2.0),
        wall(w - t / 2.0, t / 2.0, w - t / 2.0, h - t / 2.0),
        wall(w - t / 2.0, h - t / 2.0, t / 2.0, h - t / 2.0),
        wall(t / 2.0, h - t / 2.0, t / 2.0, t / 2.0),
        wall(0.06, 0.0, 0.06, 0.15),
        wall(0.06, 0.15, 0.12, 0.15),
        wall(0.20, 0.231, 0.20, 0.09),
        wall(0.14, 0.06, 0.276, 0.06),
    ];
    scene.holes = vec![
        SceneHole {
            center: Point2::new(0.10, 0.05),
            radius: 0.0075,
        },
        SceneHole {
            center: Point2::new(0.24, 0.13),
            radius: 0.0075,
        },
        SceneHole {
            center: Point2::new(0.03, 0.20),
            radius: 0.0075,
        },
    ];
    scene.marble = marble.map(|position| SceneMarble {
        position,
        radius: 0.006,
    });
    scene
}

/// Default corner markers of a `width × height` field, in [`Scene::markers`] order.
pub fn default_markers(width: f64, height: f64) -> [Point2<f64>; 4] {
    let d = DEFAULT_MARKER_INSET;
    [
        Point2::new(d, d),
        Point2::new(width - d, d),
        Point2::new(width - d, height - d),
        Point2::new(d, height - d),
    ]
}

/// Pinhole intrinsics, pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// The camera matrix K.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }
}

/// A pinhole camera above the board.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraModel {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Centre of projection in world (level-board) coordinates, metres.
    pub position: Vector3<f64>,
    /// Deviation from looking straight down, applied in camera coordinates (identity: optical axis
    /// along −z, `u` along +x, `v` along −y).
    pub attitude: Rotation3<f64>,
}

/// Default image size of the simulated camera (the resolution the tracker runs at).
pub const DEFAULT_WIDTH: u32 = 640;
/// Default image height of the simulated camera.
pub const DEFAULT_HEIGHT: u32 = 360;
/// Default height of the camera above the board, metres.
pub const DEFAULT_CAMERA_HEIGHT: f64 = 0.6;
/// Largest width or height of a rendered image, pixels. The renderer keeps 28 bytes of working
/// buffers per pixel besides the frame's 3, so 4096 × 4096 is about 520 MB; the 16384 a raw
/// frame header allows would be 8 GB, an abort for want of memory rather than an error.
pub const MAX_RENDER_SIDE: u32 = 4096;

impl CameraModel {
    /// A camera straight above the centre of a `board_size` field at `camera_height` metres, with
    /// a focal length chosen so the field and its frame fill about 88 % of the limiting image side.
    pub fn overhead(board_size: Vector2<f64>, width: u32, height: u32, camera_height: f64) -> Self {
        let margin = 2.0 * RenderStyle::default().frame_margin;
        let fit_u = 0.88 * width as f64 / (board_size.x + margin);
        let fit_v = 0.88 * height as f64 / (board_size.y + margin);
        let f = fit_u.min(fit_v) * camera_height;
        CameraModel {
            width,
            height,
            intrinsics: Intrinsics {
                fx: f,
                fy: f,
                cx: (width as f64 - 1.0) / 2.0,
                cy: (height as f64 - 1.0) / 2.0,
            },
            position: Vector3::new(board_size.x / 2.0, board_size.y / 2.0, camera_height),
            attitude: Rotation3::identity(),
        }
    }

    /// World-to-camera rotation.
    pub fn world_to_camera(&self) -> Rotation3<f64> {
        // Looking down: camera x = world x, camera y = −world y, camera z (depth) = −world z.
        let down = Rotation3::from_matrix_unchecked(Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        self.attitude * down
    }

    /// Camera coordinates of a board point `(x, y)` at `z` above the surface of a board of
    /// `board_size` tilted by `tilt`.
    pub fn board_point_in_camera(
        &self,
        board_size: Vector2<f64>,
        tilt: BoardTilt,
        p: Vector3<f64>,
    ) -> Vector3<f64> {
        let c = Vector3::new(board_size.x / 2.0, board_size.y / 2.0, 0.0);
        let world = c + tilt.rotation() * (p - c);
        self.world_to_camera() * (world - self.position)
    }

    /// Pixel coordinates of a point in camera coordinates; `None` behind the camera.
    pub fn project_camera(&self, pc: Vector3<f64>) -> Option<Point2<f64>> {
        if pc.z <= 1e-9 {
            return None;
        }
        let k = &self.intrinsics;
        Some(Point2::new(
            k.fx * pc.x / pc.z + k.cx,
            k.fy * pc.y / pc.z + k.cy,
        ))
    }

    /// Where the image shows the board point `(x, y)` lifted `z` metres off the surface.
    pub fn project_board(
        &self,
        board_size: Vector2<f64>,
        tilt: BoardTilt,
        p: Point2<f64>,
        z: f64,
    ) -> Option<Point2<f64>> {
        self.project_camera(self.board_point_in_camera(board_size, tilt, Vector3::new(p.x, p.y, z)))
    }

    /// The exact homography from the board plane `z` metres above the surface to the image.
    pub fn board_homography(
        &self,
        board_size: Vector2<f64>,
        tilt: BoardTilt,
        z: f64,
    ) -> Result<Homography> {
        let origin = self.board_point_in_camera(board_size, tilt, Vector3::new(0.0, 0.0, z));
        let ex = self.board_point_in_camera(board_size, tilt, Vector3::new(1.0, 0.0, z)) - origin;
        let ey = self.board_point_in_camera(board_size, tilt, Vector3::new(0.0, 1.0, z)) - origin;
        Homography::from_matrix(self.intrinsics.matrix() * Matrix3::from_columns(&[ex, ey, origin]))
    }
}

/// Colours and image degradations of the simulated camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderStyle {
    /// Playing field surface.
    pub board: Rgb,
    /// The board's frame around the field.
    pub frame: Rgb,
    /// Beyond the board.
    pub background: Rgb,
    /// Wall tops.
    pub wall: Rgb,
    /// Holes.
    pub hole: Rgb,
    /// The painted marble.
    pub marble: Rgb,
    /// The corner markers.
    pub marker: Rgb,
    /// Width of the board frame drawn around the field, metres.
    pub frame_margin: f64,
    /// Standard deviation of per-pixel sensor noise, in 8-bit levels.
    pub noise_std: f32,
    /// Standard deviation of the per-frame brightness gain (1 = nominal).
    pub flicker_std: f32,
    /// Brightness loss at the image corners (0 = none).
    pub vignetting: f32,
    /// Whether to apply the 3×3 binomial blur.
    pub blur: bool,
}

impl Default for RenderStyle {
    fn default() -> Self {
        RenderStyle {
            board: [205, 175, 125],
            frame: [150, 110, 70],
            background: [40, 40, 45],
            wall: [105, 85, 65],
            hole: [25, 25, 25],
            marble: [210, 35, 35],
            marker: [40, 90, 215],
            frame_margin: 0.015,
            noise_std: 3.0,
            flicker_std: 0.02,
            vignetting: 0.15,
            blur: true,
        }
    }
}

/// Board texels per metre (0.25 mm texels: finer than a pixel at any sane camera distance).
const TEXELS_PER_METRE: f64 = 4000.0;

/// Most texels of a board texture (2^24, 192 MiB); boards up to about 0.7 m square with their
/// frame get the full [`TEXELS_PER_METRE`].
const MAX_TEXELS: f64 = 16_777_216.0;

struct Texture {
    width: usize,
    height: usize,
    /// Texels per metre: [`TEXELS_PER_METRE`], or fewer on a board too large for it.
    density: f64,
    /// Board coordinates of texel (0, 0).
    origin: Vector2<f64>,
    data: Vec<[f32; 3]>,
}

/// Renders [`Scene`]s through a [`CameraModel`]; see the module docs.
pub struct Renderer {
    camera: CameraModel,
    style: RenderStyle,
    rng: ChaCha8Rng,
    layout: Option<Scene>,
    texture: Option<Texture>,
    vignette: Vec<f32>,
    linear: Vec<f32>,
    scratch: Vec<f32>,
}

impl Renderer {
    /// A renderer; every random choice (noise, flicker) flows from `seed`. Fails on an image
    /// size outside 1..=[`MAX_RENDER_SIDE`] per side, before allocating anything.
    pub fn new(camera: CameraModel, style: RenderStyle, seed: u64) -> Result<Self> {
        let side = 1..=MAX_RENDER_SIDE;
        if !side.contains(&camera.width) || !side.contains(&camera.height) {
            return Err(CameraError::Scene(format!(
                "image size {}x{} is outside 1..={MAX_RENDER_SIDE} pixels per side",
                camera.width, camera.height
            ))
            .into());
        }
        let k = camera.intrinsics;
        if ![k.fx, k.fy, k.cx, k.cy].iter().all(|v| v.is_finite()) || k.fx <= 0.0 || k.fy <= 0.0 {
            return Err(CameraError::Scene("camera intrinsics are not valid".to_string()).into());
        }
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut vignette = Vec::with_capacity(w * h);
        let r_max2 = (k.cx.powi(2) + k.cy.powi(2)).max(1.0);
        for j in 0..h {
            for i in 0..w {
                let r2 = (i as f64 - k.cx).powi(2) + (j as f64 - k.cy).powi(2);
                vignette.push(1.0 - style.vignetting * (r2 / r_max2) as f32);
            }
        }
        Ok(Renderer {
            camera,
            style,
            rng: ChaCha8Rng::seed_from_u64(seed),
            layout: None,
            texture: None,
            vignette,
            linear: vec![0.0; w * h * 3],
            scratch: vec![0.0; w * h * 3],
        })
    }

    /// The camera this renderer draws through.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// The colours and degradations in use.
    pub fn style(&self) -> &RenderStyle {
        &self.style
    }

    /// Renders `scene` into a new frame (sequence number 0, timestamp 0).
    pub fn render(&mut self, scene: &Scene) -> Result<Frame> {
        let mut frame = Frame::new(self.camera.width, self.camera.height);
        self.render_into(scene, &mut frame)?;
        Ok(frame)
    }

    /// Renders `scene` into `frame`, resizing it to the camera's image size as RGB8; the frame's
    /// timestamp and sequence number are left to the caller.
    pub fn render_into(&mut self, scene: &Scene, frame: &mut Frame) -> Result<()> {
        scene.validate()?;
        if !self.layout.as_ref().is_some_and(|l| l.same_layout(scene)) {
            self.texture = Some(build_texture(scene, &self.style)?);
            self.layout = Some(scene.clone());
        }
        self.draw_board(scene)?;
        if let Some(marble) = scene.marble {
            self.draw_marble(scene, marble);
        }
        if self.style.blur {
            self.blur();
        }
        self.finish(frame);
        Ok(())
    }

    fn draw_board(&mut self, scene: &Scene) -> Result<()> {
        let Some(tex) = self.texture.as_ref() else {
            return Err(CameraError::Scene("board texture missing".to_string()).into());
        };
        let to_board = self
            .camera
            .board_homography(scene.board_size, scene.tilt, 0.0)?
            .inverse()?;
        // Pixel -> texel coordinates, one matrix, so each pixel costs one division.
        let s = tex.density;
        let t = Matrix3::new(
            s,
            0.0,
            -s * tex.origin.x,
            0.0,
            s,
            -s * tex.origin.y,
            0.0,
            0.0,
            1.0,
        );
        let g = t * to_board.matrix;
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let bg = self.style.background.map(f32::from);
        let (tw, th) = (tex.width as f64, tex.height as f64);
        for j in 0..h {
            let row = Vector3::new(g[(0, 1)], g[(1, 1)], g[(2, 1)]) * j as f64
                + Vector3::new(g[(0, 2)], g[(1, 2)], g[(2, 2)]);
            let step = Vector3::new(g[(0, 0)], g[(1, 0)], g[(2, 0)]);
            let out = &mut self.linear[j * w * 3..(j + 1) * w * 3];
            for i in 0..w {
                let q = row + step * i as f64;
                let colour = if q.z.abs() < 1e-12 {
                    bg
                } else {
                    let (x, y) = (q.x / q.z - 0.5, q.y / q.z - 0.5);
                    if x < 0.0 || y < 0.0 || x >= tw - 1.0 || y >= th - 1.0 {
                        bg
                    } else {
                        bilinear(tex, x, y)
                    }
                };
                out[i * 3..i * 3 + 3].copy_from_slice(&colour);
            }
        }
        Ok(())
    }

    fn draw_marble(&mut self, scene: &Scene, marble: SceneMarble) {
        let cam = &self.camera;
        let centre = cam.board_point_in_camera(
            scene.board_size,
            scene.tilt,
            Vector3::new(marble.position.x, marble.position.y, marble.radius),
        );
        let Some(c) = cam.project_camera(centre) else {
            return;
        };
        let k = cam.intrinsics;
        let r = marble.radius;
        let reach = k.fx.max(k.fy) * r / (centre.z - r).max(1e-6) + 2.0;
        let (w, h) = (cam.width as i64, cam.height as i64);
        let i0 = ((c.x - reach).floor() as i64).clamp(0, w);
        let i1 = ((c.x + reach).ceil() as i64).saturating_add(1).clamp(0, w);
        let j0 = ((c.y - reach).floor() as i64).clamp(0, h);
        let j1 = ((c.y + reach).ceil() as i64).saturating_add(1).clamp(0, h);
        // Light from above, a little toward −u and +v: shading only modulates brightness, never
        // hue, as with a real painted marble under diffuse light.
        let light = Vector3::new(-0.3, 0.4, -1.0).normalize();
        let colour = self.style.marble.map(f32::from);
        let s2 = centre.norm_squared() - r * r;
        const N: usize = 4;
        for j in j0..j1 {
            for i in i0..i1 {
                let (mut cover, mut shade) = (0usize, 0.0f64);
                for sj in 0..N {
                    for si in 0..N {
                        let u = i as f64 + (si as f64 + 0.5) / N as f64 - 0.5;
                        let v = j as f64 + (sj as f64 + 0.5) / N as f64 - 0.5;
                        let d = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
                        let b = d.dot(&centre);
                        let a = d.norm_squared();
                        let disc = b * b - a * s2;
                        if disc < 0.0 {
                            continue;
                        }
                        let t = (b - disc.sqrt()) / a;
                        let normal = (d * t - centre) / r;
                        cover += 1;
                        shade += 0.65 + 0.35 * normal.dot(&light).max(0.0);
                    }
                }
                if cover == 0 {
                    continue;
                }
                let alpha = cover as f32 / (N * N) as f32;
                let shade = (shade / cover as f64) as f32;
                let idx = (j as usize * cam.width as usize + i as usize) * 3;
                for (px, c) in self.linear[idx..idx + 3].iter_mut().zip(colour) {
                    *px = *px * (1.0 - alpha) + c * shade * alpha;
                }
            }
        }
    }

    fn blur(&mut self) {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        let n = w * 3;
        // Whole-row slices let the compiler drop the bounds checks and vectorise both passes.
        for (s, t) in self
            .linear
            .chunks_exact(n)
            .zip(self.scratch.chunks_exact_mut(n))
        {
            for x in 0..3.min(n) {
                let r = if n > 3 { s[x + 3] } else { s[x] };
                t[x] = 0.75 * s[x] + 0.25 * r;
            }
            for x in (n - 3.min(n))..n {
                let l = if n > 3 { s[x - 3] } else { s[x] };
                t[x] = 0.75 * s[x] + 0.25 * l;
            }
            if n > 6 {
                let (left, mid, right) = (&s[..n - 6], &s[3..n - 3], &s[6..]);
                for (((t, l), m), r) in t[3..n - 3].iter_mut().zip(left).zip(mid).zip(right) {
                    *t = 0.25 * (l + r) + 0.5 * m;
                }
            }
        }
        for j in 0..h {
            let up = &self.scratch[j.saturating_sub(1) * n..][..n];
            let mid = &self.scratch[j * n..][..n];
            let down = &self.scratch[(j + 1).min(h - 1) * n..][..n];
            let dst = &mut self.linear[j * n..][..n];
            for (((d, u), m), b) in dst.iter_mut().zip(up).zip(mid).zip(down) {
                *d = 0.25 * (u + b) + 0.5 * m;
            }
        }
    }

    fn finish(&mut self, frame: &mut Frame) {
        let (w, h) = (self.camera.width as usize, self.camera.height as usize);
        frame.width = self.camera.width;
        frame.height = self.camera.height;
        frame.format = PixelFormat::Rgb8;
        frame.data.resize(w * h * 3, 0);
        let flicker: f32 = StandardNormal.sample(&mut self.rng);
        let gain = (1.0 + self.style.flicker_std * flicker).clamp(0.5, 1.5);
        // Triangular noise from two bytes per channel (std of (a + b − 255) is 255/√6): close
        // enough to Gaussian for a sensor and far cheaper than three normal draws per pixel.
        let noise_scale = self.style.noise_std * 6f32.sqrt() / 255.0;
        let rng = &mut self.rng;
        for (p, (px, vig)) in frame
            .data
            .chunks_exact_mut(3)
            .zip(self.linear.chunks_exact(3).zip(&self.vignette))
        {
            let bits = rng.next_u64();
            let g = gain * vig;
            for ch in 0..3 {
                let a = ((bits >> (16 * ch)) & 0xff) as f32;
                let b = ((bits >> (16 * ch + 8)) & 0xff) as f32;
                let v = px[ch] * g + (a + b - 255.0) * noise_scale;
                // `+ 0.5` then truncation rounds the non-negative value without a libm call.
                p[ch] = (v.clamp(0.0, 255.0) + 0.5) as u8;
            }
        }
    }
}

fn bilinear(tex: &Texture, x: f64, y: f64) -> [f32; 3] {
    // The caller keeps x and y non-negative, so truncation is the floor (and needs no libm call).
    let (x0, y0) = (x as usize, y as usize);
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let i00 = y0 * tex.width + x0;
    let (a, b, c, d) = (
        tex.data[i00],
        tex.data[i00 + 1],
        tex.data[i00 + tex.width],
        tex.data[i00 + tex.width + 1],
    );
    let mut out = [0.0; 3];
    for ch in 0..3 {
        let top = a[ch] + (b[ch] - a[ch]) * fx;
        let bottom = c[ch] + (d[ch] - c[ch]) * fx;
        out[ch] = top + (bottom - top) * fy;
    }
    out
}

/// Texels per metre and texture size, in texels, for a board and frame of `extent` metres.
fn texture_size(extent: Vector2<f64>) -> Result<(f64, usize, usize)> {
    // A board too large for the full density gets coarser texels rather than a refusal: it is a
    // valid board, and a camera that sees all of it is far enough away for them to be small
    // next to its pixels. Aiming at half the cap leaves room for rounding and padding.
    let density = TEXELS_PER_METRE.min((MAX_TEXELS / 2.0 / (extent.x * extent.y)).sqrt());
    let (width, height) = (
        (extent.x * density).ceil() + 2.0,
        (extent.y * density).ceil() + 2.0,
    );
    // Left: boards so long and thin that even two texels across exceed the cap, or so large
    // that the density is no longer a usable number.
    if !(density.is_normal() && width * height <= MAX_TEXELS) {
        return Err(CameraError::Scene(format!(
            "board with frame of {} x {} m needs a texture over {MAX_TEXELS} texels",
            extent.x, extent.y
        ))
        .into());
    }
    Ok((density, width as usize, height as usize))
}

fn build_texture(scene: &Scene, style: &RenderStyle) -> Result<Texture> {
    let m = style.frame_margin.max(0.0);
    let (bw, bh) = (scene.board_size.x, scene.board_size.y);
    let (density, width, height) = texture_size(Vector2::new(bw + 2.0 * m, bh + 2.0 * m))?;
    let mut tex = Texture {
        width,
        height,
        density,
        origin: Vector2::new(-m, -m),
        data: vec![style.frame.map(f32::from); width * height],
    };
    let field = |x: f64, y: f64| (0.0..=bw).contains(&x) && (0.0..=bh).contains(&y);
    paint(&mut tex, [0.0, 0.0, bw, bh], style.board, field);
    for hole in &scene.holes {
        let (c, r) = (hole.center, hole.radius);
        paint(
            &mut tex,
            [c.x - r, c.y - r, c.x + r, c.y + r],
            style.hole,
            |x, y| (x - c.x).powi(2) + (y - c.y).powi(2) <= r * r,
        );
    }
    for wall in &scene.walls {
        let d = wall.b - wall.a;
        let len = d.norm();
        let dir = if len > 0.0 {
            d / len
        } else {
            Vector2::new(1.0, 0.0)
        };
        let half = wall.thickness / 2.0;
        let (lo, hi) = (
            wall.a.coords.inf(&wall.b.coords),
            wall.a.coords.sup(&wall.b.coords),
        );
        let a = wall.a;
        paint(
            &mut tex,
            [lo.x - half, lo.y - half, hi.x + half, hi.y + half],
            style.wall,
            |x, y| {
                let p = Vector2::new(x - a.x, y - a.y);
                let along = p.dot(&dir);
                let across = p.x * dir.y - p.y * dir.x;
                along >= -half && along <= len + half && across.abs() <= half
            },
        );
    }
    let r = scene.marker_radius;
    for c in scene.markers {
        paint(
            &mut tex,
            [c.x - r, c.y - r, c.x + r, c.y + r],
            style.marker,
            |x, y| (x - c.x).powi(2) + (y - c.y).powi(2) <= r * r,
        );
    }
    Ok(tex)
}

/// Blends `colour` into every texel of the box `[x0, y0, x1, y1]` (board metres) by the fraction
/// of 3×3 sub-samples for which `inside` holds.
fn paint(tex: &mut Texture, bbox: [f64; 4], colour: Rgb, inside: impl Fn(f64, f64) -> bool) {
    let density = tex.density;
    let to_texel = |v: f64, o: f64| (v - o) * density;
    let i0 = to_texel(bbox[0], tex.origin.x).floor().max(0.0) as usize;
    let j0 = to_texel(bbox[1], tex.origin.y).floor().max(0.0) as usize;
    let i1 = (to_texel(bbox[2], tex.origin.x).ceil().max(0.0) as usize)
        .saturating_add(1)
        .min(tex.width);
    let j1 = (to_texel(bbox[3], tex.origin.y).ceil().max(0.0) as usize)
        .saturating_add(1)
        .min(tex.height);
    let colour = colour.map(f32::from);
    const N: usize = 3;
    for j in j0..j1 {
        for i in i0..i1 {
            let mut n = 0;
            for sj in 0..N {
                for si in 0..N {
                    // Texel (i, j) covers [i, i+1) texel units; its centre is at i + 0.5.
                    let x = tex.origin.x + (i as f64 + (si as f64 + 0.5) / N as f64) / density;
                    let y = tex.origin.y + (j as f64 + (sj as f64 + 0.5) / N as f64) / density;
                    if inside(x, y) {
                        n += 1;
                    }
                }
            }
            if n > 0 {
                let a = n as f32 / (N * N) as f32;
                let t = &mut tex.data[j * tex.width + i];
                for ch in 0..3 {
                    t[ch] = t[ch] * (1.0 - a) + colour[ch] * a;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(width: u32, height: u32) -> CameraModel {
        CameraModel::overhead(
            Vector2::new(0.276, 0.231),
            width,
            height,
            DEFAULT_CAMERA_HEIGHT,
        )
    }

    fn scene_error(width: u32, height: u32) -> String {
        match Renderer::new(camera(width, height), RenderStyle::default(), 1) {
            Err(crate::Error::Camera(CameraError::Scene(what))) => what,
            Err(other) => panic!("{width}x{height}: not a scene error: {other}"),
            Ok(_) => panic!("{width}x{height}: a renderer was made"),
        }
    }

    #[test]
    fn a_simulated_camera_larger_than_the_cap_is_refused() {
        for (w, h) in [(4097, 2), (2, 4097)] {
            let e = scene_error(w, h);
            assert!(e.contains(&format!("{w}x{h}")) && e.contains("4096"), "{e}");
        }
        let e = scene_error(0, 360);
        assert!(e.contains("0x360"), "{e}");
        // `rig --simulated --width 16384 --height 16384`: refused before ~8 GB are allocated.
        let e = scene_error(16384, 16384);
        assert!(e.contains("16384x16384"), "{e}");
        // The largest side is allowed (a thin image: the test must not allocate much).
        let r = Renderer::new(camera(4096, 2), RenderStyle::default(), 1).unwrap();
        assert_eq!(r.camera().width, 4096);
    }
}
