//! The SSM catalogue (thesis Ch. 6, Table "SSM catalogue") and the matrices of the SSMs whose
//! `G` is an explicit function of `p` (all but SL3 and CBH).
use std::fmt;
use std::str::FromStr;

use glam::DMat3;

use super::{MatrixHessian, MatrixJacobian, Params, MAX_DOF};
use crate::geometry::mat3_from_rows;

/// The state-space models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SsmKind {
    /// 2 DOF `[tx, ty]`: `G = [[1,0,tx],[0,1,ty],[0,0,1]]` (§6.1, Eq. 6.3-6.6).
    Translation,
    /// 3 DOF `[tx, ty, θ]`: rotation and translation (§6.2, Eq. 6.7-6.12).
    Isometry,
    /// 4 DOF `[tx, ty, a, b]`: `G = [[1+a,−b,tx],[b,1+a,ty],[0,0,1]]` (§6.3, Eq. 6.13-6.17).
    Similitude,
    /// 6 DOF `[tx, ty, a00, a01, a10, a11]`: `G = [[1+a00,a01,tx],[a10,1+a11,ty],[0,0,1]]` (§6.4).
    Affine,
    /// 8 DOF: `G = [[1+p1,p2,p3],[p4,1+p5,p6],[p7,p8,1]]` (§6.5, Eq. 6.23-6.28).
    Homography,
    /// 8 DOF: `G = exp(Σ p_j B_j)` with the sl(3) basis of Eq. 6.34 (§6.6).
    Sl3,
    /// 8 DOF corner-based homography: `p` = displacements of the 4 reference corners,
    /// `G = DLT(c, c + Δc)` (§6.7, Eq. 6.42).
    Cbh,
    /// 3 DOF isotropic scale and translation `[tx, ty, s]`: `G = [[1+s,0,tx],[0,1+s,ty],[0,0,1]]`.
    Ist,
    /// 4 DOF anisotropic scale and translation `[tx, ty, sx, sy]`.
    Ast,
}

impl SsmKind {
    /// Every SSM.
    pub const ALL: [SsmKind; 9] = [
        SsmKind::Translation,
        SsmKind::Isometry,
        SsmKind::Similitude,
        SsmKind::Affine,
        SsmKind::Homography,
        SsmKind::Sl3,
        SsmKind::Cbh,
        SsmKind::Ist,
        SsmKind::Ast,
    ];

