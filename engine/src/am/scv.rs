//! The conditional-variance family (thesis §5.1.2-5.1.4; spec `appearance-models.md` §3.3,
//! §4.2-4.4): SSD in bin units against a patch mapped through the joint histogram's
//! conditional expectation, which adapts the model to a changing intensity mapping.
//!
//! With `m = (L − 1)/255` (pixel values in bin units `v = m I`), `bin(v) = ⌊v + ½⌋` clamped to
//! `0..L` and the joint histogram `H(i, j) = #{k : bin(v_tk) = i, bin(v_0k) = j}`:
//! ```text
//! SCV   Î_0 = h(bin(v_0)),  h(j) = E[v_t | bin(v_0) = j]     f = −½ ‖v_t − Î_0‖²
//! RSCV  Î_t = g̃(v_t),       g(i) = E[v_0 | bin(v_t) = i]     f = −½ ‖Î_t − v_0‖²
//! LSCV  Î_0 = Σ_r W_r ⊙ (a_r v_0 + b_r)                            f = −½ ‖v_t − Î_0‖²
//!       (a_r, b_r): least squares over all bins j of h_r(j) ≈ a_r j + b_r, h_r the map of SCV
//!       over window r of the sampling grid; W_r ∝ 1/(1 + |x − c_r|²), normalised (spec §4.4,
//!       the erratum to Eq. 5.12: the affine map applies to I_0)
//! ```
//! The conditional means are the thesis's joint-histogram ones (`Σ_i i H(i, j) / Σ_i H(i, j)`)
//! with the mapped-to side kept as values rather than bins (`kernels::histogram`: the map is
//! then continuous in the moving patch, and the iterations converge). An empty bin maps to
//! itself. RSCV looks `g` up linearly between the bins around `v_t` (`g̃`, MTF's
//! `weighted_mapping`; an empty bin there takes the value between its nearest non-empty
//! neighbours instead of itself): its map applies to the moving patch, and a step function
//! there makes the residual jump as the warp moves (measured: ICLK + RSCV then ran all 30
//! iterations of every frame).
//!
//! Derivatives (thesis §5.1, Eq. 5.2-5.3): `∂f/∂I_t = m (Î_0 − v_t)` and `∂f/∂I_0 = −∂f/∂I_t`
//! for SCV and LSCV, `∂f/∂I_0 = m (Î_t − v_0)` and `∂f/∂I_t = −∂f/∂I_0` for RSCV: those of
//! SSD against the mapped side held fixed, the map's Jacobian taken as the identity. SCV's
//! `∂f/∂I_t` is exact (each `h(j)` is the mean of `v_t` over template bin `j`, so the map's own
//! derivative sums to zero within the bin), and its `f` is a step function of `I_0`; the
//! others are approximations whose direction the tests check against central differences. Every
//! Hessian is the Gauss-Newton one, `−m² JᵀJ` (§4: `∂²f/∂Î² = −I`); SCV's exact one is
//! `−m² Jᵀ(I − Π)J`, `Π` the mean over each template bin, which the Gauss-Newton one bounds
//! from below (a damped step).
//!
//! `f(I, I)` is not 0: SCV compares `v` with the mean of its template bin, a quantisation
//! floor of about `−P/24` (a uniform error of ±½ bin per pixel).
use regtrack_kernels::histogram::Regions;

use crate::error::{Error, Result};

/// The 8-bit range the bins span.
const PIX_MAX: f64 = 255.0;

/// Bin units per intensity unit, `(L − 1)/255`.
pub(super) fn scale(bins: usize) -> f64 {
    (bins - 1) as f64 / PIX_MAX
}

fn bin(v: f64, bins: usize) -> usize {
    let b = (v + 0.5).floor();
    if b.is_nan() || b <= 0.0 {
        0
    } else {
        (b as usize).min(bins - 1)
    }
}

/// `h(j) = E[a | bin(c) = j]` over the pixels `keep` selects (an empty bin maps to itself), for
/// values already in bin units: the joint histogram's conditional mean with `a` kept as a value
/// (`kernels::histogram` has why); with the pixel count of each bin.
fn conditional_means(a: &[f64], c: &[f64], keep: impl Fn(usize) -> bool, bins: usize) -> (Vec<f64>, Vec<usize>) {
    let (mut sums, mut counts) = (vec![0.0; bins], vec![0; bins]);
    for k in (0..a.len()).filter(|&k| keep(k)) {
        sums[bin(c[k], bins)] += a[k];
        counts[bin(c[k], bins)] += 1;
    }
    let h = (0..bins).map(|j| if counts[j] > 0 { sums[j] / counts[j] as f64 } else { j as f64 }).collect();
    (h, counts)
}

/// A pair in bin units with its mapped side.
pub(super) struct Mapped {
    /// `m`: bin units per intensity unit.
    m: f64,
    /// The fixed side in bin units: `v_t` (SCV, LSCV) or `v_0` (RSCV).
    fixed: Vec<f64>,
    /// The mapped side: `Î_0` (SCV, LSCV) or `Î_t` (RSCV).
    mapped: Vec<f64>,
    /// Whether the mapped side is the current patch (RSCV).
    reversed: bool,
}

