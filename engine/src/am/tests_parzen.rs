//! Helpers shared by the tests of the Parzen-histogram models (`am::tests_mi`, `tests_ccre`,
//! `tests_kld`): the thesis's 50 × 50 textures, and the batch kernel (`kernels::mutual`)
//! checked against the f64 reference on them.
use regtrack_kernels::mutual::{JointScratch, Model};

use super::*;
use crate::rng::{gaussian, uniform, Rng};

pub(super) const N: usize = 2500;
pub(super) const SIDE: usize = 50;

/// A smooth random texture on the grid (sums of a few random waves), in [20, 235].
pub(super) fn texture(rng: &mut Rng) -> Vec<f64> {
    let waves: Vec<(f64, f64, f64)> =
        (0..6).map(|_| (0.6 * gaussian(rng), 0.6 * gaussian(rng), 6.3 * uniform(rng))).collect();
    let raw: Vec<f64> = (0..N)
        .map(|k| {
            let (x, y) = ((k % SIDE) as f64, (k / SIDE) as f64);
            waves.iter().map(|(a, b, c)| (a * x + b * y + c).sin()).sum()
        })
        .collect();
    let (lo, hi) = raw.iter().fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
    raw.iter().map(|v| 20.0 + 215.0 * (v - lo) / (hi - lo)).collect()
}

/// The lane kernel for `model` against `am`'s f64 reference on the pair (`i0`, `it`): `f`, the
/// current gradient and Hessian along 8 random planes, and with `template` the template's
/// too, with masked pixels (every 13th), to 1e-5 (`f`) and 1e-4 relative.
pub(super) fn lane_kernel_matches_reference(
    am: &Am,
    model: Model,
    i0: &[f64],
    it: &[f64],
    template: bool,
    rng: &mut Rng,
) {
    let (dof, lane, bins) = (8, N + 16, am.params.bins);
    let valid: Vec<f32> = (0..lane).map(|k| if k < N && k % 13 != 4 { 1.0 } else { 0.0 }).collect();
    let pad = |v: &[f64]| -> Vec<f32> { (0..lane).map(|k| if k < N { v[k] as f32 } else { f32::NAN }).collect() };
    let planes: Vec<f32> = (0..dof * lane).map(|_| 3.0 * gaussian(rng) as f32).collect();
    let mut s = JointScratch::default();
    let f = s.histogram(model, &pad(it), &pad(i0), &valid, bins, am.params.preseed).unwrap();
    let (mut gt, mut g0) = (vec![0.0f32; lane], vec![0.0f32; lane]);
    let (mut h, mut h0) = (vec![0.0; dof * dof], vec![0.0; dof * dof]);
    s.gradient(&mut gt);
    s.hessian(&planes, lane, dof, &mut h);
    if template {
        s.template_gradient(&mut g0);
        s.template_hessian(&planes, lane, dof, &mut h0);
    }
    let keep: Vec<usize> = (0..N).filter(|&k| valid[k] > 0.0).collect();
    let take = |v: &[f64]| -> Vec<f64> { keep.iter().map(|&k| v[k] as f32 as f64).collect() };
    let (r0, rt) = (take(i0), take(it));
    let j: Vec<f64> =
        (0..dof).flat_map(|s| keep.iter().map(move |&k| (s, k))).map(|(s, k)| planes[s * lane + k] as f64).collect();
    let rf = am.similarity(&r0, &rt).unwrap();
    assert!((f - rf).abs() < 1e-5 * rf.abs().max(1e-12), "{} {bins} bins: f {f} vs {rf}", am.kind);
    let sides: &[bool] = if template { &[true, false] } else { &[true] };
    for &current in sides {
        let (g, hk) = if current { (&gt, &h) } else { (&g0, &h0) };
        let (mut rg, mut rh) = (vec![0.0; keep.len()], vec![0.0; dof * dof]);
        if current {
            am.df_dit(&r0, &rt, &mut rg).unwrap();
            am.curr_hessian(&r0, &rt, &j, dof, &mut rh).unwrap();
        } else {
            am.df_di0(&r0, &rt, &mut rg).unwrap();
            am.init_hessian(&r0, &rt, &j, dof, &mut rh).unwrap();
        }
        let gs = rg.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, &k) in keep.iter().enumerate() {
            let ok = (g[k] as f64 - rg[x]).abs() < 1e-4 * gs;
            assert!(ok, "{} {bins} bins pixel {k} (current {current}): {} vs {}", am.kind, g[k], rg[x]);
        }
        assert!(g.iter().enumerate().all(|(k, v)| valid[k] > 0.0 || *v == 0.0), "masked pixels get 0");
        let hs = rh.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for x in 0..dof * dof {
            let ok = (hk[x] - rh[x]).abs() < 1e-4 * hs;
            assert!(ok, "{} {bins} bins H[{x}] (current {current}): {} vs {}", am.kind, hk[x], rh[x]);
        }
    }
}
