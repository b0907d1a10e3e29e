//! Point derivatives of `w(x, p) = h⁻¹(G(p) h(x))` from the matrix derivatives (thesis Eq.
//! 6.25-6.28, 6.35-6.36, 6.39-6.40, written once for every SSM).
//!
//! With `h = (x, y, 1)`, `v = G h`, `w = (v₀/v₂, v₁/v₂)`, `dv_j = ∂G/∂p_j h`:
//! ```text
//! ∂w/∂p_j      = (dv_j,xy − w dv_j,z) / v₂
//! ∂²w/∂p_i∂p_j = (d²v_ij,xy − w d²v_ij,z − ∂w/∂p_i dv_j,z − ∂w/∂p_j dv_i,z) / v₂
//! ∂w/∂x_a      = (G_xy,a − w G_z,a) / v₂
//! ∂²w/∂x_a∂x_b = −(∂w/∂x_a G_z,b + ∂w/∂x_b G_z,a) / v₂
//! ```
// Tensor formulas read best with explicit indices.
#![allow(clippy::needless_range_loop)]
use glam::{DMat3, DVec2, DVec3};

use super::{MatrixHessian, MatrixJacobian, MAX_DOF};

/// The derivatives of the warp at one point; `[c]` indexes the output coordinate (x', y').
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointDerivatives {
    /// `w(x, p)`.
    pub w: DVec2,
    /// `∂w_c/∂p_j` as `dw_dp[c][j]`.
    pub dw_dp: [[f64; MAX_DOF]; 2],
    /// `∂²w_c/∂p_i∂p_j` as `d2w_dp2[c][i][j]`.
    pub d2w_dp2: [[[f64; MAX_DOF]; MAX_DOF]; 2],
    /// `∂w_c/∂x_a` as `dw_dx[c][a]`.
    pub dw_dx: [[f64; 2]; 2],
    /// `∂²w_c/∂x_a∂x_b` as `d2w_dx2[c][a][b]`.
    pub d2w_dx2: [[[f64; 2]; 2]; 2],
}

/// `∂w/∂p` only (the steepest-descent images need nothing else).
pub fn dw_dp(g: &DMat3, dg: &MatrixJacobian, dof: usize, x: DVec2) -> [[f64; MAX_DOF]; 2] {
    let h = DVec3::new(x.x, x.y, 1.0);
    let v = *g * h;
    let w = DVec2::new(v.x / v.z, v.y / v.z);
    let mut out = [[0.0; MAX_DOF]; 2];
    for j in 0..dof {
        let dv = dg[j] * h;
        out[0][j] = (dv.x - w.x * dv.z) / v.z;
        out[1][j] = (dv.y - w.y * dv.z) / v.z;
    }
    out
}

/// Every derivative at one point.
pub fn point_derivatives(
    g: &DMat3,
    dg: &MatrixJacobian,
    d2g: &MatrixHessian,
    dof: usize,
    x: DVec2,
) -> PointDerivatives {
    let h = DVec3::new(x.x, x.y, 1.0);
    let v = *g * h;
    let w = DVec2::new(v.x / v.z, v.y / v.z);
    let dwp = dw_dp(g, dg, dof, x);
    let dvz: [f64; MAX_DOF] = std::array::from_fn(|j| if j < dof { (dg[j] * h).z } else { 0.0 });
    let mut d2p = [[[0.0; MAX_DOF]; MAX_DOF]; 2];
    for i in 0..dof {
        for j in 0..dof {
            let d2v = d2g[i][j] * h;
            d2p[0][i][j] = (d2v.x - w.x * d2v.z - dwp[0][i] * dvz[j] - dwp[0][j] * dvz[i]) / v.z;
            d2p[1][i][j] = (d2v.y - w.y * d2v.z - dwp[1][i] * dvz[j] - dwp[1][j] * dvz[i]) / v.z;
        }
    }
    let col = |a: usize| g.col(a);
    let mut dwx = [[0.0; 2]; 2];
    for a in 0..2 {
        let c = col(a);
        dwx[0][a] = (c.x - w.x * c.z) / v.z;
        dwx[1][a] = (c.y - w.y * c.z) / v.z;
    }
    let mut d2x = [[[0.0; 2]; 2]; 2];
    for c in 0..2 {
        for a in 0..2 {
            for b in 0..2 {
                d2x[c][a][b] = -(dwx[c][a] * col(b).z + dwx[c][b] * col(a).z) / v.z;
            }
        }
    }
    PointDerivatives { w, dw_dp: dwp, d2w_dp2: d2p, dw_dx: dwx, d2w_dx2: d2x }
}
