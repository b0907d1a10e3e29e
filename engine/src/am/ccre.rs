//! CCRE, the cross cumulative residual entropy (thesis §5.2.3, Wang et al.; spec
//! `appearance-models.md` §3.1-3.2, §7), on the joint histogram of the current patch's
//! cumulative B-spline `ψ*` against the template's Parzen window `ψ`, with partition of unity
//! and pre-seeding (the same normalisation as MI, `am::mi`):
//!
//! ```text
//! P*(i, j) = (s + Σ_k ψ*(i − v_tk) ψ(j − v_0k)) / Z,   Z = P + s L²         (Eq. 5.37)
//! P*_t(i) = Σ_j P*(i, j),  P_0(j) = (L s + Σ_k ψ(j − v_0k)) / Z,  Q(j) = Σ_i P*(i, j)
//! f = Σ_ij P* T,  T(i, j) = log( P*(i, j) / (P*_t(i) P_0(j)) )                  (Eq. 5.36)
//! ∂f/∂v_tk = Σ_ij ψ(i − v_tk) ψ(j − v_0k)/Z · T(i, j)                            (Eq. 5.40-5.41)
//! ∂f/∂v_0k = Σ_j ∂ψ_j(v_0k)/Z · R_k(j),  R_k(j) = Σ_i ψ*(i − v_tk) T(i, j) − Q(j)/P_0(j)   (Eq. 5.47)
//! ```
//! `ψ* = 1` on every bin below a pixel's support (the "true" cumulative histogram, MTF's
//! default), so `P*` is not normalised and `f(I_0, I_0)` is the template's own value, computed
//! at initialisation; CCRE is not symmetric. (The `+1` of Eq. 5.47 sums to 0 under partition
//! of unity, and `P*_t` does not depend on `I_0`.)
//!
//! Both p-space Hessians are exact (they match central differences). Along `I_t`, where `Q`
//! is linear in the values (`Σ_i ψ*(i − v) = v + ½`),
//! ```text
//! H_t = Σ_ij G_ij G_ijᵀ / P* − Σ_i G_t(i) G_t(i)ᵀ / P*_t(i) + Σ_k c_k J_k J_kᵀ,
//! G_ij = Σ_k ψ(i − v_tk) ψ(j − v_0k)/Z J_k,  c_k = Σ_ij (−ψ'(i − v_tk)) ψ(j − v_0k)/Z T(i, j)
//! ```
//! (Eq. 5.42-5.43, with the marginal term exact rather than MTF's `1/P* − 1/P*_t` on each
//! cell). Along `I_0` (Eq. 5.48, derived again: the thesis's `2 ∂P*ᵀ∂P_0` is not symmetric)
//! ```text
//! H_0 = Σ_ij G_ij G_ijᵀ / P* − Σ_j (G_Q(j) G_0(j)ᵀ + G_0(j) G_Q(j)ᵀ) / P_0(j)
//!       + Σ_j Q(j) G_0(j) G_0(j)ᵀ / P_0(j)² + Σ_k d_k J_k J_kᵀ
//! G_ij = Σ_k ψ*(i − v_tk) ∂ψ_j(v_0k)/Z J_k,  G_Q(j) = Σ_i G_ij,  G_0(j) = Σ_k ∂ψ_j(v_0k)/Z J_k,
//! d_k = Σ_j ∂²ψ_j(v_0k)/Z R_k(j)
//! ```
//! The self Hessian is the current one at `I_t = I_0` (thesis, MTF). This reference works on
//! dense `P × L` cumulative weights (`O(P L)`); the batch (`kernels::mutual`) uses suffix sums.
//! Values outside `[0, 255]` are clamped (their derivative is then 0).
use regtrack_kernels::bspline;

use super::mi::{scale, Support};
use crate::error::{Error, Result};

