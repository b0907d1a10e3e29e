//! One-dimensional correlation with a short kernel: the two passes of the separable Gaussian
//! pre-smoothing (thesis §8.3, 5×5, σ = 3), along a row's interior and across rows.
//!
//! `out[j] = Σ_i k[i] · row[j + i]` (and `Σ_i k[i] · rows[i][j]`), summed in the order
//! `i = 0, 1, …` from `0.0`, with a separate multiply and add (no fused multiply-add). Every
//! path therefore rounds exactly as the scalar reference does, and a smoothed frame is bit for
//! bit the same on every path: tracker results do not depend on the path through their input.
use crate::simd::{dispatch, Simd};

/// Correlation of `row` with `k` over the interior, scalar reference: `out[j] = Σ_i k[i] ·
/// row[j + i]` for `j < out.len()`.
///
/// # Panics
/// If `row` is shorter than `out.len() + k.len() - 1`, or `k` is empty.
pub fn correlate_scalar(out: &mut [f32], row: &[f32], k: &[f32]) {
    check(out, row, k);
    for (j, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0f32;
        for (i, &kv) in k.iter().enumerate() {
            acc += kv * row[j + i];
        }
        *o = acc;
    }
}

fn check(out: &[f32], row: &[f32], k: &[f32]) {
    assert!(!k.is_empty(), "correlate: empty kernel");
    assert!(row.len() + 1 >= out.len() + k.len(), "correlate: the row is shorter than out + kernel - 1");
}

dispatch! {
    /// Correlation over the interior (SIMD), bit for bit [`correlate_scalar`].
    pub fn correlate / correlate_on(out: &mut [f32], row: &[f32], k: &[f32]) = correlate_body, correlate_scalar;
}

#[inline(always)]
fn correlate_body<S: Simd>(s: S, out: &mut [f32], row: &[f32], k: &[f32]) {
    check(out, row, k);
    let n = out.len();
    let body = n - n % S::LANES;
    for j in (0..body).step_by(S::LANES) {
        let mut acc = s.splat(0.0);
        for (i, &kv) in k.iter().enumerate() {
            // `*` then `+`: the same two roundings as the scalar loop.
            acc += s.splat(kv) * s.load(&row[j + i..]);
        }
        s.store(&mut out[j..], acc);
    }
    correlate_scalar(&mut out[body..], &row[body..], k);
}

/// Correlation across rows, scalar reference: `out[x] = Σ_i k[i] · rows[i][x]` (the column
/// pass of a separable filter, one output row from the `k.len()` source rows it reads), summed
/// as [`correlate_scalar`] sums.
///
/// # Panics
/// If `rows` and `k` differ in length, `k` is empty, or a row is shorter than `out`.
pub fn correlate_rows_scalar(out: &mut [f32], rows: &[&[f32]], k: &[f32]) {
    check_rows(out, rows, k);
    correlate_rows_from(out, rows, k, 0);
}

/// The scalar loop of [`correlate_rows_scalar`] over `out[from..]` (the SIMD path's tail: the
/// rows cannot be re-sliced without building a new list of them).
fn correlate_rows_from(out: &mut [f32], rows: &[&[f32]], k: &[f32], from: usize) {
    for (x, o) in out.iter_mut().enumerate().skip(from) {
        let mut acc = 0.0f32;
        for (row, &kv) in rows.iter().zip(k) {
            acc += kv * row[x];
        }
        *o = acc;
    }
}

fn check_rows(out: &[f32], rows: &[&[f32]], k: &[f32]) {
    assert!(!k.is_empty() && rows.len() == k.len(), "correlate_rows: one row per kernel tap");
    assert!(rows.iter().all(|r| r.len() >= out.len()), "correlate_rows: a row is shorter than out");
}

dispatch! {
    /// Correlation across rows (SIMD), bit for bit [`correlate_rows_scalar`].
    pub fn correlate_rows / correlate_rows_on(out: &mut [f32], rows: &[&[f32]], k: &[f32])
        = correlate_rows_body, correlate_rows_scalar;
}

