//! AM tests on random patches (spec §17 test plan): derivatives against central differences,
//! maxima, invariances, negative semidefinite self Hessians, likelihoods and features.
use super::*;
use crate::rng::{gaussian, seeded, uniform, Rng};

pub(super) const P: usize = 25;

pub(super) fn patch(rng: &mut Rng) -> Vec<f64> {
    (0..P).map(|_| 40.0 + 170.0 * uniform(rng)).collect()
}

pub(super) fn near(base: &[f64], rng: &mut Rng, s: f64) -> Vec<f64> {
    base.iter().map(|v| v + s * gaussian(rng)).collect()
}

/// Every model on a 5×5 patch grid (NGF differentiates along it; LSCV's windows, 2 × 2 of
/// 3 × 3 here, lie on it).
pub(super) fn model(kind: AmKind) -> Am {
    let mut am = Am::with_grid(kind, 5, 5);
    am.params.regions = regtrack_kernels::histogram::Regions { ku: 2, kv: 2, spacing: 2 };
    if kind == AmKind::Kld {
        // KLD's 8 marginal bins pre-seeded with 80 counts each swamp 25 pixels, and its
        // curvature (1e-7) is then at the central differences' noise; a pre-seed of 0.5 lets
        // the pixels count.
        am.params.preseed = 0.5;
    }
    if kind == AmKind::Lkld {
        // (LKLD's 2 × 2 windows hold 9 pixels each: 0.2 for the same reason.)
        am.params.preseed = 0.2;
    }
    am
}

/// The models whose derivatives are exact (the SCV family's are exact for one argument only,
/// and have tests of their own: `am::tests_scv`).
fn differentiable() -> Vec<Am> {
    let singles = AmKind::ALL.into_iter().filter(|k| !k.is_conditional()).map(model).filter(|a| a.is_differentiable());
    singles.chain(sums()).collect()
}

/// Sums of models (`am::sum`), of terms whose derivatives weigh alike on these patches, so
/// that an error in either shows (the reference takes any two models).
pub(super) fn sums() -> Vec<Am> {
    use AmKind::*;
    [(Ncc, Mi), (Ssim, Ccre), (Zncc, Kld), (Ngf, Riu), (Spss, Lkld), (Ssd, Zncc)]
        .map(|(a, b)| Am::sum(model(a), model(b)).unwrap())
        .to_vec()
}

fn close(a: f64, b: f64, scale: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * scale.max(1e-12)
}

#[test]
fn pixel_gradients_match_central_differences() {
    let mut rng = seeded(1);
    for am in differentiable() {
        for _ in 0..5 {
            let i0 = patch(&mut rng);
            let it = near(&i0, &mut rng, 20.0);
            let (mut gt, mut g0) = (vec![0.0; P], vec![0.0; P]);
            am.df_dit(&i0, &it, &mut gt).unwrap();
            am.df_di0(&i0, &it, &mut g0).unwrap();
            let scale = gt.iter().chain(&g0).fold(0.0f64, |m, v| m.max(v.abs()));
            let h = 1e-4;
            for k in 0..P {
                let (mut a, mut b) = (it.clone(), it.clone());
                a[k] += h;
                b[k] -= h;
                let fd = (am.similarity(&i0, &a).unwrap() - am.similarity(&i0, &b).unwrap()) / (2.0 * h);
                assert!(close(gt[k], fd, scale, 1e-4), "{} df/dIt[{k}]: {} vs fd {fd}", am.name(), gt[k]);
                let (mut a, mut b) = (i0.clone(), i0.clone());
                a[k] += h;
                b[k] -= h;
                let fd = (am.similarity(&a, &it).unwrap() - am.similarity(&b, &it).unwrap()) / (2.0 * h);
                assert!(close(g0[k], fd, scale, 1e-4), "{} df/dI0[{k}]: {} vs fd {fd}", am.name(), g0[k]);
            }
        }
    }
}