/// The cumulative joint histogram of a pair with its marginals and the pixels' weights.
pub(super) struct Cumulative {
    l: usize,
    z: f64,
    /// `P*(i, j)` at `i L + j` (`i` the current patch's bin, `j` the template's).
    p: Vec<f64>,
    pt: Vec<f64>,
    p0: Vec<f64>,
    q: Vec<f64>,
    /// `T(i, j)`.
    t: Vec<f64>,
    /// Per pixel of `I_t`, on every bin: `ψ*(i − v)`, `∂/∂v = ψ(i − v)`, `∂²/∂v² = −ψ'(i − v)`
    /// (both 0 where the value is clamped), at `k L + i`.
    c: Vec<f64>,
    dc: Vec<f64>,
    d2c: Vec<f64>,
    s0: Vec<Support>,
}

impl Cumulative {
    pub fn new(i0: &[f64], it: &[f64], bins: usize, seed: f64) -> Result<Self> {
        if !((4..=256).contains(&bins) && seed.is_finite() && seed >= 0.0) {
            return Err(Error::Config(format!("ccre: {bins} bins (4 to 256) and pre-seed {seed} (>= 0)")));
        }
        let (l, m, n) = (bins, scale(bins), it.len());
        let top = (l - 2) as f64;
        let (mut c, mut dc, mut d2c) = (vec![0.0; n * l], vec![0.0; n * l], vec![0.0; n * l]);
        for (k, &x) in it.iter().enumerate() {
            let v = m * x + 1.0;
            let inside = if (1.0..=top).contains(&v) { 1.0 } else { 0.0 };
            let v = v.clamp(1.0, top);
            for i in 0..l {
                let s = i as f64 - v;
                c[k * l + i] = bspline::psi_cum(s);
                dc[k * l + i] = inside * bspline::psi(s);
                d2c[k * l + i] = -inside * bspline::dpsi(s);
            }
        }
        let s0: Vec<Support> = i0.iter().map(|&x| Support::of(x, l)).collect();
        let z = n as f64 + seed * (l * l) as f64;
        let mut p = vec![seed; l * l];
        let mut p0 = vec![seed * l as f64; l];
        for (k, b) in s0.iter().enumerate() {
            for (y, wb) in b.w.iter().enumerate() {
                p0[b.first + y] += wb;
                for i in 0..l {
                    p[i * l + b.first + y] += c[k * l + i] * wb;
                }
            }
        }
        p.iter_mut().for_each(|v| *v /= z);
        p0.iter_mut().for_each(|v| *v /= z);
        if p.iter().any(|&v| v <= 0.0) || p0.iter().any(|&v| v <= 0.0) {
            return Err(Error::Textureless(
                "ccre: an empty histogram cell (a pre-seed of 0 needs full histograms)".into(),
            ));
        }
        let pt: Vec<f64> = (0..l).map(|i| p[i * l..(i + 1) * l].iter().sum()).collect();
        let q = (0..l).map(|j| (0..l).map(|i| p[i * l + j]).sum()).collect();
        let t = (0..l * l).map(|x| (p[x] / (pt[x / l] * p0[x % l])).ln()).collect();
        Ok(Self { l, z, p, pt, p0, q, t, c, dc, d2c, s0 })
    }

    pub fn f(&self) -> f64 {
        self.p.iter().zip(&self.t).map(|(p, t)| p * t).sum()
    }

    /// `∂f/∂I_t` (raw intensity units).
    pub fn gradient_t(&self, out: &mut [f64]) {
        let (l, m) = (self.l, scale(self.l));
        for (k, o) in out.iter_mut().enumerate() {
            let b = &self.s0[k];
            let mut g = 0.0;
            for i in 0..l {
                for y in 0..4 {
                    g += self.dc[k * l + i] * b.w[y] * self.t[i * l + b.first + y];
                }
            }
            *o = m * g / self.z;
        }
    }

    /// `R_k(j) = Σ_i ψ*(i − v_tk) T(i, j) − Q(j)/P_0(j)`.
    fn r(&self, k: usize, j: usize) -> f64 {
        let l = self.l;
        (0..l).map(|i| self.c[k * l + i] * self.t[i * l + j]).sum::<f64>() - self.q[j] / self.p0[j]
    }