#[inline(always)]
fn correlate_rows_body<S: Simd>(s: S, out: &mut [f32], rows: &[&[f32]], k: &[f32]) {
    check_rows(out, rows, k);
    let n = out.len();
    let body = n - n % S::LANES;
    if let ([r0, r1, r2, r3, r4], &[k0, k1, k2, k3, k4]) = (rows, k) {
        // Five taps (the pyramids' and the 5×5 smoothing's): whole vectors of equal-length
        // rows, so the loop has no bounds checks; the same sums in the same order.
        let (k0, k1, k2, k3, k4) = (s.splat(k0), s.splat(k1), s.splat(k2), s.splat(k3), s.splat(k4));
        let l = S::LANES;
        let rows5 = r0[..body].chunks_exact(l).zip(r1[..body].chunks_exact(l)).zip(r2[..body].chunks_exact(l));
        let rows5 = rows5.zip(r3[..body].chunks_exact(l)).zip(r4[..body].chunks_exact(l));
        for (o, ((((a, b), c), d), e)) in out[..body].chunks_exact_mut(l).zip(rows5) {
            let mut acc = s.splat(0.0);
            acc += k0 * s.load(a);
            acc += k1 * s.load(b);
            acc += k2 * s.load(c);
            acc += k3 * s.load(d);
            acc += k4 * s.load(e);
            s.store(o, acc);
        }
        correlate_rows_from(out, rows, k, body);
        return;
    }
    for x in (0..body).step_by(S::LANES) {
        let mut acc = s.splat(0.0);
        for (row, &kv) in rows.iter().zip(k) {
            acc += s.splat(kv) * s.load(&row[x..]);
        }
        s.store(&mut out[x..], acc);
    }
    correlate_rows_from(out, rows, k, body);
}

/// A pyramid level's horizontal pass and subsampling, scalar reference: the symmetric 5-tap
/// correlation at every other position, `out[x] = k[0]·(row[2x] + row[2x + 4]) + k[1]·(row[2x +
/// 1] + row[2x + 3]) + k[2]·row[2x + 2]`, summed in that order with separate multiplies and
/// adds.
///
/// # Panics
/// If `row` is shorter than `2·out.len() + 3`.
pub fn pyr_down_row_scalar(out: &mut [f32], row: &[f32], k: [f32; 3]) {
    assert!(out.is_empty() || row.len() >= 2 * out.len() + 3, "pyr_down_row: the row is shorter than 2 out + 3");
    for (o, t) in out.iter_mut().zip(row.windows(5).step_by(2)) {
        *o = k[0] * (t[0] + t[4]) + k[1] * (t[1] + t[3]) + k[2] * t[2];
    }
}

dispatch! {
    /// [`pyr_down_row_scalar`] in SIMD, bit for bit: the correlation at every position of two
    /// vectors, then their even lanes.
    pub fn pyr_down_row / pyr_down_row_on(out: &mut [f32], row: &[f32], k: [f32; 3])
        = pyr_down_row_body, pyr_down_row_scalar; avx512 runs avx2;
}

#[inline(always)]
fn pyr_down_row_body<S: Simd>(s: S, out: &mut [f32], row: &[f32], k: [f32; 3]) {
    let (n, l) = (out.len(), S::LANES);
    assert!(n == 0 || row.len() >= 2 * n + 3, "pyr_down_row: the row is shorter than 2 out + 3");
    // Blocks of `l` outputs read row[2x ..= 2x + 2l + 3]: whole blocks while that is inside.
    let body = (n - n % l).min((row.len().saturating_sub(4) / 2) / l * l);
    let kv = [s.splat(k[0]), s.splat(k[1]), s.splat(k[2])];
    for (x, o) in (0..body).step_by(l).zip(out[..body].chunks_exact_mut(l)) {
        let (lo, hi) = (taps5(s, &row[2 * x..], kv), taps5(s, &row[2 * x + l..], kv));
        s.store(o, s.even_lanes(lo, hi));
    }
    pyr_down_row_scalar(&mut out[body..], &row[2 * body..], k);
}

