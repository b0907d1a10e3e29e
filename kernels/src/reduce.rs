//! Reductions: dot products and the Gauss-Newton normal equations `Jᵀr`, `JᵀWJ`
//! (thesis §4.1, Eq. 4.2, 4.11).
//!
//! The steepest-descent images `sd` (`∂I/∂p`, N×S) are stored plane by plane:
//! `sd[j*n + k]` is `∂I_k/∂p_j`. The scalar references accumulate in `f64` and are the
//! specification; the SIMD versions accumulate in `f32` vector registers (`dot`: four vectors;
//! `jtr`: one per plane; `jtj`: one per entry of a tile of the Hessian) and return `f64`.
use crate::simd::{dispatch, Simd};
use crate::Accum;

/// `Σ_k a[k] b[k]`, scalar reference (accumulated in `f64`).
///
/// # Panics
/// If the slices differ in length.
pub fn dot_scalar(a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot: slice lengths differ");
    a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum()
}

dispatch! {
    /// `Σ_k a[k] b[k]` (SIMD); same contract as [`dot_scalar`].
    pub fn dot / dot_on(a: &[f32], b: &[f32]) -> f64 = dot_body, dot_scalar;
}

#[inline(always)]
fn dot_body<S: Simd>(s: S, a: &[f32], b: &[f32]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot: slice lengths differ");
    let n = a.len();
    let block = 4 * S::LANES;
    let blocks = n - n % block;
    let mut acc = [s.splat(0.0); 4];
    for k in (0..blocks).step_by(block) {
        for (i, acc) in acc.iter_mut().enumerate() {
            let o = k + i * S::LANES;
            *acc = s.mul_add(s.load(&a[o..]), s.load(&b[o..]), *acc);
        }
    }
    let body = n - n % S::LANES;
    for k in (blocks..body).step_by(S::LANES) {
        acc[0] = s.mul_add(s.load(&a[k..]), s.load(&b[k..]), acc[0]);
    }
    let simd = s.reduce_add((acc[0] + acc[1]) + (acc[2] + acc[3])) as f64;
    simd + dot_scalar(&a[body..], &b[body..])
}

/// `Σ_k a[k] b[k] w[k]`, scalar reference (accumulated in `f64`).
///
/// # Panics
/// If the slices differ in length.
pub fn dot_weighted_scalar(a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    assert!(a.len() == b.len() && a.len() == w.len(), "dot_weighted: slice lengths differ");
    (0..a.len()).map(|k| a[k] as f64 * b[k] as f64 * w[k] as f64).sum()
}

dispatch! {
    /// `Σ_k a[k] b[k] w[k]` (SIMD); same contract as [`dot_weighted_scalar`].
    pub fn dot_weighted / dot_weighted_on(a: &[f32], b: &[f32], w: &[f32]) -> f64
        = dot_weighted_body, dot_weighted_scalar;
}

#[inline(always)]
fn dot_weighted_body<S: Simd>(s: S, a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    assert!(a.len() == b.len() && a.len() == w.len(), "dot_weighted: slice lengths differ");
    let n = a.len();
    let block = 4 * S::LANES;
    let blocks = n - n % block;
    let mut acc = [s.splat(0.0); 4];
    let ab = |o: usize| s.load(&a[o..]) * s.load(&b[o..]);
    for k in (0..blocks).step_by(block) {
        for (i, acc) in acc.iter_mut().enumerate() {
            let o = k + i * S::LANES;
            *acc = s.mul_add(ab(o), s.load(&w[o..]), *acc);
        }
    }
    let body = n - n % S::LANES;
    for k in (blocks..body).step_by(S::LANES) {
        acc[0] = s.mul_add(ab(k), s.load(&w[k..]), acc[0]);
    }
    let simd = s.reduce_add((acc[0] + acc[1]) + (acc[2] + acc[3])) as f64;
    simd + dot_weighted_scalar(&a[body..], &b[body..], &w[body..])
}

/// `Σ_k w[k] (a[k] − b[k])²`, scalar reference (accumulated in `f64`): SSD over the pixels a
/// mask keeps (the particle filter's likelihood, thesis Table 8.4).
///
/// # Panics
/// If the slices differ in length.
pub fn sq_dist_weighted_scalar(a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    assert!(a.len() == b.len() && a.len() == w.len(), "sq_dist_weighted: slice lengths differ");
    (0..a.len()).map(|k| (a[k] as f64 - b[k] as f64).powi(2) * w[k] as f64).sum()
}