    /// `∂f/∂I_0` (raw intensity units).
    pub fn gradient_0(&self, out: &mut [f64]) {
        let m = scale(self.l);
        for (k, o) in out.iter_mut().enumerate() {
            let b = &self.s0[k];
            *o = m * (0..4).map(|y| b.dw[y] * self.r(k, b.first + y)).sum::<f64>() / self.z;
        }
    }

    /// The exact p-space Hessian along `I_t(p)` with pixel Jacobian `j` (module docs).
    pub fn hessian_t(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let (l, m) = (self.l, scale(self.l));
        let np = j.len() / dof;
        let mut g = vec![0.0; l * l * dof];
        out.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..np {
            let b = &self.s0[k];
            let mut c_k = 0.0;
            for i in 0..l {
                for y in 0..4 {
                    let cell = i * l + b.first + y;
                    let d = m * self.dc[k * l + i] * b.w[y] / self.z;
                    for s in 0..dof {
                        g[cell * dof + s] += d * j[s * np + k];
                    }
                    c_k += m * m * self.d2c[k * l + i] * b.w[y] / self.z * self.t[cell];
                }
            }
            add_outer(out, dof, c_k, |s| j[s * np + k], |s| j[s * np + k]);
        }
        let mut gt = vec![0.0; l * dof];
        for cell in 0..l * l {
            let gc = &g[cell * dof..(cell + 1) * dof];
            gt[(cell / l) * dof..(cell / l + 1) * dof].iter_mut().zip(gc).for_each(|(a, b)| *a += b);
            add_outer(out, dof, 1.0 / self.p[cell], |s| gc[s], |s| gc[s]);
        }
        for i in 0..l {
            let gi = &gt[i * dof..(i + 1) * dof];
            add_outer(out, dof, -1.0 / self.pt[i], |s| gi[s], |s| gi[s]);
        }
    }

    /// The exact p-space Hessian along `I_0(p)` with pixel Jacobian `j` (module docs).
    pub fn hessian_0(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let (l, m) = (self.l, scale(self.l));
        let np = j.len() / dof;
        let (mut g, mut g0) = (vec![0.0; l * l * dof], vec![0.0; l * dof]);
        out.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..np {
            let b = &self.s0[k];
            let mut d_k = 0.0;
            for y in 0..4 {
                let jb = b.first + y;
                let d = m * b.dw[y] / self.z;
                for s in 0..dof {
                    g0[jb * dof + s] += d * j[s * np + k];
                }
                for i in 0..l {
                    let cell = i * l + jb;
                    for s in 0..dof {
                        g[cell * dof + s] += self.c[k * l + i] * d * j[s * np + k];
                    }
                }
                d_k += m * m * b.d2w[y] / self.z * self.r(k, jb);
            }
            add_outer(out, dof, d_k, |s| j[s * np + k], |s| j[s * np + k]);
        }
        let mut gq = vec![0.0; l * dof];
        for cell in 0..l * l {
            let gc = &g[cell * dof..(cell + 1) * dof];
            gq[(cell % l) * dof..(cell % l + 1) * dof].iter_mut().zip(gc).for_each(|(a, b)| *a += b);
            add_outer(out, dof, 1.0 / self.p[cell], |s| gc[s], |s| gc[s]);
        }
        for jb in 0..l {
            let (a, b) = (&gq[jb * dof..(jb + 1) * dof], &g0[jb * dof..(jb + 1) * dof]);
            let inv = 1.0 / self.p0[jb];
            add_outer(out, dof, -inv, |s| a[s], |s| b[s]);
            add_outer(out, dof, -inv, |s| b[s], |s| a[s]);
            add_outer(out, dof, self.q[jb] * inv * inv, |s| b[s], |s| b[s]);
        }
    }
}

/// `out += w a bᵀ` (`dof × dof`, row-major).
pub(super) fn add_outer(out: &mut [f64], dof: usize, w: f64, a: impl Fn(usize) -> f64, b: impl Fn(usize) -> f64) {
    for r in 0..dof {
        for s in 0..dof {
            out[r * dof + s] += w * a(r) * b(s);
        }
    }
}
