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

/// [`homography_from_quads`] without building an error (`None` where it errs), so that it
/// allocates nothing: the appearance check maps every result this way, and an error message
/// formatted per frame and dropped was an allocation in steady state (the soak test found it).
pub fn try_homography_from_quads(src: &Quad, dst: &Quad) -> Option<DMat3> {
    if src.degeneracy().is_some() || dst.degeneracy().is_some() {
        return None;
    }
    let g = dlt(&src.0, &dst.0).ok()?;
    let g = g * (1.0 / g.z_axis.z);
    g.is_finite().then_some(g)
}

/// A similarity `T` moving the centroid of `pts` to 0 and their mean distance to `√2`.
pub(crate) fn point_normalizer<I: Iterator<Item = DVec2> + Clone>(pts: I) -> Result<DMat3> {
    normalizer(pts).map_err(|reason| Error::DegeneratePoints(reason.into()))
}

/// [`point_normalizer`] with the reason it fails.
fn normalizer<I: Iterator<Item = DVec2> + Clone>(pts: I) -> std::result::Result<DMat3, &'static str> {
    let (sum, n) = pts.clone().fold((DVec2::ZERO, 0usize), |(s, n), p| (s + p, n + 1));
    let c = sum / n as f64;
    let d = pts.map(|p| p.distance(c)).sum::<f64>() / n as f64;
    if !(d > 1e-12 && d.is_finite()) {
        return Err("the points coincide");
    }
    let s = std::f64::consts::SQRT_2 / d;
    Ok(mat3_from_rows([s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0]))
}

/// Linear least squares `min ‖A x − b‖` through the normal equations (`K ≤ 8` unknowns, rows
/// `(a_i, b_i)` pre-normalised by the caller); allocates nothing.
pub(crate) fn lstsq<const K: usize>(rows: impl IntoIterator<Item = ([f64; K], f64)>) -> Result<[f64; K]> {
    solve_lstsq(rows).map_err(|reason| Error::DegeneratePoints(reason.into()))
}

/// [`lstsq`] with the reason it fails.
fn solve_lstsq<const K: usize>(
    rows: impl IntoIterator<Item = ([f64; K], f64)>,
) -> std::result::Result<[f64; K], &'static str> {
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
        return Err("the least-squares system is singular");
    }
    Ok(x)
}

/// Normalised DLT (Hartley): both point sets normalised, `h₂₂ = 1`, least squares; allocates
/// nothing.
pub fn homography_from_points(src: &[DVec2], dst: &[DVec2]) -> Result<DMat3> {
    dlt(src, dst).map_err(|reason| Error::DegeneratePoints(reason.into()))
}

/// [`homography_from_points`] with the reason it fails.
fn dlt(src: &[DVec2], dst: &[DVec2]) -> std::result::Result<DMat3, &'static str> {
    let (ts, td) = (normalizer(src.iter().copied())?, normalizer(dst.iter().copied())?);
    let rows = src.iter().zip(dst).flat_map(|(p, q)| {
        let (p, q) = (project(&ts, *p), project(&td, *q));
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        [([x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y], u), ([0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y], v)]
    });
    let h = solve_lstsq(rows)?;
    let hn = mat3_from_rows([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0]);
    Ok(td.inverse() * hn * ts)
}

/// The projective map of the unit square's corners `(0,0), (1,0), (1,1), (0,1)` onto `q`
/// (Heckbert 1989, §2.2.3: the square-to-quad map in closed form), or `None` when three of the
/// points are (nearly) collinear. The points should be normalised (order 1).
fn square_to(q: [DVec2; 4]) -> Option<DMat3> {
    let [p0, p1, p2, p3] = q;
    let s = p0 - p1 + p2 - p3;
    let (d1, d2) = (p1 - p2, p3 - p2);
    let den = d1.perp_dot(d2);
    if den.abs() < 1e-10 {
        return None;
    }
    let g = s.perp_dot(d2) / den;
    let h = d1.perp_dot(s) / den;
    let m = mat3_from_rows([
        p1.x - p0.x + g * p1.x,
        p3.x - p0.x + h * p3.x,
        p0.x,
        p1.y - p0.y + g * p1.y,
        p3.y - p0.y + h * p3.y,
        p0.y,
        g,
        h,
        1.0,
    ]);
    (m.determinant().abs() > 1e-10).then_some(m)
}

