//! Tests of the SCV family (`am::scv`): the exact side's derivatives against central
//! differences, the Gauss-Newton Hessians where they are exact, the adaptation to intensity
//! maps that SSD cannot follow, and the likelihood and distance.
use super::tests::{model, near, patch, P};
use super::*;
use crate::rng::{gaussian, seeded, uniform};

const FAMILY: [AmKind; 3] = [AmKind::Scv, AmKind::Rscv, AmKind::Lscv];

/// Central difference of `f` along pixel `k` of `x`.
fn fd(f: impl Fn(&[f64]) -> f64, x: &[f64], k: usize, h: f64) -> f64 {
    let (mut a, mut b) = (x.to_vec(), x.to_vec());
    a[k] += h;
    b[k] -= h;
    (f(&a) - f(&b)) / (2.0 * h)
}

/// The cosine of two vectors.
fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
    dot(a, b) / (dot(a, a) * dot(b, b)).sqrt()
}

/// SCV's `∂f/∂I_t = m (Î_0 − v_t)` is exact: `h(j)` is the mean of `v_t` over template bin
/// `j`, so the map's own derivative sums to zero within each bin; and `f` is a step function of
/// `I_0`. The other gradients are the thesis's approximation (Eq. 5.2-5.3, the map's Jacobian
/// taken as the identity): each side is minus the other, and on 30 × 30 patches (whose 64 bins
/// hold several pixels each, as the thesis's 50 × 50 ones do) the side each model's methods
/// lean on points where central differences of the true `f` point.
#[test]
fn scv_current_gradient_is_exact_and_the_others_point_the_right_way() {
    let mut rng = seeded(21);
    for kind in FAMILY {
        let (am, p) = if kind == AmKind::Scv {
            (model(kind), P)
        } else {
            let mut am = Am::with_grid(kind, 30, 30);
            am.params.regions = regtrack_kernels::histogram::Regions { ku: 2, kv: 2, spacing: 10 };
            (am, 900)
        };
        let mut worst: f64 = 1.0;
        for _ in 0..5 {
            let i0: Vec<f64> = (0..p).map(|_| 40.0 + 170.0 * uniform(&mut rng)).collect();
            let it = near(&i0, &mut rng, 20.0);
            let (mut gt, mut g0) = (vec![0.0; p], vec![0.0; p]);
            am.df_dit(&i0, &it, &mut gt).unwrap();
            am.df_di0(&i0, &it, &mut g0).unwrap();
            let scale = gt.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(scale > 1e-3, "{kind}: a zero gradient proves nothing");
            assert!((0..p).all(|k| (g0[k] + gt[k]).abs() <= 1e-12 * scale), "{kind}: the two sides are opposite");
            let fd_t: Vec<f64> = (0..p).map(|k| fd(|x| am.similarity(&i0, x).unwrap(), &it, k, 1e-5)).collect();
            let fd_0: Vec<f64> = (0..p).map(|k| fd(|x| am.similarity(x, &it).unwrap(), &i0, k, 1e-5)).collect();
            match kind {
                AmKind::Scv => {
                    for k in 0..P {
                        assert!(
                            (gt[k] - fd_t[k]).abs() <= 1e-4 * scale,
                            "scv pixel {k}: {} against fd {}",
                            gt[k],
                            fd_t[k]
                        );
                        assert!(fd_0[k].abs() <= 1e-9, "scv pixel {k}: f is not a step function of I_0");
                    }
                }
                // RSCV's methods lean on I_0's side (its map of I_t is nearly flat), LSCV's on
                // I_t's.
                AmKind::Rscv => worst = worst.min(cosine(&g0, &fd_0)),
                _ => worst = worst.min(cosine(&gt, &fd_t)),
            }
        }
        println!("{kind}: worst cosine of the gradient with central differences {worst:.4}");
        assert!(worst > 0.95, "{kind}: the approximate gradient points off ({worst})");
    }
}

