//! Tests of KLD (`am::kld`) beyond the generic ones of `am::tests` (central differences of both
//! gradients and both Hessians, the maximum `f(I, I) = 0`, the likelihood): its indifference
//! to warps that keep the histogram, and the batch kernel against this reference.
use super::tests::near;
use super::tests_ccre::{texture, N};
use super::*;
use crate::rng::{gaussian, seeded};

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
/// gradients and both Hessians along 8 random planes, with masked pixels, to 1e-4 relative.
#[test]
fn the_lane_kernel_matches_the_reference() {
    use regtrack_kernels::mutual::{JointScratch, Model};
    let mut rng = seeded(52);
    let (dof, lane) = (8, N + 16);
    for bins in [8, 16] {
        let am = Am { params: AmParams { bins, ..AmParams::thesis(AmKind::Kld) }, kind: AmKind::Kld };
        let i0 = texture(&mut rng);
        let it: Vec<f64> = near(&i0, &mut rng, 12.0).iter().map(|v| v * 0.8 + 20.0).collect();
        let valid: Vec<f32> = (0..lane).map(|k| if k < N && k % 13 != 4 { 1.0 } else { 0.0 }).collect();
        let pad = |v: &[f64]| -> Vec<f32> { (0..lane).map(|k| if k < N { v[k] as f32 } else { f32::NAN }).collect() };
        let planes: Vec<f32> = (0..dof * lane).map(|_| 3.0 * gaussian(&mut rng) as f32).collect();
        let mut s = JointScratch::default();
        let f = s.histogram(Model::Kld, &pad(&it), &pad(&i0), &valid, bins, am.params.preseed).unwrap();
        let (mut gt, mut g0) = (vec![0.0f32; lane], vec![0.0f32; lane]);
        s.gradient(&mut gt);
        s.template_gradient(&mut g0);
        let (mut h, mut h0) = (vec![0.0; dof * dof], vec![0.0; dof * dof]);
        s.hessian(&planes, lane, dof, &mut h);
        s.template_hessian(&planes, lane, dof, &mut h0);
        let keep: Vec<usize> = (0..N).filter(|&k| valid[k] > 0.0).collect();
        let take = |v: &[f64]| -> Vec<f64> { keep.iter().map(|&k| v[k] as f32 as f64).collect() };
        let (r0, rt) = (take(&i0), take(&it));
        let j: Vec<f64> = (0..dof)
            .flat_map(|s| keep.iter().map(move |&k| (s, k)))
            .map(|(s, k)| planes[s * lane + k] as f64)
            .collect();
        let rf = am.similarity(&r0, &rt).unwrap();
        assert!((f - rf).abs() < 1e-5 * rf.abs(), "{bins} bins: f {f} vs {rf}");
        for (g, current) in [(&gt, true), (&g0, false)] {
            let mut rg = vec![0.0; keep.len()];
            if current {
                am.df_dit(&r0, &rt, &mut rg).unwrap();
            } else {
                am.df_di0(&r0, &rt, &mut rg).unwrap();
            }
            let gs = rg.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (x, &k) in keep.iter().enumerate() {
                assert!((g[k] as f64 - rg[x]).abs() < 1e-4 * gs, "{bins} bins pixel {k} (current {current})");
            }
            assert!(g.iter().enumerate().all(|(k, v)| valid[k] > 0.0 || *v == 0.0), "masked pixels get 0");
        }
        for (h, current) in [(&h, true), (&h0, false)] {
            let mut rh = vec![0.0; dof * dof];
            if current {
                am.curr_hessian(&r0, &rt, &j, dof, &mut rh).unwrap();
            } else {
                am.init_hessian(&r0, &rt, &j, dof, &mut rh).unwrap();
            }
            let hs = rh.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for x in 0..dof * dof {
                assert!(
                    (h[x] - rh[x]).abs() < 1e-4 * hs,
                    "{bins} bins H[{x}] (current {current}): {} vs {}",
                    h[x],
                    rh[x]
                );
            }
        }
    }
}
