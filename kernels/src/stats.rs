//! Weighted patch statistics: `Σw`, the weighted mean and variance of pixel values (used to
//! detect textureless templates, and by the normalised AMs of thesis Ch. 5).
//!
//! Two passes (mean, then squared deviations) avoid the cancellation of `E[v²] − E[v]²`.
use crate::reduce::dot_scalar;
use crate::simd::{dispatch, Simd};

/// Statistics of a weighted patch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PatchStats {
    /// `Σ_k w[k]`.
    pub weight: f64,
    /// `Σ w v / Σ w` (0 when the weight is 0).
    pub mean: f64,
    /// `Σ w (v − mean)² / Σ w` (0 when the weight is 0).
    pub variance: f64,
}

/// Weighted statistics of `vals`, scalar reference.
///
/// # Panics
/// If the slices differ in length.
pub fn patch_stats_scalar(vals: &[f32], w: &[f32]) -> PatchStats {
    assert_eq!(vals.len(), w.len(), "patch_stats: slice lengths differ");
    let weight: f64 = w.iter().map(|&x| x as f64).sum();
    if weight <= 0.0 {
        return PatchStats { weight, mean: 0.0, variance: 0.0 };
    }
    let mean = dot_scalar(vals, w) / weight;
    let ss: f64 = vals.iter().zip(w).map(|(&v, &x)| x as f64 * (v as f64 - mean).powi(2)).sum();
    PatchStats { weight, mean, variance: ss / weight }
}

dispatch! {
    /// Weighted statistics of `vals` (SIMD); same contract as [`patch_stats_scalar`].
    pub fn patch_stats / patch_stats_on(vals: &[f32], w: &[f32]) -> PatchStats = patch_stats_body, patch_stats_scalar;
}

#[inline(always)]
fn patch_stats_body<S: Simd>(s: S, vals: &[f32], w: &[f32]) -> PatchStats {
    assert_eq!(vals.len(), w.len(), "patch_stats: slice lengths differ");
    let n = vals.len();
    let body = n - n % S::LANES;
    // Σw and Σ w v in one pass.
    let (mut wsum, mut wv) = (s.splat(0.0), s.splat(0.0));
    for k in (0..body).step_by(S::LANES) {
        let wk = s.load(&w[k..]);
        wsum += wk;
        wv = s.mul_add(wk, s.load(&vals[k..]), wv);
    }
    let weight = s.reduce_add(wsum) as f64 + w[body..].iter().map(|&x| x as f64).sum::<f64>();
    if weight <= 0.0 {
        return PatchStats { weight, mean: 0.0, variance: 0.0 };
    }
    let mean = (s.reduce_add(wv) as f64 + dot_scalar(&vals[body..], &w[body..])) / weight;
    let m = s.splat(mean as f32);
    let mut ss = s.splat(0.0);
    for k in (0..body).step_by(S::LANES) {
        let d = s.load(&vals[k..]) - m;
        ss = s.mul_add(s.load(&w[k..]) * d, d, ss);
    }
    let tail: f64 = (body..n).map(|k| w[k] as f64 * (vals[k] as f64 - mean).powi(2)).sum();
    PatchStats { weight, mean, variance: (s.reduce_add(ss) as f64 + tail) / weight }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn stats_match_scalar_reference() {
        let mut rng = rng(50);
        for (isa, &n) in paths_and_lengths() {
            let v = uniform_vec(&mut rng, n, 100.0, 140.0);
            let w: Vec<f32> = (0..n).map(|k| if k % 4 == 1 { 0.0 } else { 1.0 }).collect();
            let (a, b) = (patch_stats_on(isa, &v, &w), patch_stats_scalar(&v, &w));
            assert_close_reduction(a.weight, b.weight, b.weight, 1e-6, "weight");
            assert_close_reduction(a.mean, b.mean, b.mean.abs(), 1e-5, "mean");
            assert_close_reduction(a.variance, b.variance, b.variance, 1e-4, "variance");
        }
    }

    #[test]
    fn constant_patch_has_zero_variance() {
        let v = vec![42.0f32; 100];
        let w = vec![1.0f32; 100];
        let s = patch_stats(&v, &w);
        assert_eq!(s.weight, 100.0);
        assert!((s.mean - 42.0).abs() < 1e-9);
        assert!(s.variance.abs() < 1e-9);
        assert_eq!(patch_stats(&[], &[]).weight, 0.0);
    }
}
