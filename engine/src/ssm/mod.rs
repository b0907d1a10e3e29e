//! State-space models (thesis Ch. 6): the warp `w(x, p) = h⁻¹(G(p) h(x))`, its derivatives,
//! updates, inversion and composition, estimators and samplers.
//!
//! Every SSM is defined by its matrix `G(p)` and the matrix derivatives `∂G/∂p_j`,
//! `∂²G/∂p_i∂p_j`; the point derivatives `∂w/∂p`, `∂²w/∂p²`, `∂w/∂x`, `∂²w/∂x²` follow from one
//! chain rule through `h⁻¹` (see [`derivatives`]). So the per-SSM code is a handful of 3×3
//! matrices, and the per-pixel work stays in the batched kernels.
//!
//! Parameters act in the tracker's *template frame*: image coordinates moved to the centroid
//! of the initial quad and scaled isotropically so its mean corner radius is `√2/2`
//! (`docs/ARCHITECTURE.md`). The scaling is a similarity, so each SSM keeps its meaning (a
//! translation of the template frame is a translation in the image, an isometry an isometry),
//! and the parameters stay of order one.
mod cbh;
pub mod derivatives;
pub mod estimate;
mod kind;
pub mod sampler;
mod sl3;

use glam::{DMat3, DVec2};

pub use derivatives::PointDerivatives;
pub use kind::SsmKind;

use crate::error::{Error, Result};
use crate::geometry::{homography_from_4, project, Quad};

/// The largest number of SSM parameters.
pub const MAX_DOF: usize = 8;

/// SSM parameters; the first [`SsmKind::dof`] entries are used, the rest are 0.
pub type Params = [f64; MAX_DOF];

/// `∂G/∂p_j` for each parameter (unused entries are zero).
pub type MatrixJacobian = [DMat3; MAX_DOF];

/// `∂²G/∂p_i∂p_j` (symmetric; unused entries are zero).
pub type MatrixHessian = [[DMat3; MAX_DOF]; MAX_DOF];

/// An SSM bound to the reference corners of one tracker, in its template frame. Only the
/// corner-based homography uses the corners in its parameterisation; every SSM uses them for
/// corner ↔ state conversions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ssm {
    kind: SsmKind,
    corners: Quad,
    /// The unit square → reference corners map, once (`None` when the closed form fails).
    unit_to_corners: Option<DMat3>,
}

impl Ssm {
    /// `kind` with reference corners `corners` (checked: a valid quad).
    pub fn new(kind: SsmKind, corners: &Quad) -> Result<Self> {
        corners.validate()?;
        Ok(Self::on(kind, *corners))
    }

    /// `kind` on the normalised unit square.
    pub fn unit(kind: SsmKind) -> Self {
        Self::on(kind, Quad::UNIT_SQUARE)
    }

    fn on(kind: SsmKind, corners: Quad) -> Self {
        let unit_to_corners = homography_from_4(&Quad::UNIT_SQUARE.0, &corners.0).ok();
        Self { kind, corners, unit_to_corners }
    }

    /// The homography of the unit square onto the reference corners (closed form, computed when
    /// the SSM is made: the `N_hom` sampler needs it for every draw).
    pub fn unit_to_corners(&self) -> Result<DMat3> {
        // (Where the closed form failed, again for its error.)
        self.unit_to_corners.map_or_else(|| homography_from_4(&Quad::UNIT_SQUARE.0, &self.corners.0), Ok)
    }

    /// The model.
    pub fn kind(&self) -> SsmKind {
        self.kind
    }
    /// Number of parameters `S`.
    pub fn dof(&self) -> usize {
        self.kind.dof()
    }
    /// The reference corners.
    pub fn corners_ref(&self) -> &Quad {
        &self.corners
    }

    fn check(&self, p: &[f64]) -> Result<()> {
        if p.len() < self.dof() || p[..self.dof()].iter().any(|v| !v.is_finite()) {
            return Err(Error::Config(format!(
                "{} parameters must be {} finite numbers, got {p:?}",
                self.kind,
                self.dof()
            )));
        }
        Ok(())
    }

    /// The warp matrix `G(p)`.
    pub fn matrix(&self, p: &[f64]) -> Result<DMat3> {
        self.check(p)?;
        let g = match self.kind {
            SsmKind::Sl3 => sl3::matrix(p),
            SsmKind::Cbh => cbh::matrix(&self.corners, p)?,
            k => k.linear_matrix(p),
        };
        finite(g, "warp matrix")
    }

    /// The parameters of a matrix of this SSM's group (the inverse of [`matrix`](Self::matrix));
    /// a general matrix is projected: scale normalised, then the SSM's entries read off (for
    /// a proper fit of a general transform use [`estimate::fit`]).
    pub fn params(&self, g: &DMat3) -> Result<Params> {
        if !g.is_finite() || g.determinant().abs() < 1e-300 {
            return Err(Error::Config(format!("singular or non-finite warp matrix {g:?}")));
        }
        let p = match self.kind {
            SsmKind::Sl3 => sl3::params(g)?,
            SsmKind::Cbh => cbh::params(&self.corners, g)?,
            k => k.linear_params(&(*g * (1.0 / g.z_axis.z))),
        };
        if p.iter().all(|v| v.is_finite()) {
            Ok(p)
        } else {
            Err(Error::Config(format!("the {} parameters of {g:?} are not finite", self.kind)))
        }
    }

    /// `∂G/∂p_j` at `p`.
    pub fn matrix_jacobian(&self, p: &[f64]) -> Result<MatrixJacobian> {
        self.check(p)?;
        Ok(match self.kind {
            SsmKind::Sl3 => sl3::jacobian(p),
            SsmKind::Cbh => cbh::derivatives(&self.corners, p)?.1,
            k => k.linear_jacobian(p),
        })
    }