/// The homography through exactly four correspondences (a robust estimator's minimal subset),
/// in closed form: both point sets normalised (Hartley), then `G = Q_dst · Q_src⁻¹` with `Q`
/// the square-to-quad maps ([`square_to`]). About a tenth of the work of the least-squares
/// DLT, the same map up to rounding; an error when three points of either set are collinear.
pub fn homography_from_4(src: &[DVec2; 4], dst: &[DVec2; 4]) -> Result<DMat3> {
    let (ts, td) = (point_normalizer(src.iter().copied())?, point_normalizer(dst.iter().copied())?);
    let (qs, qd) = (src.map(|p| project(&ts, p)), dst.map(|p| project(&td, p)));
    let (Some(a), Some(b)) = (square_to(qs), square_to(qd)) else {
        return Err(Error::DegeneratePoints("three of the four points are collinear".into()));
    };
    Ok(td.inverse() * b * a.inverse() * ts)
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
    fn the_infallible_form_agrees_with_the_checked_one() {
        let good = Quad::from_flat([103.2, 51.7, 301.9, 60.1, 288.4, 250.3, 96.6, 231.0]);
        let bad = [
            Quad::from_flat([0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0]),
            Quad::from_flat([0.0, 0.0, 10.0, 10.0, 10.0, 0.0, 0.0, 10.0]),
            Quad(good.0.map(|p| p * f64::NAN)),
            Quad::from_flat([1e300, 0.0, 1e301, 1.0, 1e300, 1e300, 0.0, 1e301]),
        ];
        for q in std::iter::once(good).chain(bad) {
            let (a, b) =
                (try_homography_from_quads(&Quad::UNIT_SQUARE, &q), homography_from_quads(&Quad::UNIT_SQUARE, &q));
            assert_eq!(a, b.as_ref().ok().copied(), "{q}");
            assert_eq!(
                try_homography_from_quads(&q, &Quad::UNIT_SQUARE),
                homography_from_quads(&q, &Quad::UNIT_SQUARE).ok(),
                "{q}"
            );
        }
        assert!(try_homography_from_quads(&Quad::UNIT_SQUARE, &good).is_some());
    }

    /// The closed form is the least-squares DLT's map through four points, up to rounding, for
    /// random point sets in pixel coordinates; collinear triples are refused.
    #[test]
    fn four_point_closed_form_matches_the_dlt() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..500 {
            let src: [DVec2; 4] = std::array::from_fn(|_| DVec2::new(640.0 * next(), 480.0 * next()));
            let dst: [DVec2; 4] =
                std::array::from_fn(|i| src[i] + DVec2::new(40.0 * next() - 20.0, 40.0 * next() - 20.0));
            let (Ok(a), Ok(b)) = (homography_from_4(&src, &dst), homography_from_points(&src, &dst)) else {
                continue;
            };
            for (s, d) in src.iter().zip(&dst) {
                assert!(project(&a, *s).distance(*d) < 1e-6, "{s} -> {} for {d}", project(&a, *s));
                let p = DVec2::new(640.0 * next(), 480.0 * next());
                let (u, v) = (project(&a, p), project(&b, p));
                assert!(u.distance(v) < 1e-6 * (1.0 + v.length()), "{p}: {u} against the DLT's {v}");
            }
        }
        let line = [DVec2::new(0.0, 0.0), DVec2::new(10.0, 10.0), DVec2::new(20.0, 20.0), DVec2::new(5.0, 40.0)];
        let fine = [DVec2::new(0.0, 0.0), DVec2::new(10.0, 0.0), DVec2::new(10.0, 10.0), DVec2::new(0.0, 10.0)];
        for order in [[0, 1, 2, 3], [1, 2, 3, 0], [2, 3, 0, 1], [3, 0, 1, 2], [0, 2, 1, 3]] {
            let l = order.map(|i| line[i]);
            assert!(homography_from_4(&l, &fine).is_err(), "{order:?}");
            assert!(homography_from_4(&fine, &l).is_err(), "{order:?}");
        }
    }

    #[test]
    fn degenerate_targets_are_rejected() {
        let bad = Quad::from_flat([0.0, 0.0, 5.0, 5.0, 10.0, 10.0, 0.0, 10.0]);
        assert!(homography_from_quads(&Quad::UNIT_SQUARE, &bad).is_err());
    }
}
