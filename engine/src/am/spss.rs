//! SPSS, the sum of pixel-wise SSIM (thesis §5.2.5, spec §8.2): SSIM on 1×1 windows,
//! `f = Σ_k (2 I_t I_0 + C1)/(I_t² + I_0² + C1)`, `f* = P`. Derivatives (with the spec's erratum
//! to Eq. 5.67, coefficient 2 not 3):
//!
//! ```text
//! f'_k  = 2 (I_0 − I_t f_k) / den_k,      f''_k = −2 (f_k + 2 I_t f'_k) / den_k     (diagonal)
//! ```

fn terms(i0: f64, it: f64, c1: f64) -> (f64, f64, f64) {
    let den = it * it + i0 * i0 + c1;
    let fk = (2.0 * it * i0 + c1) / den;
    let d1 = 2.0 * (i0 - it * fk) / den;
    let d2 = -2.0 * (fk + 2.0 * it * d1) / den;
    (fk, d1, d2)
}

pub(super) fn f(i0: &[f64], it: &[f64], c1: f64) -> f64 {
    i0.iter().zip(it).map(|(a, b)| terms(*a, *b, c1).0).sum()
}

pub(super) fn df_dit(i0: &[f64], it: &[f64], c1: f64, out: &mut [f64]) {
    out.iter_mut().zip(i0.iter().zip(it)).for_each(|(o, (a, b))| *o = terms(*a, *b, c1).1);
}

/// `Jᵀ diag(f'') J`.
pub(super) fn hessian_t(i0: &[f64], it: &[f64], c1: f64, j: &[f64], dof: usize, out: &mut [f64]) {
    let n = it.len();
    let w: Vec<f64> = (0..n).map(|k| terms(i0[k], it[k], c1).2).collect();
    for a in 0..dof {
        for b in 0..dof {
            out[a * dof + b] = (0..n).map(|k| w[k] * j[a * n + k] * j[b * n + k]).sum();
        }
    }
}
