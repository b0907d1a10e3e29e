//! MI, mutual information (thesis §5.2.2, Dame & Marchand; spec `appearance-models.md` §3.1-3.2,
//! §6), on the cubic B-spline Parzen joint histogram with partition of unity and pre-seeding:
//!
//! ```text
//! v = m I + 1,  m = (L − 3)/255                  values in [1, L − 2]: every pixel's weights
//!                                                 ψ(b − v) lie on four bins and sum to 1
//! P(i, j) = (s + Σ_k ψ(i − v_tk) ψ(j − v_0k)) / Z,    Z = P + s L²   (s the pre-seed, 10)
//! P_t(i) = Σ_j P(i, j),  P_0(j) = Σ_i P(i, j)
//! f = Σ_ij P(i, j) log( P(i, j) / (P_t(i) P_0(j)) )                     (Eq. 5.22-5.24)
//! ∂f/∂v_tk = Σ_ij ∂P_ij/∂v_tk (1 + log(P_ij / P_t(i))),  ∂P_ij/∂v_tk = −ψ'(i − v_tk) ψ(j − v_0k)/Z
//! ```
//! (Eq. 5.26-5.27; the sums over `i, j` touch the 4 × 4 cells of pixel `k` only.) The p-space
//! Hessian is the exact one, `G_ij = Σ_k ∂P_ij/∂v_tk J_k` (`L² × S`), `G_t(i) = Σ_j G_ij`:
//! ```text
//! H = Σ_ij G_ij G_ijᵀ / P_ij − Σ_i G_t(i) G_t(i)ᵀ / P_t(i) + Σ_k c_k J_k J_kᵀ,
//! c_k = Σ_ij ψ''(i − v_tk) ψ(j − v_0k)/Z (1 + log(P_ij / P_t(i)))
//! ```
//! in `O(16 P S + L² S²)`: the spec's "exact version" of Eq. 5.29 (Dame's form replaces the
//! second term by `−Σ_ij G_ij G_ijᵀ / P_t(i)`); it costs the same and matches central
//! differences. MI is symmetric: the template's derivatives are the transposed pair's.
//! The self Hessian is the current one at `I_t = I_0` (Eq. 5.32-5.35, with the erratum: the
//! log term of the self histogram). Values outside `[0, 255]` are clamped (their derivative is
//! then 0).
use regtrack_kernels::bspline;

use crate::error::{Error, Result};

/// One pixel's four bins: the first, the weights `ψ(b − v)` and their first and second
/// derivatives in `v`.
pub(super) struct Support {
    pub first: usize,
    pub w: [f64; 4],
    pub dw: [f64; 4],
    pub d2w: [f64; 4],
}

impl Support {
    /// The support of raw value `x` with `bins` bins (POU normalisation, spec §3.2).
    pub fn of(x: f64, bins: usize) -> Self {
        let m = scale(bins);
        let v = m * x + 1.0;
        let top = (bins - 2) as f64;
        let inside = (1.0..=top).contains(&v);
        let (first, w, dw, d2w) = bspline::support(v.clamp(1.0, top));
        let (dw, d2w) = if inside { (dw, d2w) } else { ([0.0; 4], [0.0; 4]) };
        // At v = L − 2 the fourth bin is L with weight 0: fold it onto L − 1.
        let first = (first.max(0) as usize).min(bins - 4);
        let shift = |a: [f64; 4]| if v >= top { [0.0, a[0], a[1], a[2]] } else { a };
        Self { first, w: shift(w), dw: shift(dw), d2w: shift(d2w) }
    }
}

/// Bin units per intensity unit, `(L − 3)/255`.
pub(super) fn scale(bins: usize) -> f64 {
    (bins - 3) as f64 / 255.0
}

/// The joint histogram of a pair with its marginals and the pixels' supports.
pub(super) struct Joint {
    l: usize,
    z: f64,
    /// `P(i, j)` at `i L + j` (`i` the current patch's bin, `j` the template's).
    p: Vec<f64>,
    pt: Vec<f64>,
    p0: Vec<f64>,
    st: Vec<Support>,
    s0: Vec<Support>,
}

