//! Evaluation metrics (thesis §8.2; `evaluation.md` §2): the alignment error `E_AL` (Eq. 8.1),
//! the success rate, the success-rate curve over `t_p ∈ [0, 20]` and its area (the number in
//! the thesis's legends), the subsequence protocol's start frames (§8.2, `evaluation.md` §1.3)
//! and the constants of the failure tests (§2.4, §2.5).

use crate::geometry::Quad;

/// `E_AL = ¼ Σ_k ‖c_k(track) − c_k(gt)‖` (thesis Eq. 8.1). A missing estimate (failed frame)
/// gives `+∞`, which never counts as a success.
pub fn alignment_error(track: Option<&Quad>, gt: &Quad) -> f64 {
    match track {
        Some(q) if q.is_finite() => q.alignment_error(gt),
        _ => f64::INFINITY,
    }
}

/// Success rate `|{f : E_AL(f) < t_p}| / |F|` (thesis §8.2.2; strict `<` as in the thesis).
/// Returns 0 for an empty set.
pub fn success_rate(errors: &[f64], threshold: f64) -> f64 {
    if errors.is_empty() {
        return 0.0;
    }
    errors.iter().filter(|&&e| e < threshold).count() as f64 / errors.len() as f64
}

/// The error given to a frame that cannot be scored as tracked: the tracker reported a failure,
/// or the frame comes after the unrecoverable-failure cut-off (MTF's `overflow_err` and
/// `invalid_tracker_state`, `evaluation.md` §1.2, §2.4). It exceeds every threshold.
pub const FAILED_ERROR: f64 = 1e3;

/// An error as the evaluation scores it: capped at [`FAILED_ERROR`], which also stands for a
/// missing or non-finite estimate (a lost frame).
pub fn scored_error(e: f64) -> f64 {
    if e.is_finite() {
        e.min(FAILED_ERROR)
    } else {
        FAILED_ERROR
    }
}

/// The re-initialisation test's failure threshold on `E_AL`, pixels (thesis §8.2.3).
pub const REINIT_THRESHOLD: f64 = 20.0;

/// Frames skipped after a failure before the tracker is re-initialised from ground truth.
pub const REINIT_SKIP: usize = 5;

/// Starting frames per sequence in the subsequence protocol.
pub const SUBSEQUENCES: usize = 10;

/// Number of thresholds of the success-rate curve.
pub const CURVE_POINTS: usize = 100;

/// The thresholds of the success-rate curve, `linspace(0, 20, 100)` as in MTF's scripts.
pub fn curve_thresholds() -> [f64; CURVE_POINTS] {
    std::array::from_fn(|k| 20.0 * k as f64 / (CURVE_POINTS - 1) as f64)
}

/// The success-rate curve: `sr[k] = |{f : E_AL(f) ≤ t_k}| / |F|` at the thresholds of
/// [`curve_thresholds`] (`≤`, as MTF's plotting code has it). `errors` pools the frames of all
/// sequences (frame-weighted, `evaluation.md` §2.2). All zeros for an empty set.
pub fn success_curve(errors: &[f64]) -> [f64; CURVE_POINTS] {
    let mut sorted: Vec<f64> = errors.iter().map(|e| if e.is_nan() { f64::INFINITY } else { *e }).collect();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len().max(1) as f64;
    curve_thresholds().map(|t| sorted.partition_point(|&e| e <= t) as f64 / n)
}

/// The area under a success-rate curve as the thesis's legends give it: the trapezoidal
/// integral over the thresholds `t ≥ 1` (MTF's `trapz(err_thr(err_thr >= 1), SR)`), at most
/// `≈ 19`; the mean success rate over `t ∈ [1, 20]` is `area / 19`.
pub fn curve_area(curve: &[f64; CURVE_POINTS]) -> f64 {
    let t = curve_thresholds();
    let first = t.iter().position(|&x| x >= 1.0).expect("thresholds reach 20");
    (first..CURVE_POINTS - 1).map(|k| 0.5 * (curve[k] + curve[k + 1]) * (t[k + 1] - t[k])).sum()
}

