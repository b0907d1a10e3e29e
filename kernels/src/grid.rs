//! Finite differences on the sampling grid (NGF, thesis §5.2.7): for a row-major
//! `res_x × res_y` patch, `G_x v` and `G_y v` (central differences `/2` inside, one-sided
//! differences still `/2` on the border rows and columns), the adjoint `G_xᵀ a + G_yᵀ b`,
//! and the per-pixel NGF weights.
use crate::simd::{dispatch, Simd};

fn check_grid(n: usize, res_x: usize, res_y: usize) {
    assert!(res_x >= 2 && res_y >= 2, "grid: at least 2x2 points");
    assert!(res_x * res_y <= n, "grid: lanes shorter than the grid");
}

/// The two difference pairs `(k⁺, k⁻)` of grid point `k`, along x then along y.
pub fn stencil(k: usize, res_x: usize, res_y: usize) -> [(usize, usize); 2] {
    let (x, y) = (k % res_x, k / res_x);
    let sx = if x == 0 {
        (k + 1, k)
    } else if x == res_x - 1 {
        (k, k - 1)
    } else {
        (k + 1, k - 1)
    };
    let sy = if y == 0 {
        (k + res_x, k)
    } else if y == res_y - 1 {
        (k, k - res_x)
    } else {
        (k + res_x, k - res_x)
    };
    [sx, sy]
}

/// `out_x = G_x v`, `out_y = G_y v` on the first `res_x·res_y` values; the rest are set to 0.
/// Scalar reference.
///
/// # Panics
/// If the lanes differ in length or are shorter than the grid.
pub fn grid_gradient_scalar(out_x: &mut [f32], out_y: &mut [f32], v: &[f32], res_x: usize, res_y: usize) {
    let n = v.len();
    assert!(out_x.len() == n && out_y.len() == n, "grid_gradient: lane lengths differ");
    check_grid(n, res_x, res_y);
    let m = res_x * res_y;
    for k in 0..m {
        let [(a, b), (c, d)] = stencil(k, res_x, res_y);
        out_x[k] = 0.5 * (v[a] - v[b]);
        out_y[k] = 0.5 * (v[c] - v[d]);
    }
    out_x[m..].fill(0.0);
    out_y[m..].fill(0.0);
}

dispatch! {
    /// Grid gradient (SIMD over the interior rows; the border values use the reference formulas).
    pub fn grid_gradient / grid_gradient_on(out_x: &mut [f32], out_y: &mut [f32], v: &[f32], res_x: usize, res_y: usize)
        = grid_gradient_body, grid_gradient_scalar;
}

#[inline(always)]
fn grid_gradient_body<S: Simd>(s: S, out_x: &mut [f32], out_y: &mut [f32], v: &[f32], res_x: usize, res_y: usize) {
    let n = v.len();
    assert!(out_x.len() == n && out_y.len() == n, "grid_gradient: lane lengths differ");
    check_grid(n, res_x, res_y);
    let (m, half, lanes) = (res_x * res_y, s.splat(0.5), S::LANES);
    for y in 0..res_y {
        let row = y * res_x;
        // x differences: interior columns 1..res_x-1 in whole vectors, the rest scalar.
        let mut x = 1;
        while x + lanes < res_x {
            let k = row + x;
            s.store(&mut out_x[k..], half * (s.load(&v[k + 1..]) - s.load(&v[k - 1..])));
            x += lanes;
        }
        for x in (x..res_x - 1).chain([0, res_x - 1]) {
            let k = row + x;
            let [(a, b), _] = stencil(k, res_x, res_y);
            out_x[k] = 0.5 * (v[a] - v[b]);
        }
        // y differences: whole rows.
        let (up, down) = match y {
            0 => (row + res_x, row),
            _ if y == res_y - 1 => (row, row - res_x),
            _ => (row + res_x, row - res_x),
        };
        let mut x = 0;
        while x + lanes <= res_x {
            s.store(&mut out_y[row + x..], half * (s.load(&v[up + x..]) - s.load(&v[down + x..])));
            x += lanes;
        }
        for x in x..res_x {
            out_y[row + x] = 0.5 * (v[up + x] - v[down + x]);
        }
    }
    out_x[m..].fill(0.0);
    out_y[m..].fill(0.0);
}

/// `out = G_xᵀ a + G_yᵀ b` (the adjoint of [`grid_gradient_scalar`]), scalar reference.
///
/// # Panics
/// If the lanes differ in length or are shorter than the grid.
pub fn grid_adjoint_scalar(out: &mut [f32], a: &[f32], b: &[f32], res_x: usize, res_y: usize) {
    let n = out.len();
    assert!(a.len() == n && b.len() == n, "grid_adjoint: lane lengths differ");
    check_grid(n, res_x, res_y);
    out.fill(0.0);
    for k in 0..res_x * res_y {
        let [(p, q), (r, s)] = stencil(k, res_x, res_y);
        out[p] += 0.5 * a[k];
        out[q] -= 0.5 * a[k];
        out[r] += 0.5 * b[k];
        out[s] -= 0.5 * b[k];
    }
}

