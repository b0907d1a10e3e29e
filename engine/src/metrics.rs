//! Evaluation metrics (thesis §8.2): the alignment error `E_AL` (Eq. 8.1) and the success rate.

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
}
