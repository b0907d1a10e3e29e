//! SSD (thesis §5.1.1): `f = −½ Σ (I_t − I_0)²`, `∂f/∂I_t = I_0 − I_t`, `∂²f/∂I_t² = −I`.

pub(super) fn f(i0: &[f64], it: &[f64]) -> f64 {
    -0.5 * i0.iter().zip(it).map(|(a, b)| (b - a) * (b - a)).sum::<f64>()
}

pub(super) fn df_dit(i0: &[f64], it: &[f64], out: &mut [f64]) {
    out.iter_mut().zip(i0.iter().zip(it)).for_each(|(o, (a, b))| *o = a - b);
}

/// `−Jᵀ J`.
pub(super) fn neg_jtj(j: &[f64], dof: usize, p: usize, out: &mut [f64]) {
    for a in 0..dof {
        for b in 0..dof {
            out[a * dof + b] = -(0..p).map(|k| j[a * p + k] * j[b * p + k]).sum::<f64>();
        }
    }
}
