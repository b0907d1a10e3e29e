//! The tracked region: a quadrilateral with corners in the MTF order UL, UR, LR, LL
//! (clockwise in image coordinates, thesis Fig. 6.1 / §8.2 ground-truth format).
use std::fmt;

use glam::{DMat3, DVec2};

use super::linalg::project;
use crate::error::{Error, Result};

/// Four corners in the order upper-left, upper-right, lower-right, lower-left.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quad(pub [DVec2; 4]);

impl Quad {
    /// The normalised unit square `c_norm = [[−.5,.5,.5,−.5],[−.5,−.5,.5,.5]]` (thesis §6.5.1).
    pub const UNIT_SQUARE: Quad =
        Quad([DVec2::new(-0.5, -0.5), DVec2::new(0.5, -0.5), DVec2::new(0.5, 0.5), DVec2::new(-0.5, 0.5)]);

    /// From `[ulx, uly, urx, ury, lrx, lry, llx, lly]`.
    pub fn from_flat(v: [f64; 8]) -> Self {
        Quad(std::array::from_fn(|i| DVec2::new(v[2 * i], v[2 * i + 1])))
    }

    /// As `[ulx, uly, urx, ury, lrx, lry, llx, lly]`.
    pub fn to_flat(&self) -> [f64; 8] {
        std::array::from_fn(|i| if i % 2 == 0 { self.0[i / 2].x } else { self.0[i / 2].y })
    }

    /// The axis-aligned rectangle with top-left corner `(x, y)` and size `w × h`.
    pub fn from_rect(x: f64, y: f64, w: f64, h: f64) -> Self {
        Quad([DVec2::new(x, y), DVec2::new(x + w, y), DVec2::new(x + w, y + h), DVec2::new(x, y + h)])
    }

    /// The corners of a whole `width` × `height` image, pixel centres at integers: from
    /// `(0, 0)` to `(width − 1, height − 1)`.
    pub fn frame(width: usize, height: usize) -> Self {
        Self::from_rect(0.0, 0.0, width.saturating_sub(1) as f64, height.saturating_sub(1) as f64)
    }

    /// The corners mapped by the homography `m` (with the projective division).
    pub fn warped(&self, m: &DMat3) -> Self {
        Quad(self.0.map(|c| project(m, c)))
    }

    /// The mean of the corners.
    pub fn centroid(&self) -> DVec2 {
        self.0.iter().sum::<DVec2>() / 4.0
    }

    /// Mean distance of the corners from the centroid.
    pub fn mean_radius(&self) -> f64 {
        let c = self.centroid();
        self.0.iter().map(|p| p.distance(c)).sum::<f64>() / 4.0
    }

    /// Whether all corners are finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|p| p.is_finite())
    }

    /// Checks that the quad can be tracked: finite corners forming a strictly convex,
    /// non-self-intersecting quadrilateral (either orientation) of non-negligible area.
    /// Collinear corners, repeated corners, bow-ties and concave quads are rejected: none of
    /// them is the image of a square under a homography that keeps the square in front of
    /// the camera.
    pub fn validate(&self) -> Result<()> {
        match self.degeneracy() {
            None => Ok(()),
            Some(reason) => Err(Error::DegenerateQuad { quad: self.to_string(), reason: reason.into() }),
        }
    }

    /// Why the quad cannot be tracked, or `None` when it can ([`validate`](Self::validate)
    /// without building an error: it does not allocate, so hot loops can use it).
    pub fn degeneracy(&self) -> Option<&'static str> {
        if !self.is_finite() {
            return Some("corners must be finite numbers");
        }
        let r = self.mean_radius();
        if r < 1e-3 {
            return Some("the corners coincide");
        }
        // z_i = cross(e_i, e_{i+1}) for consecutive edges; all must share one sign.
        let z: [f64; 4] = std::array::from_fn(|i| {
            let (a, b, c) = (self.0[i], self.0[(i + 1) % 4], self.0[(i + 2) % 4]);
            (b - a).perp_dot(c - b)
        });
        let tol = 1e-6 * r * r;
        if z.iter().any(|v| v.abs() <= tol) {
            return Some("three corners are collinear (or two coincide)");
        }
        if !(z.iter().all(|&v| v > 0.0) || z.iter().all(|&v| v < 0.0)) {
            return Some("the quad is self-intersecting or concave");
        }
        let (d1, d2) = (self.0[2] - self.0[0], self.0[3] - self.0[1]);
        if d1.perp_dot(d2).abs() <= tol {
            return Some("the diagonals are parallel");
        }
        None
    }

    /// Whether every corner lies in `[0, width-1] × [0, height-1]`.
    pub fn is_inside(&self, width: usize, height: usize) -> bool {
        self.0.iter().all(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= (width - 1) as f64 && p.y <= (height - 1) as f64)
    }

    /// The alignment error `E_AL` (thesis Eq. 8.1): mean Euclidean distance between
    /// corresponding corners.
    pub fn alignment_error(&self, other: &Quad) -> f64 {
        self.0.iter().zip(&other.0).map(|(a, b)| a.distance(*b)).sum::<f64>() / 4.0
    }

    /// `sqrt(Σ ‖a_i − b_i‖²)`: the L2 norm of the change of all 8 coordinates (the thesis's
    /// stopping criterion, §8.3).
    pub fn l2_change(&self, other: &Quad) -> f64 {
        self.0.iter().zip(&other.0).map(|(a, b)| a.distance_squared(*b)).sum::<f64>().sqrt()
    }
}

impl fmt::Display for Quad {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.0;
        write!(
            f,
            "[({}, {}), ({}, {}), ({}, {}), ({}, {})]",
            p[0].x, p[0].y, p[1].x, p[1].y, p[2].x, p[2].y, p[3].x, p[3].y
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_convex_quads_of_both_orientations() {
        let q = Quad::from_rect(10.0, 20.0, 30.0, 40.0);
        q.validate().unwrap();
        let mut m = q;
        m.0.reverse();
        m.validate().unwrap();
        Quad::from_flat([0.0, 0.0, 10.0, 1.0, 12.0, 9.0, -1.0, 11.0]).validate().unwrap();
    }

    #[test]
    fn rejects_degenerate_quads() {
        let cases = [
            ([0.0, 0.0, 5.0, 0.0, 10.0, 0.0, 0.0, 10.0], "collinear"),
            ([0.0, 0.0, 10.0, 10.0, 10.0, 0.0, 0.0, 10.0], "self-intersecting"),
            ([0.0, 0.0, 10.0, 0.0, 2.0, 2.0, 0.0, 10.0], "concave"),
            ([1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0], "coincide"),
            ([0.0, 0.0, 10.0, 0.0, 10.0, 0.0, 0.0, 10.0], "collinear"),
            ([f64::NAN, 0.0, 10.0, 0.0, 10.0, 10.0, 0.0, 10.0], "finite"),
        ];
        for (v, want) in cases {
            let e = Quad::from_flat(v).validate().unwrap_err().to_string();
            assert!(e.contains(want), "{v:?}: {e}");
        }
    }

    #[test]
    fn alignment_error_is_mean_corner_distance() {
        let a = Quad::from_rect(0.0, 0.0, 10.0, 10.0);
        let mut b = a;
        b.0[0].x += 3.0;
        b.0[1].y += 4.0;
        assert!((a.alignment_error(&b) - 7.0 / 4.0).abs() < 1e-12);
        assert!((a.l2_change(&b) - 5.0).abs() < 1e-12);
        assert!(a.is_inside(11, 11) && !a.is_inside(10, 11));
    }
}
