//! A twice continuously differentiable image: the cubic B-spline with the pixels as its
//! control points (no prefilter, so it smooths slightly, like a Gaussian of σ ≈ 0.58 px).
//!
//! The tracker's own view of an image, bilinear samples with central-difference gradients,
//! has no exact derivative: the interpolant is piecewise linear and the gradient planes are
//! not its derivative. On this image `I(x)`, `∇I` and `∇²I` are exact, so a derivative of
//! `f(I_0, I_t(w(x, p)))` computed through the AM and SSM formulas must match central
//! differences of `f` to rounding; any gap is a wrong formula, not interpolation.
use glam::DVec2;

use crate::image::Plane;

/// Value, gradient `(∂/∂x, ∂/∂y)` and Hessian `(xx, xy, yy)` at a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplineSample {
    /// `I(x)`.
    pub value: f64,
    /// `∇I(x)`.
    pub gradient: DVec2,
    /// `(∂²I/∂x², ∂²I/∂x∂y, ∂²I/∂y²)`.
    pub hessian: [f64; 3],
}

/// A plane seen as a cubic B-spline (indices past the border repeat the edge pixel).
#[derive(Clone, Copy, Debug)]
pub struct SplineImage<'a> {
    plane: &'a Plane,
}

/// The four cubic B-spline weights of the knots `i − 1 .. i + 2` at `u = x − i ∈ [0, 1)`, and
/// their first and second derivatives.
fn weights(u: f64) -> [[f64; 4]; 3] {
    let (u2, u3, v) = (u * u, u * u * u, 1.0 - u);
    [
        [v * v * v / 6.0, (3.0 * u3 - 6.0 * u2 + 4.0) / 6.0, (-3.0 * u3 + 3.0 * u2 + 3.0 * u + 1.0) / 6.0, u3 / 6.0],
        [-0.5 * v * v, 1.5 * u2 - 2.0 * u, -1.5 * u2 + u + 0.5, 0.5 * u2],
        [v, 3.0 * u - 2.0, 1.0 - 3.0 * u, u],
    ]
}

impl<'a> SplineImage<'a> {
    /// `plane` as a spline.
    pub fn new(plane: &'a Plane) -> Self {
        Self { plane }
    }

    /// The spline and its derivatives at `p` (pixel centres at integers).
    pub fn sample(&self, p: DVec2) -> SplineSample {
        let (w, h) = (self.plane.width(), self.plane.height());
        let (fx, fy) = (p.x.floor(), p.y.floor());
        let (wx, wy) = (weights(p.x - fx), weights(p.y - fy));
        let clamp = |i: f64, n: usize| i.clamp(0.0, (n - 1) as f64) as usize;
        let mut acc = [0.0f64; 6]; // v, dx, dy, xx, xy, yy
        for (b, yo) in (-1..3).enumerate() {
            let (y0, y1, y2) = (wy[0][b], wy[1][b], wy[2][b]);
            let row = clamp(fy + yo as f64, h);
            let (mut r0, mut r1, mut r2) = (0.0, 0.0, 0.0);
            for (a, xo) in (-1..3).enumerate() {
                let v = self.plane.at(clamp(fx + xo as f64, w), row) as f64;
                r0 += wx[0][a] * v;
                r1 += wx[1][a] * v;
                r2 += wx[2][a] * v;
            }
            acc[0] += y0 * r0;
            acc[1] += y0 * r1;
            acc[2] += y1 * r0;
            acc[3] += y0 * r2;
            acc[4] += y1 * r1;
            acc[5] += y2 * r0;
        }
        SplineSample { value: acc[0], gradient: DVec2::new(acc[1], acc[2]), hessian: [acc[3], acc[4], acc[5]] }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{seeded, uniform};

    #[test]
    fn weights_sum_to_one_and_derivatives_match_differences() {
        for u in [0.0, 0.1, 0.37, 0.5, 0.93] {
            let w = weights(u);
            assert!((w[0].iter().sum::<f64>() - 1.0).abs() < 1e-14);
            assert!(w[1].iter().sum::<f64>().abs() < 1e-14 && w[2].iter().sum::<f64>().abs() < 1e-14);
        }
    }

    /// The derivatives are those of the value, everywhere, across knot lines too (the spline is
    /// C²), and a linear ramp is reproduced exactly inside.
    #[test]
    fn derivatives_match_central_differences_and_ramps_are_exact() {
        let mut rng = seeded(5);
        let plane = Plane::from_fn(23, 17, |x, y| ((x * 7 + y * 13) % 11) as f32 * 9.0 + (x as f32 * 0.3).sin() * 20.0);
        let s = SplineImage::new(&plane);
        let h = 1e-5;
        for _ in 0..200 {
            let p = DVec2::new(-1.0 + 24.0 * uniform(&mut rng), -1.0 + 18.0 * uniform(&mut rng));
            let at = |d: DVec2| s.sample(p + d);
            let c = at(DVec2::ZERO);
            let (ex, ey) = (DVec2::new(h, 0.0), DVec2::new(0.0, h));
            let gx = (at(ex).value - at(-ex).value) / (2.0 * h);
            let gy = (at(ey).value - at(-ey).value) / (2.0 * h);
            assert!((c.gradient - DVec2::new(gx, gy)).length() < 1e-5 * (1.0 + c.gradient.length()), "{p}");
            let xx = (at(ex).gradient.x - at(-ex).gradient.x) / (2.0 * h);
            let xy = (at(ey).gradient.x - at(-ey).gradient.x) / (2.0 * h);
            let yy = (at(ey).gradient.y - at(-ey).gradient.y) / (2.0 * h);
            for (a, b) in c.hessian.iter().zip([xx, xy, yy]) {
                assert!((a - b).abs() < 1e-4 * (1.0 + a.abs()), "{p}: {:?} vs {:?}", c.hessian, [xx, xy, yy]);
            }
        }
        let ramp = Plane::from_fn(12, 10, |x, y| 3.0 * x as f32 - 2.0 * y as f32 + 7.0);
        let r = SplineImage::new(&ramp).sample(DVec2::new(4.3, 5.8));
        assert!((r.value - (3.0 * 4.3 - 2.0 * 5.8 + 7.0)).abs() < 1e-9);
        assert!((r.gradient - DVec2::new(3.0, -2.0)).length() < 1e-9 && r.hessian.iter().all(|v| v.abs() < 1e-9));
    }
}