/// f along `I(p) = I + J p + ½ pᵀ K p` (per pixel).
fn along(i: &[f64], j: &[f64], k2: Option<&[f64]>, dof: usize, p: &[f64]) -> Vec<f64> {
    (0..P)
        .map(|k| {
            let lin: f64 = (0..dof).map(|s| j[s * P + k] * p[s]).sum();
            let quad: f64 = k2.map_or(0.0, |q| {
                (0..dof)
                    .flat_map(|a| (0..dof).map(move |b| (a, b)))
                    .map(|(a, b)| 0.5 * q[(a * dof + b) * P + k] * p[a] * p[b])
                    .sum()
            });
            i[k] + lin + quad
        })
        .collect()
}

fn fd_hessian(f: &dyn Fn(&[f64]) -> f64, dof: usize, h: f64) -> Vec<f64> {
    let mut out = vec![0.0; dof * dof];
    for a in 0..dof {
        for b in 0..dof {
            let e = |sa: f64, sb: f64| {
                let mut p = vec![0.0; dof];
                p[a] += sa * h;
                p[b] += sb * h;
                f(&p)
            };
            out[a * dof + b] = (e(1.0, 1.0) - e(1.0, -1.0) - e(-1.0, 1.0) + e(-1.0, -1.0)) / (4.0 * h * h);
        }
    }
    out
}

#[test]
fn p_space_hessians_match_central_differences() {
    let mut rng = seeded(2);
    let dof = 4;
    for am in differentiable() {
        for second_order in [false, true] {
            let i0 = patch(&mut rng);
            let it = near(&i0, &mut rng, 15.0);
            let j: Vec<f64> = (0..dof * P).map(|_| 3.0 * gaussian(&mut rng)).collect();
            let k2: Vec<f64> = (0..dof * dof * P).map(|_| gaussian(&mut rng)).collect();
            // Symmetrise the pixel Hessians.
            let k2: Vec<f64> = (0..dof * dof * P)
                .map(|idx| {
                    let (ab, k) = (idx / P, idx % P);
                    let (a, b) = (ab / dof, ab % dof);
                    0.5 * (k2[idx] + k2[(b * dof + a) * P + k])
                })
                .collect();
            let k2o = second_order.then_some(&k2[..]);
            // Current: I_t(p).
            let mut h = vec![0.0; dof * dof];
            am.curr_hessian(&i0, &it, &j, dof, &mut h).unwrap();
            if second_order {
                let mut g = vec![0.0; P];
                am.df_dit(&i0, &it, &mut g).unwrap();
                am.add_second_order(&g, &k2, dof, &mut h);
            }
            let fd = fd_hessian(&|p| am.similarity(&i0, &along(&it, &j, k2o, dof, p)).unwrap(), dof, 1e-3);
            let scale = fd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for x in 0..dof * dof {
                assert!(
                    close(h[x], fd[x], scale, 1e-4),
                    "{} curr H[{x}] (2nd order {second_order}): {} vs fd {}",
                    am.name(),
                    h[x],
                    fd[x]
                );
            }
            // Initial: I_0(p).
            am.init_hessian(&i0, &it, &j, dof, &mut h).unwrap();
            if second_order {
                let mut g = vec![0.0; P];
                am.df_di0(&i0, &it, &mut g).unwrap();
                am.add_second_order(&g, &k2, dof, &mut h);
            }
            let fd = fd_hessian(&|p| am.similarity(&along(&i0, &j, k2o, dof, p), &it).unwrap(), dof, 1e-3);
            let scale = fd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for x in 0..dof * dof {
                assert!(close(h[x], fd[x], scale, 1e-4), "{} init H[{x}]: {} vs fd {}", am.name(), h[x], fd[x]);
            }
            // Self: both at I_0.
            am.self_hessian(&i0, &j, dof, &mut h).unwrap();
            let fd = fd_hessian(&|p| am.similarity(&i0, &along(&i0, &j, None, dof, p)).unwrap(), dof, 1e-3);
            let scale = fd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for x in 0..dof * dof {
                assert!(close(h[x], fd[x], scale, 1e-4), "{} self H[{x}]: {} vs fd {}", am.name(), h[x], fd[x]);
            }
        }
    }
}