impl Mapped {
    /// SCV (`reversed` false: the template mapped) or RSCV (true: the current patch mapped).
    pub fn global(i0: &[f64], it: &[f64], bins: usize, reversed: bool) -> Self {
        let m = scale(bins);
        let (v0, vt): (Vec<f64>, Vec<f64>) = (i0.iter().map(|v| m * v).collect(), it.iter().map(|v| m * v).collect());
        let (from, to) = if reversed { (&vt, &v0) } else { (&v0, &vt) };
        // The map sends `from`'s bins to the mean of `to`'s.
        let (mut h, counts) = conditional_means(to, from, |_| true, bins);
        let mapped = if reversed {
            // The empty bins filled from their nearest non-empty neighbours.
            let filled: Vec<usize> = (0..bins).filter(|&j| counts[j] > 0).collect();
            if let (Some(&lo), Some(&hi)) = (filled.first(), filled.last()) {
                let g = h.clone();
                for (j, hj) in h.iter_mut().enumerate() {
                    let below = filled.iter().rev().find(|&&i| i <= j).copied().unwrap_or(lo);
                    let above = filled.iter().find(|&&i| i >= j).copied().unwrap_or(hi);
                    *hj = if below == above {
                        g[below]
                    } else {
                        g[below] + (g[above] - g[below]) * (j - below) as f64 / (above - below) as f64
                    };
                }
            }
            // Linear between the bins around v (the ends held flat).
            from.iter()
                .map(|&v| {
                    let x = if v.is_nan() { 0.0 } else { v.clamp(0.0, (bins - 1) as f64) };
                    let j0 = (x.floor() as usize).min(bins - 2);
                    h[j0] + (x - j0 as f64) * (h[j0 + 1] - h[j0])
                })
                .collect()
        } else {
            from.iter().map(|&v| h[bin(v, bins)]).collect()
        };
        let fixed = if reversed { v0 } else { vt };
        Self { m, fixed, mapped, reversed }
    }

    /// LSCV on a `res_x × res_y` grid (row-major; `C` channels one after the other).
    pub fn local(i0: &[f64], it: &[f64], bins: usize, grid: (usize, usize), regions: Regions) -> Result<Self> {
        let (rx, ry) = grid;
        let n = rx * ry;
        if n == 0 || !i0.len().is_multiple_of(n) {
            return Err(Error::Config(format!("lscv needs the patch's grid shape: {rx}x{ry} for {} values", i0.len())));
        }
        let (wx, wy) = regions.size(rx, ry).ok_or_else(|| {
            Error::Config(format!(
                "lscv: {}x{} windows {} points apart do not fit a {rx}x{ry} grid",
                regions.ku, regions.kv, regions.spacing
            ))
        })?;
        let m = scale(bins);
        let (v0, vt): (Vec<f64>, Vec<f64>) = (i0.iter().map(|v| m * v).collect(), it.iter().map(|v| m * v).collect());
        let jbar = (bins - 1) as f64 / 2.0;
        let sxx: f64 = (0..bins).map(|j| (j as f64 - jbar).powi(2)).sum();
        let mut fits = vec![];
        for v in 0..regions.kv {
            for u in 0..regions.ku {
                let (x0, y0) = (u * regions.spacing, v * regions.spacing);
                let inside = |k: usize| {
                    let (x, y) = ((k % n) % rx, (k % n) / rx);
                    (x0..x0 + wx).contains(&x) && (y0..y0 + wy).contains(&y)
                };
                let (h, _) = conditional_means(&vt, &v0, inside, bins);
                let hbar = h.iter().sum::<f64>() / bins as f64;
                let a = (0..bins).map(|j| (j as f64 - jbar) * (h[j] - hbar)).sum::<f64>() / sxx;
                let centre = (x0 as f64 + (wx - 1) as f64 / 2.0, y0 as f64 + (wy - 1) as f64 / 2.0);
                fits.push((a, hbar - a * jbar, centre));
            }
        }
        let mapped = (0..v0.len())
            .map(|k| {
                let (x, y) = (((k % n) % rx) as f64, ((k % n) / rx) as f64);
                let w: Vec<f64> =
                    fits.iter().map(|(_, _, (cx, cy))| 1.0 / (1.0 + (x - cx).powi(2) + (y - cy).powi(2))).collect();
                let total: f64 = w.iter().sum();
                fits.iter().zip(&w).map(|((a, b, _), w)| w / total * (a * v0[k] + b)).sum()
            })
            .collect();
        Ok(Self { m, fixed: vt, mapped, reversed: false })
    }

    /// `f = −½ ‖fixed − mapped‖²` in bin units.
    pub fn f(&self) -> f64 {
        -0.5 * self.fixed.iter().zip(&self.mapped).map(|(a, b)| (a - b) * (a - b)).sum::<f64>()
    }

    /// `∂f/∂I_t` (exact for SCV; the identity-map approximation for RSCV and LSCV).
    pub fn df_dit(&self, out: &mut [f64]) {
        // SCV: ∂f/∂I_t = m (Î_0 − v_t); RSCV: m (v_0 − Î_t).
        for (o, (x, y)) in out.iter_mut().zip(self.fixed.iter().zip(&self.mapped)) {
            *o = if self.reversed { self.m * (x - y) } else { self.m * (y - x) };
        }
    }

    /// `∂f/∂I_0 = −∂f/∂I_t` (the identity-map approximation).
    pub fn df_di0(&self, out: &mut [f64]) {
        self.df_dit(out);
        out.iter_mut().for_each(|v| *v = -*v);
    }

    /// The Gauss-Newton Hessian `−m² JᵀJ`.
    pub fn hessian(&self, j: &[f64], dof: usize, out: &mut [f64]) {
        let p = self.fixed.len();
        super::ssd::neg_jtj(j, dof, p, out);
        out.iter_mut().for_each(|v| *v *= self.m * self.m);
    }
}