dispatch! {
    /// `Σ_k w[k] (a[k] − b[k])²` (SIMD); same contract as [`sq_dist_weighted_scalar`].
    pub fn sq_dist_weighted / sq_dist_weighted_on(a: &[f32], b: &[f32], w: &[f32]) -> f64
        = sq_dist_weighted_body, sq_dist_weighted_scalar;
}

#[inline(always)]
fn sq_dist_weighted_body<S: Simd>(s: S, a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    weighted_distance::<S, false>(s, a, b, w)
}

/// `Σ_k w[k] |a[k] − b[k]|`, scalar reference (accumulated in `f64`): SAD over the pixels a
/// mask keeps.
///
/// # Panics
/// If the slices differ in length.
pub fn abs_dist_weighted_scalar(a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    assert!(a.len() == b.len() && a.len() == w.len(), "abs_dist_weighted: slice lengths differ");
    (0..a.len()).map(|k| (a[k] as f64 - b[k] as f64).abs() * w[k] as f64).sum()
}

dispatch! {
    /// `Σ_k w[k] |a[k] − b[k]|` (SIMD); same contract as [`abs_dist_weighted_scalar`].
    pub fn abs_dist_weighted / abs_dist_weighted_on(a: &[f32], b: &[f32], w: &[f32]) -> f64
        = abs_dist_weighted_body, abs_dist_weighted_scalar;
}

#[inline(always)]
fn abs_dist_weighted_body<S: Simd>(s: S, a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    weighted_distance::<S, true>(s, a, b, w)
}

/// `Σ_k w[k] |a[k] − b[k]|` (`L1`) or `Σ_k w[k] (a[k] − b[k])²`: four vector accumulators,
/// the scalar reference on the tail.
#[inline(always)]
fn weighted_distance<S: Simd, const L1: bool>(s: S, a: &[f32], b: &[f32], w: &[f32]) -> f64 {
    let n = w.len();
    assert!(a.len() == n && b.len() == n, "weighted distance: slice lengths differ");
    let block = 4 * S::LANES;
    let blocks = n - n % block;
    let mut acc = [s.splat(0.0); 4];
    for k in (0..blocks).step_by(block) {
        for (i, acc) in acc.iter_mut().enumerate() {
            let o = k + i * S::LANES;
            *acc += distance_term::<S, L1>(s, &a[o..], &b[o..], &w[o..]);
        }
    }
    let body = n - n % S::LANES;
    for k in (blocks..body).step_by(S::LANES) {
        acc[0] += distance_term::<S, L1>(s, &a[k..], &b[k..], &w[k..]);
    }
    let simd = s.reduce_add((acc[0] + acc[1]) + (acc[2] + acc[3])) as f64;
    let tail = (&a[body..], &b[body..], &w[body..]);
    simd + if L1 {
        abs_dist_weighted_scalar(tail.0, tail.1, tail.2)
    } else {
        sq_dist_weighted_scalar(tail.0, tail.1, tail.2)
    }
}

/// The first vector of `w ⊙ |a − b|` (`L1`) or `w ⊙ (a − b)²`. (A function, not a closure:
/// callgrind showed such a closure called out of line, once a vector.)
#[inline(always)]
fn distance_term<S: Simd, const L1: bool>(s: S, a: &[f32], b: &[f32], w: &[f32]) -> S::F {
    let d = s.load(a) - s.load(b);
    (if L1 { s.abs(d) } else { d * d }) * s.load(w)
}

fn check_jtr(out: &[f64], sd: &[f32], r: &[f32]) -> (usize, usize) {
    let (s, n) = (out.len(), r.len());
    assert_eq!(sd.len(), s * n, "jtr: sd must hold out.len() planes of r.len() values");
    (s, n)
}

/// `out[j] (+)= Σ_k sd[j*n + k] r[k]` for `j < out.len()`, `n = r.len()`: the Jacobian-
/// transpose-residual product `Jᵀr`, scalar reference.
///
/// # Panics
/// If `sd.len() != out.len() * r.len()`.
pub fn jtr_scalar(out: &mut [f64], sd: &[f32], r: &[f32], acc: Accum) {
    let (_, n) = check_jtr(out, sd, r);
    for (j, o) in out.iter_mut().enumerate() {
        let v = dot_scalar(&sd[j * n..(j + 1) * n], r);
        *o = if acc == Accum::Add { *o + v } else { v };
    }
}

