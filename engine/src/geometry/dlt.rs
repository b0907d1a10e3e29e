//! Homography from four point correspondences by the direct linear transform (thesis §6.7,
//! Eq. 6.41), with Hartley normalisation of both point sets for conditioning.
use glam::{DMat3, DVec2};

use super::linalg::{mat3_from_rows, project, solve_in_place};
use super::Quad;
use crate::error::{Error, Result};

/// The similarity `N` that moves the centroid of `q` to the origin and scales its mean corner
/// radius to `√2/2` (the unit square's), i.e. `N(x) = s (x − c)`.
pub fn isotropic_normalization(q: &Quad) -> DMat3 {
    let c = q.centroid();
    let s = std::f64::consts::FRAC_1_SQRT_2 / q.mean_radius();
    mat3_from_rows([s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0])
}

/// The homography `G` with `h⁻¹(G h(src_i)) = dst_i` for the four corners, normalised so that
/// `G[2][2] = 1`. Both quads must be valid ([`Quad::validate`]); otherwise, or if the system
/// is singular, a [`Error::DegenerateQuad`] is returned.
pub fn homography_from_quads(src: &Quad, dst: &Quad) -> Result<DMat3> {
    src.validate()?;
    dst.validate()?;
    let (ns, nd) = (isotropic_normalization(src), isotropic_normalization(dst));
    let ps: [DVec2; 4] = src.0.map(|p| project(&ns, p));
    let pd: [DVec2; 4] = dst.0.map(|p| project(&nd, p));
    // Unknowns h0..h7 with h8 = 1:  x' (h6 x + h7 y + 1) = h0 x + h1 y + h2, same for y'.
    let mut a = [0.0f64; 64];
    let mut b = [0.0f64; 8];
    for i in 0..4 {
        let (x, y, u, v) = (ps[i].x, ps[i].y, pd[i].x, pd[i].y);
        a[(2 * i) * 8..(2 * i + 1) * 8].copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
        b[2 * i] = u;
        a[(2 * i + 1) * 8..(2 * i + 2) * 8].copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
        b[2 * i + 1] = v;
    }
    if !solve_in_place(&mut a, &mut b, 8) {
        return Err(Error::DegenerateQuad { quad: dst.to_string(), reason: "the DLT system is singular".into() });
    }
    let hn = mat3_from_rows([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7], 1.0]);
    let g = nd.inverse() * hn * ns;
    let g = g * (1.0 / g.z_axis.z);
    if !g.is_finite() {
        return Err(Error::DegenerateQuad { quad: dst.to_string(), reason: "the homography is not finite".into() });
    }
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_the_unit_square_onto_a_quad_exactly() {
        let dst = Quad::from_flat([103.2, 51.7, 301.9, 60.1, 288.4, 250.3, 96.6, 231.0]);
        let g = homography_from_quads(&Quad::UNIT_SQUARE, &dst).unwrap();
        for (s, d) in Quad::UNIT_SQUARE.0.iter().zip(dst.0) {
            assert!(project(&g, *s).distance(d) < 1e-9);
        }
        assert!((g.z_axis.z - 1.0).abs() < 1e-15);
        // The inverse maps back.
        let gi = homography_from_quads(&dst, &Quad::UNIT_SQUARE).unwrap();
        assert!((gi * g * (1.0 / (gi * g).z_axis.z)).abs_diff_eq(DMat3::IDENTITY, 1e-9));
    }

    #[test]
    fn degenerate_targets_are_rejected() {
        let bad = Quad::from_flat([0.0, 0.0, 5.0, 5.0, 10.0, 10.0, 0.0, 10.0]);
        assert!(homography_from_quads(&Quad::UNIT_SQUARE, &bad).is_err());
    }
}
