//! The cubic B-spline Parzen window of the histogram appearance models (MI, CCRE, and the
//! B-spline option of the SCV family): spec `appearance-models.md` §3.1, thesis Eq. 5.25-5.31
//! and 5.39-5.41, with the errata found there.
//!
//! ```text
//! ψ(s)   = (2 − |s|)³ / 6                 1 ≤ |s| < 2
//!        = 2/3 − s² + |s|³ / 2            |s| < 1
//! ψ'(s)  = −(2 − |s|)² / 2 · sgn s        1 ≤ |s| < 2      (ERRATUM T5.28: the thesis drops the sign)
//!        = −2s + (3/2) s |s|              |s| < 1          (ERRATUM T5.28: no constant 4)
//! ψ''(s) = 2 − |s|                        1 ≤ |s| < 2
//!        = 3|s| − 2                       |s| < 1
//! ψ*(s)  = ∫_s^∞ ψ(z) dz                  a piecewise quartic from 1 (s ≤ −2) to 0 (s ≥ 2)
//! ```
//!
//! With `s = b − v` for a bin `b` and a pixel value `v`, `∂ψ(b − v)/∂v = −ψ'(b − v)` and
//! `∂ψ*(b − v)/∂v = +ψ(b − v)` (ERRATUM, the text after T5.41 gives −ψ). A value `v` in
//! `[1, L − 2]` (the partition-of-unity normalisation) has its weights on the four bins
//! `⌊v⌋ − 1 ..= ⌊v⌋ + 2`, and they sum to 1.

/// ψ(s), the cubic B-spline: 2/3 at 0, support (−2, 2), integral 1.
pub fn psi(s: f64) -> f64 {
    let a = s.abs();
    if a < 1.0 {
        2.0 / 3.0 - s * s + a * a * a / 2.0
    } else if a < 2.0 {
        (2.0 - a).powi(3) / 6.0
    } else {
        0.0
    }
}

/// ψ'(s), the derivative of [`psi`] (the spec's corrected form).
pub fn dpsi(s: f64) -> f64 {
    let a = s.abs();
    if a < 1.0 {
        -2.0 * s + 1.5 * s * a
    } else if a < 2.0 {
        -(2.0 - a).powi(2) / 2.0 * s.signum()
    } else {
        0.0
    }
}

/// ψ''(s), the second derivative of [`psi`].
pub fn d2psi(s: f64) -> f64 {
    let a = s.abs();
    if a < 1.0 {
        3.0 * a - 2.0
    } else if a < 2.0 {
        2.0 - a
    } else {
        0.0
    }
}

/// ψ*(s) = ∫_s^∞ ψ(z) dz, the cumulative ("residual") B-spline of CCRE: 1 for s ≤ −2, 1/2 at
/// 0, 0 for s ≥ 2; a piecewise quartic (the thesis's "quintic" is a misnomer).
pub fn psi_cum(s: f64) -> f64 {
    if s <= -2.0 {
        1.0
    } else if s <= -1.0 {
        1.0 - (2.0 + s).powi(4) / 24.0
    } else if s <= 0.0 {
        0.5 - 2.0 * s / 3.0 + s.powi(3) / 3.0 + s.powi(4) / 8.0
    } else if s <= 1.0 {
        0.5 - 2.0 * s / 3.0 + s.powi(3) / 3.0 - s.powi(4) / 8.0
    } else if s < 2.0 {
        (2.0 - s).powi(4) / 24.0
    } else {
        0.0
    }
}