dispatch! {
    /// `Jᵀr` (SIMD); same contract as [`jtr_scalar`].
    ///
    /// The planes are taken up to eight at a time (four on the baseline path, whose registers
    /// hold fewer accumulators) with one accumulator each, so that each load of `r` serves that
    /// many products. Measured at 2504 pixels and eight planes before run-time dispatch:
    /// AVX2 0.77 µs (0.81 with four planes, 1.32 plane by plane), SSE2 1.14 µs (1.18 with eight
    /// planes, 1.56 plane by plane).
    pub fn jtr / jtr_on(out: &mut [f64], sd: &[f32], r: &[f32], acc: Accum) = jtr_body, jtr_scalar;
}

#[inline(always)]
fn jtr_body<S: Simd>(s: S, out: &mut [f64], sd: &[f32], r: &[f32], acc: Accum) {
    let (planes, n) = check_jtr(out, sd, r);
    let group = S::ACCUMULATORS.min(8);
    let mut j = 0;
    while j < planes {
        let g = (planes - j).min(group);
        let sums = match g {
            8 => jtr_planes::<S, 8>(s, sd, n, j, r),
            7 => jtr_planes::<S, 7>(s, sd, n, j, r),
            6 => jtr_planes::<S, 6>(s, sd, n, j, r),
            5 => jtr_planes::<S, 5>(s, sd, n, j, r),
            4 => jtr_planes::<S, 4>(s, sd, n, j, r),
            3 => jtr_planes::<S, 3>(s, sd, n, j, r),
            2 => jtr_planes::<S, 2>(s, sd, n, j, r),
            _ => jtr_planes::<S, 1>(s, sd, n, j, r),
        };
        for (o, v) in out[j..j + g].iter_mut().zip(sums) {
            *o = if acc == Accum::Add { *o + v } else { v };
        }
        j += g;
    }
}

/// Pixels per f32 partial sum of the reductions (a multiple of every path's lanes).
const BLOCK_PIXELS: usize = 256;

/// `Σ_k sd[(j0 + g) n + k] r[k]` for the `G` planes from `j0` (the body of [`jtr`]).
#[inline(always)]
fn jtr_planes<S: Simd, const G: usize>(s: S, sd: &[f32], n: usize, j0: usize, r: &[f32]) -> [f64; 8] {
    let body = n - n % S::LANES;
    let planes: [&[f32]; G] = core::array::from_fn(|g| &sd[(j0 + g) * n..(j0 + g + 1) * n]);
    let mut out = [0.0f64; 8];
    // f32 partial sums over blocks of `BLOCK_PIXELS`, added up in f64: the rounding error grows
    // with the block, not with the patch.
    for b0 in (0..body).step_by(BLOCK_PIXELS) {
        let mut acc = [s.splat(0.0); G];
        let (pp, rp) = (planes.map(<[f32]>::as_ptr), r.as_ptr());
        let (mut k, end) = (b0, body.min(b0 + BLOCK_PIXELS));
        while k < end {
            // SAFETY: k + LANES ≤ body ≤ n, and `r` and every plane hold n values (checked).
            unsafe {
                let rv = s.load_ptr(rp.add(k));
                for (a, p) in acc.iter_mut().zip(&pp) {
                    *a = s.mul_add(s.load_ptr(p.add(k)), rv, *a);
                }
            }
            k += S::LANES;
        }
        for g in 0..G {
            out[g] += s.reduce_add(acc[g]) as f64;
        }
    }
    for g in 0..G {
        out[g] += dot_scalar(&planes[g][body..], &r[body..]);
    }
    out
}

fn check_jtj(out: &[f64], dof: usize, sd: &[f32], w: &[f32]) -> usize {
    let n = w.len();
    assert_eq!(out.len(), dof * dof, "jtj: out must be dof x dof");
    assert_eq!(sd.len(), dof * n, "jtj: sd must hold dof planes of w.len() values");
    n
}

