//! Plane-to-image homographies: the direct linear transform (DLT) from point correspondences, and
//! the lift of a board homography to a parallel plane above the board.
//!
//! The tracker calibrates the board in every frame from its four corner markers; the marble's
//! centre, however, rides one marble radius above the board surface, and a camera looking at it
//! from the side of the optical axis sees it displaced outward (parallax, about 1.5 mm at the board
//! corners for a 6 mm marble and a camera 0.6 m up). [`Homography::lifted`] removes that
//! displacement when the camera intrinsics are known.

use crate::error::{CameraError, Error, Result};
use nalgebra::{Matrix3, Point2, SMatrix, Vector3};

/// A projective map of the plane: `p' ~ H p` in homogeneous coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Homography {
    /// The 3×3 matrix, scaled so that its Frobenius norm is 1 and `h[(2, 2)] >= 0`.
    pub matrix: Matrix3<f64>,
}

impl Homography {
    /// Wraps a matrix; fails when it is singular or not finite.
    pub fn from_matrix(matrix: Matrix3<f64>) -> Result<Self> {
        let norm = matrix.norm();
        if !norm.is_finite() || norm == 0.0 {
            return Err(degenerate("matrix is zero or not finite"));
        }
        let mut m = matrix / norm;
        if m[(2, 2)] < 0.0 {
            m = -m;
        }
        if m.determinant().abs() < 1e-14 {
            return Err(degenerate("matrix is singular"));
        }
        Ok(Homography { matrix: m })
    }

    /// The homography taking each `from[i]` to `to[i]`, by the normalised DLT (Hartley): both point
    /// sets are centred and scaled to mean distance √2, the 2n×9 system is solved by SVD for its
    /// least singular vector, and the result is denormalised. Needs at least four points, no three
    /// of them on a line.
    pub fn from_correspondences(from: &[Point2<f64>], to: &[Point2<f64>]) -> Result<Self> {
        if from.len() != to.len() {
            return Err(degenerate("the two point lists differ in length"));
        }
        if from.len() < 4 {
            return Err(degenerate("fewer than four point pairs"));
        }
        if from
            .iter()
            .chain(to)
            .any(|p| !p.x.is_finite() || !p.y.is_finite())
        {
            return Err(degenerate("a point is not finite"));
        }
        let tf = normalising_transform(from)?;
        let tt = normalising_transform(to)?;
        // AᵀA accumulated directly keeps the solve a fixed 9×9 whatever the number of points.
        let mut ata = SMatrix::<f64, 9, 9>::zeros();
        for (p, q) in from.iter().zip(to) {
            let p = tf * Vector3::new(p.x, p.y, 1.0);
            let q = tt * Vector3::new(q.x, q.y, 1.0);
            let (x, y) = (p.x / p.z, p.y / p.z);
            let (u, v) = (q.x / q.z, q.y / q.z);
            let r1 = SMatrix::<f64, 1, 9>::from_row_slice(&[
                -x,
                -y,
                -1.0,
                0.0,
                0.0,
                0.0,
                u * x,
                u * y,
                u,
            ]);
            let r2 = SMatrix::<f64, 1, 9>::from_row_slice(&[
                0.0,
                0.0,
                0.0,
                -x,
                -y,
                -1.0,
                v * x,
                v * y,
                v,
            ]);
            ata += r1.transpose() * r1 + r2.transpose() * r2;
        }
        let eigen = ata.symmetric_eigen();
        let (mut best, mut best_value) = (0, f64::INFINITY);
        for (i, value) in eigen.eigenvalues.iter().enumerate() {
            if *value < best_value {
                best = i;
                best_value = *value;
            }
        }
        let h = eigen.eigenvectors.column(best);
        let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
        let tt_inv = tt
            .try_inverse()
            .ok_or_else(|| degenerate("target points are degenerate"))?;
        let result = Homography::from_matrix(tt_inv * hn * tf)?;
        // Three collinear points leave a rank-deficient system whose least vector is not unique;
        // a second tiny eigenvalue tells.
        let mut values: Vec<f64> = eigen.eigenvalues.iter().copied().collect();
        values.sort_by(f64::total_cmp);
        if values[1] < 1e-12 * values[8].max(1e-300) {
            return Err(degenerate(
                "points are degenerate (three on a line, or repeated)",
            ));
        }
        Ok(result)
    }

    /// Maps a point; `None` when it maps to infinity (on the horizon line of the plane).
    pub fn apply(&self, p: Point2<f64>) -> Option<Point2<f64>> {
        let q = self.matrix * Vector3::new(p.x, p.y, 1.0);
        if q.z.abs() < 1e-15 {
            return None;
        }
        Some(Point2::new(q.x / q.z, q.y / q.z))
    }

    /// The homogeneous weight `p` maps to (the third coordinate before the division). Its sign
    /// tells the two sides of the horizon line apart: image points on the far side of a plane's
    /// horizon map to points of the plane behind the camera, with the opposite sign to the
    /// plane's visible points.
    pub fn weight(&self, p: Point2<f64>) -> f64 {
        (self.matrix * Vector3::new(p.x, p.y, 1.0)).z
    }

