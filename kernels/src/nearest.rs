//! Distances of one query to many stored rows: the exact scan of nearest-neighbour search
//! (thesis §4.2.1.1, Alg. 6; spec `search-methods.md` §4.2), which is the oracle every
//! approximate index is measured against and the re-ranking step of the kd-tree's candidates.
//!
//! `rows` holds the stored features one after the other, each `q.len()` long; `out[i]` is the
//! distance of row `i` to `q`. The scalar references accumulate in `f64`; the SIMD versions keep
//! four `f32` vector accumulators per row.
use crate::simd::{dispatch, Simd};

fn check(q: &[f32], rows: &[f32], out: &[f32], what: &str) {
    assert!(
        rows.len() == out.len() * q.len() && (!q.is_empty() || rows.is_empty()),
        "{what}: {} stored values are not {} rows of {}",
        rows.len(),
        out.len(),
        q.len()
    );
}

/// `out[i] = Σ_k (q[k] − rows[i·F + k])²` with `F = q.len()`, scalar reference.
///
/// # Panics
/// If `rows.len() != out.len() · q.len()`.
pub fn sq_dist_rows_scalar(q: &[f32], rows: &[f32], out: &mut [f32]) {
    check(q, rows, out, "sq_dist_rows");
    if q.is_empty() {
        return out.fill(0.0);
    }
    for (o, r) in out.iter_mut().zip(rows.chunks_exact(q.len())) {
        *o = q.iter().zip(r).map(|(&a, &b)| (a as f64 - b as f64).powi(2)).sum::<f64>() as f32;
    }
}

dispatch! {
    /// Squared Euclidean distances of `q` to every row (SIMD); same contract as
    /// [`sq_dist_rows_scalar`].
    pub fn sq_dist_rows / sq_dist_rows_on(q: &[f32], rows: &[f32], out: &mut [f32])
        = sq_dist_rows_body, sq_dist_rows_scalar;
}

/// `out[i] = Σ_k |q[k] − rows[i·F + k]|` with `F = q.len()`, scalar reference (SAD's distance).
///
/// # Panics
/// If `rows.len() != out.len() · q.len()`.
pub fn abs_dist_rows_scalar(q: &[f32], rows: &[f32], out: &mut [f32]) {
    check(q, rows, out, "abs_dist_rows");
    if q.is_empty() {
        return out.fill(0.0);
    }
    for (o, r) in out.iter_mut().zip(rows.chunks_exact(q.len())) {
        *o = q.iter().zip(r).map(|(&a, &b)| (a as f64 - b as f64).abs()).sum::<f64>() as f32;
    }
}

dispatch! {
    /// Sums of absolute differences of `q` to every row (SIMD); same contract as
    /// [`abs_dist_rows_scalar`].
    pub fn abs_dist_rows / abs_dist_rows_on(q: &[f32], rows: &[f32], out: &mut [f32])
        = abs_dist_rows_body, abs_dist_rows_scalar;
}

#[inline(always)]
fn sq_dist_rows_body<S: Simd>(s: S, q: &[f32], rows: &[f32], out: &mut [f32]) {
    rows_body(s, q, rows, out, "sq_dist_rows", |s, d, acc| s.mul_add(d, d, acc), |a, b| (a - b).powi(2));
}

#[inline(always)]
fn abs_dist_rows_body<S: Simd>(s: S, q: &[f32], rows: &[f32], out: &mut [f32]) {
    rows_body(s, q, rows, out, "abs_dist_rows", |s, d, acc| s.abs(d) + acc, |a, b| (a - b).abs());
}

/// The shared loop: per row, four vector accumulators of `term(q − r)` over the body, the
/// tail in `f64` by `tail`.
#[inline(always)]
fn rows_body<S: Simd>(
    s: S,
    q: &[f32],
    rows: &[f32],
    out: &mut [f32],
    what: &str,
    term: impl Fn(S, S::F, S::F) -> S::F,
    tail: impl Fn(f64, f64) -> f64,
) {
    check(q, rows, out, what);
    let n = q.len();
    if n == 0 {
        return out.fill(0.0);
    }
    let block = 4 * S::LANES;
    let blocks = n - n % block;
    let body = n - n % S::LANES;
    for (o, r) in out.iter_mut().zip(rows.chunks_exact(n)) {
        let mut acc = [s.splat(0.0); 4];
        for k in (0..blocks).step_by(block) {
            for (i, acc) in acc.iter_mut().enumerate() {
                let j = k + i * S::LANES;
                *acc = term(s, s.load(&q[j..]) - s.load(&r[j..]), *acc);
            }
        }
        for k in (blocks..body).step_by(S::LANES) {
            acc[0] = term(s, s.load(&q[k..]) - s.load(&r[k..]), acc[0]);
        }
        let t: f64 = q[body..].iter().zip(&r[body..]).map(|(&a, &b)| tail(a as f64, b as f64)).sum();
        *o = (s.reduce_add((acc[0] + acc[1]) + (acc[2] + acc[3])) as f64 + t) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    /// Every path against the scalar reference: feature lengths from empty to 2,500 (tails and
    /// exact multiples), 1 to 13 rows, values of several magnitudes; to 1e-5 of the sum of the
    /// terms' magnitudes.
    #[test]
    fn row_distances_match_the_scalar_reference() {
        let mut rng = rng(40);
        for (isa, &n) in paths_and_lengths() {
            for (rows_n, scale) in [(1, 1.0f32), (13, 255.0), (4, 1e-3)] {
                let q: Vec<f32> = uniform_vec(&mut rng, n, -1.0, 1.0).iter().map(|v| v * scale).collect();
                let rows: Vec<f32> = uniform_vec(&mut rng, n * rows_n, -1.0, 1.0).iter().map(|v| v * scale).collect();
                type Pair = (fn(Isa, &[f32], &[f32], &mut [f32]), fn(&[f32], &[f32], &mut [f32]), &'static str);
                let pairs: [Pair; 2] = [
                    (sq_dist_rows_on, sq_dist_rows_scalar, "sq_dist_rows"),
                    (abs_dist_rows_on, abs_dist_rows_scalar, "abs_dist_rows"),
                ];
                for (simd, scalar, what) in pairs {
                    let (mut a, mut b) = (vec![f32::NAN; rows_n], vec![f32::NAN; rows_n]);
                    simd(isa, &q, &rows, &mut a);
                    scalar(&q, &rows, &mut b);
                    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
                        assert_close_reduction(
                            *x as f64,
                            *y as f64,
                            *y as f64,
                            1e-5,
                            &format!("{what} ({isa}) row {i}"),
                        );
                    }
                }
            }
        }
    }

    /// The references are what they say, on a case worked by hand.
    #[test]
    fn references_on_a_known_case() {
        let q = [1.0, 2.0, 3.0];
        let rows = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 2.0, 0.0, 5.0];
        let mut out = [0.0; 3];
        sq_dist_rows_scalar(&q, &rows, &mut out);
        assert_eq!(out, [0.0, 14.0, 9.0]);
        abs_dist_rows(&q, &rows, &mut out);
        assert_eq!(out, [0.0, 6.0, 5.0]);
    }

    #[test]
    #[should_panic(expected = "are not 2 rows of 3")]
    fn a_ragged_store_panics() {
        sq_dist_rows(&[0.0; 3], &[0.0; 5], &mut [0.0; 2]);
    }
}
