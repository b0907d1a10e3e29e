//! NGF, normalised gradient fields (thesis §5.2.7, spec §10). Gradients are taken on the
//! sampling grid (central differences `/2` inside, one-sided differences still `/2` on the
//! border rows and columns):
//!
//! ```text
//! n(g) = √(|g|² + η²),  r_k = (g_0,k · g_t,k) / (n(g_0,k) n(g_t,k)),  f = Σ_k r_k²
//! ∂f/∂I_t = 2 rᵀ R,  R = diag(A_x) G_x + diag(A_y) G_y,  A = (g_0 − r₁ g_t / n_t²) / (n_0 n_t)
//! ∂²f/∂I_t² = 2 RᵀR + 2 Σ_k r_k G_kᵀ Q_k G_k,
//!     Q_k = ∂²r_k/∂g_t² = −(u g_tᵀ + g_t uᵀ + (u·g_t) I)/n_t³ + 3 (u·g_t) g_t g_tᵀ / n_t⁵,  u = g_0/n_0
//! ```
//! (`r₁ = g_0·g_t`). The thesis gives only the Gauss-Newton-like `H_self ≈ −2 (RJ)ᵀ(RJ)`; the
//! exact Hessians here are what the finite-difference tests check. NGF is symmetric, but it is
//! *not* maximised at `I_t = I_0` in intensity space (raising the contrast of `I_t` raises `f`),
//! so its gradient does not vanish there.

/// The grid difference operators: for point `k`, `(k⁺, k⁻)` along x and along y (the same
/// stencil the batched kernels use).
pub(super) fn stencil(res_x: usize, res_y: usize) -> Vec<[(usize, usize); 2]> {
    (0..res_x * res_y).map(|k| regtrack_kernels::grid::stencil(k, res_x, res_y)).collect()
}

/// The mean grid-gradient norm `mean_k |∇I(k)|` of a patch on a `res_x × res_y` grid: what a
/// template-relative `η` scales (`NgfEta::Template`).
pub(super) fn mean_gradient_norm(i: &[f64], res_x: usize, res_y: usize) -> f64 {
    let g = grad(i, &stencil(res_x, res_y));
    g.iter().map(|v| v[0].hypot(v[1])).sum::<f64>() / g.len().max(1) as f64
}

fn grad(i: &[f64], st: &[[(usize, usize); 2]]) -> Vec<[f64; 2]> {
    st.iter().map(|s| [0.5 * (i[s[0].0] - i[s[0].1]), 0.5 * (i[s[1].0] - i[s[1].1])]).collect()
}

pub(super) struct Fields {
    st: Vec<[(usize, usize); 2]>,
    g0: Vec<[f64; 2]>,
    gt: Vec<[f64; 2]>,
    eta2: f64,
}

impl Fields {
    pub fn new(i0: &[f64], it: &[f64], res_x: usize, res_y: usize, eta: f64) -> Self {
        let st = stencil(res_x, res_y);
        Self { g0: grad(i0, &st), gt: grad(it, &st), st, eta2: eta * eta }
    }

    fn n(&self, g: &[f64; 2]) -> f64 {
        (g[0] * g[0] + g[1] * g[1] + self.eta2).sqrt()
    }

    fn r(&self, k: usize) -> f64 {
        let (a, b) = (&self.g0[k], &self.gt[k]);
        (a[0] * b[0] + a[1] * b[1]) / (self.n(a) * self.n(b))
    }

    pub fn f(&self) -> f64 {
        (0..self.st.len()).map(|k| self.r(k).powi(2)).sum()
    }

    /// `∂r_k/∂g_t,k`.
    fn dr(&self, k: usize) -> [f64; 2] {
        let (a, b) = (&self.g0[k], &self.gt[k]);
        let (n0, nt) = (self.n(a), self.n(b));
        let r1 = a[0] * b[0] + a[1] * b[1];
        [(a[0] - r1 * b[0] / (nt * nt)) / (n0 * nt), (a[1] - r1 * b[1] / (nt * nt)) / (n0 * nt)]
    }

    /// `Q_k = ∂²r_k/∂g_t,k²`.
    fn q(&self, k: usize) -> [[f64; 2]; 2] {
        let (a, b) = (&self.g0[k], &self.gt[k]);
        let (n0, nt) = (self.n(a), self.n(b));
        let u = [a[0] / n0, a[1] / n0];
        let ug = u[0] * b[0] + u[1] * b[1];
        let (nt3, nt5) = (nt.powi(3), nt.powi(5));
        let mut q = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                let id = if i == j { 1.0 } else { 0.0 };
                q[i][j] = -(u[i] * b[j] + b[i] * u[j] + ug * id) / nt3 + 3.0 * ug * b[i] * b[j] / nt5;
            }
        }
        q
    }

    /// `G_k v` for a vector `v` over the grid: the two grid differences at `k`.
    fn gk(&self, k: usize, v: &dyn Fn(usize) -> f64) -> [f64; 2] {
        let s = &self.st[k];
        [0.5 * (v(s[0].0) - v(s[0].1)), 0.5 * (v(s[1].0) - v(s[1].1))]
    }

    pub fn df_dit(&self, out: &mut [f64]) {
        out.fill(0.0);
        for k in 0..self.st.len() {
            let (rk, d) = (self.r(k), self.dr(k));
            let s = &self.st[k];
            // 2 r_k (dr · G_k) scattered onto the stencil.
            for (c, &(p, m)) in s.iter().enumerate() {
                out[p] += rk * d[c];
                out[m] -= rk * d[c];
            }
        }
    }

    /// `Jᵀ (∂²f/∂I_t²) J`.
    pub fn hessian_t(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let n = self.st.len();
        out.fill(0.0);
        for k in 0..n {
            let (rk, d, q) = (self.r(k), self.dr(k), self.q(k));
            // G_k J: 2 × dof.
            let gj: Vec<[f64; 2]> = (0..dof).map(|s| self.gk(k, &|x| j[s * n + x])).collect();
            let rj: Vec<f64> = gj.iter().map(|g| d[0] * g[0] + d[1] * g[1]).collect();
            for a in 0..dof {
                for b in 0..dof {
                    let quad: f64 = (0..2)
                        .flat_map(|i| (0..2).map(move |l| (i, l)))
                        .map(|(i, l)| gj[a][i] * q[i][l] * gj[b][l])
                        .sum();
                    out[a * dof + b] += 2.0 * rj[a] * rj[b] + 2.0 * rk * quad;
                }
            }
        }
    }
}