/// The symmetric 5-tap sums of [`pyr_down_row_scalar`] at the `LANES` positions from `r[0]`
/// (an inline function, not a closure: a closure is not compiled with the path's features).
#[inline(always)]
fn taps5<S: Simd>(s: S, r: &[f32], [k0, k1, k2]: [S::F; 3]) -> S::F {
    let r = &r[..S::LANES + 4];
    k0 * (s.load(r) + s.load(&r[4..])) + k1 * (s.load(&r[1..]) + s.load(&r[3..])) + k2 * s.load(&r[2..])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn pyr_down_row_is_bit_identical_to_the_scalar_reference_on_every_path() {
        let mut rng = rng(43);
        let k = [0.054_488_685, 0.244_201_34, 0.402_619_95];
        for isa in simd_paths() {
            for n in [0, 1, 3, 7, 8, 9, 15, 16, 17, 31, 33, 170, 257] {
                // The shortest row the reference accepts, and a longer one.
                for extra in [0, 1, 2, 9] {
                    let row = uniform_vec(&mut rng, 2 * n + 3 + extra, -300.0, 300.0);
                    let (mut want, mut got) = (vec![0.0; n], vec![f32::NAN; n]);
                    pyr_down_row_scalar(&mut want, &row, k);
                    pyr_down_row_on(isa, &mut got, &row, k);
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&want), bits(&got), "{isa} n {n} row {}", row.len());
                }
            }
        }
    }

    #[test]
    fn every_path_is_bit_identical_to_the_scalar_reference() {
        let mut rng = rng(41);
        for isa in simd_paths() {
            for (n, taps) in [(1, 1), (7, 5), (16, 5), (33, 3), (250, 5), (509, 7), (64, 11)] {
                let k = uniform_vec(&mut rng, taps, 0.0, 1.0);
                let row = uniform_vec(&mut rng, n + taps - 1, -300.0, 300.0);
                let (mut want, mut got) = (vec![0.0; n], vec![f32::NAN; n]);
                correlate_scalar(&mut want, &row, &k);
                correlate_on(isa, &mut got, &row, &k);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&want), bits(&got), "{isa} n {n} taps {taps}");
            }
        }
    }

    #[test]
    fn across_rows_every_path_is_bit_identical_to_the_scalar_reference() {
        let mut rng = rng(43);
        for isa in simd_paths() {
            for &n in TEST_LENGTHS {
                for taps in [1, 3, 5, 7] {
                    let k = uniform_vec(&mut rng, taps, 0.0, 1.0);
                    let rows: Vec<Vec<f32>> = (0..taps).map(|i| uniform_vec(&mut rng, n + i, -300.0, 300.0)).collect();
                    let rows: Vec<&[f32]> = rows.iter().map(|r| r.as_slice()).collect();
                    let (mut want, mut got) = (vec![0.0; n], vec![f32::NAN; n]);
                    correlate_rows_scalar(&mut want, &rows, &k);
                    correlate_rows_on(isa, &mut got, &rows, &k);
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&want), bits(&got), "{isa} n {n} taps {taps}");
                }
            }
        }
    }

    #[test]
    fn the_reference_is_the_definition() {
        let (row, k) = ([1.0f32, 2.0, 4.0, 8.0, 16.0], [0.25f32, 0.5, 0.25]);
        let mut out = [0.0f32; 3];
        correlate_scalar(&mut out, &row, &k);
        assert_eq!(out, [2.25, 4.5, 9.0]);
    }

    #[test]
    #[should_panic(expected = "shorter")]
    fn a_short_row_is_refused() {
        correlate_scalar(&mut [0.0; 4], &[0.0; 5], &[1.0; 3]);
    }
}
