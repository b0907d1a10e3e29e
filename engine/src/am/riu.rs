//! RIU, ratio image uniformity (thesis §5.2.6, with the spec's corrected derivatives; the
//! thesis's Eq. 5.73-5.76 lose a sign and a factor `P` on the `f ∂R̄/∂R_k` term):
//!
//! ```text
//! R_k = (I_t,k + C)/(I_0,k + C),  m = mean(R),  c_k = R_k − m,  f = −(1/P) Σ c_k² / m   (f* = 0)
//! g_k = ∂f/∂R_k = −(2 c_k + f)/(P m),   ∂²f/∂R² = −(1/(P m)) [2 P_c + g 1ᵀ + 1 gᵀ]
//! ∂f/∂I_t = g ⊙ 1/(I_0 + C),            ∂²f/∂I_t² = D_t (∂²f/∂R²) D_t,  D_t = diag(1/(I_0 + C))
//! ∂f/∂I_0 = g ⊙ (−R/(I_0 + C)),         ∂²f/∂I_0² = D_0 (∂²f/∂R²) D_0 + diag(g ⊙ 2R/(I_0 + C)²)
//! ```
//! RIU is not symmetric: `I_0` is the template.

pub(super) struct Ratio {
    pub f: f64,
    r: Vec<f64>,
    g: Vec<f64>,
    m: f64,
    /// `1/(I_0 + C)`.
    inv0: Vec<f64>,
}

impl Ratio {
    pub fn new(i0: &[f64], it: &[f64], c: f64) -> Self {
        let p = it.len() as f64;
        let inv0: Vec<f64> = i0.iter().map(|v| 1.0 / (v + c)).collect();
        let r: Vec<f64> = it.iter().zip(&inv0).map(|(t, d)| (t + c) * d).collect();
        let m = r.iter().sum::<f64>() / p;
        let f = -r.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / p / m;
        let g = r.iter().map(|x| -(2.0 * (x - m) + f) / (p * m)).collect();
        Self { f, r, g, m, inv0 }
    }

    pub fn df_dit(&self, out: &mut [f64]) {
        out.iter_mut().enumerate().for_each(|(k, o)| *o = self.g[k] * self.inv0[k]);
    }

    pub fn df_di0(&self, out: &mut [f64]) {
        out.iter_mut().enumerate().for_each(|(k, o)| *o = -self.g[k] * self.r[k] * self.inv0[k]);
    }

    /// `Kᵀ (∂²f/∂R²) K` with `K = diag(dr) J`.
    fn contract(&self, dr: &[f64], j: &[f64], dof: usize, out: &mut [f64]) {
        let n = self.r.len();
        let p = n as f64;
        let kk = |s: usize, k: usize| dr[k] * j[s * n + k];
        let one: Vec<f64> = (0..dof).map(|s| (0..n).map(|k| kk(s, k)).sum()).collect();
        let kg: Vec<f64> = (0..dof).map(|s| (0..n).map(|k| kk(s, k) * self.g[k]).sum()).collect();
        for a in 0..dof {
            for b in 0..dof {
                let ktk: f64 = (0..n).map(|k| kk(a, k) * kk(b, k)).sum();
                out[a * dof + b] =
                    -(2.0 * (ktk - one[a] * one[b] / p) + kg[a] * one[b] + one[a] * kg[b]) / (p * self.m);
            }
        }
    }

    pub fn hessian_t(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        self.contract(&self.inv0, j, dof, out);
    }

    pub fn hessian_0(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let n = self.r.len();
        let d0: Vec<f64> = (0..n).map(|k| -self.r[k] * self.inv0[k]).collect();
        self.contract(&d0, j, dof, out);
        for a in 0..dof {
            for b in 0..dof {
                out[a * dof + b] += (0..n)
                    .map(|k| self.g[k] * 2.0 * self.r[k] * self.inv0[k] * self.inv0[k] * j[a * n + k] * j[b * n + k])
                    .sum::<f64>();
            }
        }
    }
}
