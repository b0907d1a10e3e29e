//! Tests of LKLD (`am::lkld`) beyond the generic ones of `am::tests` (central differences of both
//! gradients and both Hessians, the maximum `f(I, I) = 0`, the likelihood): one window is KLD,
//! the windows see where the intensities are, and the batch kernel (`kernels::local_kld`, cells
//! of the windows' overlap) against this reference (one KLD per window), with masked pixels and
//! three channels.
use regtrack_kernels::histogram::Regions;
use regtrack_kernels::local_kld::{LocalScratch, Side};
use regtrack_kernels::pad_to_lanes;

use super::tests::near;
use super::tests_parzen::{texture, N, SIDE};
use super::*;
use crate::rng::{gaussian, seeded, Rng};

fn lkld(regions: Regions, bins: usize, preseed: f64) -> Am {
    let mut am = Am::with_grid(AmKind::Lkld, SIDE, SIDE);
    (am.params.regions, am.params.bins, am.params.preseed) = (regions, bins, preseed);
    am
}

/// A single window over the whole grid is KLD, to rounding: f, both gradients, both Hessians.
#[test]
fn one_window_is_kld() {
    let mut rng = seeded(61);
    let (dof, bins, seed) = (6, 16, 10.0);
    let local = lkld(Regions { ku: 1, kv: 1, spacing: 1 }, bins, seed);
    let kld = Am { params: local.params, ..Am::new(AmKind::Kld) };
    let i0 = texture(&mut rng);
    let it: Vec<f64> = near(&i0, &mut rng, 10.0).iter().map(|v| 0.9 * v + 10.0).collect();
    let j: Vec<f64> = (0..dof * N).map(|_| gaussian(&mut rng)).collect();
    let close = |a: &[f64], b: &[f64], what: &str| {
        let s = b.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
        assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12 * s), "{what}");
    };
    close(&[local.similarity(&i0, &it).unwrap()], &[kld.similarity(&i0, &it).unwrap()], "f");
    let (mut a, mut b) = (vec![0.0; N], vec![0.0; N]);
    local.df_dit(&i0, &it, &mut a).unwrap();
    kld.df_dit(&i0, &it, &mut b).unwrap();
    close(&a, &b, "df/dI_t");
    local.df_di0(&i0, &it, &mut a).unwrap();
    kld.df_di0(&i0, &it, &mut b).unwrap();
    close(&a, &b, "df/dI_0");
    let (mut ha, mut hb) = (vec![0.0; dof * dof], vec![0.0; dof * dof]);
    local.curr_hessian(&i0, &it, &j, dof, &mut ha).unwrap();
    kld.curr_hessian(&i0, &it, &j, dof, &mut hb).unwrap();
    close(&ha, &hb, "H_t");
    local.init_hessian(&i0, &it, &j, dof, &mut ha).unwrap();
    kld.init_hessian(&i0, &it, &j, dof, &mut hb).unwrap();
    close(&ha, &hb, "H_0");
}

/// KLD scores a patch with its halves swapped as the maximum (the same histogram); LKLD's
/// windows see the move.
#[test]
fn the_windows_see_where_the_intensities_are() {
    let mut rng = seeded(62);
    let am = lkld(AmParams::thesis(AmKind::Lkld).regions, 8, 10.0);
    assert!(!am.is_symmetric() && am.f_star(N) == 0.0);
    let i0 = texture(&mut rng);
    let swapped: Vec<f64> = (0..N).map(|k| i0[(k + N / 2) % N]).collect();
    let kld = Am { params: am.params, ..Am::new(AmKind::Kld) };
    assert!(kld.similarity(&i0, &swapped).unwrap().abs() < 1e-12);
    assert_eq!(am.similarity(&i0, &i0).unwrap(), 0.0);
    assert!(am.similarity(&i0, &swapped).unwrap() < -1e-3, "LKLD is blind to the swap");
    let wide = lkld(Regions { ku: 3, kv: 3, spacing: 30 }, 8, 10.0);
    assert!(wide.similarity(&i0, &i0).is_err(), "windows that do not fit the grid");
    assert!(Am::new(AmKind::Lkld).similarity(&i0, &i0).is_err(), "no grid");
}

