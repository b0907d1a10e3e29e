//! NCC (thesis §5.2.1, with the spec's erratum to Eq. 5.20):
//!
//! ```text
//! Ī = I − μ·1,  b = ‖Ī_t‖,  c = ‖Ī_0‖,  î = Ī/‖Ī‖,  f = î_0 · î_t
//! ∂f/∂I_t   = (î_0 − f î_t) / b
//! ∂²f/∂I_t² = P_c (1/b²) [ −f I − î_0 î_tᵀ − î_t î_0ᵀ + 3f î_t î_tᵀ ] P_c
//! ```
//! In p-space, with `J̃ = P_c J / b` (column means removed):
//! `H = −f J̃ᵀJ̃ − (J̃ᵀî_t)(î_0ᵀJ̃) − (J̃ᵀî_0)(î_tᵀJ̃) + 3f (J̃ᵀî_t)(î_tᵀJ̃)`.
//! ZNCC with population σ is `P (f − 1)`, so its derivatives are `P` times these.
use crate::error::{Error, Result};

/// Mean and centred norm `‖I − μ‖` of a patch; an error for a constant patch.
pub(super) fn centre(i: &[f64]) -> Result<(f64, f64)> {
    let mean = i.iter().sum::<f64>() / i.len() as f64;
    let norm = i.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>().sqrt();
    // A NaN norm fails too.
    if norm.is_nan() || norm <= 1e-12 * (1.0 + mean.abs()) * (i.len() as f64).sqrt() {
        return Err(Error::Textureless("a constant patch has no normalised cross-correlation".into()));
    }
    Ok((mean, norm))
}

/// The normalised patches of a pair.
pub(super) struct Pair {
    pub f: f64,
    /// `‖Ī_t‖`.
    b: f64,
    i0h: Vec<f64>,
    ith: Vec<f64>,
}

impl Pair {
    pub fn new(i0: &[f64], it: &[f64]) -> Result<Self> {
        let ((m0, c), (mt, b)) = (centre(i0)?, centre(it)?);
        let i0h: Vec<f64> = i0.iter().map(|v| (v - m0) / c).collect();
        let ith: Vec<f64> = it.iter().map(|v| (v - mt) / b).collect();
        let f = i0h.iter().zip(&ith).map(|(a, b)| a * b).sum();
        Ok(Self { f, b, i0h, ith })
    }

    pub fn df_dit(&self, out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = (self.i0h[k] - self.f * self.ith[k]) / self.b;
        }
    }

    pub fn hessian_t(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let p = self.ith.len();
        // J̃ = P_c J / b, column by column.
        let jt: Vec<f64> = (0..dof)
            .flat_map(|s| {
                let col = &j[s * p..(s + 1) * p];
                let mean = col.iter().sum::<f64>() / p as f64;
                col.iter().map(move |v| (v - mean) / self.b)
            })
            .collect();
        let dotv = |s: usize, v: &[f64]| (0..p).map(|k| jt[s * p + k] * v[k]).sum::<f64>();
        let ut: Vec<f64> = (0..dof).map(|s| dotv(s, &self.ith)).collect();
        let u0: Vec<f64> = (0..dof).map(|s| dotv(s, &self.i0h)).collect();
        for a in 0..dof {
            for c in 0..dof {
                let jtj: f64 = (0..p).map(|k| jt[a * p + k] * jt[c * p + k]).sum();
                out[a * dof + c] = -self.f * jtj - ut[a] * u0[c] - u0[a] * ut[c] + 3.0 * self.f * ut[a] * ut[c];
            }
        }
    }
}
