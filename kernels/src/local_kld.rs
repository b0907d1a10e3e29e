//! LKLD, the localised KLD (MTF; spec `appearance-models.md` §15) on the arena's lanes: the sum,
//! over LSCV's overlapping windows of the sampling grid ([`Regions`], spec §4.4), of KLD's
//! negated divergence between the two patches' cubic B-spline Parzen marginals
//! ([`mutual`](crate::mutual), `Model::Kld`: partition of unity, `L s` pre-seed counts a bin),
//! each window over its own pixels (all channels of them):
//!
//! ```text
//! P_x^r(i) = (L s + Σ_{k∈r} ψ(i − v_k)) / Z_r,   Z_r = N_r + s L²   (P_u^r alike)
//! f = −Σ_r Σ_i P_x^r(i) log(P_x^r(i) / P_u^r(i))
//! ```
//! The windows' edges cut the grid into cells (at most `(2K_u + 1)(2K_v + 1)`), each inside a
//! fixed set of windows. The histograms accumulate per cell, a window's is the sum of its
//! cells', and the derivatives' per-bin factors are summed per cell over its windows, so a pixel
//! costs what it costs in KLD (four bins), not once per window:
//! ```text
//! ∂f/∂x_k = Σ_b ∂ψ_b(x_k) T_x(c_k, j),   T_x(c, i) = −Σ_{r∋c} log(P_x^r(i) / P_u^r(i)) / Z_r
//! ∂f/∂u_k = Σ_b ∂ψ_b(u_k) T_u(c_k, j),   T_u(c, i) =  Σ_{r∋c} (P_x^r(i) / P_u^r(i) − 1) / Z_r
//! H_x = −Σ_r Σ_i G_r(i) G_r(i)ᵀ / P_x^r(i)            + Σ_k (Σ_b ∂²ψ_b(x_k) T_x(c_k, j)) J_k J_kᵀ
//! H_u = −Σ_r Σ_i P_x^r(i) / P_u^r(i)² G_r(i) G_r(i)ᵀ  + Σ_k (Σ_b ∂²ψ_b(u_k) T_u(c_k, j)) J_k J_kᵀ
//! G_r(i) = Σ_{c⊂r} Σ_{k∈c} ∂ψ_i(·_k) J_k / Z_r                  (j = first bin of k + b)
//! ```
//! (the `+1` of `∂f/∂x` sums to 0 under partition of unity; `−1` in `T_u` does too, and keeps
//! the ratio's digits in the f32 weights near alignment). The engine's `am::lkld` is the f64
//! reference (one KLD per window) and the tests compare the two.
use crate::histogram::Regions;
use crate::mutual::{pixel_jacobian, Supports};
use crate::pad_to_lanes;

/// The most windows (one bit each in a cell's membership).
pub const MAX_WINDOWS: usize = 64;

/// Which patch of the pair a derivative is taken along.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// `x`, the current patch `I_t`.
    Current,
    /// `u`, the template `I_0`.
    Template,
}

/// The cells of a grid's windows, the pixels' supports and the histograms of one evaluation;
/// allocated once (for the largest patch, bin and cell counts seen), reused without allocation.
#[derive(Debug, Default)]
pub struct LocalScratch {
    /// The geometry the cells are for: grid, lane length and windows.
    key: Option<(usize, usize, usize, Regions)>,
    /// Each lane value's cell (`u16::MAX` on padding), each cell's windows (bits).
    cell_of: Vec<u16>,
    members: Vec<u64>,
    windows: usize,
    l: usize,
    /// The supports of `x` and `u` (`mutual::bspline_supports`; the weights' derivatives
    /// follow from the positions where they are needed).
    sx: Supports,
    su: Supports,
    /// Per cell: the raw histograms of `x` and `u` (`L` bins) and the pixels counted.
    hx: Vec<f64>,
    hu: Vec<f64>,
    count: Vec<f64>,
    /// Per window: `Z_r` and the normalised marginals (`L` bins).
    z: Vec<f64>,
    px: Vec<f64>,
    pu: Vec<f64>,
    /// Per window: its terms of the two tables (`L` bins).
    lx: Vec<f64>,
    lu: Vec<f64>,
    /// Per cell: the tables `T_x`, `T_u` (`L` bins) and the Hessian's `Σ_k ∂ψ_i J_k` (rows of
    /// 8, `S` used); per bin, one window's `G_r`.
    tx: Vec<f64>,
    tu: Vec<f64>,
    g: Vec<[f64; 8]>,
    gr: Vec<[f64; 8]>,
}

