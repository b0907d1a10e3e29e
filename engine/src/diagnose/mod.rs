//! Diagnostics of an appearance model × state-space model on real frames (MTF's Diagnostics
//! module; thesis §4.1, Eq. 4.2-4.18, Ch. 5 and 6): the cost surface `f` and its gradient
//! along each SSM parameter around the ground truth, and every analytic gradient and Hessian
//! the search methods use compared with central differences of `f`.
//!
//! A user whose tracker fails on their data sees here whether the AM's optimum is where the
//! ground truth is, how wide its basin is, and whether the linearisation the trackers step
//! with points the way the cost surface falls; a developer sees a wrong derivative flagged.
//!
//! - [`SplineImage`]: the frames as cubic B-splines, on which the derivatives are exact.
//! - [`Pair`]: `f(I_0(w(x, q)), I_t(w(x, p)))` on the tracker's sampling grid, either side
//!   varying ([`Side`]).
//! - [`check`]: a [`Differentiable`]'s analytic gradient or Hessian against differences.
//! - [`diagnose`]: the checks and surfaces of one AM × SSM, as a [`Report`].
mod check;
mod pair;
mod report;
mod spline;

pub use check::{check, numerical_gradient, numerical_hessian, Check, Differentiable, Quantity};
pub use pair::{Pair, Sampling, Side, Varying};
pub use report::{diagnose, diagnose_sides, DiagnoseOptions, Report, Surface, GRADIENT_TOLERANCE, HESSIAN_TOLERANCE};
pub use spline::{SplineImage, SplineSample};

#[cfg(test)]
mod tests;