    /// `∂²G/∂p_i∂p_j` at `p`.
    pub fn matrix_hessian(&self, p: &[f64]) -> Result<MatrixHessian> {
        self.check(p)?;
        Ok(match self.kind {
            SsmKind::Sl3 => sl3::hessian(p),
            SsmKind::Cbh => cbh::derivatives(&self.corners, p)?.2,
            k => k.linear_hessian(p),
        })
    }

    /// Brings a product of group elements back onto the group (scale, rounding drift):
    /// `G/G₂₂` for the projective SSMs, `G/∛det` for SL3, an exact re-projection for the others.
    pub fn normalize(&self, g: &DMat3) -> Result<DMat3> {
        let out = match self.kind {
            SsmKind::Homography | SsmKind::Cbh => *g * (1.0 / g.z_axis.z),
            SsmKind::Sl3 => *g * (1.0 / g.determinant().cbrt()),
            k => k.linear_matrix(&self.params(g)?),
        };
        finite(out, "normalised warp")
    }

    /// The identity parameters (all zero for every SSM).
    pub fn identity(&self) -> Params {
        [0.0; MAX_DOF]
    }

    /// Additive update `p + Δp` (thesis §4.1.3, FALK/IALK).
    pub fn additive_update(&self, p: &[f64], dp: &[f64]) -> Result<Params> {
        self.check(p)?;
        self.check(dp)?;
        Ok(std::array::from_fn(|j| if j < self.dof() { p[j] + dp[j] } else { 0.0 }))
    }

    /// Compositional update `p ∘ Δp`: `G ← G(p) G(Δp)` (Eq. 4.19).
    pub fn compositional_update(&self, p: &[f64], dp: &[f64]) -> Result<Params> {
        let g = self.normalize(&(self.matrix(p)? * self.matrix(dp)?))?;
        self.params(&g)
    }

    /// `p⁻¹` with `w(w(x, p), p⁻¹) = x` (Eq. 4.20).
    pub fn invert(&self, p: &[f64]) -> Result<Params> {
        let g = self.matrix(p)?;
        if g.determinant().abs() < 1e-12 {
            return Err(Error::Config(format!("the {} warp {p:?} is singular", self.kind)));
        }
        self.params(&self.normalize(&g.inverse())?)
    }

    /// `p₁₂` with `w(x, p₁₂) = w(w(x, p₁), p₂)`, i.e. `G₁₂ = G(p₂) G(p₁)`.
    pub fn compose(&self, p1: &[f64], p2: &[f64]) -> Result<Params> {
        let g = self.normalize(&(self.matrix(p2)? * self.matrix(p1)?))?;
        self.params(&g)
    }

    /// The reference corners warped by `p`.
    pub fn corners(&self, p: &[f64]) -> Result<Quad> {
        let g = self.matrix(p)?;
        let q = self.corners.warped(&g);
        if q.is_finite() {
            Ok(q)
        } else {
            Err(Error::Config(format!("the {} warp {p:?} sends a corner to infinity", self.kind)))
        }
    }

    /// The parameters whose warp best maps the reference corners onto `q` (exact for the
    /// 8-DOF SSMs; least squares on the SSM's characteristic points otherwise).
    pub fn params_from_corners(&self, q: &Quad) -> Result<Params> {
        q.validate()?;
        let g = estimate::fit(self.kind, &self.corners.0, &q.0)?;
        self.params(&g)
    }

    /// `w(x, p)`.
    pub fn warp_point(&self, p: &[f64], x: DVec2) -> Result<DVec2> {
        Ok(project(&self.matrix(p)?, x))
    }

    /// All point derivatives of the warp at `p` and `x`.
    pub fn point_derivatives(&self, p: &[f64], x: DVec2) -> Result<PointDerivatives> {
        let (g, dg, d2g) = (self.matrix(p)?, self.matrix_jacobian(p)?, self.matrix_hessian(p)?);
        Ok(derivatives::point_derivatives(&g, &dg, &d2g, self.dof(), x))
    }

    /// Writes `∂w/∂p` at the identity for the points `(xs[k], ys[k])` plane by plane, as the
    /// steepest-descent kernel wants it: `dwx[j*stride + k]`, `dwy[j*stride + k]`; lanes
    /// `xs.len()..stride` of each plane are 0.
    ///
    /// # Panics
    /// If `dwx`/`dwy` are not `dof * stride` long or `xs.len() > stride`.
    pub fn dw_dp_identity(
        &self,
        xs: &[f32],
        ys: &[f32],
        stride: usize,
        dwx: &mut [f32],
        dwy: &mut [f32],
    ) -> Result<()> {
        let (n, s) = (xs.len(), self.dof());
        assert!(ys.len() == n && n <= stride, "dw_dp_identity: bad point count");
        assert!(dwx.len() == s * stride && dwy.len() == s * stride, "dw_dp_identity: bad output size");
        let dg = self.matrix_jacobian(&self.identity())?;
        dwx.fill(0.0);
        dwy.fill(0.0);
        for k in 0..n {
            let d = derivatives::dw_dp(&DMat3::IDENTITY, &dg, s, DVec2::new(xs[k] as f64, ys[k] as f64));
            for j in 0..s {
                dwx[j * stride + k] = d[0][j] as f32;
                dwy[j * stride + k] = d[1][j] as f32;
            }
        }
        Ok(())
    }
}

fn finite(g: DMat3, what: &str) -> Result<DMat3> {
    if g.is_finite() {
        Ok(g)
    } else {
        Err(Error::Config(format!("the {what} is not finite")))
    }
}

#[cfg(test)]
mod tests;