    /// The parameters' names, in order (as in the variants' docs; SL3's are the coefficients
    /// of its basis, CBH's the corner displacements UL, UR, LR, LL).
    pub const fn param_names(self) -> &'static [&'static str] {
        match self {
            SsmKind::Translation => &["tx", "ty"],
            SsmKind::Isometry => &["tx", "ty", "theta"],
            SsmKind::Similitude => &["tx", "ty", "a", "b"],
            SsmKind::Affine => &["tx", "ty", "a00", "a01", "a10", "a11"],
            SsmKind::Homography => &["p1", "p2", "p3", "p4", "p5", "p6", "p7", "p8"],
            SsmKind::Sl3 => &["b1", "b2", "b3", "b4", "b5", "b6", "b7", "b8"],
            SsmKind::Cbh => &["dx_ul", "dy_ul", "dx_ur", "dy_ur", "dx_lr", "dy_lr", "dx_ll", "dy_ll"],
            SsmKind::Ist => &["tx", "ty", "s"],
            SsmKind::Ast => &["tx", "ty", "sx", "sy"],
        }
    }

    /// Number of parameters `S`.
    pub const fn dof(self) -> usize {
        match self {
            SsmKind::Translation => 2,
            SsmKind::Isometry | SsmKind::Ist => 3,
            SsmKind::Similitude | SsmKind::Ast => 4,
            SsmKind::Affine => 6,
            SsmKind::Homography | SsmKind::Sl3 | SsmKind::Cbh => 8,
        }
    }

    /// The smallest number of point correspondences that determine the warp (thesis §4.2.2).
    pub const fn min_points(self) -> usize {
        match self {
            SsmKind::Translation => 1,
            SsmKind::Isometry | SsmKind::Similitude | SsmKind::Ist | SsmKind::Ast => 2,
            SsmKind::Affine => 3,
            SsmKind::Homography | SsmKind::Sl3 | SsmKind::Cbh => 4,
        }
    }

    /// The name used on the command line and in configs.
    pub const fn name(self) -> &'static str {
        match self {
            SsmKind::Translation => "translation",
            SsmKind::Isometry => "isometry",
            SsmKind::Similitude => "similitude",
            SsmKind::Affine => "affine",
            SsmKind::Homography => "homography",
            SsmKind::Sl3 => "sl3",
            SsmKind::Cbh => "cbh",
            SsmKind::Ist => "ist",
            SsmKind::Ast => "ast",
        }
    }

    /// `G(p)` for the explicitly parameterised SSMs (not SL3, CBH).
    pub(crate) fn linear_matrix(self, p: &[f64]) -> DMat3 {
        let r = match self {
            SsmKind::Translation => [1.0, 0.0, p[0], 0.0, 1.0, p[1], 0.0, 0.0, 1.0],
            SsmKind::Isometry => {
                let (s, c) = p[2].sin_cos();
                [c, -s, p[0], s, c, p[1], 0.0, 0.0, 1.0]
            }
            SsmKind::Similitude => [1.0 + p[2], -p[3], p[0], p[3], 1.0 + p[2], p[1], 0.0, 0.0, 1.0],
            SsmKind::Affine => [1.0 + p[2], p[3], p[0], p[4], 1.0 + p[5], p[1], 0.0, 0.0, 1.0],
            SsmKind::Homography => [1.0 + p[0], p[1], p[2], p[3], 1.0 + p[4], p[5], p[6], p[7], 1.0],
            SsmKind::Ist => [1.0 + p[2], 0.0, p[0], 0.0, 1.0 + p[2], p[1], 0.0, 0.0, 1.0],
            SsmKind::Ast => [1.0 + p[2], 0.0, p[0], 0.0, 1.0 + p[3], p[1], 0.0, 0.0, 1.0],
            SsmKind::Sl3 | SsmKind::Cbh => unreachable!("not an explicit SSM"),
        };
        mat3_from_rows(r)
    }

    /// The parameters read off a matrix with `G₂₂ = 1` (a projection for matrices outside the
    /// group: the entries the SSM does not have are ignored, symmetric ones averaged).
    pub(crate) fn linear_params(self, g: &DMat3) -> Params {
        let e = |r: usize, c: usize| g.col(c)[r];
        let mut p = [0.0; MAX_DOF];
        // (Arrays, not vectors: this runs for every particle and every update.)
        let mut put = |v: &[f64]| p[..v.len()].copy_from_slice(v);
        match self {
            SsmKind::Translation => put(&[e(0, 2), e(1, 2)]),
            SsmKind::Isometry => put(&[e(0, 2), e(1, 2), e(1, 0).atan2(e(0, 0))]),
            SsmKind::Similitude => put(&[e(0, 2), e(1, 2), 0.5 * (e(0, 0) + e(1, 1)) - 1.0, 0.5 * (e(1, 0) - e(0, 1))]),
            SsmKind::Affine => put(&[e(0, 2), e(1, 2), e(0, 0) - 1.0, e(0, 1), e(1, 0), e(1, 1) - 1.0]),
            SsmKind::Homography => {
                put(&[e(0, 0) - 1.0, e(0, 1), e(0, 2), e(1, 0), e(1, 1) - 1.0, e(1, 2), e(2, 0), e(2, 1)])
            }
            SsmKind::Ist => put(&[e(0, 2), e(1, 2), 0.5 * (e(0, 0) + e(1, 1)) - 1.0]),
            SsmKind::Ast => put(&[e(0, 2), e(1, 2), e(0, 0) - 1.0, e(1, 1) - 1.0]),
            SsmKind::Sl3 | SsmKind::Cbh => unreachable!("not an explicit SSM"),
        }
        p
    }

    /// `∂G/∂p_j` for the explicit SSMs.
    pub(crate) fn linear_jacobian(self, p: &[f64]) -> MatrixJacobian {
        let unit = |r: usize, c: usize| {
            let mut m = [0.0; 9];
            m[3 * r + c] = 1.0;
            mat3_from_rows(m)
        };
        // Written into a fixed array: the forward search methods call this every iteration.
        let mut j = [DMat3::ZERO; MAX_DOF];
        let mut put = |cols: &[DMat3]| j[..cols.len()].copy_from_slice(cols);
        match self {
            SsmKind::Translation => put(&[unit(0, 2), unit(1, 2)]),
            SsmKind::Isometry => {
                let (s, c) = p[2].sin_cos();
                put(&[unit(0, 2), unit(1, 2), mat3_from_rows([-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0])])
            }
            SsmKind::Similitude => put(&[unit(0, 2), unit(1, 2), unit(0, 0) + unit(1, 1), unit(1, 0) - unit(0, 1)]),
            SsmKind::Affine => put(&[unit(0, 2), unit(1, 2), unit(0, 0), unit(0, 1), unit(1, 0), unit(1, 1)]),
            SsmKind::Homography => {
                put(&[unit(0, 0), unit(0, 1), unit(0, 2), unit(1, 0), unit(1, 1), unit(1, 2), unit(2, 0), unit(2, 1)])
            }
            SsmKind::Ist => put(&[unit(0, 2), unit(1, 2), unit(0, 0) + unit(1, 1)]),
            SsmKind::Ast => put(&[unit(0, 2), unit(1, 2), unit(0, 0), unit(1, 1)]),
            SsmKind::Sl3 | SsmKind::Cbh => unreachable!("not an explicit SSM"),
        }
        j
    }

    /// `∂²G/∂p_i∂p_j` for the explicit SSMs: zero except the isometry's `∂²G/∂θ²`.
    pub(crate) fn linear_hessian(self, p: &[f64]) -> MatrixHessian {
        let mut h = [[DMat3::ZERO; MAX_DOF]; MAX_DOF];
        if self == SsmKind::Isometry {
            let (s, c) = p[2].sin_cos();
            h[2][2] = mat3_from_rows([-c, s, 0.0, -s, -c, 0.0, 0.0, 0.0, 0.0]);
        }
        h
    }
}

impl fmt::Display for SsmKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SsmKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let k = match s.to_ascii_lowercase().as_str() {
            "translation" | "trans" | "2" => SsmKind::Translation,
            "isometry" | "iso" | "3" => SsmKind::Isometry,
            "similitude" | "sim" | "4" => SsmKind::Similitude,
            "affine" | "aff" | "6" => SsmKind::Affine,
            "homography" | "hom" | "8" => SsmKind::Homography,
            "sl3" => SsmKind::Sl3,
            "cbh" | "c8" => SsmKind::Cbh,
            "ist" | "3s" => SsmKind::Ist,
            "ast" | "4s" => SsmKind::Ast,
            _ => {
                let names: Vec<&str> = SsmKind::ALL.iter().map(|k| k.name()).collect();
                return Err(format!("unknown SSM '{s}' (expected one of: {})", names.join(", ")));
            }
        };
        Ok(k)
    }
}