/// The windows (bit positions) of a cell's membership mask.
fn windows_of(mut bits: u64) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        (bits != 0).then(|| {
            let r = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            r
        })
    })
}

/// The cuts of one axis of `res` points by `k` windows of `size` points `spacing` apart: each
/// point's interval and each interval's windows (bits).
fn axis_cells(res: usize, k: usize, spacing: usize, size: usize) -> (Vec<usize>, Vec<u64>) {
    let mut cuts: Vec<usize> = (0..k).flat_map(|u| [u * spacing, u * spacing + size]).chain([0, res]).collect();
    cuts.sort_unstable();
    cuts.dedup();
    let intervals: Vec<(usize, usize)> = cuts.windows(2).map(|w| (w[0], w[1])).collect();
    let mask = intervals
        .iter()
        .map(|&(lo, hi)| {
            (0..k).filter(|&u| u * spacing <= lo && hi <= u * spacing + size).fold(0u64, |m, u| m | 1 << u)
        })
        .collect();
    let of = (0..res).map(|x| intervals.iter().position(|&(lo, hi)| (lo..hi).contains(&x)).expect("cut")).collect();
    (of, mask)
}

impl LocalScratch {
    /// The cells of `regions` on a `res_x × res_y` grid for lanes of `lane` values (channel
    /// planes of `pad_to_lanes(res_x · res_y)`), unless they are the last ones built.
    fn cells(&mut self, res_x: usize, res_y: usize, lane: usize, regions: Regions) -> Option<()> {
        if self.key == Some((res_x, res_y, lane, regions)) {
            return Some(());
        }
        let (wx, wy) = regions.size(res_x, res_y)?;
        let (n, np) = (res_x * res_y, pad_to_lanes(res_x * res_y));
        if regions.ku * regions.kv > MAX_WINDOWS || !lane.is_multiple_of(np) {
            return None;
        }
        let (ox, mx) = axis_cells(res_x, regions.ku, regions.spacing, wx);
        let (oy, my) = axis_cells(res_y, regions.kv, regions.spacing, wy);
        let nx = mx.len();
        self.members.clear();
        for ym in &my {
            for xm in &mx {
                let bits = (0..regions.kv)
                    .filter(|v| ym >> v & 1 == 1)
                    .flat_map(|v| (0..regions.ku).filter(|u| xm >> u & 1 == 1).map(move |u| v * regions.ku + u))
                    .fold(0u64, |m, r| m | 1 << r);
                self.members.push(bits);
            }
        }
        self.cell_of.clear();
        self.cell_of.extend((0..lane).map(|k| {
            let q = k % np;
            if q < n {
                (oy[q / res_x] * nx + ox[q % res_x]) as u16
            } else {
                u16::MAX
            }
        }));
        self.windows = regions.ku * regions.kv;
        self.key = Some((res_x, res_y, lane, regions));
        Some(())
    }

