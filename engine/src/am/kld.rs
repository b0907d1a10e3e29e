//! KLD, the negated Kullback-Leibler divergence of the two patches' intensity distributions
//! (MTF; spec `appearance-models.md` §15, excluded from the thesis's study because it is weak
//! with high-DOF SSMs): the cubic B-spline Parzen marginals of MI (`am::mi`, partition of unity),
//! pre-seeded as the margins of MI's joint histogram (`L s` counts a bin, `Z = P + s L²`):
//!
//! ```text
//! P_t(i) = (L s + Σ_k ψ(i − v_tk)) / Z,   P_0(i) = (L s + Σ_k ψ(i − v_0k)) / Z
//! f = −Σ_i P_t(i) log(P_t(i) / P_0(i)) ≤ 0        (MTF returns +KL: a sign slip, spec §15)
//! ∂f/∂v_tk = −Σ_i ∂ψ_i(v_tk)/Z log(P_t(i)/P_0(i)),   ∂f/∂v_0k = Σ_i ∂ψ_i(v_0k)/Z P_t(i)/P_0(i)
//! ```
//! (the `+1` of the current gradient sums to 0 under partition of unity). The p-space Hessians
//! are exact, with `G_t(i) = Σ_k ∂ψ_i(v_tk)/Z J_k` and `G_0` alike:
//! ```text
//! H_t = −Σ_i G_t(i) G_t(i)ᵀ / P_t(i) − Σ_k (Σ_i ∂²ψ_i(v_tk)/Z log(P_t(i)/P_0(i))) J_k J_kᵀ
//! H_0 = −Σ_i P_t(i) G_0(i) G_0(i)ᵀ / P_0(i)² + Σ_k (Σ_i ∂²ψ_i(v_0k)/Z P_t(i)/P_0(i)) J_k J_kᵀ
//! ```
//! `f(I, I) = 0` is the maximum, but it is reached by every warp that keeps the patch's
//! histogram, which is why the model is weak. The self Hessian is the current one at
//! `I_t = I_0`.
use super::ccre::add_outer;
use super::mi::{scale, Support};
use crate::error::{Error, Result};

/// The two marginals of a pair and the pixels' supports.
pub(super) struct Marginals {
    z: f64,
    pt: Vec<f64>,
    p0: Vec<f64>,
    st: Vec<Support>,
    s0: Vec<Support>,
}

impl Marginals {
    pub fn new(i0: &[f64], it: &[f64], bins: usize, seed: f64) -> Result<Self> {
        if !((4..=256).contains(&bins) && seed.is_finite() && seed > 0.0) {
            return Err(Error::Config(format!("kld: {bins} bins (4 to 256) and pre-seed {seed} (> 0)")));
        }
        let l = bins;
        let st: Vec<Support> = it.iter().map(|&x| Support::of(x, l)).collect();
        let s0: Vec<Support> = i0.iter().map(|&x| Support::of(x, l)).collect();
        let z = it.len() as f64 + seed * (l * l) as f64;
        let hist = |s: &[Support]| {
            let mut h = vec![seed * l as f64; l];
            for p in s {
                for (y, w) in p.w.iter().enumerate() {
                    h[p.first + y] += w;
                }
            }
            h.iter().map(|v| v / z).collect::<Vec<f64>>()
        };
        Ok(Self { z, pt: hist(&st), p0: hist(&s0), st, s0 })
    }

    pub fn f(&self) -> f64 {
        -self.pt.iter().zip(&self.p0).map(|(a, b)| a * (a / b).ln()).sum::<f64>()
    }

    /// `∂f/∂I_t` (raw intensity units).
    pub fn gradient_t(&self, out: &mut [f64]) {
        let m = scale(self.pt.len());
        for (o, a) in out.iter_mut().zip(&self.st) {
            let g: f64 = (0..4).map(|y| a.dw[y] * (self.pt[a.first + y] / self.p0[a.first + y]).ln()).sum();
            *o = -m * g / self.z;
        }
    }

    /// `∂f/∂I_0` (raw intensity units).
    pub fn gradient_0(&self, out: &mut [f64]) {
        let m = scale(self.pt.len());
        for (o, b) in out.iter_mut().zip(&self.s0) {
            let g: f64 = (0..4).map(|y| b.dw[y] * self.pt[b.first + y] / self.p0[b.first + y]).sum();
            *o = m * g / self.z;
        }
    }

    /// The exact p-space Hessian along `I_t(p)` (`template` false) or `I_0(p)` (`template`
    /// true) with pixel Jacobian `j` (module docs).
    pub fn hessian(&self, template: bool, j: &[f64], dof: usize, out: &mut [f64]) {
        let (l, m) = (self.pt.len(), scale(self.pt.len()));
        let np = j.len() / dof;
        let s = if template { &self.s0 } else { &self.st };
        let mut g = vec![0.0; l * dof];
        out.iter_mut().for_each(|v| *v = 0.0);
        for (k, a) in s.iter().enumerate().take(np) {
            let mut c = 0.0;
            for y in 0..4 {
                let i = a.first + y;
                let d = m * a.dw[y] / self.z;
                for r in 0..dof {
                    g[i * dof + r] += d * j[r * np + k];
                }
                let ratio = self.pt[i] / self.p0[i];
                c += m * m * a.d2w[y] / self.z * if template { ratio } else { -ratio.ln() };
            }
            add_outer(out, dof, c, |r| j[r * np + k], |r| j[r * np + k]);
        }
        for i in 0..l {
            let w = if template { -self.pt[i] / (self.p0[i] * self.p0[i]) } else { -1.0 / self.pt[i] };
            let gi = &g[i * dof..(i + 1) * dof];
            add_outer(out, dof, w, |r| gi[r], |r| gi[r]);
        }
    }
}