/// The support of a pixel value `v` (bin units): its first bin `⌊v⌋ − 1` and, for the four
/// bins `b` from there, the weights `ψ(b − v)`, their derivatives `∂/∂v = −ψ'(b − v)` and
/// second derivatives `∂²/∂v² = ψ''(b − v)`. The first bin may be negative or the last past
/// `L − 1` when `v` is outside `[1, L − 2]`, and at `v = L − 2` exactly the fourth bin is `L`
/// with weight 0: the caller clamps the bins to `0..L` (spec §3.2).
pub fn support(v: f64) -> (i64, [f64; 4], [f64; 4], [f64; 4]) {
    let first = v.floor() as i64 - 1;
    let s = |i: usize| (first + i as i64) as f64 - v;
    let w = std::array::from_fn(|i| psi(s(i)));
    let dw = std::array::from_fn(|i| -dpsi(s(i)));
    let d2w = std::array::from_fn(|i| d2psi(s(i)));
    (first, w, dw, d2w)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points that avoid the knots (where the second derivative has kinks).
    fn samples() -> impl Iterator<Item = f64> {
        (0..400).map(|i| -2.3 + 4.6 * (i as f64 + 0.37) / 400.0).filter(|s| (s.round() - s).abs() > 1e-3)
    }

    #[test]
    fn derivatives_match_central_differences() {
        let h = 1e-6;
        for s in samples() {
            let fd = (psi(s + h) - psi(s - h)) / (2.0 * h);
            assert!((fd - dpsi(s)).abs() < 1e-8, "ψ'({s}): {} against {fd}", dpsi(s));
            let fd2 = (dpsi(s + h) - dpsi(s - h)) / (2.0 * h);
            assert!((fd2 - d2psi(s)).abs() < 1e-6, "ψ''({s}): {} against {fd2}", d2psi(s));
            // dψ*/ds = −ψ.
            let fdc = (psi_cum(s + h) - psi_cum(s - h)) / (2.0 * h);
            assert!((fdc + psi(s)).abs() < 1e-8, "ψ*'({s}): {fdc} against −ψ = {}", -psi(s));
        }
    }

    #[test]
    fn the_errata_hold() {
        // T5.28 prints (4 − 12s ∓ 9s²)/6 on |s| < 1: at s = 0 the slope is 0, not 2/3.
        assert_eq!(dpsi(0.0), 0.0);
        assert!((dpsi(0.5) - (-12.0 * 0.5 + 9.0 * 0.25) / 6.0).abs() < 1e-15);
        // On 1 < s < 2 the slope is negative (the thesis drops the sign).
        assert!(dpsi(1.5) < 0.0 && dpsi(-1.5) > 0.0);
        // ∂ψ*(b − v)/∂v = +ψ(b − v), not −ψ.
        let (b, v, h) = (3.0, 2.4, 1e-6);
        let d = (psi_cum(b - (v + h)) - psi_cum(b - (v - h))) / (2.0 * h);
        assert!((d - psi(b - v)).abs() < 1e-8, "{d} against {}", psi(b - v));
        assert_eq!((psi_cum(-2.0), psi_cum(0.0), psi_cum(2.0)), (1.0, 0.5, 0.0));
    }

    #[test]
    fn weights_are_a_partition_of_unity_and_psi_integrates_to_one() {
        for k in 0..=700 {
            let v = 1.0 + 6.0 * k as f64 / 700.0; // [1, L − 2] for L = 9
            let (first, w, dw, d2w) = support(v);
            // Inside 0..=8, but for a zero weight on bin 9 at v = 7 exactly.
            assert!(
                first >= 0 && (first + 3 <= 8 || (first + 3 == 9 && w[3] == 0.0)),
                "v {v}: bins {first}..={}",
                first + 3
            );
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-14, "v {v}: Σψ = {}", w.iter().sum::<f64>());
            // The weights' derivatives sum to 0: the total mass does not move.
            assert!(dw.iter().sum::<f64>().abs() < 1e-14 && d2w.iter().sum::<f64>().abs() < 1e-13, "v {v}");
            // No weight is lost outside the four bins.
            assert_eq!(psi(first as f64 - 1.0 - v), 0.0);
            assert_eq!(psi(first as f64 + 4.0 - v), 0.0);
        }
        let n = 40_000;
        let integral: f64 = (0..n).map(|i| psi(-2.0 + 4.0 * (i as f64 + 0.5) / n as f64) * 4.0 / n as f64).sum();
        assert!((integral - 1.0).abs() < 1e-8, "∫ψ = {integral}");
        // Continuity at the knots.
        for k in [-2.0, -1.0, 0.0, 1.0, 2.0f64] {
            for f in [psi, dpsi, psi_cum] {
                assert!((f(k - 1e-12) - f(k + 1e-12)).abs() < 1e-9, "a jump at {k}");
            }
        }
    }
}
