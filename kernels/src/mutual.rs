//! The information-theoretic models on the arena's lanes: mutual information (MI, thesis
//! §5.2.2; spec `appearance-models.md` §3.2, §6) and the cross cumulative residual entropy
//! (CCRE, §5.2.3; spec §7), both on cubic B-spline Parzen joint histograms of two patches with
//! partition of unity and pre-seeding: `f`, `∂f/∂x` for either patch and the exact p-space
//! Hessian along `x`, in `O(16 P + L²)` and `O(16 P S + L² S²)`.
//!
//! ```text
//! v = m x + 1, m = (L − 3)/255 (clamped to [1, L − 2]),   P(i, j) = (s + Σ_k φ(i − v_k) ψ(j − u_k)) / Z
//! Z = W + s L²,  P_x(i) = Σ_j P(i, j),  P_u(j) = (L s + Σ_k ψ(j − u_k)) / Z
//! f = Σ_ij P log(P / (P_x P_u))
//! ∂f/∂x_k = Σ_ab ∂φ_a(v_k) ψ_b(u_k) / Z · T_ij                               (4 × 4 cells)
//! H = Σ_ij G_ij G_ijᵀ / P_ij − Σ_i G_x(i) G_x(i)ᵀ / P_x(i) + Σ_k c_k J_k J_kᵀ
//! ```
//! MI: `φ = ψ` and `T = 1 + log(P / P_x)` (the model is symmetric: `x` is the patch
//! differentiated, `I_t` for the forward methods and `I_0` for ICLK). CCRE: `φ = ψ*`, the
//! cumulative B-spline, 1 on every bin below the support (summed with per-bin counters and a
//! suffix sum, not per bin), `x = I_t`, `u = I_0` always, and `T = log(P / (P_x P_u))`; its
//! template gradient, `∂f/∂u_k`, reads the prefix sums of `T` over the bins below `x`'s support
//! ([`JointScratch::template_gradient`]). `W` counts the valid pixels;
//! `G_ij = Σ_k ∂P_ij/∂x_k J_k`, `c_k = Σ_ab ∂²φ_a(v_k) ψ_b(u_k)/Z T_ij`. The engine's `am::mi`
//! and `am::ccre` are the f64 references and the tests compare the two.

/// Which model the joint histogram is built for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Model {
    /// Mutual information: both patches through the B-spline `ψ`.
    #[default]
    Mi,
    /// Cross cumulative residual entropy: `x` through the cumulative `ψ*`, `u` through `ψ`.
    Ccre,
    /// The negated Kullback-Leibler divergence of the margins, `f = −Σ_i P_x log(P_x/P_u)`:
    /// both through `ψ`, the joint histogram kept for its margins (`T = −log(P_x/P_u)` on every
    /// cell of a row; the Hessian has no cell term).
    Kld,
}

/// Per-pixel supports and the histogram of one evaluation; allocated once (for the largest
/// patch and bin count seen), reused without allocation.
#[derive(Debug, Default)]
pub struct JointScratch {
    model: Model,
    l: usize,
    z: f64,
    /// First bin of each pixel of `x` and of `u`.
    fx: Vec<u8>,
    fu: Vec<u8>,
    /// `φ`, `∂φ/∂x` (raw units) and `∂²φ/∂x²` of `x`'s four bins; `ψ`, `∂ψ/∂u` and `∂²ψ/∂u²`
    /// of `u`'s.
    wx: Vec<[f32; 4]>,
    dx: Vec<[f32; 4]>,
    d2x: Vec<[f32; 4]>,
    wu: Vec<[f32; 4]>,
    du: Vec<[f32; 4]>,
    d2u: Vec<[f32; 4]>,
    /// `P(i, j)` (`i` the bin of `x`), `P_x`, `P_u`, and the table `T`.
    p: Vec<f64>,
    px: Vec<f64>,
    pu: Vec<f64>,
    table: Vec<f32>,
    /// CCRE: the pixels' counts on the bins below their support (`[first][j]`), the column
    /// sums `Q` of `P` and the prefix sums `S` of `T` for the template's derivatives.
    below: Vec<f64>,
    q: Vec<f64>,
    prefix: Vec<f32>,
    /// CCRE's template Hessian: `Σ_k ∂ψ_j(u_k) J_k` over the pixels whose support starts at
    /// each bin (`[first][j]`, suffix-summed into `G`) and in all (`G_0`, `L` rows).
    e: Vec<[f64; 8]>,
    g0: Vec<[f64; 8]>,
    /// `G` (`L²` rows of 8, `S` used) and `G_x` (`L` rows) of the Hessian, and the pixels'
    /// weights `c_k`.
    g: Vec<[f64; 8]>,
    gx: Vec<[f64; 8]>,
    c: Vec<f32>,
}

