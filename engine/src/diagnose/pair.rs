//! One AM × SSM on a template and a current frame: `f(I_0(w(x, q)), I_t(w(x, p)))` as a
//! function of either side's SSM parameters, sampled on the tracker's grid.
//!
//! Both sides share the template frame of the template's quad (the normalisation `N` of
//! `docs/ARCHITECTURE.md`): a grid point `u` of the unit square mapped by `B` onto the
//! normalised quad is sampled at `N⁻¹ G(p) u`. The template side is at `q = 0`, the current
//! side at `p*`, the SSM's parameters of the current quad (exact for the 8-DOF SSMs, the least
//! squares fit otherwise). Varying one side with the other fixed gives the gradients and
//! Hessians the search methods use (thesis §4.1, Eq. 4.2-4.18):
//! - current side: `∂f/∂I_t J_t` (FALK, FCLK, ESM's forward half) and
//!   `J_tᵀ ∂²f/∂I_t² J_t + Σ_k ∂f/∂I_t,k D_k` (the Std Hessian with the second-order term);
//! - template side: `∂f/∂I_0 J_0` (ICLK) and the same Hessian of `I_0`;
//!
//! with `J_k,s = ∇I(x_k) ∂x_k/∂p_s` and `D_k = (∂x_k/∂p)ᵀ ∇²I ∂x_k/∂p + ∇I · ∂²x_k/∂p²`.
//! On the [`SplineImage`] these are exact derivatives of `f`; on the tracker's view (bilinear
//! samples, central-difference gradient planes, [`Sampling::Tracker`]) they are the
//! linearisation the trackers step with.
use glam::{DMat3, DVec2};

use super::check::Differentiable;
use super::spline::SplineImage;
use crate::am::Am;
use crate::error::{Error, Result};
use crate::geometry::{isotropic_normalization, project, Quad};
use crate::grid::SamplingGrid;
use crate::image::Frame;
use crate::ssm::{derivatives::point_derivatives, Params, Ssm, SsmKind, MAX_DOF};
use crate::synth::bilinear_or_zero;

/// Which side of the pair a [`Side`] varies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Varying {
    /// The current image's warp `p` (the template fixed).
    Current,
    /// The template's warp `q` (the current image fixed at `p*`).
    Template,
}

/// How the images are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    /// The cubic B-spline: exact derivatives.
    Spline,
    /// What the trackers read: bilinear samples, and the frame's central-difference gradient
    /// planes sampled bilinearly for `J` (no second-order term).
    Tracker,
}

/// The AM × SSM on a template frame and a current frame.
#[derive(Debug)]
pub struct Pair<'a> {
    am: Am,
    ssm: Ssm,
    /// Template frame → image coordinates (`N⁻¹`).
    to_image: DMat3,
    /// The grid points in the template frame.
    points: Vec<DVec2>,
    template: &'a Frame,
    current: &'a Frame,
    /// `p*`.
    optimum: Params,
    /// Each side's values at its default parameters ([`Pair::at`]), by side (current,
    /// template) and sampling (spline, tracker): what the other side is compared with.
    fixed: [[Vec<f64>; 2]; 2],
}

/// Values, pixel Jacobian (`S` planes of `P`) and pixel Hessians (`S × S` planes of `P`) of one
/// side at its parameters.
struct Samples {
    values: Vec<f64>,
    jacobian: Vec<f64>,
    hessians: Vec<f64>,
}

impl<'a> Pair<'a> {
    /// `am` (on this grid, its template constants resolved on the template) and `ssm` on
    /// `res_x × res_y` grid points, the template at `template_quad` in `template`, the current image's optimum at
    /// `current_quad` in `current`. Gray frames only.
    pub fn new(
        am: &Am,
        ssm: SsmKind,
        (res_x, res_y): (usize, usize),
        template: &'a Frame,
        template_quad: &Quad,
        current: &'a Frame,
        current_quad: &Quad,
    ) -> Result<Self> {
        if template.channels() != 1 || current.channels() != 1 {
            return Err(Error::Config("diagnose reads gray frames".into()));
        }
        template_quad.validate()?;
        current_quad.validate()?;
        let n = isotropic_normalization(template_quad);
        let ssm = Ssm::new(ssm, &template_quad.warped(&n))?;
        let b = ssm.unit_to_corners()?;
        let grid = SamplingGrid::new(res_x, res_y)?;
        let points =
            (0..grid.len()).map(|k| project(&b, DVec2::new(grid.xs()[k] as f64, grid.ys()[k] as f64))).collect();
        let optimum = ssm.params_from_corners(&current_quad.warped(&n))?;
        // The model reads its patches on this grid (NGF's gradients, LKLD's windows).
        let mut on_grid = *am;
        on_grid.set_grid((res_x, res_y));
        let mut pair = Self {
            am: on_grid,
            ssm,
            to_image: n.inverse(),
            points,
            template,
            current,
            optimum,
            fixed: Default::default(),
        };
        for side in [Varying::Current, Varying::Template] {
            for sampling in [Sampling::Spline, Sampling::Tracker] {
                pair.fixed[side as usize][sampling as usize] =
                    pair.samples(side, sampling, &pair.at(side), false)?.values;
            }
        }
        pair.am = on_grid.for_template(pair.fixed_values(Varying::Template, Sampling::Spline))?;
        Ok(pair)
    }