/// `out[a*dof + b] (+)= Σ_k w[k] sd[a*n + k] sd[b*n + k]`: the weighted Gauss-Newton Hessian
/// `JᵀWJ` (row-major, symmetric), scalar reference.
///
/// # Panics
/// If `out.len() != dof²` or `sd.len() != dof * w.len()`.
pub fn jtj_scalar(out: &mut [f64], dof: usize, sd: &[f32], w: &[f32], acc: Accum) {
    let n = check_jtj(out, dof, sd, w);
    jtj_with(out, dof, acc, |a, b| dot_weighted_scalar(&sd[a * n..(a + 1) * n], &sd[b * n..(b + 1) * n], w));
}

dispatch! {
    /// `JᵀWJ` (SIMD); same contract as [`jtj_scalar`].
    ///
    /// One pass over the pixels per tile of the upper triangle (4×4 entries on AVX-512, 2×4 on
    /// AVX2, 2×2 on the baseline: as many accumulators as the registers hold), so each plane
    /// is loaded once per tile instead of once per entry.
    pub fn jtj / jtj_on(out: &mut [f64], dof: usize, sd: &[f32], w: &[f32], acc: Accum) = jtj_body, jtj_scalar;
}

#[inline(always)]
fn jtj_body<S: Simd>(s: S, out: &mut [f64], dof: usize, sd: &[f32], w: &[f32], acc: Accum) {
    let n = check_jtj(out, dof, sd, w);
    match S::ACCUMULATORS {
        16.. => jtj_tiles::<S, 4, 4, true>(s, out, dof, sd, w, n, acc),
        8.. => jtj_tiles::<S, 2, 4, true>(s, out, dof, sd, w, n, acc),
        _ => jtj_tiles::<S, 2, 2, true>(s, out, dof, sd, w, n, acc),
    }
}

fn check_gram(out: &[f64], dof: usize, sd: &[f32]) -> usize {
    assert_eq!(out.len(), dof * dof, "jtj_unweighted: out must be dof x dof");
    assert!(dof > 0 && sd.len().is_multiple_of(dof), "jtj_unweighted: sd must hold dof planes of equal length");
    sd.len() / dof
}

/// `out[a*dof + b] (+)= Σ_k sd[a*n + k] sd[b*n + k]` with `n = sd.len() / dof`: the
/// unweighted Gauss-Newton Hessian `JᵀJ` (for planes that are already 0 where a pixel drops
/// out), scalar reference.
///
/// # Panics
/// If `out.len() != dof²`, `dof == 0` or `sd.len()` is not a multiple of `dof`.
pub fn jtj_unweighted_scalar(out: &mut [f64], dof: usize, sd: &[f32], acc: Accum) {
    let n = check_gram(out, dof, sd);
    jtj_with(out, dof, acc, |a, b| dot_scalar(&sd[a * n..(a + 1) * n], &sd[b * n..(b + 1) * n]));
}

dispatch! {
    /// `JᵀJ` (SIMD); same contract as [`jtj_unweighted_scalar`], the tiles of [`jtj`] without
    /// the weight loads and products.
    pub fn jtj_unweighted / jtj_unweighted_on(out: &mut [f64], dof: usize, sd: &[f32], acc: Accum)
        = jtj_unweighted_body, jtj_unweighted_scalar;
}

#[inline(always)]
fn jtj_unweighted_body<S: Simd>(s: S, out: &mut [f64], dof: usize, sd: &[f32], acc: Accum) {
    let n = check_gram(out, dof, sd);
    // (The weights are not read: any slice of n values will do.)
    let w = &sd[..n];
    match S::ACCUMULATORS {
        16.. => jtj_tiles::<S, 4, 4, false>(s, out, dof, sd, w, n, acc),
        8.. => jtj_tiles::<S, 2, 4, false>(s, out, dof, sd, w, n, acc),
        _ => jtj_tiles::<S, 2, 2, false>(s, out, dof, sd, w, n, acc),
    }
}

