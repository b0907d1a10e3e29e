//! SL3: `G = exp(X(p))`, `X = Σ p_j B_j` with the sl(3) basis of thesis Eq. 6.34 (Kwon et al.);
//! `∂G/∂p_j = D exp(X)[B_j]` (Eq. 6.37-6.38) and `∂²G/∂p_i∂p_j = D² exp(X)[B_i, B_j]`, both
//! exact through block-triangular exponentials (the thesis omits the second derivatives).
use glam::DMat3;

use super::{MatrixHessian, MatrixJacobian, Params, MAX_DOF};
use crate::error::{Error, Result};
use crate::geometry::expm::{expm3, expm3_frechet, expm3_frechet2, logm3};
use crate::geometry::mat3_from_rows;

/// The basis `B_1..B_8` (Eq. 6.34).
pub(crate) fn basis() -> [DMat3; 8] {
    [
        mat3_from_rows([1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0]),
        mat3_from_rows([0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0]),
        mat3_from_rows([0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        mat3_from_rows([0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        mat3_from_rows([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        mat3_from_rows([0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
        mat3_from_rows([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        mat3_from_rows([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
    ]
}

/// `X(p) = Σ p_j B_j`.
pub(crate) fn algebra(p: &[f64]) -> DMat3 {
    basis().iter().zip(p).fold(DMat3::ZERO, |x, (b, v)| x + *b * *v)
}

pub(crate) fn matrix(p: &[f64]) -> DMat3 {
    expm3(&algebra(p))
}

/// `p` from `G`: `X = log(G / ∛det G)`, then `p1 = X00, p2 = −X11 − p1, p3 = (X10 − X01)/2,
/// p4 = (X10 + X01)/2, p5 = X02, p6 = X12, p7 = X20, p8 = X21` (§6.6).
pub(crate) fn params(g: &DMat3) -> Result<Params> {
    let d = g.determinant();
    let x = logm3(&(*g * (1.0 / d.cbrt())))
        .ok_or_else(|| Error::Config(format!("the matrix {g:?} has no real SL3 logarithm")))?;
    let e = |r: usize, c: usize| x.col(c)[r];
    let p1 = e(0, 0);
    let mut p = [0.0; MAX_DOF];
    p.copy_from_slice(&[
        p1,
        -e(1, 1) - p1,
        0.5 * (e(1, 0) - e(0, 1)),
        0.5 * (e(1, 0) + e(0, 1)),
        e(0, 2),
        e(1, 2),
        e(2, 0),
        e(2, 1),
    ]);
    Ok(p)
}

pub(crate) fn jacobian(p: &[f64]) -> MatrixJacobian {
    let x = algebra(p);
    basis().map(|b| expm3_frechet(&x, &b))
}

pub(crate) fn hessian(p: &[f64]) -> MatrixHessian {
    let x = algebra(p);
    let b = basis();
    let mut h = [[DMat3::ZERO; MAX_DOF]; MAX_DOF];
    for i in 0..8 {
        for j in i..8 {
            h[i][j] = expm3_frechet2(&x, &b[i], &b[j]);
            h[j][i] = h[i][j];
        }
    }
    h
}
