//! Tests of MI (`am::mi`) beyond the generic central-difference ones of `am::tests` (which cover
//! its gradients and its exact Hessians): its maximum, its indifference to non-monotone
//! intensity maps, its self Hessian, likelihood and constants, on the thesis's 50 × 50 patches,
//! whose 2,500 pixels outweigh the pre-seed of 10 bins (1,000 counts; 25 pixels do not).
use super::tests::near;
use super::tests_parzen::{lane_kernel_matches_reference, texture, N, SIDE};
use super::*;
use crate::rng::seeded;

#[test]
fn the_maximum_is_near_alignment_and_survives_a_non_monotone_map() {
    let mut rng = seeded(31);
    let am = Am::new(AmKind::Mi);
    for _ in 0..5 {
        let i0 = texture(&mut rng);
        let f0 = am.similarity(&i0, &i0).unwrap();
        for _ in 0..10 {
            let noisy = near(&i0, &mut rng, 8.0);
            assert!(am.similarity(&i0, &noisy).unwrap() < f0, "noise raises MI");
        }
        // Shifted by a pixel (another patch of the same texture): lower.
        let shifted: Vec<f64> = (0..N).map(|k| i0[(k + 1) % N]).collect();
        assert!(am.similarity(&i0, &shifted).unwrap() < 0.9 * f0, "a shifted patch scores as well");
        // A non-monotone map (two values to one: a bit of the patch's ~3.3 bits at 10 bins
        // lost) keeps a large part of the information above an unrelated texture's (the
        // estimator's floor: measured 0.06 against 0.30 for the patch itself); NCC loses it.
        let folded: Vec<f64> = i0.iter().map(|v| (2.0 * v - 255.0).abs()).collect();
        let other = texture(&mut rng);
        let (f_fold, f_other) = (am.similarity(&i0, &folded).unwrap(), am.similarity(&i0, &other).unwrap());
        assert!(
            f_fold > f_other + 0.3 * (f0 - f_other) && f_fold > 2.0 * f_other,
            "folded {f_fold}, unrelated {f_other}, self {f0}"
        );
        let ncc = Am::new(AmKind::Ncc).similarity(&i0, &folded).unwrap();
        assert!(ncc.abs() < 0.5, "NCC {ncc} follows the fold");
    }
}

/// The self Hessian at the template is negative definite for the pixel Jacobian of a
/// translation (the image's own gradient), and the translation gradient `Jᵀ ∂f/∂I_t` at
/// alignment is small against that of a 2-px misalignment.
#[test]
fn the_self_hessian_is_negative_semidefinite() {
    let mut rng = seeded(32);
    let am = Am::new(AmKind::Mi);
    let dof = 2;
    for _ in 0..5 {
        let i0 = texture(&mut rng);
        // J: the central-difference gradients along x and y.
        let s = SIDE as isize;
        let at = |x: isize, y: isize| i0[(y.clamp(0, s - 1) * s + x.clamp(0, s - 1)) as usize];
        let mut j = vec![0.0; dof * N];
        for k in 0..N {
            let (x, y) = ((k % SIDE) as isize, (k / SIDE) as isize);
            j[k] = 0.5 * (at(x + 1, y) - at(x - 1, y));
            j[N + k] = 0.5 * (at(x, y + 1) - at(x, y - 1));
        }
        let mut h = vec![0.0; dof * dof];
        am.self_hessian(&i0, &j, dof, &mut h).unwrap();
        let (det, tr) = (h[0] * h[3] - h[1] * h[2], h[0] + h[3]);
        assert!(tr < 0.0 && det > 0.0, "self Hessian {h:?} is not negative definite");
        let (mut g, mut g2) = (vec![0.0; N], vec![0.0; N]);
        am.df_dit(&i0, &i0, &mut g).unwrap();
        let moved: Vec<f64> = (0..N).map(|k| at((k % SIDE) as isize + 2, (k / SIDE) as isize)).collect();
        am.df_dit(&i0, &moved, &mut g2).unwrap();
        let (mut p, mut p2) = (vec![0.0; dof], vec![0.0; dof]);
        Am::jacobian(&g, &j, dof, &mut p);
        Am::jacobian(&g2, &j, dof, &mut p2);
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        println!("translation gradient at alignment {:.3e}, 2 px off {:.3e}", norm(&p), norm(&p2));
        assert!(norm(&p) < 0.1 * norm(&p2), "translation gradient at alignment {p:?} against {p2:?}");
    }
}

#[test]
fn likelihood_constants_and_errors() {
    let mut rng = seeded(33);
    let am = Am::new(AmKind::Mi);
    assert!(am.is_symmetric() && am.is_differentiable() && am.f_star(N).is_nan());
    assert_eq!((am.params.bins, am.params.preseed, am.params.likelihood_alpha), (10, 10.0, 1.0));
    assert_eq!(am.likelihood(1.0, N), 1.0);
    assert!(am.likelihood(0.3, N) < am.likelihood(0.6, N) && am.likelihood(-0.1, N) == 0.0);
    let (a, b) = (texture(&mut rng), texture(&mut rng));
    assert!((am.similarity(&a, &b).unwrap() - am.similarity(&b, &a).unwrap()).abs() < 1e-12, "symmetric");
    for (bins, seed) in [(3, 10.0), (300, 10.0), (10, -1.0), (10, f64::NAN)] {
        let bad = Am { params: AmParams { bins, preseed: seed, ..am.params }, ..am };
        assert!(bad.similarity(&a, &b).is_err(), "{bins} bins, pre-seed {seed}");
    }
    // Without a pre-seed an empty cell has no logarithm: a clear error, not NaN.
    let unseeded = Am { params: AmParams { preseed: 0.0, ..am.params }, ..am };
    assert!(unseeded.similarity(&a, &b).is_err());
    // Values off the 8-bit range are clamped (finite f and gradient).
    let wild: Vec<f64> = a.iter().map(|v| 3.0 * v - 200.0).collect();
    let mut g = vec![0.0; N];
    assert!(am.similarity(&a, &wild).unwrap().is_finite());
    am.df_dit(&a, &wild, &mut g).unwrap();
    assert!(g.iter().all(|v| v.is_finite()));
}

/// The batch's f32 kernel (`kernels::mutual`) against this f64 reference: f, `∂f/∂I_t` and the
/// exact Hessian (`tests_parzen`; MI's template derivatives are the transposed pair's).
#[test]
fn the_lane_kernel_matches_the_reference() {
    let mut rng = seeded(34);
    for bins in [10, 24] {
        let am = Am { params: AmParams { bins, ..AmParams::thesis(AmKind::Mi) }, ..Am::new(AmKind::Mi) };
        let i0 = texture(&mut rng);
        let it = near(&i0, &mut rng, 12.0);
        lane_kernel_matches_reference(&am, regtrack_kernels::mutual::Model::Mi, &i0, &it, false, &mut rng);
    }
}
