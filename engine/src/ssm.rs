//! State-space models (thesis Ch. 6): the warp `w(x, p_s) = h⁻¹(G(p_s) h(x))` and its Jacobian
//! at the identity, which the compositional search methods need.
//!
//! Parameters act in the tracker's *template frame*: image coordinates moved to the centroid
//! of the initial quad and scaled isotropically so its mean corner radius is `√2/2` (see
//! `docs/ARCHITECTURE.md`). The scaling is a similarity, so a translation (or, later, an
//! isometry or similitude) of the template frame is the same kind of motion in the image,
//! while the parameters stay of order one for the `f32` kernels.
use std::fmt;
use std::str::FromStr;

use glam::DMat3;

use crate::geometry::mat3_from_rows;

/// The state-space models regtrack implements.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SsmKind {
    /// 2 DOF, `w = (x + t_x, y + t_y)` (thesis §6.1, Eq. 6.3-6.5).
    Translation,
    /// 8 DOF, `G = [[1+p1, p2, p3], [p4, 1+p5, p6], [p7, p8, 1]]` (thesis §6.5, Eq. 6.23-6.25).
    Homography,
}

impl SsmKind {
    /// Every SSM, in thesis order.
    pub const ALL: [SsmKind; 2] = [SsmKind::Translation, SsmKind::Homography];

    /// Number of parameters `S`.
    pub const fn dof(self) -> usize {
        match self {
            SsmKind::Translation => 2,
            SsmKind::Homography => 8,
        }
    }

    /// The name used on the command line and in configs.
    pub const fn name(self) -> &'static str {
        match self {
            SsmKind::Translation => "translation",
            SsmKind::Homography => "homography",
        }
    }

    /// The warp matrix `G(p)`; `p.len()` must be [`dof`](Self::dof).
    ///
    /// # Panics
    /// If `p.len() != self.dof()`.
    pub fn warp_matrix(self, p: &[f64]) -> DMat3 {
        assert_eq!(p.len(), self.dof(), "warp_matrix: wrong parameter count for {self}");
        match self {
            SsmKind::Translation => mat3_from_rows([1.0, 0.0, p[0], 0.0, 1.0, p[1], 0.0, 0.0, 1.0]),
            SsmKind::Homography => mat3_from_rows([1.0 + p[0], p[1], p[2], p[3], 1.0 + p[4], p[5], p[6], p[7], 1.0]),
        }
    }

    /// Writes the warp Jacobian at the identity, `∂w(x_k, p)/∂p |_{p=0}`, plane by plane:
    /// `dwx[j*stride + k] = ∂w_x/∂p_j`, `dwy[j*stride + k] = ∂w_y/∂p_j` for the points
    /// `(xs[k], ys[k])`, `k < xs.len()`. Lanes `xs.len()..stride` of each plane are set to 0.
    ///
    /// Homography (Eq. 6.25 at p = 0): `∂w/∂p = [[x, y, 1, 0, 0, 0, −x², −xy], [0, 0, 0, x, y, 1, −xy, −y²]]`.
    ///
    /// # Panics
    /// If `dwx` or `dwy` is not `dof * stride` long, or `xs.len() > stride`.
    pub fn dw_dp_identity(self, xs: &[f32], ys: &[f32], stride: usize, dwx: &mut [f32], dwy: &mut [f32]) {
        let (n, s) = (xs.len(), self.dof());
        assert!(ys.len() == n && n <= stride, "dw_dp_identity: bad point count");
        assert!(dwx.len() == s * stride && dwy.len() == s * stride, "dw_dp_identity: bad output size");
        dwx.fill(0.0);
        dwy.fill(0.0);
        let mut plane = |j: usize, fx: &dyn Fn(f32, f32) -> f32, fy: &dyn Fn(f32, f32) -> f32| {
            let (px, py) = (&mut dwx[j * stride..j * stride + n], &mut dwy[j * stride..j * stride + n]);
            for k in 0..n {
                px[k] = fx(xs[k], ys[k]);
                py[k] = fy(xs[k], ys[k]);
            }
        };
        let zero = |_: f32, _: f32| 0.0;
        let one = |_: f32, _: f32| 1.0;
        match self {
            SsmKind::Translation => {
                plane(0, &one, &zero);
                plane(1, &zero, &one);
            }
            SsmKind::Homography => {
                plane(0, &|x, _| x, &zero);
                plane(1, &|_, y| y, &zero);
                plane(2, &one, &zero);
                plane(3, &zero, &|x, _| x);
                plane(4, &zero, &|_, y| y);
                plane(5, &zero, &one);
                plane(6, &|x, _| -x * x, &|x, y| -x * y);
                plane(7, &|x, y| -x * y, &|_, y| -y * y);
            }
        }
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
        match s.to_ascii_lowercase().as_str() {
            "translation" | "trans" | "2" => Ok(SsmKind::Translation),
            "homography" | "hom" | "8" => Ok(SsmKind::Homography),
            _ => Err(format!("unknown SSM '{s}' (expected one of: translation, homography)")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::project;
    use glam::DVec2;

    /// Central differences of w(x, p) at p = 0 against the analytic Jacobian.
    #[test]
    fn jacobian_at_identity_matches_central_differences() {
        let pts = [(0.3f32, -0.4f32), (-0.5, 0.5), (0.7, 0.1), (0.0, 0.0), (-0.25, -0.6)];
        let xs: Vec<f32> = pts.iter().map(|p| p.0).collect();
        let ys: Vec<f32> = pts.iter().map(|p| p.1).collect();
        for ssm in SsmKind::ALL {
            let (s, stride) = (ssm.dof(), 8);
            let (mut dwx, mut dwy) = (vec![9.0; s * stride], vec![9.0; s * stride]);
            ssm.dw_dp_identity(&xs, &ys, stride, &mut dwx, &mut dwy);
            let h = 1e-6;
            for j in 0..s {
                let (mut pp, mut pm) = (vec![0.0; s], vec![0.0; s]);
                pp[j] = h;
                pm[j] = -h;
                let (gp, gm) = (ssm.warp_matrix(&pp), ssm.warp_matrix(&pm));
                for (k, &(x, y)) in pts.iter().enumerate() {
                    let u = DVec2::new(x as f64, y as f64);
                    let d = (project(&gp, u) - project(&gm, u)) / (2.0 * h);
                    let (ax, ay) = (dwx[j * stride + k] as f64, dwy[j * stride + k] as f64);
                    assert!(
                        (d.x - ax).abs() < 1e-6 && (d.y - ay).abs() < 1e-6,
                        "{ssm} p{j} point {k}: fd {d} vs ({ax}, {ay})"
                    );
                }
                for k in pts.len()..stride {
                    assert_eq!((dwx[j * stride + k], dwy[j * stride + k]), (0.0, 0.0), "padding must be zero");
                }
            }
        }
    }

    #[test]
    fn identity_parameters_give_the_identity_and_names_parse() {
        for ssm in SsmKind::ALL {
            assert_eq!(ssm.warp_matrix(&vec![0.0; ssm.dof()]), DMat3::IDENTITY);
            assert_eq!(ssm.name().parse::<SsmKind>().unwrap(), ssm);
        }
        assert!("affinity".parse::<SsmKind>().unwrap_err().contains("expected one of"));
    }
}