/// One pixel's four bins among `L`: the first, the position `t = v − ⌊v⌋` in its bin, the
/// bin units per raw unit where the value is inside `[0, 255]` (0 where it is clamped: its
/// derivatives vanish), and the B-spline weights `ψ` with their first and second derivatives
/// in raw units.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Spline {
    pub first: u8,
    pub t: f32,
    pub slope: f32,
    pub w: [f32; 4],
    pub dw: [f32; 4],
    pub d2w: [f32; 4],
}

/// The support of raw value `x` among `bins` bins: the cubic B-spline's four pieces in closed
/// form, with `t = v − ⌊v⌋` (the same values as `bspline::support`, which the tests check).
/// `DERIVATIVES` false leaves the derivatives 0 (the histogram's `u` side of MI needs none).
#[inline(always)]
pub(crate) fn support<const DERIVATIVES: bool>(x: f32, bins: usize) -> Spline {
    let m = (bins - 3) as f32 / 255.0;
    let v = m * x + 1.0;
    let top = (bins - 2) as f32;
    let slope = if (1.0..=top).contains(&v) { m } else { 0.0 };
    let v = if v.is_nan() { 1.0 } else { v.clamp(1.0, top) };
    // At v = L − 2 the support would reach bin L with weight 0: take the one below instead,
    // with t = 1 (the same weights on bins L − 4 ..= L − 1).
    // (v ≥ 1, so truncation is the floor, without a libm call on the baseline x86-64.)
    let f = ((v as i32) as f32).min(top - 1.0);
    let t = v - f;
    let (t2, t3, u) = (t * t, t * t * t, 1.0 - t);
    let w =
        [u * u * u / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0, (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0];
    let (d, dd) = (slope, slope * m);
    let (dw, d2w) = if DERIVATIVES {
        (
            [-d * u * u / 2.0, d * (3.0 * t2 - 4.0 * t) / 2.0, d * (-3.0 * t2 + 2.0 * t + 1.0) / 2.0, d * t2 / 2.0],
            [dd * u, dd * (3.0 * t - 2.0), dd * (1.0 - 3.0 * t), dd * t],
        )
    } else {
        ([0.0; 4], [0.0; 4])
    };
    Spline { first: (f as usize - 1) as u8, t, slope, w, dw, d2w }
}

/// `ψ*(b − v)` on the four support bins `⌊v⌋ − 1 ..= ⌊v⌋ + 2` with `t = v − ⌊v⌋` (spec §3.1;
/// 1 on every bin below, 0 above): `1 − (1 − t)⁴/24`, `ψ*(−t)`, `ψ*(1 − t)`, `t⁴/24`.
#[inline(always)]
fn cumulative(t: f32) -> [f32; 4] {
    let (t2, u) = (t * t, 1.0 - t);
    let (u2, t4) = (u * u, t2 * t2);
    [
        1.0 - u2 * u2 / 24.0,
        0.5 + 2.0 * t / 3.0 - t2 * t / 3.0 + t4 / 8.0,
        0.5 - 2.0 * u / 3.0 + u2 * u / 3.0 - u2 * u2 / 8.0,
        t4 / 24.0,
    ]
}

/// Pixel `k`'s row of the Jacobian `planes` (`dof` planes of `lane` values) in f64, padded with
/// zeros to 8.
#[inline(always)]
pub(crate) fn pixel_jacobian(planes: &[f32], lane: usize, dof: usize, k: usize) -> [f64; 8] {
    let mut jk = [0f64; 8];
    for (s, j) in jk.iter_mut().enumerate().take(dof) {
        *j = planes[s * lane + k] as f64;
    }
    jk
}

impl JointScratch {
    /// The joint histogram of `x` against `u` for `model` over the pixels whose `valid` is
    /// positive, with `bins` bins and pre-seed `seed`; returns `f`. Needs `bins` in `4..=256`
    /// and every cell positive (a positive pre-seed), else returns `None`.
    pub fn histogram(
        &mut self,
        model: Model,
        x: &[f32],
        u: &[f32],
        valid: &[f32],
        bins: usize,
        seed: f64,
    ) -> Option<f64> {
        let n = x.len();
        assert!(u.len() == n && valid.len() == n, "joint histogram: lane lengths");
        if !(4..=256).contains(&bins) {
            return None;
        }
        let l = bins;
        (self.model, self.l) = (model, l);
        let m = (l - 3) as f32 / 255.0;
        for v in [&mut self.fx, &mut self.fu] {
            v.resize(n, 0);
        }
        for v in [&mut self.wx, &mut self.dx, &mut self.d2x, &mut self.wu, &mut self.du, &mut self.d2u] {
            v.resize(n, [0.0; 4]);
        }
        self.p.clear();
        self.p.resize(l * l, seed);
        self.pu.clear();
        self.pu.resize(l, seed * l as f64);
        self.below.clear();
        if model == Model::Ccre {
            self.below.resize(l * l, 0.0);
        }
        let mut count = 0usize;
        let (p, pu, below) = (&mut self.p, &mut self.pu, &mut self.below);
        let pixels = self
            .fx
            .iter_mut()
            .zip(&mut self.fu)
            .zip(&mut self.wx)
            .zip(&mut self.dx)
            .zip(&mut self.d2x)
            .zip(self.wu.iter_mut().zip(&mut self.du).zip(&mut self.d2u));
        for ((((((fx, fu), wx), dx), d2x), ((wu, du), d2u)), ((&xk, &uk), &vk)) in
            pixels.zip(x.iter().zip(u).zip(valid))
        {
            if vk <= 0.0 {
                (*fx, *fu, *wx, *dx, *d2x) = (0, 0, [0.0; 4], [0.0; 4], [0.0; 4]);
                (*wu, *du, *d2u) = ([0.0; 4], [0.0; 4], [0.0; 4]);
                continue;
            }
            count += 1;
            let sx = support::<true>(xk, l);
            let su = if model == Model::Mi { support::<false>(uk, l) } else { support::<true>(uk, l) };
            let (f, g, v) = (sx.first, su.first, su.w);
            let (w, d, d2) = match model {
                Model::Mi | Model::Kld => (sx.w, sx.dw, sx.d2w),
                // φ = ψ*: ∂ψ*(b − v)/∂v = ψ(b − v), ∂²ψ*(b − v)/∂v² = −ψ'(b − v) (spec §3.1),
                // in raw units; the bins below the support count whole.
                Model::Ccre => {
                    let row = f as usize * l + g as usize;
                    let cells: &mut [f64; 4] = (&mut below[row..row + 4]).try_into().expect("four cells");
                    for (c, wb) in cells.iter_mut().zip(&v) {
                        *c += *wb as f64;
                    }
                    (cumulative(sx.t), sx.w.map(|a| a * sx.slope), sx.dw.map(|a| a * m))
                }
            };
            (*fx, *fu, *wx, *dx, *d2x) = (f, g, w, d, d2);
            *wu = v;
            if model != Model::Mi {
                // (MI's template derivatives are the transposed pair's: no need to keep them.)
                (*du, *d2u) = (su.dw, su.d2w);
            }
            for (a, wa) in w.iter().enumerate() {
                let row = (f as usize + a) * l + g as usize;
                let cells: &mut [f64; 4] = (&mut p[row..row + 4]).try_into().expect("four cells");
                for (c, wb) in cells.iter_mut().zip(&v) {
                    *c += (wa * wb) as f64;
                }
            }
            if model == Model::Ccre {
                // (CCRE's column sums are not the template's histogram; MI's and KLD's are,
                // under partition of unity, and are summed once below.)
                let cells: &mut [f64; 4] = (&mut pu[g as usize..g as usize + 4]).try_into().expect("four bins");
                for (c, wb) in cells.iter_mut().zip(&v) {
                    *c += *wb as f64;
                }
            }
        }
        if model == Model::Ccre {
            // Row i gets the pixels whose support starts above it: Σ_{f > i} below[f].
            let mut run = [0.0f64; 256];
            for i in (0..l).rev() {
                for j in 0..l {
                    p[i * l + j] += run[j];
                    run[j] += below[i * l + j];
                }
            }
        }
        self.z = count as f64 + seed * (l * l) as f64;
        let z = self.z;
        self.p.iter_mut().for_each(|v| *v /= z);
        if model == Model::Ccre {
            self.pu.iter_mut().for_each(|v| *v /= z);
        }
        if !self.p.iter().all(|v| *v > 0.0) {
            return None;
        }
        self.px.clear();
        self.px.extend((0..l).map(|i| self.p[i * l..(i + 1) * l].iter().sum::<f64>()));
        if model != Model::Ccre {
            let p = &self.p;
            self.pu.clear();
            self.pu.extend((0..l).map(|j| (0..l).map(|i| p[i * l + j]).sum::<f64>()));
        }
        self.table.clear();
        let (p, px, pu) = (&self.p, &self.px, &self.pu);
        match model {
            Model::Mi => self.table.extend((0..l * l).map(|c| (1.0 + (p[c] / px[c / l]).ln()) as f32)),
            Model::Ccre => self.table.extend((0..l * l).map(|c| (p[c] / (px[c / l] * pu[c % l])).ln() as f32)),
            Model::Kld => self.table.extend((0..l * l).map(|c| -(px[c / l] / pu[c / l]).ln() as f32)),
        }
        if model == Model::Kld {
            return Some(-(0..l).map(|i| px[i] * (px[i] / pu[i]).ln()).sum::<f64>());
        }
        Some((0..l * l).map(|c| p[c] * (p[c] / (px[c / l] * pu[c % l])).ln()).sum())
    }

    /// `∂f/∂x` of the last [`histogram`](Self::histogram) into `out` (0 on masked pixels).
    pub fn gradient(&self, out: &mut [f32]) {
        let (l, inv_z) = (self.l, 1.0 / self.z as f32);
        let pixels = self.fx.iter().zip(&self.fu).zip(&self.dx).zip(&self.wu);
        for (o, (((&fx, &fu), dx), wu)) in out.iter_mut().zip(pixels) {
            let mut g = 0.0f32;
            for (a, da) in dx.iter().enumerate() {
                let row = (fx as usize + a) * l + fu as usize;
                let t: &[f32; 4] = self.table[row..row + 4].try_into().expect("four cells");
                g += da * (wu[0] * t[0] + wu[1] * t[1] + wu[2] * t[2] + wu[3] * t[3]);
            }
            *o = g * inv_z;
        }
    }

    /// CCRE's `∂f/∂u` (the template's) of the last [`histogram`](Self::histogram) into `out`
    /// (0 on masked pixels; spec §7, Eq. 5.47 with the `+1` and marginal terms summed out):
    /// ```text
    /// ∂f/∂u_k = Σ_b ∂ψ_b(u_k)/Z · (S(f_k, j) + Σ_a ψ*_a(v_k) T(f_k + a, j)),   j = g_k + b
    /// S(i, j) = Σ_{i' < i} T(i', j) − Q(j)/P_u(j),   Q(j) = Σ_i P(i, j)
    /// ```
    /// (`f_k`, `g_k` the first bins of `x`'s and `u`'s supports: `ψ* = 1` below `f_k`.)
    ///
    /// KLD's: `∂f/∂u_k = Σ_b ∂ψ_b(u_k)/Z · P_x(j)/P_u(j)`.
    pub fn template_gradient(&mut self, out: &mut [f32]) {
        if self.model == Model::Kld {
            let inv_z = 1.0 / self.z;
            for (o, (&fu, du)) in out.iter_mut().zip(self.fu.iter().zip(&self.du)) {
                let j = fu as usize;
                // (P_x/P_u − 1: the weights' derivatives sum to 0, and near alignment the
                // ratio is 1 to many digits, which the f32 weights would otherwise cancel.)
                *o = ((0..4).map(|b| du[b] as f64 * (self.px[j + b] / self.pu[j + b] - 1.0)).sum::<f64>() * inv_z)
                    as f32;
            }
            return;
        }
        self.fill_prefix();
        let l = self.l;
        let inv_z = 1.0 / self.z as f32;
        let pixels = self.fx.iter().zip(&self.fu).zip(&self.wx).zip(&self.du);
        for (o, (((&fx, &fu), wx), du)) in out.iter_mut().zip(pixels) {
            let row = fx as usize * l + fu as usize;
            let mut r: [f32; 4] = self.prefix[row..row + 4].try_into().expect("four cells");
            for (a, wa) in wx.iter().enumerate() {
                let t: &[f32; 4] = self.table[row + a * l..row + a * l + 4].try_into().expect("four cells");
                for b in 0..4 {
                    r[b] += wa * t[b];
                }
            }
            *o = (du[0] * r[0] + du[1] * r[1] + du[2] * r[2] + du[3] * r[3]) * inv_z;
        }
    }

    /// CCRE's `Q(j) = Σ_i P(i, j)` and `S(i, j) = Σ_{i' < i} T(i', j) − Q(j)/P_u(j)`.
    fn fill_prefix(&mut self) {
        assert_eq!(self.model, Model::Ccre, "the template derivatives of MI are the transposed pair's");
        let l = self.l;
        self.prefix.clear();
        self.prefix.resize(l * l, 0.0);
        self.q.clear();
        self.q.extend((0..l).map(|j| (0..l).map(|i| self.p[i * l + j]).sum::<f64>()));
        for j in 0..l {
            let mut run = -self.q[j] / self.pu[j];
            for i in 0..l {
                self.prefix[i * l + j] = run as f32;
                run += self.table[i * l + j] as f64;
            }
        }
    }

    /// CCRE's exact p-space Hessian along `u(p)` (the template's) with the pixel Jacobian
    /// `planes` (as [`hessian`](Self::hessian) takes them), of the last
    /// [`histogram`](Self::histogram), into `h` (spec §7, Eq. 5.48 derived again; `am::ccre`):
    /// ```text
    /// H = Σ_ij G_ij G_ijᵀ / P − Σ_j (G_Q(j) G_0(j)ᵀ + G_0(j) G_Q(j)ᵀ) / P_u(j)
    ///     + Σ_j Q(j) G_0(j) G_0(j)ᵀ / P_u(j)² + Σ_k d_k J_k J_kᵀ
    /// G_ij = Σ_k ψ*_i(v_k) ∂ψ_j(u_k)/Z J_k,  G_Q(j) = Σ_i G_ij,  G_0(j) = Σ_k ∂ψ_j(u_k)/Z J_k
    /// d_k = Σ_b ∂²ψ_b(u_k)/Z (S(f_k, j) + Σ_a ψ*_a(v_k) T(f_k + a, j))
    /// ```
    /// The bins below a pixel's support (`ψ* = 1`) reach `G` through per-bin sums and a
    /// suffix sum, as in the histogram.
    ///
    /// KLD's: `H = −Σ_j P_x(j)/P_u(j)² G_0(j) G_0(j)ᵀ + Σ_k (Σ_b ∂²ψ_b(u_k)/Z P_x(j)/P_u(j)) J_k J_kᵀ`.
    pub fn template_hessian(&mut self, planes: &[f32], lane: usize, dof: usize, h: &mut [f64]) {
        if self.model == Model::Kld {
            self.kld_template_hessian(planes, lane, dof, h);
            return;
        }
        self.fill_prefix();
        let (l, z) = (self.l, self.z);
        let n = self.fx.len();
        assert!(dof <= 8 && planes.len() >= dof * lane && h.len() >= dof * dof && lane >= n);
        for v in [&mut self.g, &mut self.e] {
            v.clear();
            v.resize(l * l, [0.0; 8]);
        }
        for v in [&mut self.g0, &mut self.gx] {
            v.clear();
            v.resize(l, [0.0; 8]);
        }
        self.c.clear();
        self.c.resize(lane, 0.0);
        let inv_z = 1.0 / z;
        for k in 0..n {
            if self.wu[k] == [0.0; 4] {
                continue;
            }
            let (fx, fu) = (self.fx[k] as usize, self.fu[k] as usize);
            let jk = pixel_jacobian(planes, lane, dof, k);
            let (wx, du, d2u) = (self.wx[k], self.du[k], self.d2u[k]);
            let mut d_k = 0.0f64;
            for b in 0..4 {
                let j = fu + b;
                let d = du[b] as f64 * inv_z;
                let mut r = self.prefix[fx * l + j] as f64;
                for (s, v) in jk.iter().enumerate() {
                    self.g0[j][s] += d * v;
                    self.e[fx * l + j][s] += d * v;
                }
                for (a, &wa) in wx.iter().enumerate() {
                    let cell = (fx + a) * l + j;
                    r += wa as f64 * self.table[cell] as f64;
                    let dw = d * wa as f64;
                    for (s, v) in jk.iter().enumerate() {
                        self.g[cell][s] += dw * v;
                    }
                }
                d_k += d2u[b] as f64 * inv_z * r;
            }
            self.c[k] = d_k as f32;
        }
        crate::reduce::jtj(&mut h[..dof * dof], dof, &planes[..dof * lane], &self.c, crate::Accum::Replace);
        // Row i of G gets the pixels whose support starts above it (`gx` keeps the running
        // sums per column j); G_Q(j) = Σ_i G_ij.
        let mut gq = [[0.0f64; 8]; 256];
        for i in (0..l).rev() {
            for (j, q) in gq.iter_mut().enumerate().take(l) {
                let cell = i * l + j;
                let (gc, run, e) = (&mut self.g[cell], &mut self.gx[j], &self.e[cell]);
                for s in 0..8 {
                    gc[s] += run[s];
                    run[s] += e[s];
                    q[s] += gc[s];
                }
                let (gc, inv) = (self.g[cell], 1.0 / self.p[cell]);
                for r in 0..dof {
                    for s in r..dof {
                        h[r * dof + s] += gc[r] * gc[s] * inv;
                    }
                }
            }
        }
        for (j, a) in gq.iter().enumerate().take(l) {
            let (b, inv) = (self.g0[j], 1.0 / self.pu[j]);
            let w = self.q[j] * inv * inv;
            for r in 0..dof {
                for s in r..dof {
                    h[r * dof + s] += -(a[r] * b[s] + b[r] * a[s]) * inv + w * b[r] * b[s];
                }
            }
        }
        for r in 0..dof {
            for s in 0..r {
                h[r * dof + s] = h[s * dof + r];
            }
        }
    }

    /// KLD's template Hessian ([`template_hessian`](Self::template_hessian)).
    fn kld_template_hessian(&mut self, planes: &[f32], lane: usize, dof: usize, h: &mut [f64]) {
        let (l, n, inv_z) = (self.l, self.fx.len(), 1.0 / self.z);
        assert!(dof <= 8 && planes.len() >= dof * lane && h.len() >= dof * dof && lane >= n);
        self.g0.clear();
        self.g0.resize(l, [0.0; 8]);
        // (The diagonal term is summed in f64 here, not through `reduce::jtj`: it nearly cancels
        // the G_0 term along the warps that keep the histogram, KLD's flat directions.)
        h[..dof * dof].fill(0.0);
        for k in 0..n {
            if self.wu[k] == [0.0; 4] {
                continue;
            }
            let fu = self.fu[k] as usize;
            let (du, d2u) = (self.du[k], self.d2u[k]);
            let jk = pixel_jacobian(planes, lane, dof, k);
            let mut d_k = 0.0f64;
            for b in 0..4 {
                let j = fu + b;
                let d = du[b] as f64 * inv_z;
                for (g, v) in self.g0[j].iter_mut().zip(&jk) {
                    *g += d * v;
                }
                d_k += d2u[b] as f64 * inv_z * (self.px[j] / self.pu[j] - 1.0);
            }
            for r in 0..dof {
                for s in 0..dof {
                    h[r * dof + s] += d_k * jk[r] * jk[s];
                }
            }
        }
        for j in 0..l {
            let (g, w) = (self.g0[j], -self.px[j] / (self.pu[j] * self.pu[j]));
            for r in 0..dof {
                for s in 0..dof {
                    h[r * dof + s] += w * g[r] * g[s];
                }
            }
        }
    }

    /// The exact p-space Hessian of `f` along `x(p)` with the pixel Jacobian `planes` (`dof`
    /// planes of `lane` values, `dof ≤ 8`), of the last [`histogram`](Self::histogram), into `h`
    /// (`dof × dof`, row-major). `G` accumulates in fixed rows of 8 (no bounds checks, unrolled);
    /// the diagonal term `Σ_k c_k J_k J_kᵀ` is one weighted `reduce::jtj`.
    pub fn hessian(&mut self, planes: &[f32], lane: usize, dof: usize, h: &mut [f64]) {
        let (l, z) = (self.l, self.z);
        let n = self.fx.len();
        assert!(dof <= 8 && planes.len() >= dof * lane && h.len() >= dof * dof && lane >= n);
        self.g.clear();
        self.g.resize(l * l, [0.0; 8]);
        self.c.clear();
        self.c.resize(lane, 0.0);
        let inv_z = 1.0 / z;
        for k in 0..n {
            if self.wu[k] == [0.0; 4] {
                continue;
            }
            let (fx, fu) = (self.fx[k] as usize, self.fu[k] as usize);
            let jk = pixel_jacobian(planes, lane, dof, k);
            let (wu, dx, d2x) = (self.wu[k], self.dx[k], self.d2x[k]);
            let mut c_k = 0.0f64;
            for a in 0..4 {
                let row = (fx + a) * l + fu;
                let cells = &mut self.g[row..row + 4];
                let t = &self.table[row..row + 4];
                let da = dx[a] as f64 * inv_z;
                for b in 0..4 {
                    let d = da * wu[b] as f64;
                    let cell = &mut cells[b];
                    for s in 0..8 {
                        cell[s] += d * jk[s];
                    }
                    c_k += (d2x[a] * wu[b]) as f64 * inv_z * t[b] as f64;
                }
            }
            self.c[k] = c_k as f32;
        }
        crate::reduce::jtj(&mut h[..dof * dof], dof, &planes[..dof * lane], &self.c, crate::Accum::Replace);
        self.gx.clear();
        self.gx.resize(l, [0.0; 8]);
        for c in 0..l * l {
            let gc = self.g[c];
            let gi = &mut self.gx[c / l];
            for s in 0..8 {
                gi[s] += gc[s];
            }
            if self.model == Model::Kld {
                continue;
            }
            let inv = 1.0 / self.p[c];
            for r in 0..dof {
                for s in r..dof {
                    h[r * dof + s] += gc[r] * gc[s] * inv;
                }
            }
        }
        for i in 0..l {
            let gi = self.gx[i];
            let inv = 1.0 / self.px[i];
            for r in 0..dof {
                for s in r..dof {
                    h[r * dof + s] -= gi[r] * gi[s] * inv;
                }
            }
        }
        for r in 0..dof {
            for s in 0..r {
                h[r * dof + s] = h[s * dof + r];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bspline;

    /// The closed form equals `bspline::support` (with the fold at `v = L − 2`) across the
    /// range, the ends and past them, for several bin counts, to 1e-5.
    #[test]
    fn closed_form_supports_equal_the_spline() {
        for bins in [4usize, 10, 24, 256] {
            let m = (bins - 3) as f64 / 255.0;
            for i in 0..=2600 {
                let x = -20.0 + 300.0 * i as f64 / 2600.0;
                let Spline { first, w, dw, d2w, .. } = support::<true>(x as f32, bins);
                // The same v as the kernel forms (in f32): only the formulas differ.
                let v32 = ((bins - 3) as f32 / 255.0) * x as f32 + 1.0;
                let v = (v32 as f64).clamp(1.0, (bins - 2) as f64);
                let inside = (1.0..=(bins - 2) as f32).contains(&v32);
                let (f0, w0, dw0, d2w0) = bspline::support(v);
                for b in 0..4 {
                    // The spline's weight on bin `first + b` (0 when outside its support).
                    let at = |a: [f64; 4]| {
                        let idx = first as i64 + b as i64 - f0;
                        if (0..4).contains(&idx) {
                            a[idx as usize]
                        } else {
                            0.0
                        }
                    };
                    let (ew, edw, ed2w) = (at(w0), at(dw0) * m, at(d2w0) * m * m);
                    let (edw, ed2w) = if inside { (edw, ed2w) } else { (0.0, 0.0) };
                    assert!((w[b] as f64 - ew).abs() < 1e-5, "bins {bins} x {x} bin {b}: {} vs {ew}", w[b]);
                    assert!((dw[b] as f64 - edw).abs() < 1e-5, "bins {bins} x {x} d bin {b}: {} vs {edw}", dw[b]);
                    assert!((d2w[b] as f64 - ed2w).abs() < 1e-5, "bins {bins} x {x} d2 bin {b}: {} vs {ed2w}", d2w[b]);
                }
                assert!(first as usize + 3 < bins);
            }
        }
    }
}
