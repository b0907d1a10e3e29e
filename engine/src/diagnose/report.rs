//! The diagnosis of one AM × SSM: derivative checks and cost surfaces.
use std::fmt;

use super::check::{check, Check, Differentiable, Quantity};
use super::pair::{Pair, Sampling, Varying};
use crate::error::Result;
use crate::ssm::SsmKind;

/// How far and how finely a diagnosis looks, in pixels of corner motion (each parameter's
/// unit is converted with [`Pair::corner_motion`], so every parameter's plot spans the same
/// image motion).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiagnoseOptions {
    /// Half-width of each cost surface (default 5 px).
    pub range_px: f64,
    /// Samples per surface (default 41).
    pub samples: usize,
    /// Central-difference step of the exact gradient checks (default 1e-3 px).
    pub gradient_step_px: f64,
    /// Second-difference step of the exact Hessian checks (default 1e-3 px: their truncation
    /// error falls as the step squared, and is 6e-3 at 3e-3 px for NGF x AST on the coins).
    pub hessian_step_px: f64,
    /// Central-difference step on the tracker's piecewise-linear view (default 0.25 px).
    pub tracker_step_px: f64,
    /// Where the tracker's gradients are checked: every parameter moved from its default by
    /// an equal share of this many pixels (default 1 px; at the optimum itself the gradient
    /// is nearly zero and its direction noise).
    pub tracker_offset_px: f64,
}

impl Default for DiagnoseOptions {
    fn default() -> Self {
        Self {
            range_px: 5.0,
            samples: 41,
            gradient_step_px: 1e-3,
            hessian_step_px: 1e-3,
            tracker_step_px: 0.25,
            tracker_offset_px: 1.0,
        }
    }
}

/// The largest relative error ([`Check::error`]) an exact gradient may show at the default
/// steps. Over every AM × SSM on camera.png and a homography of it the worst is 3.9e-5, on the
/// coins fixture 3.6e-5 (docs/RESULTS.md); a wrong formula is off by far more (a 1 % error in
/// the largest entry is 1e-2).
pub const GRADIENT_TOLERANCE: f64 = 1e-3;
/// The same for an exact Hessian: second differences are coarser (worst 2.7e-4 and 7.1e-4
/// there).
pub const HESSIAN_TOLERANCE: f64 = 1e-2;

/// `f` and `∂f/∂p_s` along one parameter around `p*`, the other parameters fixed.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// The parameter.
    pub param: usize,
    /// Offsets from `p*` in parameter units.
    pub offsets: Vec<f64>,
    /// The same offsets as corner motion in pixels (signed: the farthest corner's distance).
    pub offsets_px: Vec<f64>,
    /// `f` on the spline image.
    pub f: Vec<f64>,
    /// `f` as the trackers read the image (bilinear samples).
    pub f_tracker: Vec<f64>,
    /// The analytic `∂f/∂p_s` on the spline image.
    pub gradient: Vec<f64>,
    /// Central differences of `f` on the spline image.
    pub gradient_numerical: Vec<f64>,
}

/// The diagnosis of one AM × SSM at one frame pair.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// The model's name (`ssd`, `ncc+mi`, ...).
    pub am: String,
    /// The SSM.
    pub ssm: SsmKind,
    /// `p*`, the current side's parameters at the current quad.
    pub optimum: Vec<f64>,
    /// The farthest corner's motion in pixels per unit of each parameter.
    pub corner_motion: Vec<f64>,
    /// The derivative checks (none for a model without derivatives).
    pub checks: Vec<Check>,
    /// One cost surface per parameter, on the current side.
    pub surfaces: Vec<Surface>,
    /// Why checks are missing or approximate, when they are.
    pub note: Option<String>,
}

impl Report {
    /// The exact derivatives that failed their check.
    pub fn flagged(&self) -> impl Iterator<Item = &Check> {
        self.checks.iter().filter(|c| c.flagged())
    }
}

/// Diagnoses `pair` (module docs of [`super`]).
pub fn diagnose(pair: &Pair<'_>, opts: &DiagnoseOptions) -> Result<Report> {
    diagnose_sides(
        pair,
        opts,
        &pair.side(Varying::Current, Sampling::Spline),
        &pair.side(Varying::Template, Sampling::Spline),
    )
}