/// [`jtj`] (`W`: weighted by `w`) or [`jtj_unweighted`] by `RA × RB` tiles of the upper
/// triangle.
#[inline(always)]
fn jtj_tiles<S: Simd, const RA: usize, const RB: usize, const W: bool>(
    s: S,
    out: &mut [f64],
    dof: usize,
    sd: &[f32],
    w: &[f32],
    n: usize,
    acc: Accum,
) {
    let body = n - n % S::LANES;
    let plane = |j: usize| &sd[j * n..(j + 1) * n];
    let mut set = |a: usize, b: usize, v: f64| {
        for (i, j) in [(a, b), (b, a)] {
            let o = &mut out[i * dof + j];
            *o = if acc == Accum::Add { *o + v } else { v };
            if a == b {
                break;
            }
        }
    };
    for a0 in (0..dof).step_by(RA) {
        // Past the last plane a tile repeats it; those entries are computed and dropped.
        let rows: [&[f32]; RA] = core::array::from_fn(|i| plane((a0 + i).min(dof - 1)));
        for b0 in (a0..dof).step_by(RB) {
            let cols: [&[f32]; RB] = core::array::from_fn(|j| plane((b0 + j).min(dof - 1)));
            let mut t = [[s.splat(0.0); RB]; RA];
            let (rp, cp, wp) = (rows.map(<[f32]>::as_ptr), cols.map(<[f32]>::as_ptr), w.as_ptr());
            let mut k = 0;
            while k < body {
                // SAFETY: k + LANES ≤ body ≤ n, and `w` and every plane hold n values (checked).
                unsafe {
                    let c: [S::F; RB] = core::array::from_fn(|j| s.load_ptr(cp[j].add(k)));
                    let wk = if W { s.load_ptr(wp.add(k)) } else { s.splat(1.0) };
                    for i in 0..RA {
                        let r = if W { s.load_ptr(rp[i].add(k)) * wk } else { s.load_ptr(rp[i].add(k)) };
                        for j in 0..RB {
                            t[i][j] = s.mul_add(r, c[j], t[i][j]);
                        }
                    }
                }
                k += S::LANES;
            }
            for i in 0..RA {
                for j in 0..RB {
                    let (a, b) = (a0 + i, b0 + j);
                    if a < dof && b < dof && a <= b {
                        let (x, y) = (&rows[i][body..], &cols[j][body..]);
                        let tail = if W { dot_weighted_scalar(x, y, &w[body..]) } else { dot_scalar(x, y) };
                        set(a, b, s.reduce_add(t[i][j]) as f64 + tail);
                    }
                }
            }
        }
    }
}