/// The start frames (0-based) of the subsequence protocol for a sequence of `n_frames`:
/// `gap = max(⌊(N − 1)/10⌋, 1)`, starts `0, gap, …, 9·gap`, keeping those that leave at least
/// one frame to track (`evaluation.md` §1.3).
pub fn subsequence_starts(n_frames: usize) -> Vec<usize> {
    let gap = (n_frames.saturating_sub(1) / SUBSEQUENCES).max(1);
    (0..SUBSEQUENCES).map(|k| k * gap).filter(|&s| s + 1 < n_frames).collect()
}

/// Mean of the finite errors (`None` when there is none).
pub fn mean_finite(errors: &[f64]) -> Option<f64> {
    let f: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
    (!f.is_empty()).then(|| f.iter().sum::<f64>() / f.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn success_rate_is_strict_and_counts_failures() {
        let e = [0.5, 2.0, 1.99, f64::INFINITY];
        assert_eq!(success_rate(&e, 2.0), 0.5);
        assert_eq!(success_rate(&[], 2.0), 0.0);
        assert_eq!(mean_finite(&e), Some((0.5 + 2.0 + 1.99) / 3.0));
        let q = Quad::from_rect(0.0, 0.0, 1.0, 1.0);
        assert_eq!(alignment_error(None, &q), f64::INFINITY);
        assert_eq!(alignment_error(Some(&q), &q), 0.0);
    }

    #[test]
    fn curve_and_area_match_hand_computed_values() {
        let t = curve_thresholds();
        assert_eq!((t[0], t[99]), (0.0, 20.0));
        assert!((t[1] - 20.0 / 99.0).abs() < 1e-15);
        // Every frame perfect: SR 1 everywhere, area = 20 − t[5] = 20 − 100/99.
        let c = success_curve(&[0.0, 0.0]);
        assert!(c.iter().all(|&v| v == 1.0));
        assert!((curve_area(&c) - (20.0 - 100.0 / 99.0)).abs() < 1e-12);
        // Every frame failed: area 0.
        assert_eq!(curve_area(&success_curve(&[FAILED_ERROR, f64::INFINITY, f64::NAN])), 0.0);
        // Half the frames at exactly t[50] (≈ 10.10 px, counted there: ≤), half failed.
        let c = success_curve(&[t[50], FAILED_ERROR]);
        assert_eq!((c[49], c[50], c[99]), (0.0, 0.5, 0.5));
        // Area by hand: SR 0.5 from t[50] to 20, and the ramp from t[49] to t[50] contributes
        // half a step at 0.25.
        let step = 20.0 / 99.0;
        let expected = 0.5 * (99 - 50) as f64 * step + 0.25 * step;
        assert!((curve_area(&c) - expected).abs() < 1e-12, "{} vs {expected}", curve_area(&c));
        // Errors uniform over [0, 20): the mean SR over [1, 20] is about 1/2 of the maximum.
        let e: Vec<f64> = (0..20000).map(|i| i as f64 * 0.001).collect();
        let a = curve_area(&success_curve(&e));
        assert!((a - (20.0f64.powi(2) - (100.0f64 / 99.0).powi(2)) / 40.0).abs() < 0.01, "{a}");
        assert_eq!(success_curve(&[]), [0.0; CURVE_POINTS]);
    }

    #[test]
    fn subsequence_starts_follow_the_mtf_script() {
        assert_eq!(subsequence_starts(401), (0..10).map(|k| k * 40).collect::<Vec<_>>());
        assert_eq!(subsequence_starts(50), vec![0, 4, 8, 12, 16, 20, 24, 28, 32, 36]);
        assert_eq!(subsequence_starts(5), vec![0, 1, 2, 3]);
        assert_eq!(subsequence_starts(1), Vec::<usize>::new());
    }
}
