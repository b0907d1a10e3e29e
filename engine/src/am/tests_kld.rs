//! Tests of KLD (`am::kld`) beyond the generic ones of `am::tests` (central differences of both
//! gradients and both Hessians, the maximum `f(I, I) = 0`, the likelihood): its indifference
//! to warps that keep the histogram, and the batch kernel against this reference.
use super::tests::near;
use super::tests_parzen::{lane_kernel_matches_reference, texture, N};
use super::*;
use crate::rng::seeded;

/// KL compares the intensity distributions only: a patch shuffled pixel by pixel has the same
/// histogram and scores the maximum, which is why the model is weak with high-DOF SSMs.
#[test]
fn the_maximum_is_any_patch_with_the_same_histogram() {
    let mut rng = seeded(51);
    let am = Am::new(AmKind::Kld);
    assert!(!am.is_symmetric() && am.f_star(N) == 0.0);
    assert_eq!((am.params.bins, am.params.preseed), (16, 10.0));
    let i0 = texture(&mut rng);
    assert_eq!(am.similarity(&i0, &i0).unwrap(), 0.0);
    let reversed: Vec<f64> = i0.iter().rev().copied().collect();
    assert!(am.similarity(&i0, &reversed).unwrap().abs() < 1e-12);
    let brighter: Vec<f64> = i0.iter().map(|v| (v + 30.0).min(255.0)).collect();
    assert!(am.similarity(&i0, &brighter).unwrap() < -1e-3);
    let zero = Am { params: AmParams { preseed: 0.0, ..am.params }, ..am };
    assert!(zero.similarity(&i0, &brighter).is_err(), "an empty bin has no logarithm");
}

/// The lane kernel (`kernels::mutual`, `Model::Kld`) against this reference: f, both
/// gradients and both Hessians (`tests_parzen`).
#[test]
fn the_lane_kernel_matches_the_reference() {
    let mut rng = seeded(52);
    for bins in [8, 16] {
        let am = Am { params: AmParams { bins, ..AmParams::thesis(AmKind::Kld) }, ..Am::new(AmKind::Kld) };
        let i0 = texture(&mut rng);
        let it: Vec<f64> = near(&i0, &mut rng, 12.0).iter().map(|v| v * 0.8 + 20.0).collect();
        lane_kernel_matches_reference(&am, regtrack_kernels::mutual::Model::Kld, &i0, &it, true, &mut rng);
    }
}