#[test]
fn esm_jacobian_matches_central_differences() {
    let mut rng = seeded(3);
    let dof = 3;
    for am in differentiable() {
        let i0 = patch(&mut rng);
        let it = near(&i0, &mut rng, 10.0);
        let j0: Vec<f64> = (0..dof * P).map(|_| gaussian(&mut rng)).collect();
        let jt: Vec<f64> = (0..dof * P).map(|_| gaussian(&mut rng)).collect();
        let mut d = vec![0.0; dof];
        am.difference_of_jacobians(&i0, &it, &j0, &jt, dof, &mut d).unwrap();
        for s in 0..dof {
            let f = |h: f64| {
                let mut p = vec![0.0; dof];
                p[s] = h;
                let a = along(&i0, &j0, None, dof, &p.iter().map(|v| -v).collect::<Vec<_>>());
                am.similarity(&a, &along(&it, &jt, None, dof, &p)).unwrap()
            };
            let fd = (f(1e-4) - f(-1e-4)) / 2e-4;
            assert!(close(d[s], fd, d[s].abs().max(1.0), 1e-4), "{} ESM J[{s}]: {} vs {fd}", am.name(), d[s]);
        }
        let mut h = vec![0.0; dof * dof];
        am.sum_of_self_hessians(&i0, &it, &j0, &jt, dof, &mut h).unwrap();
        let (mut a, mut b) = (vec![0.0; dof * dof], vec![0.0; dof * dof]);
        am.self_hessian(&i0, &j0, dof, &mut a).unwrap();
        am.self_hessian(&it, &jt, dof, &mut b).unwrap();
        assert!((0..dof * dof).all(|x| (h[x] - a[x] - b[x]).abs() < 1e-9));
    }
}

#[test]
fn the_maximum_is_at_alignment_and_self_hessians_are_negative_semidefinite() {
    let mut rng = seeded(4);
    let dof = 5;
    for kind in AmKind::ALL {
        // NGF is not maximised at I_t = I_0 in intensity space (more contrast raises f), so
        // neither property holds for it (module doc of am/ngf.rs); its gradient is checked above.
        // The SCV family's f(I, I) is a quantisation floor that depends on I (`am::scv`).
        // MI's maximum is not at f(I, I) exactly either (Parzen smoothing and the pre-seed), and
        // on 25 pixels against its 1,000 pre-seeded counts it is tiny: `am::tests_mi`; the
        // same holds for CCRE (`am::tests_ccre`).
        // (KLD's f(I, I) = 0 is its maximum, and LKLD's, and they pass.)
        if kind == AmKind::Ngf || kind.is_conditional() || matches!(kind, AmKind::Mi | AmKind::Ccre) {
            continue;
        }
        let am = model(kind);
        let i = patch(&mut rng);
        let f0 = am.similarity(&i, &i).unwrap();
        assert!((f0 - am.f_star(P)).abs() < 1e-9, "{kind}: f(I, I) = {f0}");
        for _ in 0..20 {
            let other = near(&i, &mut rng, 5.0);
            assert!(am.similarity(&i, &other).unwrap() < f0, "{kind}: not a maximum");
        }
        assert!((am.likelihood(f0, P) - 1.0).abs() < 1e-12, "{kind}: likelihood at f*");
        let fw = am.similarity(&i, &near(&i, &mut rng, 30.0)).unwrap();
        let l = am.likelihood(fw, P);
        assert!((0.0..1.0).contains(&l), "{kind}: likelihood {l}");
        if !am.is_differentiable() {
            assert!(am.df_dit(&i, &i, &mut [0.0; P]).is_err());
            continue;
        }
        let mut g = vec![1.0; P];
        am.df_dit(&i, &i, &mut g).unwrap();
        assert!(g.iter().all(|v| v.abs() < 1e-9), "{kind}: df/dI at alignment {g:?}");
        let j: Vec<f64> = (0..dof * P).map(|_| gaussian(&mut rng)).collect();
        let mut h = vec![0.0; dof * dof];
        am.self_hessian(&i, &j, dof, &mut h).unwrap();
        // −H is positive semidefinite: every vᵀ(−H)v >= 0.
        for _ in 0..200 {
            let v: Vec<f64> = (0..dof).map(|_| gaussian(&mut rng)).collect();
            let q: f64 =
                (0..dof).flat_map(|a| (0..dof).map(move |b| (a, b))).map(|(a, b)| v[a] * h[a * dof + b] * v[b]).sum();
            assert!(q <= 1e-9, "{kind}: vᵀHv = {q}");
        }
    }
}

