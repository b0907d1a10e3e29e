//! LKLD, the localised KLD (MTF; spec `appearance-models.md` §15, not in the thesis's study):
//! the sum of KLD (`am::kld`) over LSCV's overlapping windows of the sampling grid (spec §4.4:
//! `K_u × K_v` windows of `(N_x − (K_u − 1) sp) × (N_y − (K_v − 1) sp)` points, `sp` apart),
//! each window's marginals over its own pixels (all channels of them):
//!
//! ```text
//! f = −Σ_r Σ_i P_t^r(i) log(P_t^r(i) / P_0^r(i)) ≤ 0,   P^r as KLD's over window r (Z_r = N_r + s L²)
//! ```
//! so derivatives and Hessians are the windows' KLD ones added up. Comparing distributions per
//! window keeps where the intensities are, which a single histogram forgets (KLD is blind to
//! any warp that keeps the patch's histogram). This is the definition, one KLD per window; the
//! batch kernel (`kernels::local_kld`) sums per cell of the windows' overlap instead, and the
//! tests compare the two. MTF indexes a window's pixels with the window's width for the row
//! stride (`y · size_x + x`), which reads the wrong pixels; here they are the window's.
use regtrack_kernels::histogram::Regions;
use regtrack_kernels::local_kld::MAX_WINDOWS;

use super::kld::Marginals;
use crate::error::{Error, Result};

/// The windows' pixels and marginals.
pub(super) struct Local {
    p: usize,
    windows: Vec<(Vec<usize>, Marginals)>,
}

impl Local {
    /// LKLD of the pair on a `res_x × res_y` grid (row-major; `C` channels one after the
    /// other), over the values `keep` marks (all of them without).
    pub fn new(
        i0: &[f64],
        it: &[f64],
        (rx, ry): (usize, usize),
        regions: Regions,
        (bins, seed): (usize, f64),
        keep: Option<&[bool]>,
    ) -> Result<Self> {
        let (n, p) = (rx * ry, i0.len());
        if n == 0 || !p.is_multiple_of(n) {
            return Err(Error::Config(format!("lkld needs the patch's grid shape: {rx}x{ry} for {p} values")));
        }
        let fits = regions.size(rx, ry).filter(|_| regions.ku * regions.kv <= MAX_WINDOWS);
        let (wx, wy) = fits.ok_or_else(|| {
            Error::Config(format!(
                "lkld: {}x{} windows {} points apart do not fit a {rx}x{ry} grid (at most {MAX_WINDOWS} windows)",
                regions.ku, regions.kv, regions.spacing
            ))
        })?;
        let mut windows = Vec::with_capacity(regions.ku * regions.kv);
        for v in 0..regions.kv {
            for u in 0..regions.ku {
                let (x0, y0) = (u * regions.spacing, v * regions.spacing);
                let idx: Vec<usize> = (0..p)
                    .filter(|&k| {
                        let (x, y) = ((k % n) % rx, (k % n) / rx);
                        (x0..x0 + wx).contains(&x) && (y0..y0 + wy).contains(&y) && keep.is_none_or(|m| m[k])
                    })
                    .collect();
                let take = |v: &[f64]| -> Vec<f64> { idx.iter().map(|&k| v[k]).collect() };
                let m = Marginals::new(&take(i0), &take(it), bins, seed)?;
                windows.push((idx, m));
            }
        }
        Ok(Self { p, windows })
    }

    pub fn f(&self) -> f64 {
        self.windows.iter().map(|(_, m)| m.f()).sum()
    }

    /// The windows' gradients added up: `∂f/∂I_t` (`template` false) or `∂f/∂I_0`.
    pub fn gradient(&self, template: bool, out: &mut [f64]) {
        out.fill(0.0);
        for (idx, m) in &self.windows {
            let mut g = vec![0.0; idx.len()];
            if template {
                m.gradient_0(&mut g);
            } else {
                m.gradient_t(&mut g);
            }
            idx.iter().zip(&g).for_each(|(&k, v)| out[k] += v);
        }
    }

    /// The windows' exact p-space Hessians added up, along `I_t(p)` (`template` false) or
    /// `I_0(p)`, with the pixel Jacobian `j` (`dof` planes of `P` values).
    pub fn hessian(&self, template: bool, j: &[f64], dof: usize, out: &mut [f64]) {
        out.fill(0.0);
        let mut h = vec![0.0; dof * dof];
        for (idx, m) in &self.windows {
            let jr: Vec<f64> = (0..dof).flat_map(|s| idx.iter().map(move |&k| j[s * self.p + k])).collect();
            m.hessian(template, &jr, dof, &mut h);
            out.iter_mut().zip(&h).for_each(|(o, v)| *o += v);
        }
    }
}