/// [`diagnose`] with the exact sides given: `pair`'s own, or (to show that the report catches
/// a wrong formula) a wrapper of them with a deliberate error.
pub fn diagnose_sides(
    pair: &Pair<'_>,
    opts: &DiagnoseOptions,
    current: &dyn Differentiable,
    template: &dyn Differentiable,
) -> Result<Report> {
    let (am, ssm) = (pair.am(), pair.ssm());
    let motion = pair.corner_motion()?;
    let steps = |px: f64| motion.iter().map(|m| px / m.max(1e-300)).collect::<Vec<_>>();
    let surfaces = surfaces(pair, opts, current, &motion)?;
    let mut report = Report {
        am: am.name(),
        ssm: ssm.kind(),
        optimum: pair.optimum().to_vec(),
        corner_motion: motion.clone(),
        checks: Vec::new(),
        surfaces,
        note: None,
    };
    if !am.is_differentiable() {
        report.note = Some(format!("{} has no derivatives: cost surfaces only", report.am));
        return Ok(report);
    }
    // The SCV family's derivatives treat the intensity map as fixed (thesis Eq. 5.2-5.3):
    // only SCV's current-image gradient is exact.
    let conditional = am.kind.is_conditional();
    if conditional {
        report.note = Some(format!(
            "{}: the intensity map is held fixed (Eq. 5.2-5.3); only scv's current-image gradient is exact, \
             the rest are approximations, reported and not judged",
            report.am
        ));
    }
    let exact_current_gradient = !conditional || am.kind == crate::am::AmKind::Scv;
    let (g, h, t) = (steps(opts.gradient_step_px), steps(opts.hessian_step_px), steps(opts.tracker_step_px));
    let (pc, pt) = (pair.at(Varying::Current), pair.at(Varying::Template));
    let dof = ssm.dof();
    let (pc, pt) = (&pc[..dof], &pt[..dof]);
    let tracked_c = pair.side(Varying::Current, Sampling::Tracker);
    let tracked_t = pair.side(Varying::Template, Sampling::Tracker);
    let off = |p: &[f64]| -> Vec<f64> {
        p.iter().zip(&motion).map(|(v, m)| v + opts.tracker_offset_px / (dof as f64 * m.max(1e-300))).collect()
    };
    let (oc, ot) = (off(pc), off(pt));
    let moved = |what: &str| format!("gradient as tracked, {what}, {} px off", opts.tracker_offset_px);
    report.checks = vec![
        check(
            "gradient, current image (FALK, IALK, FCLK, ESM)",
            current,
            Quantity::Gradient,
            pc,
            &g,
            exact_current_gradient,
            GRADIENT_TOLERANCE,
        )?,
        check(
            "Hessian, current image, with the second-order term",
            current,
            Quantity::Hessian,
            pc,
            &h,
            !conditional,
            HESSIAN_TOLERANCE,
        )?,
        check("gradient, template (ICLK)", template, Quantity::Gradient, pt, &g, !conditional, GRADIENT_TOLERANCE)?,
        check(
            "Hessian, template, with the second-order term",
            template,
            Quantity::Hessian,
            pt,
            &h,
            !conditional,
            HESSIAN_TOLERANCE,
        )?,
        check(moved("current image"), &tracked_c, Quantity::Gradient, &oc, &t, false, GRADIENT_TOLERANCE)?,
        check(moved("template"), &tracked_t, Quantity::Gradient, &ot, &t, false, GRADIENT_TOLERANCE)?,
    ];
    Ok(report)
}

fn surfaces(
    pair: &Pair<'_>,
    opts: &DiagnoseOptions,
    current: &dyn Differentiable,
    motion: &[f64],
) -> Result<Vec<Surface>> {
    let tracked = pair.side(Varying::Current, Sampling::Tracker);
    let dof = pair.ssm().dof();
    let differentiable = pair.am().is_differentiable();
    let n = opts.samples.max(2);
    let mut grad = vec![0.0; dof];
    (0..dof)
        .map(|s| {
            let step = opts.gradient_step_px / motion[s];
            let mut out = Surface {
                param: s,
                offsets: Vec::with_capacity(n),
                offsets_px: Vec::with_capacity(n),
                f: Vec::with_capacity(n),
                f_tracker: Vec::with_capacity(n),
                gradient: Vec::with_capacity(n),
                gradient_numerical: Vec::with_capacity(n),
            };
            for i in 0..n {
                let px = opts.range_px * (2.0 * i as f64 / (n - 1) as f64 - 1.0);
                let mut p = pair.optimum().to_vec();
                p[s] += px / motion[s];
                out.offsets.push(px / motion[s]);
                out.offsets_px.push(px);
                out.f.push(current.f(&p)?);
                out.f_tracker.push(tracked.f(&p)?);
                if differentiable {
                    current.gradient(&p, &mut grad)?;
                    out.gradient.push(grad[s]);
                    let mut a = p.clone();
                    a[s] += step;
                    let mut b = p;
                    b[s] -= step;
                    out.gradient_numerical.push((current.f(&a)? - current.f(&b)?) / (2.0 * step));
                }
            }
            Ok(out)
        })
        .collect()
}

impl fmt::Display for Report {
    /// A table: one row per check (error, tolerance, cosine, verdict).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} x {} (p* = {:.4?})", self.am, self.ssm, self.optimum)?;
        if let Some(n) = &self.note {
            writeln!(f, "  note: {n}")?;
        }
        for c in &self.checks {
            let (verdict, tolerance) = match (c.exact, c.flagged()) {
                (false, _) => ("approximation", "-".to_string()),
                (true, true) => ("FLAGGED", format!("{:.0e}", c.tolerance)),
                (true, false) => ("ok", format!("{:.0e}", c.tolerance)),
            };
            writeln!(
                f,
                "  {:<52} error {:>9.2e} (tolerance {tolerance:>5})  cosine {:.6}  {verdict}",
                c.name, c.error, c.cosine
            )?;
        }
        Ok(())
    }
}