    /// The windows' marginals of `x` against `u` over the pixels whose `valid` is positive, the
    /// lanes holding channel planes of `pad_to_lanes(res_x · res_y)` values of a `res_x × res_y`
    /// grid, with `bins` bins and pre-seed `seed`; returns `f`. `None` unless `bins` is in
    /// `4..=256`, `seed` positive, and the windows fit the grid (at most [`MAX_WINDOWS`]).
    #[allow(clippy::too_many_arguments)]
    pub fn histogram(
        &mut self,
        x: &[f32],
        u: &[f32],
        valid: &[f32],
        (res_x, res_y): (usize, usize),
        regions: Regions,
        bins: usize,
        seed: f64,
    ) -> Option<f64> {
        let n = x.len();
        assert!(u.len() == n && valid.len() == n, "local histograms: lane lengths");
        if !((4..=256).contains(&bins) && seed.is_finite() && seed > 0.0) {
            return None;
        }
        self.cells(res_x, res_y, n, regions)?;
        let (l, cells, windows) = (bins, self.members.len(), self.windows);
        self.l = l;
        self.sx.fill(x, valid, l, false);
        self.su.fill(u, valid, l, false);
        for (v, len) in [(&mut self.hx, cells * l), (&mut self.hu, cells * l), (&mut self.count, cells)] {
            v.clear();
            v.resize(len, 0.0);
        }
        for (k, &on) in valid.iter().enumerate() {
            let c = self.cell_of[k];
            if on <= 0.0 || c == u16::MAX {
                continue;
            }
            let c = c as usize;
            let (fx, fu, wx, wu) = (self.sx.first(k), self.su.first(k), self.sx.w(k), self.su.w(k));
            self.count[c] += 1.0;
            for b in 0..4 {
                self.hx[c * l + fx + b] += wx[b] as f64;
                self.hu[c * l + fu + b] += wu[b] as f64;
            }
        }
        for (v, len) in [(&mut self.z, windows), (&mut self.px, windows * l), (&mut self.pu, windows * l)] {
            v.clear();
            v.resize(len, 0.0);
        }
        for c in 0..cells {
            for r in windows_of(self.members[c]) {
                self.z[r] += self.count[c];
                for i in 0..l {
                    self.px[r * l + i] += self.hx[c * l + i];
                    self.pu[r * l + i] += self.hu[c * l + i];
                }
            }
        }
        // Per window and bin: the marginals, then the table's two factors `−log(P_x/P_u)/Z_r`
        // and `(P_x/P_u − 1)/Z_r` (into px and pu, which nothing reads after), one logarithm each.
        let mut f = 0.0;
        for r in 0..windows {
            self.z[r] += seed * (l * l) as f64;
            let z = self.z[r];
            for i in r * l..(r + 1) * l {
                let (px, pu) = ((self.px[i] + seed * l as f64) / z, (self.pu[i] + seed * l as f64) / z);
                let log = (px / pu).ln();
                f -= px * log;
                (self.px[i], self.pu[i]) = (px, pu);
            }
        }
        for (v, len) in [
            (&mut self.tx, cells * l),
            (&mut self.tu, cells * l),
            (&mut self.lx, windows * l),
            (&mut self.lu, windows * l),
        ] {
            v.clear();
            v.resize(len, 0.0);
        }
        for r in 0..windows {
            let inv_z = 1.0 / self.z[r];
            for i in r * l..(r + 1) * l {
                let ratio = self.px[i] / self.pu[i];
                (self.lx[i], self.lu[i]) = (-ratio.ln() * inv_z, (ratio - 1.0) * inv_z);
            }
        }
        for c in 0..cells {
            for r in windows_of(self.members[c]) {
                for i in 0..l {
                    self.tx[c * l + i] += self.lx[r * l + i];
                    self.tu[c * l + i] += self.lu[r * l + i];
                }
            }
        }
        Some(f)
    }

    /// `∂f/∂x` (`side` current) or `∂f/∂u` (template) of the last
    /// [`histogram`](Self::histogram) into `out` (0 on masked pixels).
    pub fn gradient(&self, side: Side, out: &mut [f32]) {
        let l = self.l;
        let (sp, t) = self.side(side);
        for (k, o) in out.iter_mut().enumerate().take(sp.first.len()) {
            let c = self.cell_of[k];
            *o = if c == u16::MAX || sp.slope[k] == 0.0 {
                0.0
            } else {
                let (row, d) = (c as usize * l + sp.first(k), sp.bin_derivative(k));
                ((0..4).map(|b| d[b] as f64 * t[row + b]).sum::<f64>() * sp.slope[k] as f64) as f32
            };
        }
    }