#[test]
fn correlation_models_are_invariant_to_affine_intensity_change() {
    let mut rng = seeded(5);
    for kind in [AmKind::Ncc, AmKind::Zncc] {
        let am = Am::new(kind);
        let i0 = patch(&mut rng);
        let it = near(&i0, &mut rng, 20.0);
        let f = am.similarity(&i0, &it).unwrap();
        for (a, b) in [(0.5, 30.0), (2.0, -100.0), (1.3, 0.0)] {
            let changed: Vec<f64> = it.iter().map(|v| a * v + b).collect();
            assert!((am.similarity(&i0, &changed).unwrap() - f).abs() < 1e-9 * f.abs().max(1.0), "{kind} ({a}, {b})");
        }
        // SSD is not invariant (the test can tell).
        let ssd = Am::new(AmKind::Ssd);
        let changed: Vec<f64> = it.iter().map(|v| 2.0 * v).collect();
        assert!((ssd.similarity(&i0, &changed).unwrap() - ssd.similarity(&i0, &it).unwrap()).abs() > 1.0);
    }
}

#[test]
fn distance_features_match_the_similarity() {
    let mut rng = seeded(6);
    for kind in AmKind::ALL {
        let am = model(kind);
        let (a, b) = (patch(&mut rng), patch(&mut rng));
        let (mut fa, mut fb) = (vec![0.0; P], vec![0.0; P]);
        am.dist_feature(&a, &mut fa).unwrap();
        am.dist_feature(&b, &mut fb).unwrap();
        let d = am.distance(&fa, &fb);
        let f = am.similarity(&a, &b).unwrap();
        let expect = match kind {
            AmKind::Ssd | AmKind::Zncc => -2.0 * f,
            AmKind::Sad
            | AmKind::Ncc
            | AmKind::Ssim
            | AmKind::Spss
            | AmKind::Riu
            | AmKind::Ngf
            | AmKind::Scv
            | AmKind::Rscv
            | AmKind::Lscv
            | AmKind::Mi
            | AmKind::Ccre
            | AmKind::Kld
            | AmKind::Lkld => -f,
            AmKind::Sum => unreachable!("not in ALL"),
        };
        assert!((d - expect).abs() < 1e-9 * expect.abs().max(1.0), "{kind}: distance {d} vs {expect}");
    }
    let flat = vec![7.0; P];
    assert!(Am::new(AmKind::Ncc).similarity(&flat, &flat).is_err(), "constant patch");
    let mut nan = flat.clone();
    nan[3] = f64::NAN;
    assert!(Am::new(AmKind::Ssd).similarity(&nan, &flat).is_err(), "NaN pixel");
}

#[test]
fn riu_is_gain_invariant_and_asymmetric() {
    let mut rng = seeded(7);
    let am = Am::new(AmKind::Riu);
    assert!(!am.is_symmetric());
    // With C = 0, R is invariant to a common gain of I_t: f(I0, a·It) = f(I0, It).
    let c0 = Am { params: AmParams { riu_c: 0.0, ..AmParams::thesis(AmKind::Riu) }, ..Am::new(AmKind::Riu) };
    let i0 = patch(&mut rng);
    let it = near(&i0, &mut rng, 10.0);
    let gained: Vec<f64> = i0.iter().map(|v| 1.7 * v).collect();
    assert!(c0.similarity(&i0, &gained).unwrap().abs() < 1e-12, "a pure gain keeps R uniform");
    let f = c0.similarity(&i0, &it).unwrap();
    let scaled: Vec<f64> = it.iter().map(|v| 2.5 * v).collect();
    assert!(
        (c0.similarity(&i0, &scaled).unwrap() - 2.5 * f).abs() < 1e-9 * f.abs().max(1.0),
        "f scales with the gain of R's mean"
    );
    assert!((am.similarity(&i0, &it).unwrap() - am.similarity(&it, &i0).unwrap()).abs() > 1e-9);
}

