//! SSM tests: analytic derivatives against central differences at random states, round trips,
//! group properties, estimators, samplers, degenerate input.
use glam::{DMat3, DVec2};

use super::estimate::{fit, fit_robust, RobustMethod, RobustParams};
use super::sampler::{characteristic_points, weighted_mean, Dynamics, Mixture, Sampler};
use super::*;
use crate::geometry::{homography_from_quads, mat3_from_rows, project, Quad};
use crate::rng::{gaussian, seeded, uniform, Rng};

/// A template-frame reference quad like the batch makes (centroid 0, mean radius √2/2).
fn ref_quad() -> Quad {
    let q = Quad::from_flat([-0.62, -0.48, 0.71, -0.52, 0.66, 0.55, -0.69, 0.47]);
    let n = crate::geometry::isotropic_normalization(&q);
    q.warped(&n)
}

/// A random state of moderate size for each SSM.
fn random_params(kind: SsmKind, rng: &mut Rng) -> Params {
    let mut p = [0.0; MAX_DOF];
    let scale: &[f64] = match kind {
        SsmKind::Translation => &[0.2, 0.2],
        SsmKind::Isometry => &[0.2, 0.2, 0.6],
        SsmKind::Similitude | SsmKind::Ast => &[0.2, 0.2, 0.15, 0.15],
        SsmKind::Ist => &[0.2, 0.2, 0.15],
        SsmKind::Affine => &[0.2, 0.2, 0.1, 0.1, 0.1, 0.1],
        SsmKind::Homography => &[0.1, 0.1, 0.2, 0.1, 0.1, 0.2, 0.08, 0.08],
        SsmKind::Sl3 => &[0.1, 0.1, 0.2, 0.1, 0.2, 0.2, 0.08, 0.08],
        SsmKind::Cbh => &[0.08; 8],
    };
    for (j, s) in scale.iter().enumerate() {
        p[j] = s * (2.0 * uniform(rng) - 1.0);
    }
    p
}

fn close(an: f64, fd: f64, tol: f64) -> bool {
    (an - fd).abs() <= tol * an.abs().max(1.0)
}