/// Grid adjoint. The scatter is written as the reference loop; it is not on a per-pixel hot
/// path that SIMD would change (one pass, four scattered adds per point).
pub fn grid_adjoint(out: &mut [f32], a: &[f32], b: &[f32], res_x: usize, res_y: usize) {
    grid_adjoint_scalar(out, a, b, res_x, res_y)
}

#[allow(clippy::too_many_arguments)]
fn check_ngf(out_x: &[f32], out_y: &[f32], ax: &[f32], ay: &[f32], bx: &[f32], by: &[f32], mask: &[f32]) -> usize {
    let n = out_x.len();
    assert!(
        [out_y.len(), ax.len(), ay.len(), bx.len(), by.len(), mask.len()].iter().all(|&l| l == n),
        "ngf_weights: slice lengths differ"
    );
    n
}

/// NGF weights for the derivative with respect to the image whose grid gradient is `a`, paired
/// with `b`: `r = (a·b)/(n_a n_b)`, `n = √(|g|² + η²)`, and
/// `out = 2 r (b − (a·b) a / n_a²)/(n_a n_b)` per component, masked. Then
/// `∂f/∂I_a = G_xᵀ out_x + G_yᵀ out_y` for `f = Σ r²`; returns the masked similarity
/// `Σ_k mask_k r_k²`. Scalar reference.
///
/// # Panics
/// If the lanes differ in length.
#[allow(clippy::too_many_arguments)]
pub fn ngf_weights_scalar(
    out_x: &mut [f32],
    out_y: &mut [f32],
    ax: &[f32],
    ay: &[f32],
    bx: &[f32],
    by: &[f32],
    eta2: f32,
    mask: &[f32],
) -> f64 {
    let n = check_ngf(out_x, out_y, ax, ay, bx, by, mask);
    let mut f = 0.0f64;
    for k in 0..n {
        let na2 = ax[k] * ax[k] + ay[k] * ay[k] + eta2;
        let nab = (na2 * (bx[k] * bx[k] + by[k] * by[k] + eta2)).sqrt();
        let r1 = ax[k] * bx[k] + ay[k] * by[k];
        let s = mask[k] * 2.0 * (r1 / nab) / nab;
        out_x[k] = s * (bx[k] - r1 * ax[k] / na2);
        out_y[k] = s * (by[k] - r1 * ay[k] / na2);
        f += (mask[k] * (r1 / nab) * (r1 / nab)) as f64;
    }
    f
}