    /// The model, its template constants resolved.
    pub fn am(&self) -> &Am {
        &self.am
    }

    /// The SSM (in the template frame).
    pub fn ssm(&self) -> &Ssm {
        &self.ssm
    }

    /// `p*`: the current side's parameters at the current quad.
    pub fn optimum(&self) -> &[f64] {
        &self.optimum[..self.ssm.dof()]
    }

    /// The parameters where `side` is evaluated by default: `p*` for the current side, the
    /// identity for the template.
    pub fn at(&self, side: Varying) -> Params {
        match side {
            Varying::Current => self.optimum,
            Varying::Template => self.ssm.identity(),
        }
    }

    /// The largest distance a corner of the sampled quad moves in the image per unit of each
    /// parameter at `p*` (central differences of the corners): parameter steps and plot ranges
    /// in pixels (no corner moves farther than that many pixels).
    pub fn corner_motion(&self) -> Result<Vec<f64>> {
        let (dof, h) = (self.ssm.dof(), 1e-6);
        let corners = |p: &Params| -> Result<Quad> { Ok(self.ssm.corners(p)?.warped(&self.to_image)) };
        (0..dof)
            .map(|s| {
                let (mut a, mut b) = (self.optimum, self.optimum);
                a[s] += h;
                b[s] -= h;
                let (qa, qb) = (corners(&a)?, corners(&b)?);
                Ok(qa.0.iter().zip(&qb.0).map(|(x, y)| (*x - *y).length()).fold(0.0, f64::max) / (2.0 * h))
            })
            .collect()
    }

    /// One side as a function of its parameters.
    pub fn side(&self, varying: Varying, sampling: Sampling) -> Side<'_, 'a> {
        Side { pair: self, varying, sampling }
    }

    /// `side`'s values at its default parameters.
    fn fixed_values(&self, side: Varying, sampling: Sampling) -> &[f64] {
        &self.fixed[side as usize][sampling as usize]
    }

    /// `f` with the varying side at `p`, the other at its default.
    fn f(&self, varying: Varying, sampling: Sampling, p: &[f64]) -> Result<f64> {
        let var = self.samples(varying, sampling, p, false)?.values;
        let (i0, it) = order(varying, &var, self.fixed_values(varying_other(varying), sampling));
        self.am.similarity(i0, it)
    }

