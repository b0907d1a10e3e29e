//! Warping point sets: `x' = h⁻¹(G · h(x))` (thesis Ch. 6, Eq. 6.1-6.2).
//!
//! Points are struct-of-arrays: `xs[k], ys[k]`. The 3×3 matrix `g` is row-major,
//! `[g00, g01, g02, g10, g11, g12, g20, g21, g22]`.
use wide::f32x8;

use crate::LANES;

/// Projective warp of a point set, scalar reference:
/// `out_x[k] = (g00 x + g01 y + g02) / (g20 x + g21 y + g22)`, likewise `out_y`.
///
/// # Panics
/// If the four slices do not have the same length.
pub fn warp_projective_scalar(out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9]) {
    let n = check_lengths(out_x, out_y, xs, ys);
    for k in 0..n {
        let (x, y) = (xs[k], ys[k]);
        let d = g[6] * x + g[7] * y + g[8];
        out_x[k] = (g[0] * x + g[1] * y + g[2]) / d;
        out_y[k] = (g[3] * x + g[4] * y + g[5]) / d;
    }
}

/// Projective warp of a point set (SIMD); same contract as [`warp_projective_scalar`].
pub fn warp_projective(out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9]) {
    if crate::FORCE_SCALAR {
        return warp_projective_scalar(out_x, out_y, xs, ys, g);
    }
    let n = check_lengths(out_x, out_y, xs, ys);
    let body = n - n % LANES;
    let gv = g.map(f32x8::splat);
    for k in (0..body).step_by(LANES) {
        let x = f32x8::from(&xs[k..k + LANES]);
        let y = f32x8::from(&ys[k..k + LANES]);
        // One division per point instead of two (the results differ from the reference's
        // two quotients by at most an ulp or two).
        let inv = f32x8::ONE / (gv[6] * x + gv[7] * y + gv[8]);
        let wx = (gv[0] * x + gv[1] * y + gv[2]) * inv;
        let wy = (gv[3] * x + gv[4] * y + gv[5]) * inv;
        out_x[k..k + LANES].copy_from_slice(wx.as_array());
        out_y[k..k + LANES].copy_from_slice(wy.as_array());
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

/// Affine warp of a point set (SIMD); same contract as [`warp_affine_scalar`].
pub fn warp_affine(out_x: &mut [f32], out_y: &mut [f32], xs: &[f32], ys: &[f32], g: &[f32; 9]) {
    if crate::FORCE_SCALAR {
        return warp_affine_scalar(out_x, out_y, xs, ys, g);
    }
    let n = check_lengths(out_x, out_y, xs, ys);
    let body = n - n % LANES;
    let gv = g.map(f32x8::splat);
    for k in (0..body).step_by(LANES) {
        let x = f32x8::from(&xs[k..k + LANES]);
        let y = f32x8::from(&ys[k..k + LANES]);
        let wx = gv[0] * x + gv[1] * y + gv[2];
        let wy = gv[3] * x + gv[4] * y + gv[5];
        out_x[k..k + LANES].copy_from_slice(wx.as_array());
        out_y[k..k + LANES].copy_from_slice(wy.as_array());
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

    fn check_against_reference(simd: WarpFn, scalar: WarpFn, seed: u64, what: &str) {
        let mut rng = rng(seed);
        for &n in TEST_LENGTHS {
            let g = random_homography(&mut rng);
            let xs = uniform_vec(&mut rng, n, -300.0, 300.0);
            let ys = uniform_vec(&mut rng, n, -300.0, 300.0);
            let (mut ax, mut ay, mut bx, mut by) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            simd(&mut ax, &mut ay, &xs, &ys, &g);
            scalar(&mut bx, &mut by, &xs, &ys, &g);
            assert_close_slices(&ax, &bx, 1e-5, &format!("{what} x"));
            assert_close_slices(&ay, &by, 1e-5, &format!("{what} y"));
        }
    }

    #[test]
    fn projective_matches_scalar_reference() {
        check_against_reference(warp_projective, warp_projective_scalar, 1, "warp_projective");
    }

    #[test]
    fn affine_matches_scalar_reference() {
        check_against_reference(warp_affine, warp_affine_scalar, 2, "warp_affine");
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