/// SCV's exact p-space Hessian along `I_t(p) = I_t + J p` is `−m² Jᵀ (I − Π) J`, `Π` the mean
/// over each template bin (the map follows `I_t`); the Gauss-Newton one the search methods take,
/// `−m² JᵀJ` (the map held fixed), is that minus `m² JᵀΠJ`: more negative, a damped step.
/// Every model's Gauss-Newton Hessian is negative semidefinite and the same for either side.
#[test]
fn gauss_newton_hessians_bound_the_exact_one() {
    let mut rng = seeded(22);
    let dof = 3;
    for kind in FAMILY {
        let am = model(kind);
        let i0 = patch(&mut rng);
        let it = near(&i0, &mut rng, 15.0);
        let j: Vec<f64> = (0..dof * P).map(|_| 3.0 * gaussian(&mut rng)).collect();
        let mut h = vec![0.0; dof * dof];
        am.curr_hessian(&i0, &it, &j, dof, &mut h).unwrap();
        let mut h0 = vec![0.0; dof * dof];
        am.init_hessian(&i0, &it, &j, dof, &mut h0).unwrap();
        assert_eq!(h, h0, "{kind}: one Gauss-Newton Hessian for either side");
        let quad = |h: &[f64], v: &[f64]| (0..dof * dof).map(|x| v[x / dof] * h[x] * v[x % dof]).sum::<f64>();
        for _ in 0..100 {
            let v: Vec<f64> = (0..dof).map(|_| gaussian(&mut rng)).collect();
            assert!(quad(&h, &v) <= 1e-9, "{kind}: vᵀHv = {}", quad(&h, &v));
        }
        if kind != AmKind::Scv {
            continue;
        }
        let m = (am.params.bins - 1) as f64 / 255.0;
        let bins: Vec<usize> = i0.iter().map(|v| ((m * v + 0.5).floor() as usize).min(am.params.bins - 1)).collect();
        // (I − Π) J, column by column.
        let centred: Vec<f64> = (0..dof * P)
            .map(|x| {
                let (s, k) = (x / P, x % P);
                let same: Vec<usize> = (0..P).filter(|&l| bins[l] == bins[k]).collect();
                j[s * P + k] - same.iter().map(|&l| j[s * P + l]).sum::<f64>() / same.len() as f64
            })
            .collect();
        let exact = |a: usize, b: usize| -m * m * (0..P).map(|k| centred[a * P + k] * centred[b * P + k]).sum::<f64>();
        let along = |p: &[f64]| -> Vec<f64> {
            (0..P).map(|k| it[k] + (0..dof).map(|s| j[s * P + k] * p[s]).sum::<f64>()).collect()
        };
        let e = 1e-4;
        let scale = h.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        let mut diff = vec![0.0; dof * dof];
        for a in 0..dof {
            for b in 0..dof {
                let at = |da: f64, db: f64| {
                    let mut p = vec![0.0; dof];
                    p[a] += da;
                    p[b] += db;
                    am.similarity(&i0, &along(&p)).unwrap()
                };
                let fd = (at(e, e) - at(e, -e) - at(-e, e) + at(-e, -e)) / (4.0 * e * e);
                assert!((exact(a, b) - fd).abs() <= 1e-4 * scale, "scv H[{a}{b}]: {} against fd {fd}", exact(a, b));
                diff[a * dof + b] = h[a * dof + b] - exact(a, b);
            }
        }
        // GN − exact = −m² JᵀΠJ ≤ 0, and not zero (the test can tell them apart).
        assert!(diff.iter().any(|v| v.abs() > 1e-3 * scale), "scv: Π J vanishes on this patch");
        for _ in 0..100 {
            let v: Vec<f64> = (0..dof).map(|_| gaussian(&mut rng)).collect();
            assert!(quad(&diff, &v) <= 1e-9, "scv: the Gauss-Newton Hessian is not the more negative");
        }
    }
}

/// An intensity map SSD cannot follow: `I_t = φ(I_0)` costs SCV (any map of bins), RSCV (an
/// invertible one) and LSCV (an affine one) no more than the quantisation floor (±½ bin per
/// pixel), while SSD pays the whole difference; and another patch scores far lower. (LSCV fits
/// its maps over all bins, the empty ones as themselves, so it gets a 30 × 30 patch whose
/// windows fill their bins.)
#[test]
fn the_family_follows_intensity_maps_that_ssd_cannot() {
    let mut rng = seeded(23);
    type Map = fn(f64) -> f64;
    let maps: [(AmKind, Map); 4] = [
        (AmKind::Scv, |v| (2.0 * v - 255.0).abs()),
        (AmKind::Scv, |v| 255.0 * (v / 255.0).powi(3)),
        (AmKind::Rscv, |v| 255.0 * (v / 255.0).powf(0.4)),
        (AmKind::Lscv, |v| 0.5 * v + 90.0),
    ];
    for (kind, phi) in maps {
        let (am, p) = if kind == AmKind::Lscv {
            let mut am = Am::with_grid(kind, 30, 30);
            am.params.regions = regtrack_kernels::histogram::Regions { ku: 2, kv: 2, spacing: 10 };
            (am, 900)
        } else {
            (model(kind), P)
        };
        let i0: Vec<f64> = (0..p).map(|_| 255.0 * uniform(&mut rng)).collect();
        let other: Vec<f64> = (0..p).map(|_| 255.0 * uniform(&mut rng)).collect();
        let it: Vec<f64> = i0.iter().map(|v| phi(*v)).collect();
        let f = am.similarity(&i0, &it).unwrap();
        let floor = -0.5 * 0.25 * p as f64;
        assert!(f >= floor, "{kind}: f = {f} under the floor {floor}");
        let m = (am.params.bins - 1) as f64 / 255.0;
        let ssd = Am::new(AmKind::Ssd).similarity(&i0, &it).unwrap() * m * m;
        assert!(ssd < 20.0 * floor, "{kind}: SSD {ssd} follows the map too");
        let moved: Vec<f64> = other.iter().map(|v| phi(*v)).collect();
        assert!(am.similarity(&i0, &moved).unwrap() < 4.0 * floor, "{kind}: another patch scores as well");
    }
}

#[test]
fn likelihood_distance_and_bins() {
    let mut rng = seeded(24);
    for kind in FAMILY {
        let am = model(kind);
        assert!(!am.is_symmetric() && am.is_differentiable() && am.f_star(P).is_nan());
        assert_eq!(am.likelihood(0.0, P), 1.0);
        assert!(am.likelihood(-10.0, P) < am.likelihood(-1.0, P));
        let (a, b) = (patch(&mut rng), near(&patch(&mut rng), &mut rng, 5.0));
        let (mut fa, mut fb) = (vec![0.0; P], vec![0.0; P]);
        am.dist_feature(&a, &mut fa).unwrap();
        am.dist_feature(&b, &mut fb).unwrap();
        assert_eq!(am.distance(&fa, &fb), -am.similarity(&a, &b).unwrap(), "{kind}");
        let mut bad = am;
        bad.params.bins = 1;
        assert!(bad.similarity(&a, &b).is_err(), "{kind}: one bin");
    }
    // LSCV needs the grid and windows that fit it.
    assert!(Am::new(AmKind::Lscv).similarity(&patch(&mut rng), &patch(&mut rng)).is_err());
    assert!(Am::with_grid(AmKind::Lscv, 5, 5).similarity(&patch(&mut rng), &patch(&mut rng)).is_err());
}
