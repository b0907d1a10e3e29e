//! Warping point sets: `x' = h⁻¹(G · h(x))` (thesis Ch. 6, Eq. 6.1-6.2).
//!
//! Points are struct-of-arrays: `xs[k], ys[k]`. The 3×3 matrix `g` is row-major,
//! `[g00, g01, g02, g10, g11, g12, g20, g21, g22]`.
use crate::simd::{dispatch, Simd};

/// Projective warp of a point set, scalar reference:
/// `out_x[k] = (g00 x + g01 y + g02) / (g20 x + g21 y + g22)`, likewise `out_y`.
///
/// # Panics
/// If the four slices do not have the same length.
pub fn warp_projective_scalar(out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9]) {
    let n = check_lengths(out_x, out_y, xs, ys);
    for k in 0..n {
        let (x, y) = (xs[k], ys[k]);
        let inv = 1.0 / (g[6] * x + g[7] * y + g[8]);
        out_x[k] = (g[0] * x + g[1] * y + g[2]) * inv;
        out_y[k] = (g[3] * x + g[4] * y + g[5]) * inv;
    }
}

dispatch! {
    /// Projective warp of a point set (SIMD); same contract as [`warp_projective_scalar`].
    pub fn warp_projective / warp_projective_on(out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9])
        = warp_projective_body, warp_projective_scalar;
}

#[inline(always)]
fn warp_projective_body<S: Simd>(s: S, out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9]) {
    let n = check_lengths(out_x, out_y, xs, ys);
    let body = n - n % S::LANES;
    let gv = g.map(|v| s.splat(v));
    for k in (0..body).step_by(S::LANES) {
        let (x, y) = (s.load(&xs[k..]), s.load(&ys[k..]));
        // One reciprocal per point (the results differ from the reference's by an ulp or two).
        let inv = s.recip(gv[6] * x + gv[7] * y + gv[8]);
        s.store(&mut out_x[k..], (gv[0] * x + gv[1] * y + gv[2]) * inv);
        s.store(&mut out_y[k..], (gv[3] * x + gv[4] * y + gv[5]) * inv);
    }
    warp_projective_scalar(&mut out_x[body..], &mut out_y[body..], &xs[body..], &ys[body..], g);
}

/// Affine warp of a point set, scalar reference (the bottom row of `g` is ignored):
/// `out_x[k] = g00 x + g01 y + g02`, `out_y[k] = g10 x + g11 y + g12`.
///
/// # Panics
/// If the four slices do not have the same length.
pub fn warp_affine_scalar(out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9]) {
    let n = check_lengths(out_x, out_y, xs, ys);
    for k in 0..n {
        let (x, y) = (xs[k], ys[k]);
        out_x[k] = g[0] * x + g[1] * y + g[2];
        out_y[k] = g[3] * x + g[4] * y + g[5];
    }
}

dispatch! {
    /// Affine warp of a point set (SIMD); same contract as [`warp_affine_scalar`].
    pub fn warp_affine / warp_affine_on(out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9])
        = warp_affine_body, warp_affine_scalar;
}

#[inline(always)]
fn warp_affine_body<S: Simd>(s: S, out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9]) {
    let n = check_lengths(out_x, out_y, xs, ys);
    let body = n - n % S::LANES;
    let gv = g.map(|v| s.splat(v));
    for k in (0..body).step_by(S::LANES) {
        let (x, y) = (s.load(&xs[k..]), s.load(&ys[k..]));
        s.store(&mut out_x[k..], s.mul_add(gv[0], x, s.mul_add(gv[1], y, gv[2])));
        s.store(&mut out_y[k..], s.mul_add(gv[3], x, s.mul_add(gv[4], y, gv[5])));
    }
    warp_affine_scalar(&mut out_x[body..], &mut out_y[body..], &xs[body..], &ys[body..], g);
}

fn check_lengths(out_x: &[f32], out_y: &[f32], xs: &[f32], ys: &[f32]) -> usize {
    let n = xs.len();
    assert!(ys.len() == n && out_x.len() == n && out_y.len() == n, "warp: slice lengths differ");
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    fn random_homography(rng: &mut Rng) -> [f32; 9] {
        [
            uniform(rng, 0.5, 2.0),
            uniform(rng, -0.3, 0.3),
            uniform(rng, -200.0, 200.0),
            uniform(rng, -0.3, 0.3),
            uniform(rng, 0.5, 2.0),
            uniform(rng, -200.0, 200.0),
            uniform(rng, -1e-3, 1e-3),
            uniform(rng, -1e-3, 1e-3),
            1.0,
        ]
    }

    type WarpFn = fn(&mut [f32], &mut [f32], &[f32], &[f32], &[f32; 9]);
    type WarpOn = fn(Isa, &mut [f32], &mut [f32], &[f32], &[f32], &[f32; 9]);

    fn check_against_reference(simd_on: WarpOn, scalar: WarpFn, seed: u64, what: &str) {
        let mut rng = rng(seed);
        for (isa, &n) in paths_and_lengths() {
            let simd = |a: &mut [f32], b: &mut [f32], x: &[f32], y: &[f32], g: &[f32; 9]| simd_on(isa, a, b, x, y, g);
            let what = &format!("{what} ({isa})");
            let g = random_homography(&mut rng);
            let xs = uniform_vec(&mut rng, n, -300.0, 300.0);
            let ys = uniform_vec(&mut rng, n, -300.0, 300.0);
            let (mut ax, mut ay, mut bx, mut by) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            simd(&mut ax, &mut ay, &xs, &ys, &g);
            scalar(&mut bx, &mut by, &xs, &ys, &g);
            // The error bound of a sum of products is relative to its terms (the result can cancel),
            // over the denominator.
            for k in 0..n {
                let (x, y) = (xs[k].abs(), ys[k].abs());
                let den = (g[6] * xs[k] + g[7] * ys[k] + g[8]).abs();
                let sx = (g[0].abs() * x + g[1].abs() * y + g[2].abs()) / den;
                let sy = (g[3].abs() * x + g[4].abs() * y + g[5].abs()) / den;
                assert!((ax[k] - bx[k]).abs() <= 1e-5 * sx.max(1.0), "{what} x[{k}]: {} vs {}", ax[k], bx[k]);
                assert!((ay[k] - by[k]).abs() <= 1e-5 * sy.max(1.0), "{what} y[{k}]: {} vs {}", ay[k], by[k]);
            }
        }
    }

    #[test]
    fn projective_matches_scalar_reference() {
        check_against_reference(warp_projective_on, warp_projective_scalar, 1, "warp_projective");
    }

    #[test]
    fn affine_matches_scalar_reference() {
        check_against_reference(warp_affine_on, warp_affine_scalar, 2, "warp_affine");
    }

    #[test]
    fn projective_reference_is_the_homogeneous_map() {
        // A pure translation by (3, -2) scaled homogeneously by 2 must still translate.
        let g = [2.0, 0.0, 6.0, 0.0, 2.0, -4.0, 0.0, 0.0, 2.0];
        let (mut ox, mut oy) = ([0.0; 3], [0.0; 3]);
        warp_projective_scalar(&mut ox, &mut oy, &[0.0, 1.0, -5.0], &[0.0, 2.0, 7.0], &g);
        assert_eq!(ox, [3.0, 4.0, -2.0]);
        assert_eq!(oy, [-2.0, 0.0, 5.0]);
    }
}