    /// The inverse map.
    pub fn inverse(&self) -> Result<Homography> {
        let inv = self
            .matrix
            .try_inverse()
            .ok_or_else(|| degenerate("homography is not invertible"))?;
        Homography::from_matrix(inv)
    }

    /// The 2×2 Jacobian of the map at `p` (image pixels per board metre when this maps board to
    /// image); its determinant's square root is the local scale.
    pub fn local_scale(&self, p: Point2<f64>) -> f64 {
        let m = &self.matrix;
        let w = m[(2, 0)] * p.x + m[(2, 1)] * p.y + m[(2, 2)];
        let u = m[(0, 0)] * p.x + m[(0, 1)] * p.y + m[(0, 2)];
        let v = m[(1, 0)] * p.x + m[(1, 1)] * p.y + m[(1, 2)];
        let w2 = w * w;
        let j00 = (m[(0, 0)] * w - u * m[(2, 0)]) / w2;
        let j01 = (m[(0, 1)] * w - u * m[(2, 1)]) / w2;
        let j10 = (m[(1, 0)] * w - v * m[(2, 0)]) / w2;
        let j11 = (m[(1, 1)] * w - v * m[(2, 1)]) / w2;
        (j00 * j11 - j01 * j10).abs().sqrt()
    }

    /// Given this homography from a board plane to the image of a pinhole camera with intrinsic
    /// matrix `k`, the homography of the parallel plane `height` metres above it (towards the
    /// camera), in the same board coordinates.
    ///
    /// `K⁻¹H = λ[r₁ r₂ t]` holds the plane's axes and origin in camera coordinates; the lifted
    /// plane has origin `t + height·r₃` with `r₃ = r₁ × r₂` the plane's normal.
    pub fn lifted(&self, k: &Matrix3<f64>, height: f64) -> Result<Homography> {
        let k_inv = k
            .try_inverse()
            .ok_or_else(|| degenerate("camera matrix is not invertible"))?;
        let m = k_inv * self.matrix;
        let scale = 0.5 * (m.column(0).norm() + m.column(1).norm());
        if scale == 0.0 || !scale.is_finite() {
            return Err(degenerate("homography has no plane axes"));
        }
        let mut m = m / scale;
        // The plane must lie in front of the camera (positive depth at its origin).
        if m[(2, 2)] < 0.0 {
            m = -m;
        }
        let r1: Vector3<f64> = m.column(0).into();
        let r2: Vector3<f64> = m.column(1).into();
        let t: Vector3<f64> = m.column(2).into();
        // The board's normal points up, away from the board and toward the camera: it must have a
        // negative depth component in camera coordinates.
        let mut r3 = r1.cross(&r2);
        if r3.z > 0.0 {
            r3 = -r3;
        }
        let lifted = Matrix3::from_columns(&[r1, r2, t + r3 * height]);
        Homography::from_matrix(k * lifted)
    }
}

fn degenerate(what: &str) -> Error {
    Error::Camera(CameraError::Homography(what.to_string()))
}

/// Similarity taking the points to centroid 0 and mean distance √2.
fn normalising_transform(points: &[Point2<f64>]) -> Result<Matrix3<f64>> {
    let n = points.len() as f64;
    let cx = points.iter().map(|p| p.x).sum::<f64>() / n;
    let cy = points.iter().map(|p| p.y).sum::<f64>() / n;
    let mean = points
        .iter()
        .map(|p| ((p.x - cx).powi(2) + (p.y - cy).powi(2)).sqrt())
        .sum::<f64>()
        / n;
    if mean <= 0.0 || !mean.is_finite() {
        return Err(degenerate("all points coincide"));
    }
    let s = std::f64::consts::SQRT_2 / mean;
    Ok(Matrix3::new(
        s,
        0.0,
        -s * cx,
        0.0,
        s,
        -s * cy,
        0.0,
        0.0,
        1.0,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn four_points_round_trip_exactly() {
        let truth = Homography::from_matrix(Matrix3::new(
            800.0, 12.0, 320.0, -5.0, -790.0, 180.0, 0.02, 0.03, 1.0,
        ))
        .unwrap();
        let board = [
            Point2::new(0.0, 0.0),
            Point2::new(0.276, 0.0),
            Point2::new(0.276, 0.231),
            Point2::new(0.0, 0.231),
        ];
        let image: Vec<_> = board.iter().map(|p| truth.apply(*p).unwrap()).collect();
        let h = Homography::from_correspondences(&board, &image).unwrap();
        for p in [Point2::new(0.1, 0.2), Point2::new(0.25, 0.01)] {
            let e = (h.apply(p).unwrap() - truth.apply(p).unwrap()).norm();
            assert!(e < 1e-8, "error {e} px");
        }
    }

    #[test]
    fn collinear_points_are_rejected() {
        let a = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(2.0, 2.0),
            Point2::new(3.0, 3.0),
        ];
        assert!(Homography::from_correspondences(&a, &a).is_err());
        assert!(Homography::from_correspondences(&a[..3], &a[..3]).is_err());
    }
}
