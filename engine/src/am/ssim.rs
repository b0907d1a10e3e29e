//! SSIM over the whole patch (thesis §5.2.4, spec §8.1) with `α = β = γ = 1`, `C3 = C2/2`:
//!
//! ```text
//! a = 2μ_tμ_0 + C1,  b = 2σ_t0 + C2,  c = μ_t² + μ_0² + C1,  d = σ_t² + σ_0² + C2,  f = ab/(cd)
//! ∂f/∂I_t = (2/(cd)) [ (μ_0 b − f μ_t d)/P · 1 + (a Ī_0 − f c Ī_t)/(P−1) ]
//! ∂²f/∂I_t² = (g'' − f h'' − f'ᵀh' − h'ᵀf') / h,   g = ab, h = cd     (spec's clean form; the
//!             thesis's Eq. 5.58-5.63 is garbled)
//! ```
//! Means use `1/P`, (co)variances `1/(P−1)`.

pub(super) struct Stats {
    pub f: f64,
    mu_t: f64,
    mu_0: f64,
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    bar_t: Vec<f64>,
    bar_0: Vec<f64>,
}

impl Stats {
    pub fn new(i0: &[f64], it: &[f64], c1: f64, c2: f64) -> Self {
        let p = it.len() as f64;
        let (mu_t, mu_0) = (it.iter().sum::<f64>() / p, i0.iter().sum::<f64>() / p);
        let bar_t: Vec<f64> = it.iter().map(|v| v - mu_t).collect();
        let bar_0: Vec<f64> = i0.iter().map(|v| v - mu_0).collect();
        let var = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>() / (p - 1.0);
        let cov = bar_t.iter().zip(&bar_0).map(|(x, y)| x * y).sum::<f64>() / (p - 1.0);
        let (a, b) = (2.0 * mu_t * mu_0 + c1, 2.0 * cov + c2);
        let (c, d) = (mu_t * mu_t + mu_0 * mu_0 + c1, var(&bar_t) + var(&bar_0) + c2);
        Self { f: a * b / (c * d), mu_t, mu_0, a, b, c, d, bar_t, bar_0 }
    }

    pub fn df_dit(&self, out: &mut [f64]) {
        let p = self.bar_t.len() as f64;
        let k = 2.0 / (self.c * self.d);
        let k1 = k * (self.mu_0 * self.b - self.f * self.mu_t * self.d) / p;
        for (i, o) in out.iter_mut().enumerate() {
            *o = k1 + k * (self.a * self.bar_0[i] - self.f * self.c * self.bar_t[i]) / (p - 1.0);
        }
    }

    /// `Jᵀ (∂²f/∂I_t²) J`.
    pub fn hessian_t(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let n = self.bar_t.len();
        let p = n as f64;
        let proj = |v: &dyn Fn(usize) -> f64| -> Vec<f64> {
            (0..dof).map(|s| (0..n).map(|k| j[s * n + k] * v(k)).sum()).collect()
        };
        let one = proj(&|_| 1.0);
        let mut fp = vec![0.0; n];
        self.df_dit(&mut fp);
        let ja: Vec<f64> = one.iter().map(|v| v * 2.0 * self.mu_0 / p).collect();
        let jb = proj(&|k| 2.0 * self.bar_0[k] / (p - 1.0));
        let jc: Vec<f64> = one.iter().map(|v| v * 2.0 * self.mu_t / p).collect();
        let jd = proj(&|k| 2.0 * self.bar_t[k] / (p - 1.0));
        let jf = proj(&|k| fp[k]);
        let jh: Vec<f64> = (0..dof).map(|s| self.d * jc[s] + self.c * jd[s]).collect();
        let h = self.c * self.d;
        for x in 0..dof {
            for y in 0..dof {
                let jtj: f64 = (0..n).map(|k| j[x * n + k] * j[y * n + k]).sum();
                let g2 = ja[x] * jb[y] + jb[x] * ja[y];
                let h2 = self.d * 2.0 / (p * p) * one[x] * one[y]
                    + jc[x] * jd[y]
                    + jd[x] * jc[y]
                    + self.c * 2.0 / (p - 1.0) * (jtj - one[x] * one[y] / p);
                out[x * dof + y] = (g2 - self.f * h2 - jf[x] * jh[y] - jh[x] * jf[y]) / h;
            }
        }
    }
}