#[test]
fn ngf_is_contrast_invariant_as_eta_vanishes_and_its_likelihood_peaks_at_f_star() {
    let mut rng = seeded(8);
    let mut am = model(AmKind::Ngf);
    am.params.ngf_eta = NgfEta::Fixed(1e-6);
    let i0 = patch(&mut rng);
    let it = near(&i0, &mut rng, 20.0);
    let f = am.similarity(&i0, &it).unwrap();
    let scaled: Vec<f64> = it.iter().map(|v| 3.0 * v + 10.0).collect();
    assert!(
        (am.similarity(&i0, &scaled).unwrap() - f).abs() < 1e-6 * f.abs().max(1.0),
        "gain and bias invariance with η → 0"
    );
    let am = model(AmKind::Ngf);
    let fs = am.similarity(&i0, &i0).unwrap();
    assert!(
        (am.likelihood_at(fs - am.params.likelihood_beta * 0.0, fs, P)
            - (-am.params.likelihood_alpha * (1.0 - fs / (fs + 1.0)).powi(2)).exp())
        .abs()
            < 1e-12
    );
    assert!(am.likelihood_at(0.5 * fs, fs, P) < am.likelihood_at(fs, fs, P));
    // Without the grid shape NGF refuses to run.
    assert!(Am::new(AmKind::Ngf).similarity(&i0, &it).is_err());
}

/// NGF's η: a number is fixed, `Kx` a multiple of the template's mean grid-gradient norm, which
/// `Am::for_template` resolves (and `similarity` resolves from its template argument).
#[test]
fn ngf_eta_forms_parse_print_and_resolve() {
    assert_eq!("100".parse::<NgfEta>().unwrap(), NgfEta::Fixed(100.0));
    assert_eq!("0.5x".parse::<NgfEta>().unwrap(), NgfEta::Template(0.5));
    assert_eq!(NgfEta::DEFAULT.to_string(), "1x");
    assert_eq!(NgfEta::Fixed(10.0).to_string().parse::<NgfEta>().unwrap(), NgfEta::Fixed(10.0));
    for bad in ["", "x", "-1", "0x", "nan", "1y"] {
        assert!(bad.parse::<NgfEta>().is_err(), "{bad}");
    }
    let mut rng = seeded(7);
    let i0 = patch(&mut rng);
    let it = near(&i0, &mut rng, 10.0);
    let mut am = model(AmKind::Ngf);
    am.params.ngf_eta = NgfEta::Template(2.0);
    let fixed = am.for_template(&i0).unwrap();
    let NgfEta::Fixed(eta) = fixed.params.ngf_eta else { panic!("not resolved") };
    // The mean of |∇I_0| over the 5 × 5 grid, by hand.
    let g = |k: usize| {
        let [(a, b), (c, d)] = regtrack_kernels::grid::stencil(k, 5, 5);
        (0.5 * (i0[a] - i0[b])).hypot(0.5 * (i0[c] - i0[d]))
    };
    let mean = (0..P).map(g).sum::<f64>() / P as f64;
    assert!((eta - 2.0 * mean).abs() < 1e-12, "{eta} vs {}", 2.0 * mean);
    assert_eq!(fixed.similarity(&i0, &it).unwrap(), am.similarity(&i0, &it).unwrap());
    // A fixed η is left alone, and the other models are unchanged.
    assert_eq!(fixed.for_template(&it).unwrap().params, fixed.params);
    assert_eq!(model(AmKind::Ssd).for_template(&i0).unwrap().params, model(AmKind::Ssd).params);
}
