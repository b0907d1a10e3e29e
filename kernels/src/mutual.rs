//! Mutual information on the arena's lanes (thesis §5.2.2; spec `appearance-models.md` §3.2,
//! §6): the cubic B-spline Parzen joint histogram of two patches with partition of unity and
//! pre-seeding, `f`, `∂f/∂x` for either patch and the exact p-space Hessian, in
//! `O(16 P + L²)` and `O(16 P S + L² S²)`.
//!
//! ```text
//! v = m x + 1, m = (L − 3)/255 (clamped to [1, L − 2]),   P(i, j) = (s + Σ_k ψ(i − v_k) ψ(j − u_k)) / Z
//! Z = W + s L²,  P_x(i) = Σ_j P(i, j),  f = Σ_ij P log(P / (P_x P_y))
//! ∂f/∂x_k = m Σ_ab ∂ψ_a(v_k) ψ_b(u_k) / Z · (1 + log(P_ij / P_x(i)))        (4 × 4 cells)
//! H = Σ_ij G_ij G_ijᵀ / P_ij − Σ_i G_x(i) G_x(i)ᵀ / P_x(i) + Σ_k c_k J_k J_kᵀ
//! ```
//! `x` is the patch differentiated (`I_t` for the forward methods, `I_0` for ICLK: MI is
//! symmetric), `u` the other's values, `W` the valid pixels; `G_ij = Σ_k ∂P_ij/∂x_k J_k`,
//! `c_k = m² Σ_ab ψ''_a(v_k) ψ_b(u_k)/Z (1 + log(P_ij/P_x(i)))`. The engine's `am::mi` is the
//! f64 reference and the tests compare the two.

/// Per-pixel supports and the histogram of one evaluation; allocated once (for the largest
/// patch and bin count seen), reused without allocation.
#[derive(Debug, Default)]
pub struct MiScratch {
    l: usize,
    z: f64,
    /// First bin of each pixel of `x` and of `u`.
    fx: Vec<u8>,
    fu: Vec<u8>,
    /// `ψ`, `∂ψ/∂x` (raw units) and `∂²ψ/∂x²` of `x`'s four bins; `ψ` of `u`'s.
    wx: Vec<[f32; 4]>,
    dx: Vec<[f32; 4]>,
    d2x: Vec<[f32; 4]>,
    wu: Vec<[f32; 4]>,
    /// `P(i, j)` (`i` the bin of `x`), `P_x`, `P_y`, and `1 + log(P / P_x)`.
    p: Vec<f64>,
    px: Vec<f64>,
    pu: Vec<f64>,
    table: Vec<f32>,
    /// `G` (`L²` rows of 8, `S` used) and `G_x` (`L` rows) of the Hessian, and the pixels'
    /// weights `c_k`.
    g: Vec<[f64; 8]>,
    gx: Vec<[f64; 8]>,
    c: Vec<f32>,
}