#[test]
fn derivatives_match_central_differences_at_random_states() {
    let mut rng = seeded(1);
    for kind in SsmKind::ALL {
        let ssm = Ssm::new(kind, &ref_quad()).unwrap();
        let d = kind.dof();
        for trial in 0..6 {
            let p = if trial == 0 { ssm.identity() } else { random_params(kind, &mut rng) };
            let x = DVec2::new(1.4 * uniform(&mut rng) - 0.7, 1.4 * uniform(&mut rng) - 0.7);
            let an = ssm.point_derivatives(&p, x).unwrap();
            let w = |p: &Params, x: DVec2| ssm.warp_point(p, x).unwrap();
            let at = |p: &Params, x: DVec2| ssm.point_derivatives(p, x).unwrap();
            let h = 1e-5;
            for j in 0..d {
                let (mut pp, mut pm) = (p, p);
                pp[j] += h;
                pm[j] -= h;
                let fd = (w(&pp, x) - w(&pm, x)) / (2.0 * h);
                for c in 0..2 {
                    assert!(
                        close(an.dw_dp[c][j], fd[c], 1e-4),
                        "{kind} dw{c}/dp{j} at {p:?}: {} vs fd {}",
                        an.dw_dp[c][j],
                        fd[c]
                    );
                }
                let (dp, dm) = (at(&pp, x), at(&pm, x));
                for i in 0..d {
                    for c in 0..2 {
                        let fd2 = (dp.dw_dp[c][i] - dm.dw_dp[c][i]) / (2.0 * h);
                        assert!(
                            close(an.d2w_dp2[c][i][j], fd2, 1e-4),
                            "{kind} d2w{c}/dp{i}dp{j}: {} vs fd {fd2}",
                            an.d2w_dp2[c][i][j]
                        );
                    }
                }
            }
            for a in 0..2 {
                let e = if a == 0 { DVec2::X } else { DVec2::Y } * h;
                let fd = (w(&p, x + e) - w(&p, x - e)) / (2.0 * h);
                let (dp, dm) = (at(&p, x + e), at(&p, x - e));
                for c in 0..2 {
                    assert!(
                        close(an.dw_dx[c][a], fd[c], 1e-4),
                        "{kind} dw{c}/dx{a}: {} vs fd {}",
                        an.dw_dx[c][a],
                        fd[c]
                    );
                    for b in 0..2 {
                        let fd2 = (dp.dw_dx[c][b] - dm.dw_dx[c][b]) / (2.0 * h);
                        assert!(
                            close(an.d2w_dx2[c][b][a], fd2, 1e-4),
                            "{kind} d2w{c}/dx{b}dx{a}: {} vs fd {fd2}",
                            an.d2w_dx2[c][b][a]
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn round_trips_inverse_and_composition_at_random_states() {
    let mut rng = seeded(2);
    for kind in SsmKind::ALL {
        let ssm = Ssm::new(kind, &ref_quad()).unwrap();
        let d = kind.dof();
        for _ in 0..50 {
            let p = random_params(kind, &mut rng);
            let q = random_params(kind, &mut rng);
            let back = ssm.params(&ssm.matrix(&p).unwrap()).unwrap();
            assert!((0..d).all(|j| (back[j] - p[j]).abs() < 1e-9), "{kind}: from_matrix(to_matrix({p:?})) = {back:?}");
            let id = ssm.compose(&p, &ssm.invert(&p).unwrap()).unwrap();
            assert!(id[..d].iter().all(|v| v.abs() < 1e-9), "{kind}: compose(p, invert(p)) = {id:?}");
            let id2 = ssm.compositional_update(&p, &ssm.invert(&p).unwrap()).unwrap();
            assert!(id2[..d].iter().all(|v| v.abs() < 1e-9), "{kind}: p ∘ p⁻¹ = {id2:?}");
            // w(x, compose(p, q)) = w(w(x, p), q).
            let x = DVec2::new(0.3, -0.2);
            let pq = ssm.compose(&p, &q).unwrap();
            let lhs = ssm.warp_point(&pq, x).unwrap();
            let rhs = ssm.warp_point(&q, ssm.warp_point(&p, x).unwrap()).unwrap();
            assert!(lhs.distance(rhs) < 1e-9, "{kind}: composition order");
            // Corners round trip through the least-squares fit.
            let back = ssm.params_from_corners(&ssm.corners(&p).unwrap()).unwrap();
            assert!((0..d).all(|j| (back[j] - p[j]).abs() < 1e-7), "{kind}: corners round trip {back:?} vs {p:?}");
            assert_eq!(ssm.additive_update(&p, &q).unwrap()[0], p[0] + q[0]);
        }
    }
}

#[test]
fn sl3_matrices_have_unit_determinant_and_cbh_fixes_the_corners() {
    let mut rng = seeded(3);
    let sl3 = Ssm::unit(SsmKind::Sl3);
    for _ in 0..100 {
        let p = random_params(SsmKind::Sl3, &mut rng);
        assert!((sl3.matrix(&p).unwrap().determinant() - 1.0).abs() < 1e-12);
        let q = random_params(SsmKind::Sl3, &mut rng);
        assert!((sl3.matrix(&sl3.compositional_update(&p, &q).unwrap()).unwrap().determinant() - 1.0).abs() < 1e-12);
    }
    let cbh = Ssm::new(SsmKind::Cbh, &ref_quad()).unwrap();
    assert!(cbh.matrix(&cbh.identity()).unwrap().abs_diff_eq(DMat3::IDENTITY, 1e-12));
    let p = random_params(SsmKind::Cbh, &mut rng);
    let moved = cbh.corners(&p).unwrap();
    for k in 0..4 {
        assert!(moved.0[k].distance(ref_quad().0[k] + DVec2::new(p[2 * k], p[2 * k + 1])) < 1e-12);
    }
}

#[test]
fn least_squares_fits_recover_each_model_from_noise_free_points() {
    let mut rng = seeded(4);
    for kind in SsmKind::ALL {
        let ssm = Ssm::new(kind, &ref_quad()).unwrap();
        let p = random_params(kind, &mut rng);
        let g = ssm.matrix(&p).unwrap();
        let src: Vec<DVec2> =
            (0..30).map(|_| DVec2::new(2.0 * uniform(&mut rng) - 1.0, 2.0 * uniform(&mut rng) - 1.0)).collect();
        let dst: Vec<DVec2> = src.iter().map(|s| project(&g, *s)).collect();
        let f = fit(kind, &src, &dst).unwrap();
        for s in &src {
            assert!(project(&f, *s).distance(project(&g, *s)) < 1e-9, "{kind}");
        }
    }
}

/// A pixel-space warp of `kind` that moves the box `(100, 80, 300, 220)` by 10-20 px.
fn pixel_warp(kind: SsmKind) -> DMat3 {
    let box0 = Quad::from_rect(100.0, 80.0, 300.0, 220.0);
    match kind {
        SsmKind::Translation => mat3_from_rows([1.0, 0.0, 12.5, 0.0, 1.0, -7.25, 0.0, 0.0, 1.0]),
        SsmKind::Similitude => {
            let (s, a) = (1.06, 0.09f64);
            let (c, n) = (s * a.cos(), s * a.sin());
            mat3_from_rows([c, -n, 14.0, n, c, -30.0, 0.0, 0.0, 1.0])
        }
        SsmKind::Affine => mat3_from_rows([1.04, 0.07, -9.0, -0.05, 0.96, 16.0, 0.0, 0.0, 1.0]),
        _ => {
            let moved = Quad::from_flat([112.0, 71.0, 395.0, 95.0, 410.0, 310.0, 93.0, 290.0]);
            homography_from_quads(&box0, &moved).unwrap()
        }
    }
}

/// 200 correspondences of `g`, 0.2 px noise on the inliers, gross outliers displaced by
/// 20-200 px.
fn contaminated(rng: &mut Rng, g: &DMat3, outlier_fraction: f64) -> (Vec<DVec2>, Vec<DVec2>, Vec<bool>) {
    let n = 200;
    let n_out = (outlier_fraction * n as f64).round() as usize;
    let (mut src, mut dst, mut truth) = (vec![], vec![], vec![]);
    for i in 0..n {
        let s = DVec2::new(100.0 + 300.0 * uniform(rng), 80.0 + 220.0 * uniform(rng));
        let mut d = project(g, s) + DVec2::new(0.2 * gaussian(rng), 0.2 * gaussian(rng));
        let outlier = i < n_out;
        if outlier {
            let a = std::f64::consts::TAU * uniform(rng);
            d += DVec2::new(a.cos(), a.sin()) * (20.0 + 180.0 * uniform(rng));
        }
        src.push(s);
        dst.push(d);
        truth.push(!outlier);
    }
    (src, dst, truth)
}

/// The bar: LMS recovers each warp with 45 % outliers and RANSAC with 70 %, the inlier
/// mask exactly the inliers; least squares does not (so the data can fail an estimator).
#[test]
fn ransac_and_lms_recover_each_model_with_gross_outliers() {
    let box0 = Quad::from_rect(100.0, 80.0, 300.0, 220.0);
    for kind in [SsmKind::Translation, SsmKind::Similitude, SsmKind::Affine, SsmKind::Homography] {
        let g = pixel_warp(kind);
        let corner_error =
            |w: &DMat3| box0.0.iter().map(|c| project(w, *c).distance(project(&g, *c))).fold(0.0, f64::max);
        for (method, fraction) in [(RobustMethod::Ransac, 0.7), (RobustMethod::Lms, 0.45)] {
            for refine in [false, true] {
                for seed in 0..4 {
                    let mut rng = seeded(100 + seed);
                    let (src, dst, truth) = contaminated(&mut rng, &g, fraction);
                    let params = RobustParams { method, refine, ..Default::default() };
                    let r = fit_robust(kind, &src, &dst, &params, &mut rng).unwrap();
                    let err = corner_error(&r.warp);
                    assert!(err < 0.5, "{kind} {method} refine {refine} seed {seed}: corner error {err} px");
                    assert_eq!(r.inliers, truth, "{kind} {method} seed {seed}: inlier mask");
                    if seed == 0 && !refine {
                        let ls = RobustParams { method: RobustMethod::LeastSquares, ..params };
                        let e = corner_error(&fit_robust(kind, &src, &dst, &ls, &mut rng).unwrap().warp);
                        assert!(e > 1.0, "{kind}: least squares should fail here, corner error {e} px");
                    }
                }
            }
        }
    }
}

/// The Levenberg-Marquardt refinement lowers the reprojection error of a homography fitted to
/// noisy points by the algebraic DLT, to a local minimum (no entry's nudge lowers it further).
#[test]
fn refinement_lowers_the_reprojection_error() {
    let g = pixel_warp(SsmKind::Homography);
    let mut rng = seeded(9);
    let (src, mut dst, _) = contaminated(&mut rng, &g, 0.0);
    // Heteroscedastic noise, larger far from the centre, where algebraic and geometric fits differ.
    for (s, d) in src.iter().zip(dst.iter_mut()) {
        let k = 1.0 + (s.x - 250.0).abs() / 30.0;
        *d += DVec2::new(k * gaussian(&mut rng), k * gaussian(&mut rng));
    }
    let sse = |w: &DMat3| src.iter().zip(&dst).map(|(s, d)| project(w, *s).distance_squared(*d)).sum::<f64>();
    let plain = RobustParams { method: RobustMethod::LeastSquares, refine: false, ..Default::default() };
    let refined = RobustParams { refine: true, ..plain };
    let (a, b) = (
        fit_robust(SsmKind::Homography, &src, &dst, &plain, &mut rng).unwrap().warp,
        fit_robust(SsmKind::Homography, &src, &dst, &refined, &mut rng).unwrap().warp,
    );
    assert!(sse(&b) < sse(&a), "refined {} against {}", sse(&b), sse(&a));
    let steps = [1e-6, 1e-6, 1e-4, 1e-6, 1e-6, 1e-4, 1e-9, 1e-9];
    let mut rows = b.transpose().to_cols_array();
    for (i, h) in steps.iter().enumerate() {
        for sign in [-1.0, 1.0] {
            let keep = rows[i];
            rows[i] += sign * h;
            let nudged = sse(&mat3_from_rows(rows));
            rows[i] = keep;
            assert!(nudged >= sse(&b) * (1.0 - 1e-12), "entry {i}: {nudged} < {}", sse(&b));
        }
    }
}

#[test]
fn estimator_names_parse() {
    for m in RobustMethod::ALL {
        assert_eq!(m.name().parse::<RobustMethod>().unwrap(), m);
    }
    assert_eq!("LMedS".parse::<RobustMethod>().unwrap(), RobustMethod::Lms);
    assert!("median".parse::<RobustMethod>().is_err());
}

#[test]
fn robust_fits_work_for_every_model_and_reject_degenerate_input() {
    let mut rng = seeded(7);
    for kind in SsmKind::ALL {
        let ssm = Ssm::new(kind, &ref_quad()).unwrap();
        let g = ssm.matrix(&random_params(kind, &mut rng)).unwrap();
        let src: Vec<DVec2> =
            (0..60).map(|_| DVec2::new(2.0 * uniform(&mut rng) - 1.0, 2.0 * uniform(&mut rng) - 1.0)).collect();
        let mut dst: Vec<DVec2> = src.iter().map(|s| project(&g, *s)).collect();
        (0..15).for_each(|i| dst[i] += DVec2::new(3.0, -2.0));
        let params = RobustParams { threshold: 0.05, ..Default::default() };
        let r = fit_robust(kind, &src, &dst, &params, &mut rng).unwrap();
        assert!(r.inliers[15..].iter().all(|&b| b) && r.inliers[..15].iter().all(|&b| !b), "{kind}");
    }
    let line: Vec<DVec2> = (0..10).map(|i| DVec2::new(i as f64, 2.0 * i as f64)).collect();
    assert!(fit(SsmKind::Homography, &line, &line).is_err(), "collinear points");
    assert!(fit(SsmKind::Affine, &line, &line).is_err(), "collinear points");
    let same = vec![DVec2::new(1.0, 1.0); 5];
    assert!(fit(SsmKind::Similitude, &same, &same).is_err(), "coincident points");
    assert!(fit(SsmKind::Homography, &line[..3], &line[..3]).is_err(), "too few points");
    let mut nan = line.clone();
    nan[2].x = f64::NAN;
    assert!(fit(SsmKind::Translation, &nan, &line).is_err(), "NaN");
    assert!(fit_robust(SsmKind::Homography, &line, &line, &RobustParams::default(), &mut rng).is_err());
}

#[test]
fn degenerate_states_are_errors_not_nan() {
    let hom = Ssm::new(SsmKind::Homography, &ref_quad()).unwrap();
    // G = 0 matrix: p = (-1, 0, 0, 0, -1, 0, 0, 0) gives a singular G.
    let singular = [-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0];
    assert!(hom.invert(&singular).is_err());
    assert!(hom.params(&DMat3::ZERO).is_err());
    assert!(hom.matrix(&[f64::NAN; 8]).is_err());
    let cbh = Ssm::new(SsmKind::Cbh, &ref_quad()).unwrap();
    // Move corner 3 onto corner 1: the target quad is degenerate.
    let c = ref_quad().0;
    let mut p = [0.0; 8];
    p[4] = c[0].x - c[2].x;
    p[5] = c[0].y - c[2].y;
    assert!(cbh.matrix(&p).is_err());
    assert!(
        Ssm::new(SsmKind::Cbh, &Quad::from_flat([0.0, 0.0, 1.0, 0.0, 2.0, 0.0, 0.0, 1.0])).is_err(),
        "collinear corners"
    );
    assert!(Ssm::new(SsmKind::Affine, &Quad::from_flat([0.0; 8])).is_err(), "zero-area quad");
    let sl3 = Ssm::unit(SsmKind::Sl3);
    assert!(sl3.params(&glam::DMat3::from_diagonal(glam::DVec3::new(-1.0, -1.0, 1.0))).is_err(), "no real logarithm");
}

#[test]
fn sampled_corner_displacements_have_the_configured_sigma() {
    let mut rng = seeded(11);
    let n = 100_000;
    // The point sampler on the homography: every corner coordinate moves with sigma.
    let sigma = 0.05;
    let hom = Ssm::new(SsmKind::Homography, &ref_quad()).unwrap();
    let mut sq = 0.0;
    for _ in 0..n {
        let p = Sampler::Points(sigma).perturbation(&hom, &mut rng).unwrap();
        let q = hom.corners(&p).unwrap();
        sq += q.0.iter().zip(&ref_quad().0).map(|(a, b)| (*a - *b).length_squared()).sum::<f64>() / 8.0;
    }
    let std = (sq / n as f64).sqrt();
    assert!((std / sigma - 1.0).abs() < 0.05, "point sampler: std {std} for sigma {sigma}");
    // N_hom(4) on the unit square: each coordinate moves with sqrt(sd² + st²).
    let unit = Ssm::unit(SsmKind::Homography);
    let (sd, st) = super::sampler::NHOM[3];
    let (mut sq, mut sq_mean) = (0.0, 0.0);
    for _ in 0..n {
        let p = Sampler::nhom(4).unwrap().perturbation(&unit, &mut rng).unwrap();
        let q = unit.corners(&p).unwrap();
        let d: Vec<DVec2> = q.0.iter().zip(&Quad::UNIT_SQUARE.0).map(|(a, b)| *a - *b).collect();
        sq += d.iter().map(|v| v.length_squared()).sum::<f64>() / 8.0;
        sq_mean += (d.iter().sum::<DVec2>() / 4.0).length_squared() / 2.0;
    }
    let (std, expect) = ((sq / n as f64).sqrt(), (sd * sd + st * st).sqrt());
    assert!((std / expect - 1.0).abs() < 0.05, "N_hom(4): std {std}, expected {expect}");
    let (std_t, expect_t) = ((sq_mean / n as f64).sqrt(), (st * st + sd * sd / 4.0).sqrt());
    assert!((std_t / expect_t - 1.0).abs() < 0.05, "N_hom(4) common shift: std {std_t}, expected {expect_t}");
}

#[test]
fn samplers_mixtures_dynamics_and_means() {
    let mut rng = seeded(12);
    let sl3 = Ssm::unit(SsmKind::Sl3);
    let p = Sampler::nsl3(1).unwrap().perturbation(&sl3, &mut rng).unwrap();
    assert!(p.iter().all(|v| v.is_finite()));
    assert!(
        Sampler::nhom(4).unwrap().perturbation(&Ssm::unit(SsmKind::Affine), &mut rng).is_err(),
        "N_hom needs 8 DOF"
    );
    assert!(Sampler::nhom(6).is_err());
    // Mixture weights follow the mean particle weights, floored.
    let mut m = Mixture::nhom_mix();
    m.update_weights(&[Some(1.0), Some(0.0), Some(0.0), Some(0.0), None], 0.1);
    assert!((m.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12 && m.weights[0] > 0.5 && m.weights[1] > 0.05);
    let picks = (0..10_000).filter(|_| m.pick(&mut rng) == 0).count() as f64 / 10_000.0;
    assert!((picks - m.weights[0]).abs() < 0.03);
    // AR1: the velocity is a times the last motion.
    for kind in [SsmKind::Similitude, SsmKind::Homography] {
        let ssm = Ssm::new(kind, &ref_quad()).unwrap();
        let p0 = random_params(kind, &mut rng);
        let eps = random_params(kind, &mut rng);
        let (p1, v1) = Dynamics::CompositionalAr1(0.5).step(&ssm, &p0, &ssm.identity(), &eps).unwrap();
        let expect = ssm.compositional_update(&p0, &eps).unwrap();
        assert!((0..kind.dof()).all(|j| (p1[j] - expect[j]).abs() < 1e-9 && (v1[j] - 0.5 * eps[j]).abs() < 1e-9));
        let (p2, v2) = Dynamics::AdditiveAr1(0.5).step(&ssm, &p0, &eps, &eps).unwrap();
        assert!(
            (0..kind.dof()).all(|j| (p2[j] - (p0[j] + 2.0 * eps[j])).abs() < 1e-12 && (v2[j] - eps[j]).abs() < 1e-12)
        );
    }
    // Means: circular for the isometry angle, the Lie mean for SL3 recovers a common state.
    let iso = Ssm::unit(SsmKind::Isometry);
    let a = [0.0, 0.0, 3.1, 0.0, 0.0, 0.0, 0.0, 0.0];
    let b = [0.0, 0.0, -3.1, 0.0, 0.0, 0.0, 0.0, 0.0];
    let m = weighted_mean(&iso, &[a, b], &[1.0, 1.0]).unwrap();
    assert!((m[2].abs() - std::f64::consts::PI).abs() < 1e-9, "{m:?}");
    let c = random_params(SsmKind::Sl3, &mut rng);
    let m = weighted_mean(&sl3, &[c, c, c], &[0.2, 0.3, 0.5]).unwrap();
    assert!((0..8).all(|j| (m[j] - c[j]).abs() < 1e-9));
    assert!(weighted_mean(&sl3, &[c], &[0.0]).is_err());
    assert_eq!(super::sampler::max_weight(&[a, b], &[0.2, 0.8]).unwrap(), b);
    assert_eq!(characteristic_points(SsmKind::Affine, &Quad::UNIT_SQUARE).len(), 3);
}

/// The empirical covariance of 100,000 draws against each distribution of Tables 8.2 and 8.3,
/// within 2 %. `N_hom(k)` moves the unit square's 8 corner coordinates: each has variance
/// `σ_d² + σ_t²`, two coordinates on the same axis share the translation's `σ_t²`, and `x` and
/// `y` are independent. `N_sl3(k)` draws the 8 sl(3) coefficients independently with the
/// table's σ. Off-diagonal entries that should vanish are checked as correlations (≤ 0.02).
#[test]
fn sampler_covariances_match_tables_8_2_and_8_3() {
    const N: usize = 100_000;
    let covariance = |draws: &[[f64; 8]]| {
        let n = draws.len() as f64;
        let mean: [f64; 8] = std::array::from_fn(|a| draws.iter().map(|d| d[a]).sum::<f64>() / n);
        let mut c = [[0.0f64; 8]; 8];
        for d in draws {
            for a in 0..8 {
                for b in 0..8 {
                    c[a][b] += (d[a] - mean[a]) * (d[b] - mean[b]) / (n - 1.0);
                }
            }
        }
        c
    };
    let check = |what: &str, c: &[[f64; 8]; 8], expect: &dyn Fn(usize, usize) -> f64| {
        for a in 0..8 {
            for b in 0..8 {
                let (got, want) = (c[a][b], expect(a, b));
                if want != 0.0 {
                    assert!((got / want - 1.0).abs() < 0.02, "{what} cov[{a}][{b}] = {got:.4e}, want {want:.4e}");
                } else {
                    let r = got / (c[a][a] * c[b][b]).sqrt();
                    assert!(r.abs() < 0.02, "{what} corr[{a}][{b}] = {r:.4}, want 0");
                }
            }
        }
    };
    let mut rng = seeded(13);
    let unit = Ssm::unit(SsmKind::Homography);
    for (k, &(sd, st)) in super::sampler::NHOM.iter().enumerate() {
        let s = Sampler::nhom(k + 1).unwrap();
        let draws: Vec<[f64; 8]> = (0..N)
            .map(|_| {
                let q = unit.corners(&s.perturbation(&unit, &mut rng).unwrap()).unwrap();
                // (x0, y0, x1, y1, ...): coordinate 2i + axis of corner i.
                std::array::from_fn(|j| (q.0[j / 2] - Quad::UNIT_SQUARE.0[j / 2])[j % 2])
            })
            .collect();
        let expect = |a: usize, b: usize| match (a == b, a % 2 == b % 2) {
            (true, _) => sd * sd + st * st,
            (false, true) => st * st,
            (false, false) => 0.0,
        };
        check(&format!("N_hom({})", k + 1), &covariance(&draws), &expect);
    }
    let sl3 = Ssm::unit(SsmKind::Sl3);
    for (k, sigma) in super::sampler::NSL3.iter().enumerate() {
        let s = Sampler::nsl3(k + 1).unwrap();
        let draws: Vec<[f64; 8]> = (0..N).map(|_| s.perturbation(&sl3, &mut rng).unwrap()).collect();
        let expect = |a: usize, b: usize| if a == b { sigma[a] * sigma[a] } else { 0.0 };
        check(&format!("N_sl3({})", k + 1), &covariance(&draws), &expect);
    }
}

#[test]
fn every_parameter_has_a_name() {
    for k in SsmKind::ALL {
        assert_eq!(k.param_names().len(), k.dof(), "{k}");
    }
}
