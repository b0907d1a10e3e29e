//! Tests of CCRE (`am::ccre`) beyond the generic central-difference ones of `am::tests` (which
//! cover both gradients and both exact Hessians): its maximum, its asymmetry, its suffix-sum
//! batch kernel against this reference, likelihood and constants.
use super::tests::near;
use super::tests_parzen::{lane_kernel_matches_reference, texture, N};
use super::*;
use crate::rng::seeded;

#[test]
fn the_maximum_is_at_alignment_and_survives_a_non_monotone_map() {
    let mut rng = seeded(41);
    let am = Am::new(AmKind::Ccre);
    for _ in 0..5 {
        let i0 = texture(&mut rng);
        let f0 = am.similarity(&i0, &i0).unwrap();
        for _ in 0..10 {
            let noisy = near(&i0, &mut rng, 8.0);
            assert!(am.similarity(&i0, &noisy).unwrap() < f0, "noise raises CCRE");
        }
        let shifted: Vec<f64> = (0..N).map(|k| i0[(k + 1) % N]).collect();
        assert!(am.similarity(&i0, &shifted).unwrap() < 0.95 * f0, "a shifted patch scores as well");
        // A non-monotone map: CCRE's value depends on the current patch's own distribution
        // (f(I_0, g(I_0)) is at most g(I_0)'s cumulative residual entropy), so what tracking
        // needs is that the folded patch scores above the folded patch of a misaligned one.
        let fold = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| (2.0 * x - 255.0).abs()).collect() };
        let (f_fold, f_moved) = (am.similarity(&i0, &fold(&i0)).unwrap(), am.similarity(&i0, &fold(&shifted)).unwrap());
        let f_cap = am.similarity(&fold(&i0), &fold(&i0)).unwrap();
        println!("ccre: self {f0:.4}, folded {f_fold:.4} (its own {f_cap:.4}), folded and moved {f_moved:.4}");
        assert!(f_fold > f_moved + 0.2 * (f_cap - f_moved), "folded {f_fold}, moved {f_moved}, cap {f_cap}");
    }
}

#[test]
fn likelihood_constants_asymmetry_and_errors() {
    let mut rng = seeded(42);
    let am = Am::new(AmKind::Ccre);
    assert!(!am.is_symmetric() && am.is_differentiable() && am.f_star(N).is_nan());
    assert_eq!(
        (am.params.bins, am.params.preseed, am.params.likelihood_alpha, am.params.likelihood_beta),
        (16, 10.0, 100.0, 1.0)
    );
    let (a, b) = (texture(&mut rng), texture(&mut rng));
    let (fab, fba) = (am.similarity(&a, &b).unwrap(), am.similarity(&b, &a).unwrap());
    assert!((fab - fba).abs() > 1e-6 * fab.abs(), "CCRE is not symmetric: {fab} {fba}");
    // Eq. 4.22: exp(−α ((f* + β)/f − 1)²), 0 for f <= 0, larger nearer f*.
    let fs = am.similarity(&a, &a).unwrap();
    let want = (-100.0 * ((fs + 1.0) / fs - 1.0).powi(2)).exp();
    assert!((am.likelihood_at(fs, fs, N) - want).abs() <= 1e-12 * want.max(1e-300));
    assert!(am.likelihood_at(0.5 * fs, fs, N) < am.likelihood_at(fs, fs, N) || am.likelihood_at(fs, fs, N) == 0.0);
    assert_eq!(am.likelihood_at(-0.1, fs, N), 0.0);
    // The distance is −f with the template's feature first.
    let (mut fa, mut fb) = (vec![0.0; N], vec![0.0; N]);
    am.dist_feature(&a, &mut fa).unwrap();
    am.dist_feature(&b, &mut fb).unwrap();
    assert_eq!(am.distance(&fa, &fb), -fab);
    for (bins, seed) in [(3, 10.0), (300, 10.0), (16, -1.0), (16, f64::NAN)] {
        let bad = Am { params: AmParams { bins, preseed: seed, ..am.params }, ..am };
        assert!(bad.similarity(&a, &b).is_err(), "{bins} bins, pre-seed {seed}");
    }
    let unseeded = Am { params: AmParams { preseed: 0.0, ..am.params }, ..am };
    assert!(unseeded.similarity(&a, &b).is_err());
    let wild: Vec<f64> = a.iter().map(|v| 3.0 * v - 200.0).collect();
    let mut g = vec![0.0; N];
    assert!(am.similarity(&a, &wild).unwrap().is_finite());
    am.df_dit(&a, &wild, &mut g).unwrap();
    assert!(g.iter().all(|v| v.is_finite()));
    am.df_di0(&wild, &a, &mut g).unwrap();
    assert!(g.iter().all(|v| v.is_finite()));
}

/// The batch's f32 kernel (`kernels::mutual`, suffix sums) against this dense f64 reference:
/// f, both gradients and both Hessians (`tests_parzen`).
#[test]
fn the_lane_kernel_matches_the_reference() {
    let mut rng = seeded(43);
    for bins in [12, 16, 24] {
        let am = Am { params: AmParams { bins, ..AmParams::thesis(AmKind::Ccre) }, ..Am::new(AmKind::Ccre) };
        let i0 = texture(&mut rng);
        let it = near(&i0, &mut rng, 12.0);
        lane_kernel_matches_reference(&am, regtrack_kernels::mutual::Model::Ccre, &i0, &it, true, &mut rng);
    }
}
