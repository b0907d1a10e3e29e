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
    let g = homography_from_points(&src.0, &dst.0)
        .map_err(|e| Error::DegenerateQuad { quad: dst.to_string(), reason: e.to_string() })?;
    let g = g * (1.0 / g.z_axis.z);
    if !g.is_finite() {
        return Err(Error::DegenerateQuad { quad: dst.to_string(), reason: "the homography is not finite".into() });
    }
    Ok(g)
}

/// A similarity `T` moving the centroid of `pts` to 0 and their mean distance to `√2`.
pub(crate) fn point_normalizer<I: Iterator<Item = DVec2> + Clone>(pts: I) -> Result<DMat3> {
    let (sum, n) = pts.clone().fold((DVec2::ZERO, 0usize), |(s, n), p| (s + p, n + 1));
    let c = sum / n as f64;
    let d = pts.map(|p| p.distance(c)).sum::<f64>() / n as f64;
    if !(d > 1e-12 && d.is_finite()) {
        return Err(Error::DegeneratePoints("the points coincide".into()));
    }
    let s = std::f64::consts::SQRT_2 / d;
    Ok(mat3_from_rows([s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0]))
}

/// Linear least squares `min ‖A x − b‖` through the normal equations (`K ≤ 8` unknowns, rows
/// `(a_i, b_i)` pre-normalised by the caller); allocates nothing.
pub(crate) fn lstsq<const K: usize>(rows: impl IntoIterator<Item = ([f64; K], f64)>) -> Result<[f64; K]> {
    let (mut ata, mut atb) = ([0.0; 64], [0.0; K]);
    for (r, b) in rows {
        for i in 0..K {
            atb[i] += r[i] * b;
            for j in 0..K {
                ata[i * K + j] += r[i] * r[j];
            }
        }
    }
    let mut x = atb;
    if !solve_in_place(&mut ata[..K * K], &mut x, K) {
        return Err(Error::DegeneratePoints("the least-squares system is singular".into()));
    }
    Ok(x)
}

/// Normalised DLT (Hartley): both point sets normalised, `h₂₂ = 1`, least squares; allocates
/// nothing.
pub fn homography_from_points(src: &[DVec2], dst: &[DVec2]) -> Result<DMat3> {
    let (ts, td) = (point_normalizer(src.iter().copied())?, point_normalizer(dst.iter().copied())?);
    let rows = src.iter().zip(dst).flat_map(|(p, q)| {
        let (p, q) = (project(&ts, *p), project(&td, *q));
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        [([x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y], u), ([0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y], v)]
    });
    let h = lstsq(rows)?;
    let hn = mat3_from_rows([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0]);
    Ok(td.inverse() * hn * ts)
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