fn jtj_with(out: &mut [f64], dof: usize, acc: Accum, entry: impl Fn(usize, usize) -> f64) {
    for a in 0..dof {
        for b in a..dof {
            let v = entry(a, b);
            for (i, j) in [(a, b), (b, a)] {
                let o = &mut out[i * dof + j];
                *o = if acc == Accum::Add { *o + v } else { v };
                if a == b {
                    break;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn dot_matches_scalar_reference_over_magnitudes() {
        let mut rng = rng(20);
        for (isa, &n) in paths_and_lengths() {
            for scale in [1e-30f32, 1e-3, 1.0, 1e3, 1e15] {
                let a: Vec<f32> = uniform_vec(&mut rng, n, -1.0, 1.0).iter().map(|v| v * scale).collect();
                let b = uniform_vec(&mut rng, n, -255.0, 255.0);
                let w = uniform_vec(&mut rng, n, 0.0, 1.0);
                let abs: f64 = a.iter().zip(&b).map(|(&x, &y)| (x as f64 * y as f64).abs()).sum();
                assert_close_reduction(dot_on(isa, &a, &b), dot_scalar(&a, &b), abs, 1e-5, &format!("dot ({isa})"));
                let absw: f64 = (0..n).map(|k| (a[k] as f64 * b[k] as f64 * w[k] as f64).abs()).sum();
                assert_close_reduction(
                    dot_weighted_on(isa, &a, &b, &w),
                    dot_weighted_scalar(&a, &b, &w),
                    absw,
                    1e-5,
                    "dot_weighted",
                );
            }
        }
    }

    #[test]
    fn weighted_distances_match_scalar_reference() {
        let mut rng = rng(22);
        for (isa, &n) in paths_and_lengths() {
            let a = uniform_vec(&mut rng, n, 0.0, 255.0);
            let b = uniform_vec(&mut rng, n, 0.0, 255.0);
            // A mask with holes, as sampling leaves where the patch leaves the image.
            let w: Vec<f32> = (0..n).map(|k| if k % 7 == 2 { 0.0 } else { 1.0 }).collect();
            let sq = sq_dist_weighted_scalar(&a, &b, &w);
            let want: f64 = (0..n).filter(|k| k % 7 != 2).map(|k| (a[k] as f64 - b[k] as f64).powi(2)).sum();
            assert!((sq - want).abs() <= 1e-9 * want.max(1.0), "the reference is the masked SSD");
            assert_close_reduction(sq_dist_weighted_on(isa, &a, &b, &w), sq, sq, 1e-5, &format!("sq_dist ({isa})"));
            let ab = abs_dist_weighted_scalar(&a, &b, &w);
            let want: f64 = (0..n).filter(|k| k % 7 != 2).map(|k| (a[k] as f64 - b[k] as f64).abs()).sum();
            assert!((ab - want).abs() <= 1e-9 * want.max(1.0), "the reference is the masked SAD");
            assert_close_reduction(abs_dist_weighted_on(isa, &a, &b, &w), ab, ab, 1e-5, &format!("abs_dist ({isa})"));
        }
    }

    #[test]
    fn jtr_and_jtj_match_scalar_reference() {
        let mut rng = rng(21);
        for dof in (1..=10).chain([17]) {
            for (isa, &n) in paths_and_lengths() {
                let sd = uniform_vec(&mut rng, dof * n, -500.0, 500.0);
                let r = uniform_vec(&mut rng, n, -50.0, 50.0);
                let w: Vec<f32> = (0..n).map(|k| if k % 11 == 3 { 0.0 } else { 1.0 }).collect();
                let (mut a, mut b) = (vec![1.0; dof], vec![1.0; dof]);
                jtr_on(isa, &mut a, &sd, &r, Accum::Add);
                jtr_scalar(&mut b, &sd, &r, Accum::Add);
                for j in 0..dof {
                    let abs: f64 = (0..n).map(|k| (sd[j * n + k] as f64 * r[k] as f64).abs()).sum::<f64>() + 1.0;
                    assert_close_reduction(a[j], b[j], abs, 1e-5, &format!("jtr ({isa})"));
                }
                let (mut ha, mut hb) = (vec![0.0; dof * dof], vec![0.0; dof * dof]);
                jtj_on(isa, &mut ha, dof, &sd, &w, Accum::Replace);
                jtj_scalar(&mut hb, dof, &sd, &w, Accum::Replace);
                for i in 0..dof {
                    for j in 0..dof {
                        let abs: f64 = (0..n).map(|k| (sd[i * n + k] as f64 * sd[j * n + k] as f64).abs()).sum();
                        assert_close_reduction(
                            ha[i * dof + j],
                            hb[i * dof + j],
                            abs,
                            1e-5,
                            &format!("jtj ({isa}, {dof})"),
                        );
                        assert_eq!(ha[i * dof + j], ha[j * dof + i], "jtj not symmetric");
                    }
                }
                // Unweighted, against the reference and against `jtj` with unit weights.
                if n > 0 {
                    let ones = vec![1.0f32; n];
                    let (mut ua, mut ub, mut uw) = (vec![0.0; dof * dof], vec![0.0; dof * dof], vec![0.0; dof * dof]);
                    jtj_unweighted_on(isa, &mut ua, dof, &sd, Accum::Replace);
                    jtj_unweighted_scalar(&mut ub, dof, &sd, Accum::Replace);
                    jtj_scalar(&mut uw, dof, &sd, &ones, Accum::Replace);
                    for e in 0..dof * dof {
                        let (i, j) = (e / dof, e % dof);
                        let abs: f64 = (0..n).map(|k| (sd[i * n + k] as f64 * sd[j * n + k] as f64).abs()).sum();
                        assert_close_reduction(ua[e], ub[e], abs, 1e-5, &format!("jtj_unweighted ({isa}, {dof})"));
                        assert_eq!(ub[e], uw[e], "jtj_unweighted_scalar is jtj_scalar with unit weights");
                    }
                }
            }
        }
    }

    #[test]
    fn accum_replace_and_add() {
        let sd = [1.0, 2.0, 3.0, 4.0];
        let r = [10.0, 1.0];
        let mut out = [100.0, 100.0];
        jtr_scalar(&mut out, &sd, &r, Accum::Replace);
        assert_eq!(out, [12.0, 34.0]);
        jtr(&mut out, &sd, &r, Accum::Add);
        assert_eq!(out, [24.0, 68.0]);
        let mut h = [0.0; 4];
        jtj_scalar(&mut h, 2, &sd, &[1.0, 0.5], Accum::Replace);
        assert_eq!(h, [1.0 + 2.0, 3.0 + 4.0, 3.0 + 4.0, 9.0 + 8.0]);
    }
}