impl Joint {
    pub fn new(i0: &[f64], it: &[f64], bins: usize, seed: f64) -> Result<Self> {
        if !((4..=256).contains(&bins) && seed.is_finite() && seed >= 0.0) {
            return Err(Error::Config(format!("mi: {bins} bins (4 to 256) and pre-seed {seed} (>= 0)")));
        }
        let l = bins;
        let st: Vec<Support> = it.iter().map(|&x| Support::of(x, l)).collect();
        let s0: Vec<Support> = i0.iter().map(|&x| Support::of(x, l)).collect();
        let mut p = vec![seed; l * l];
        for (a, b) in st.iter().zip(&s0) {
            for (x, wa) in a.w.iter().enumerate() {
                for (y, wb) in b.w.iter().enumerate() {
                    p[(a.first + x) * l + b.first + y] += wa * wb;
                }
            }
        }
        let z = it.len() as f64 + seed * (l * l) as f64;
        p.iter_mut().for_each(|v| *v /= z);
        let pt = (0..l).map(|i| p[i * l..(i + 1) * l].iter().sum()).collect();
        let p0 = (0..l).map(|j| (0..l).map(|i| p[i * l + j]).sum()).collect();
        if p.iter().any(|&v| v <= 0.0) {
            return Err(Error::Textureless(
                "mi: an empty histogram cell (a pre-seed of 0 needs full histograms)".into(),
            ));
        }
        Ok(Self { l, z, p, pt, p0, st, s0 })
    }

    pub fn f(&self) -> f64 {
        let l = self.l;
        (0..l * l).map(|c| self.p[c] * (self.p[c] / (self.pt[c / l] * self.p0[c % l])).ln()).sum()
    }

    /// `∂f/∂I_t` (raw intensity units; the template's is the transposed pair's).
    pub fn gradient(&self, out: &mut [f64]) {
        let (l, m) = (self.l, scale(self.l));
        for (k, o) in out.iter_mut().enumerate() {
            let (a, b) = (&self.st[k], &self.s0[k]);
            let mut g = 0.0;
            for x in 0..4 {
                for y in 0..4 {
                    let (i, c) = (a.first + x, (a.first + x) * l + b.first + y);
                    g += a.dw[x] * b.w[y] / self.z * (1.0 + (self.p[c] / self.pt[i]).ln());
                }
            }
            *o = m * g;
        }
    }

    /// The exact p-space Hessian of `f` along `I_t(p)` with pixel Jacobian `j` (module docs).
    pub fn hessian(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let (l, m) = (self.l, scale(self.l));
        let np = j.len() / dof;
        let mut g = vec![0.0; l * l * dof];
        out.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..np {
            let (a, b) = (&self.st[k], &self.s0[k]);
            let mut c_k = 0.0;
            for x in 0..4 {
                for y in 0..4 {
                    let (i, c) = (a.first + x, (a.first + x) * l + b.first + y);
                    let d = m * a.dw[x] * b.w[y] / self.z;
                    for s in 0..dof {
                        g[c * dof + s] += d * j[s * np + k];
                    }
                    c_k += m * m * a.d2w[x] * b.w[y] / self.z * (1.0 + (self.p[c] / self.pt[i]).ln());
                }
            }
            for r in 0..dof {
                for s in 0..dof {
                    out[r * dof + s] += c_k * j[r * np + k] * j[s * np + k];
                }
            }
        }
        let mut gm = vec![0.0; l * dof];
        for c in 0..l * l {
            let i = c / l;
            for s in 0..dof {
                gm[i * dof + s] += g[c * dof + s];
            }
            for r in 0..dof {
                for s in 0..dof {
                    out[r * dof + s] += g[c * dof + r] * g[c * dof + s] / self.p[c];
                }
            }
        }
        for i in 0..l {
            for r in 0..dof {
                for s in 0..dof {
                    out[r * dof + s] -= gm[i * dof + r] * gm[i * dof + s] / self.pt[i];
                }
            }
        }
    }
}