dispatch! {
    /// NGF weights (SIMD); same contract as [`ngf_weights_scalar`].
    pub fn ngf_weights / ngf_weights_on(
        out_x: &mut [f32],
        out_y: &mut [f32],
        ax: &[f32],
        ay: &[f32],
        bx: &[f32],
        by: &[f32],
        eta2: f32,
        mask: &[f32],
    ) -> f64 = ngf_weights_body, ngf_weights_scalar;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn ngf_weights_body<S: Simd>(
    s: S,
    out_x: &mut [f32],
    out_y: &mut [f32],
    ax: &[f32],
    ay: &[f32],
    bx: &[f32],
    by: &[f32],
    eta2: f32,
    mask: &[f32],
) -> f64 {
    let n = check_ngf(out_x, out_y, ax, ay, bx, by, mask);
    let body = n - n % S::LANES;
    let (e, two) = (s.splat(eta2), s.splat(2.0));
    let mut acc = s.splat(0.0);
    for k in (0..body).step_by(S::LANES) {
        let (a_x, a_y, b_x, b_y) = (s.load(&ax[k..]), s.load(&ay[k..]), s.load(&bx[k..]), s.load(&by[k..]));
        let na2 = a_x * a_x + a_y * a_y + e;
        let nab = s.sqrt(na2 * (b_x * b_x + b_y * b_y + e));
        let r1 = a_x * b_x + a_y * b_y;
        let (m, rk) = (s.load(&mask[k..]), r1 / nab);
        let sc = m * two * rk / nab;
        acc += m * rk * rk;
        s.store(&mut out_x[k..], sc * (b_x - r1 * a_x / na2));
        s.store(&mut out_y[k..], sc * (b_y - r1 * a_y / na2));
    }
    s.reduce_add(acc) as f64
        + ngf_weights_scalar(
            &mut out_x[body..],
            &mut out_y[body..],
            &ax[body..],
            &ay[body..],
            &bx[body..],
            &by[body..],
            eta2,
            &mask[body..],
        )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    /// The stencil is the pair of clamped neighbours: `(min(x+1, r−1), max(x−1, 0))` along x in
    /// the point's row, likewise along y in its column; on every grid shape, odd and 2-wide.
    #[test]
    fn the_stencil_pairs_are_the_clamped_neighbours() {
        for &(rx, ry) in &[(2, 2), (2, 5), (7, 2), (3, 3), (5, 4), (50, 50), (17, 11)] {
            for k in 0..rx * ry {
                let (x, y) = (k % rx, k / rx);
                let at = |x: usize, y: usize| y * rx + x;
                let want = [
                    (at((x + 1).min(rx - 1), y), at(x.saturating_sub(1), y)),
                    (at(x, (y + 1).min(ry - 1)), at(x, y.saturating_sub(1))),
                ];
                assert_eq!(stencil(k, rx, ry), want, "point {k} ({x}, {y}) of {rx} x {ry}");
            }
        }
    }

    /// On a ramp `v = a x + b y + c` the grid gradient is `(a, b)` inside and half of it across
    /// the border rows and columns (the one-sided differences keep the `/2`), and the kernel,
    /// which the NGF model and its reference both build on the stencil, says the same.
    #[test]
    fn the_grid_gradient_of_a_ramp() {
        let (rx, ry, a, b) = (9, 6, 1.5f32, -2.25f32);
        let n = crate::pad_to_lanes(rx * ry);
        let v: Vec<f32> =
            (0..n).map(|k| if k < rx * ry { a * (k % rx) as f32 + b * (k / rx) as f32 + 7.0 } else { 0.0 }).collect();
        let (mut gx, mut gy) = (vec![0.0; n], vec![0.0; n]);
        grid_gradient_scalar(&mut gx, &mut gy, &v, rx, ry);
        for k in 0..rx * ry {
            let (x, y) = (k % rx, k / rx);
            let wx = if x == 0 || x == rx - 1 { a / 2.0 } else { a };
            let wy = if y == 0 || y == ry - 1 { b / 2.0 } else { b };
            assert!((gx[k] - wx).abs() < 1e-5 && (gy[k] - wy).abs() < 1e-5, "({x}, {y}): {} {}", gx[k], gy[k]);
            let [(xp, xm), (yp, ym)] = stencil(k, rx, ry);
            assert!((gx[k] - 0.5 * (v[xp] - v[xm])).abs() < 1e-5 && (gy[k] - 0.5 * (v[yp] - v[ym])).abs() < 1e-5);
        }
    }

    #[test]
    fn grid_gradient_matches_reference_and_adjoint_is_the_transpose() {
        let mut rng = rng(80);
        for &(rx, ry) in &[(2, 2), (5, 3), (9, 7), (17, 11), (50, 50)] {
            let n = crate::pad_to_lanes(rx * ry) + 3;
            let v = uniform_vec(&mut rng, n, 0.0, 255.0);
            let (mut a, mut b, mut c, mut d) = (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0; n]);
            grid_gradient_scalar(&mut c, &mut d, &v, rx, ry);
            for isa in simd_paths() {
                grid_gradient_on(isa, &mut a, &mut b, &v, rx, ry);
                assert_close_slices(&a, &c, 1e-5, &format!("grid_gradient x ({isa})"));
                assert_close_slices(&b, &d, 1e-5, &format!("grid_gradient y ({isa})"));
            }
            // <G v, (p, q)> = <v, Gᵀ (p, q)>.
            let p = uniform_vec(&mut rng, n, -1.0, 1.0);
            let q = uniform_vec(&mut rng, n, -1.0, 1.0);
            let mut adj = vec![0.0; n];
            grid_adjoint(&mut adj, &p, &q, rx, ry);
            let lhs: f64 = (0..rx * ry).map(|k| c[k] as f64 * p[k] as f64 + d[k] as f64 * q[k] as f64).sum();
            let rhs: f64 = (0..n).map(|k| v[k] as f64 * adj[k] as f64).sum();
            assert!((lhs - rhs).abs() < 1e-3 * lhs.abs().max(1.0), "adjoint: {lhs} vs {rhs}");
        }
    }

    #[test]
    fn ngf_weights_match_scalar_reference() {
        let mut rng = rng(81);
        for (isa, &n) in paths_and_lengths() {
            let g: Vec<Vec<f32>> = (0..4).map(|_| uniform_vec(&mut rng, n, -60.0, 60.0)).collect();
            let m: Vec<f32> = (0..n).map(|k| (k % 4 != 1) as u8 as f32).collect();
            let (mut a, mut b, mut c, mut d) = (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0; n]);
            let f1 = ngf_weights_on(isa, &mut a, &mut b, &g[0], &g[1], &g[2], &g[3], 1e4, &m);
            let f2 = ngf_weights_scalar(&mut c, &mut d, &g[0], &g[1], &g[2], &g[3], 1e4, &m);
            assert_close_reduction(f1, f2, n as f64, 1e-5, "ngf f");
            for k in 0..n {
                assert!((a[k] - c[k]).abs() <= 1e-5 * (c[k].abs() + 1e-3), "ngf x[{k}]: {} vs {}", a[k], c[k]);
                assert!((b[k] - d[k]).abs() <= 1e-5 * (d[k].abs() + 1e-3), "ngf y[{k}]: {} vs {}", b[k], d[k]);
            }
        }
    }
}
