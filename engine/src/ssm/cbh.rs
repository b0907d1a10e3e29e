//! Corner-based homography (thesis §6.7): `p = [Δc1x, Δc1y, …, Δc4x, Δc4y]` and
//! `G(p) = DLT(c, c + Δc)` (Eq. 6.42). The thesis differentiates the DLT numerically
//! (Eq. 6.44-6.45); here the derivatives are exact, by implicit differentiation of the DLT
//! system `A(c') h = b(c')` (with `h = [g00, g01, g02, g10, g11, g12, g20, g21]`, `g22 = 1`).
//! `A` and `b` are linear in `c'`, so `A h_r = b_r − A_r h` and
//! `A h_rs = −(A_r h_s + A_s h_r)`.
use glam::{DMat3, DVec2};

use super::{MatrixHessian, MatrixJacobian, Params, MAX_DOF};
use crate::error::{Error, Result};
use crate::geometry::{mat3_from_rows, project, solve_in_place, Quad};

fn targets(c: &Quad, p: &[f64]) -> [DVec2; 4] {
    std::array::from_fn(|k| c.0[k] + DVec2::new(p[2 * k], p[2 * k + 1]))
}

/// The 8×8 DLT matrix for `c → c'` (rows `2k`: x' of corner k, `2k+1`: y').
fn system(c: &Quad, t: &[DVec2; 4]) -> ([f64; 64], [f64; 8]) {
    let (mut a, mut b) = ([0.0; 64], [0.0; 8]);
    for k in 0..4 {
        let (x, y, u, v) = (c.0[k].x, c.0[k].y, t[k].x, t[k].y);
        a[16 * k..16 * k + 8].copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        a[16 * k + 8..16 * k + 16].copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
        b[2 * k] = u;
        b[2 * k + 1] = v;
    }
    (a, b)
}

fn to_matrix(h: &[f64; 8], g22: f64) -> DMat3 {
    mat3_from_rows([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], g22])
}

fn degenerate(c: &Quad, p: &[f64]) -> Error {
    Error::DegenerateQuad {
        quad: Quad(targets(c, p)).to_string(),
        reason: "the corner-based homography is singular".into(),
    }
}

/// The inverse of the DLT matrix, by solving against the identity.
fn inverse(c: &Quad, p: &[f64], a: &[f64; 64]) -> Result<[f64; 64]> {
    let mut inv = [0.0; 64];
    for col in 0..8 {
        let (mut m, mut e) = (*a, [0.0; 8]);
        e[col] = 1.0;
        if !solve_in_place(&mut m, &mut e, 8) {
            return Err(degenerate(c, p));
        }
        (0..8).for_each(|r| inv[r * 8 + col] = e[r]);
    }
    Ok(inv)
}

fn apply(inv: &[f64; 64], v: &[f64; 8]) -> [f64; 8] {
    std::array::from_fn(|r| (0..8).map(|k| inv[r * 8 + k] * v[k]).sum())
}

pub(crate) fn matrix(c: &Quad, p: &[f64]) -> Result<DMat3> {
    let t = targets(c, p);
    Quad(t).validate()?;
    let (mut a, mut b) = system(c, &t);
    if !solve_in_place(&mut a, &mut b, 8) {
        return Err(degenerate(c, p));
    }
    Ok(to_matrix(&b, 1.0))
}

/// `Δc = h⁻¹(G c) − c`.
pub(crate) fn params(c: &Quad, g: &DMat3) -> Result<Params> {
    let mut p = [0.0; MAX_DOF];
    for k in 0..4 {
        let d = project(g, c.0[k]) - c.0[k];
        p[2 * k] = d.x;
        p[2 * k + 1] = d.y;
    }
    Ok(p)
}

/// `(G, ∂G/∂p, ∂²G/∂p²)` at `p`.
pub(crate) fn derivatives(c: &Quad, p: &[f64]) -> Result<(DMat3, MatrixJacobian, MatrixHessian)> {
    let t = targets(c, p);
    Quad(t).validate()?;
    let (a, b) = system(c, &t);
    let inv = inverse(c, p, &a)?;
    let h = apply(&inv, &b);
    // p_r moves row r = 2k + i; A_r z has the single entry −(x_k z6 + y_k z7) in row r.
    let corner = |r: usize| c.0[r / 2];
    let a_r = |r: usize, z: &[f64; 8]| -(corner(r).x * z[6] + corner(r).y * z[7]);
    let hr: [[f64; 8]; 8] = std::array::from_fn(|r| {
        let mut rhs = [0.0; 8];
        rhs[r] = 1.0 - a_r(r, &h);
        apply(&inv, &rhs)
    });
    let mut jac = [DMat3::ZERO; MAX_DOF];
    for r in 0..8 {
        jac[r] = to_matrix(&hr[r], 0.0);
    }
    let mut hess = [[DMat3::ZERO; MAX_DOF]; MAX_DOF];
    for r in 0..8 {
        for s in r..8 {
            let mut rhs = [0.0; 8];
            rhs[r] -= a_r(r, &hr[s]);
            rhs[s] -= a_r(s, &hr[r]);
            let hrs = apply(&inv, &rhs);
            hess[r][s] = to_matrix(&hrs, 0.0);
            hess[s][r] = hess[r][s];
        }
    }
    Ok((to_matrix(&h, 1.0), jac, hess))
}