/// The kernel against the reference with `channels` planes of the grid (padded to the
/// lanes), every 13th value masked, along 8 random planes: f to 1e-5 relative (the kernel's
/// weights are f32), the gradients
/// and Hessians of both sides to 1e-4 of their largest entry.
fn kernel_matches(am: &Am, channels: usize, rng: &mut Rng) {
    let (dof, np) = (8, pad_to_lanes(N));
    let lane = channels * np;
    let pixels = channels * N;
    let i0: Vec<f64> = (0..channels).flat_map(|_| texture(rng)).collect();
    let it: Vec<f64> = near(&i0, rng, 12.0).iter().map(|v| v * 0.8 + 20.0).collect();
    let at = |k: usize| (k % np < N).then(|| (k / np) * N + k % np);
    let keep: Vec<bool> = (0..pixels).map(|k| k % 13 != 4).collect();
    let valid: Vec<f32> = (0..lane).map(|k| at(k).map_or(0.0, |q| if keep[q] { 1.0 } else { 0.0 })).collect();
    let pad = |v: &[f64]| -> Vec<f32> { (0..lane).map(|k| at(k).map_or(f32::NAN, |q| v[q] as f32)).collect() };
    let planes: Vec<f32> = (0..dof * lane).map(|_| 3.0 * gaussian(rng) as f32).collect();
    let p = &am.params;
    let mut s = LocalScratch::default();
    let f = s.histogram(&pad(&it), &pad(&i0), &valid, p.grid, p.regions, p.bins, p.preseed).unwrap();
    // The reference on the values the kernel read (f32), the masked ones left out.
    let round = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| *x as f32 as f64).collect() };
    let (r0, rt) = (round(&i0), round(&it));
    let reference = lkld::Local::new(&r0, &rt, p.grid, p.regions, (p.bins, p.preseed), Some(&keep)).unwrap();
    assert!((f - reference.f()).abs() < 1e-5 * reference.f().abs(), "f {f} vs {}", reference.f());
    let j: Vec<f64> = (0..dof)
        .flat_map(|c| (0..pixels).map(move |q| (c, q)))
        .map(|(c, q)| {
            let k = (q / N) * np + q % N;
            planes[c * lane + k] as f64
        })
        .collect();
    for side in [Side::Current, Side::Template] {
        let template = side == Side::Template;
        let mut g = vec![0.0f32; lane];
        s.gradient(side, &mut g);
        let mut rg = vec![0.0; pixels];
        reference.gradient(template, &mut rg);
        let gs = rg.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (k, &gk) in g.iter().enumerate() {
            let want = at(k).map_or(0.0, |q| if keep[q] { rg[q] } else { 0.0 });
            assert!((gk as f64 - want).abs() < 1e-4 * gs, "{side:?} {channels} ch value {k}: {gk} vs {want}");
        }
        let (mut h, mut rh) = (vec![0.0; dof * dof], vec![0.0; dof * dof]);
        s.hessian(side, &planes, lane, dof, &mut h);
        // (The reference's Jacobian rows of masked values are zeroed: they are not in any window.)
        let jm: Vec<f64> = j.iter().enumerate().map(|(x, v)| if keep[x % pixels] { *v } else { 0.0 }).collect();
        reference.hessian(template, &jm, dof, &mut rh);
        let hs = rh.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for x in 0..dof * dof {
            assert!((h[x] - rh[x]).abs() < 1e-4 * hs, "{side:?} {channels} ch H[{x}]: {} vs {}", h[x], rh[x]);
        }
    }
}

#[test]
fn the_lane_kernel_matches_the_reference() {
    let mut rng = seeded(63);
    for (regions, bins, seed) in [
        (Regions { ku: 3, kv: 3, spacing: 10 }, 8, 10.0),
        (Regions { ku: 2, kv: 4, spacing: 7 }, 16, 1.0),
        (Regions { ku: 1, kv: 1, spacing: 5 }, 12, 0.5),
    ] {
        for channels in [1, 3] {
            kernel_matches(&lkld(regions, bins, seed), channels, &mut rng);
        }
    }
}