    /// The varying side's samples at `p` (derivatives when `derivatives`).
    fn samples(&self, varying: Varying, sampling: Sampling, p: &[f64], derivatives: bool) -> Result<Samples> {
        let frame = match varying {
            Varying::Current => self.current,
            Varying::Template => self.template,
        };
        let dof = self.ssm.dof();
        let mut full = self.ssm.identity();
        full[..dof].copy_from_slice(&p[..dof]);
        let g = self.to_image * self.ssm.matrix(&full)?;
        let (dg, d2g) = (self.ssm.matrix_jacobian(&full)?, self.ssm.matrix_hessian(&full)?);
        let dg = dg.map(|m| self.to_image * m);
        let d2g = d2g.map(|row| row.map(|m| self.to_image * m));
        let np = self.points.len();
        let mut out = Samples {
            values: Vec::with_capacity(np),
            jacobian: vec![0.0; if derivatives { dof * np } else { 0 }],
            hessians: vec![0.0; if derivatives { dof * dof * np } else { 0 }],
        };
        let spline = SplineImage::new(frame.image());
        let (gx, gy) = frame.gradients();
        let (w, h) = (frame.image().width() as f64, frame.image().height() as f64);
        for (k, &u) in self.points.iter().enumerate() {
            let pd = derivatives.then(|| point_derivatives(&g, &dg, &d2g, dof, u));
            let x = pd.as_ref().map_or_else(|| project(&g, u), |pd| pd.w);
            if !x.is_finite() || x.x < 0.0 || x.y < 0.0 || x.x > w - 1.0 || x.y > h - 1.0 {
                return Err(Error::InvalidArgument(format!(
                    "sampling point {k} at {x} is off the {w}x{h} image: move the quad inside or narrow the range"
                )));
            }
            let (value, grad, hess) = match sampling {
                Sampling::Spline => {
                    let s = spline.sample(x);
                    (s.value, s.gradient, s.hessian)
                }
                Sampling::Tracker => (
                    bilinear_or_zero(frame.image(), x) as f64,
                    DVec2::new(bilinear_or_zero(gx, x) as f64, bilinear_or_zero(gy, x) as f64),
                    [0.0; 3],
                ),
            };
            out.values.push(value);
            let Some(pd) = pd else { continue };
            for a in 0..dof {
                let xa = DVec2::new(pd.dw_dp[0][a], pd.dw_dp[1][a]);
                out.jacobian[a * np + k] = grad.dot(xa);
                for b in 0..dof {
                    let xb = DVec2::new(pd.dw_dp[0][b], pd.dw_dp[1][b]);
                    let xab = DVec2::new(pd.d2w_dp2[0][a][b], pd.d2w_dp2[1][a][b]);
                    let curv = xa.x * (hess[0] * xb.x + hess[1] * xb.y) + xa.y * (hess[1] * xb.x + hess[2] * xb.y);
                    out.hessians[(a * dof + b) * np + k] = curv + grad.dot(xab);
                }
            }
        }
        Ok(out)
    }
}

fn varying_other(v: Varying) -> Varying {
    match v {
        Varying::Current => Varying::Template,
        Varying::Template => Varying::Current,
    }
}

/// `(I_0, I_t)` from the varying side's and the fixed side's values.
fn order<'v>(varying: Varying, var: &'v [f64], fixed: &'v [f64]) -> (&'v [f64], &'v [f64]) {
    match varying {
        Varying::Current => (fixed, var),
        Varying::Template => (var, fixed),
    }
}

/// One side of a [`Pair`] as a function of its parameters.
#[derive(Clone, Copy, Debug)]
pub struct Side<'p, 'a> {
    pair: &'p Pair<'a>,
    varying: Varying,
    sampling: Sampling,
}

impl<'p> Side<'p, '_> {
    /// The varying side's samples, `∂f/∂I` of it, and the fixed side's values (borrowed from
    /// the pair, not copied).
    fn pixel_gradient(&self, p: &[f64]) -> Result<(Samples, Vec<f64>, &'p [f64])> {
        let pair = self.pair;
        let var = pair.samples(self.varying, self.sampling, p, true)?;
        let fixed = pair.fixed_values(varying_other(self.varying), self.sampling);
        let (i0, it) = order(self.varying, &var.values, fixed);
        let mut df = vec![0.0; i0.len()];
        match self.varying {
            Varying::Current => pair.am.df_dit(i0, it, &mut df)?,
            Varying::Template => pair.am.df_di0(i0, it, &mut df)?,
        }
        Ok((var, df, fixed))
    }
}

impl Differentiable for Side<'_, '_> {
    fn dof(&self) -> usize {
        self.pair.ssm.dof()
    }

    fn f(&self, p: &[f64]) -> Result<f64> {
        self.pair.f(self.varying, self.sampling, p)
    }

    fn gradient(&self, p: &[f64], out: &mut [f64]) -> Result<()> {
        let (var, df, _) = self.pixel_gradient(p)?;
        Am::jacobian(&df, &var.jacobian, self.dof(), out);
        Ok(())
    }

    fn hessian(&self, p: &[f64], out: &mut [f64]) -> Result<()> {
        let (var, df, fixed) = self.pixel_gradient(p)?;
        let (am, dof) = (&self.pair.am, self.dof());
        match self.varying {
            Varying::Current => am.curr_hessian(fixed, &var.values, &var.jacobian, dof, out)?,
            Varying::Template => am.init_hessian(&var.values, fixed, &var.jacobian, dof, out)?,
        }
        am.add_second_order(&df, &var.hessians, dof, out);
        debug_assert!(dof <= MAX_DOF);
        Ok(())
    }
}