    /// The exact p-space Hessian of `f` along `side`'s patch with the pixel Jacobian `planes`
    /// (`dof` planes of `lane` values, `dof ≤ 8`), of the last [`histogram`](Self::histogram),
    /// into `h` (`dof × dof`, row-major), summed in f64 (KLD's flat directions nearly cancel
    /// its two terms).
    pub fn hessian(&mut self, side: Side, planes: &[f32], lane: usize, dof: usize, h: &mut [f64]) {
        let (l, n, cells) = (self.l, self.sx.first.len(), self.members.len());
        assert!(dof <= 8 && planes.len() >= dof * lane && h.len() >= dof * dof && lane >= n);
        // (The scratch rows are taken out while the side's supports and table are read.)
        let (mut g, mut gr) = (std::mem::take(&mut self.g), std::mem::take(&mut self.gr));
        g.clear();
        g.resize(cells * l, [0.0; 8]);
        let (sp, t) = self.side(side);
        let h = &mut h[..dof * dof];
        h.fill(0.0);
        for k in 0..n {
            let (c, s) = (self.cell_of[k], sp.slope[k]);
            if c == u16::MAX || s == 0.0 {
                continue;
            }
            let row = c as usize * l + sp.first(k);
            let (d, d2) = (sp.derivative(k), sp.second_derivative(k, l));
            let jk = pixel_jacobian(planes, lane, dof, k);
            let mut coef = 0.0;
            for b in 0..4 {
                let db = d[b] as f64;
                for (gc, v) in g[row + b].iter_mut().zip(&jk) {
                    *gc += db * v;
                }
                coef += d2[b] as f64 * t[row + b];
            }
            for r in 0..dof {
                for s in r..dof {
                    h[r * dof + s] += coef * jk[r] * jk[s];
                }
            }
        }
        for r in 0..self.windows {
            gr.clear();
            gr.resize(l, [0.0; 8]);
            for c in (0..cells).filter(|&c| self.members[c] >> r & 1 == 1) {
                for (gi, gc) in gr.iter_mut().zip(&g[c * l..(c + 1) * l]) {
                    for (a, b) in gi.iter_mut().zip(gc) {
                        *a += b;
                    }
                }
            }
            let inv_z = 1.0 / self.z[r];
            for (i, gi) in gr.iter().enumerate() {
                let (px, pu) = (self.px[r * l + i], self.pu[r * l + i]);
                let w = inv_z * inv_z * if side == Side::Current { -1.0 / px } else { -px / (pu * pu) };
                for a in 0..dof {
                    for b in a..dof {
                        h[a * dof + b] += w * gi[a] * gi[b];
                    }
                }
            }
        }
        for a in 0..dof {
            for b in 0..a {
                h[a * dof + b] = h[b * dof + a];
            }
        }
        (self.g, self.gr) = (g, gr);
    }

    /// The supports and the table `T` of `side`.
    fn side(&self, side: Side) -> (&Supports, &[f64]) {
        match side {
            Side::Current => (&self.sx, &self.tx),
            Side::Template => (&self.su, &self.tu),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each interval of an axis lies in exactly the windows that contain its points (which
    /// cover the grid unless they are narrower than their spacing).
    #[test]
    fn cells_follow_the_windows() {
        for (res, k, sp) in [(50usize, 3usize, 10usize), (13, 2, 3), (7, 1, 4), (20, 4, 2), (9, 3, 4)] {
            let size = res - (k - 1) * sp;
            let (of, mask) = axis_cells(res, k, sp, size);
            for (x, &i) in of.iter().enumerate() {
                let want = (0..k).filter(|u| (u * sp..u * sp + size).contains(&x)).fold(0u64, |m, u| m | 1 << u);
                assert_eq!(mask[i], want, "res {res} k {k} sp {sp} x {x}");
                assert!(want != 0 || size < sp);
            }
            assert!(mask.len() <= 2 * k + 1);
        }
    }
}