/// The support of raw value `x` among `bins` bins: the first bin, and the four weights, their
/// first and second derivatives in raw units (0 outside `[0, 255]`, where the value is clamped).
/// The cubic B-spline's four pieces in closed form, with `t = v − ⌊v⌋` (the same values as
/// `bspline::support`, which the tests check).
#[inline(always)]
fn support(x: f32, bins: usize) -> (u8, [f32; 4], [f32; 4], [f32; 4]) {
    let m = (bins - 3) as f32 / 255.0;
    let v = m * x + 1.0;
    let top = (bins - 2) as f32;
    let k = if (1.0..=top).contains(&v) { 1.0 } else { 0.0 };
    let v = if v.is_nan() { 1.0 } else { v.clamp(1.0, top) };
    // At v = L − 2 the support would reach bin L with weight 0: take the one below instead,
    // with t = 1 (the same weights on bins L − 4 ..= L − 1).
    // (v ≥ 1, so truncation is the floor, without a libm call on the baseline x86-64.)
    let f = ((v as i32) as f32).min(top - 1.0);
    let t = v - f;
    let (t2, t3, u) = (t * t, t * t * t, 1.0 - t);
    let w =
        [u * u * u / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0, (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0];
    let (d, dd) = (k * m, k * m * m);
    let dw = [-d * u * u / 2.0, d * (3.0 * t2 - 4.0 * t) / 2.0, d * (-3.0 * t2 + 2.0 * t + 1.0) / 2.0, d * t2 / 2.0];
    let d2w = [dd * u, dd * (3.0 * t - 2.0), dd * (1.0 - 3.0 * t), dd * t];
    ((f as usize - 1) as u8, w, dw, d2w)
}

impl MiScratch {
    /// The joint histogram of `x` against `u` over the pixels whose `valid` is positive, with
    /// `bins` bins and pre-seed `seed`; returns `f`. Needs `bins` in `4..=256` and every cell
    /// positive (a positive pre-seed), else returns `None`.
    pub fn histogram(&mut self, x: &[f32], u: &[f32], valid: &[f32], bins: usize, seed: f64) -> Option<f64> {
        let n = x.len();
        assert!(u.len() == n && valid.len() == n, "mi: lane lengths");
        if !(4..=256).contains(&bins) {
            return None;
        }
        let l = bins;
        self.l = l;
        for v in [&mut self.fx, &mut self.fu] {
            v.resize(n, 0);
        }
        for v in [&mut self.wx, &mut self.dx, &mut self.d2x, &mut self.wu] {
            v.resize(n, [0.0; 4]);
        }
        self.p.clear();
        self.p.resize(l * l, seed);
        let mut count = 0usize;
        let p = &mut self.p;
        let pixels = self
            .fx
            .iter_mut()
            .zip(&mut self.fu)
            .zip(&mut self.wx)
            .zip(&mut self.dx)
            .zip(&mut self.d2x)
            .zip(&mut self.wu);
        for ((((((fx, fu), wx), dx), d2x), wu), ((&xk, &uk), &vk)) in pixels.zip(x.iter().zip(u).zip(valid)) {
            if vk <= 0.0 {
                (*fx, *fu, *wx, *dx, *d2x, *wu) = (0, 0, [0.0; 4], [0.0; 4], [0.0; 4], [0.0; 4]);
                continue;
            }
            count += 1;
            let (f, w, d, d2) = support(xk, l);
            let (g, v, _, _) = support(uk, l);
            (*fx, *fu, *wx, *dx, *d2x, *wu) = (f, g, w, d, d2, v);
            for (a, wa) in w.iter().enumerate() {
                let row = (f as usize + a) * l + g as usize;
                let cells: &mut [f64; 4] = (&mut p[row..row + 4]).try_into().expect("four cells");
                for (c, wb) in cells.iter_mut().zip(&v) {
                    *c += (wa * wb) as f64;
                }
            }
        }
        self.z = count as f64 + seed * (l * l) as f64;
        let z = self.z;
        self.p.iter_mut().for_each(|v| *v /= z);
        if !self.p.iter().all(|v| *v > 0.0) {
            return None;
        }
        self.px.clear();
        self.px.extend((0..l).map(|i| self.p[i * l..(i + 1) * l].iter().sum::<f64>()));
        self.pu.clear();
        self.pu.extend((0..l).map(|j| (0..l).map(|i| self.p[i * l + j]).sum::<f64>()));
        self.table.clear();
        let (p, px) = (&self.p, &self.px);
        self.table.extend((0..l * l).map(|c| (1.0 + (p[c] / px[c / l]).ln()) as f32));
        Some((0..l * l).map(|c| p[c] * (p[c] / (px[c / l] * self.pu[c % l])).ln()).sum())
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
            let mut jk = [0f64; 8];
            for (s, j) in jk.iter_mut().enumerate().take(dof) {
                *j = planes[s * lane + k] as f64;
            }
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
                let (first, w, dw, d2w) = support(x as f32, bins);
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
