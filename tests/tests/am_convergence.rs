//! Every gradient-descent search method with every differentiable appearance model tracks synthetic homography sequences
//! (σ ≤ 4 px) of real images: E_AL < 0.5 px in at least 90 % of frames, with Gauss-Newton and
//! with Levenberg-Marquardt steps. Each configuration must reach that on as many of the 7
//! fixture images as docs/RESULTS.md reports for its row (most 7 of 7), so losing one image
//! fails. Every per-image figure is printed.
//!
//! IALK + NGF is printed but not asserted: the thesis reports that IALK does not work with NGF
//! (§9.2), and it stays below the bar here too.
//!
//! NGF runs with LM only (undamped steps diverge on every image, thesis App. A.1.1) and with the
//! engine's default η, the template's mean grid-gradient norm (`NgfEta::DEFAULT`), instead of the
//! thesis's η = 100: with η = 100 the grid gradients of 8-bit images (tens of units) are small
//! against η, `f` is then close to an unnormalised gradient correlation, and its maximum sits
//! off the true warp (measured: 0.57 px mean error at σ = 1 on camera.png, unchanged from 30 to
//! 300 iterations). `ngf_thesis_eta_tracks_worse` measures η = 100 against the default.
use rayon::prelude::*;
use regtrack::config::{AmParams, NgfEta};
use regtrack::synth::{default_box, generate, SyntheticSequence};
use regtrack::{AmKind, HessianKind, Par, Plane, Quad, SmKind, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, frame, reset_error, FIXTURES};

const FRAMES_PER_SIGMA: usize = 15;

/// η of the NGF runs that are asserted: the engine's default.
const NGF_ETA: NgfEta = NgfEta::DEFAULT;

/// One configuration under test and its label (`eta` is NGF's; the other models ignore it).
fn config(sm: SmKind, am: AmKind, lm: bool, eta: NgfEta) -> (String, TrackerConfig) {
    let am_params = (am == AmKind::Ngf && eta != NgfEta::DEFAULT)
        .then(|| AmParams { ngf_eta: eta, ..TrackerConfig { sm, am, ..Default::default() }.appearance_model().params });
    let label = match (am == AmKind::Ngf, lm) {
        (true, _) => format!("{sm} {am}+lm (eta {eta})"),
        (false, true) => format!("{sm} {am}+lm"),
        (false, false) => format!("{sm} {am}"),
    };
    (label, TrackerConfig { sm, am, lm, am_params, par: Par::Seq, ..Default::default() })
}

/// The synthetic homography sequences of fixture `i` at σ = 1 ..= `max_sigma` px, seeded as every
/// test here seeds them (`FRAMES_PER_SIGMA` frames after the first each).
fn sequences(i: usize, src: &Plane, object: &Quad, max_sigma: u64) -> Vec<SyntheticSequence> {
    (1..=max_sigma)
        .map(|sigma| generate(src, object, sigma as f64, FRAMES_PER_SIGMA + 1, 9000 + 10 * i as u64 + sigma).unwrap())
        .collect()
}

/// Fraction of frames within 0.5 px for every configuration and fixture image.
fn fractions(configs: &[(String, TrackerConfig)]) -> Vec<(String, &'static str, f64)> {
    FIXTURES
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, name)| {
            let src = fixture(name);
            let object = default_box(src.width(), src.height());
            let f0 = frame(&src);
            let seqs = sequences(i, &src, &object, 4);
            let frames: Vec<Vec<_>> = seqs.iter().map(|s| s.frames.iter().map(frame).collect()).collect();
            configs
                .iter()
                .map(|(label, cfg)| {
                    let mut t = Tracker::new(cfg.clone()).unwrap();
                    t.initialize(&f0, &object).unwrap();
                    let (mut ok, mut total) = (0, 0);
                    for (seq, fr) in seqs.iter().zip(&frames) {
                        for (f, gt) in fr.iter().zip(&seq.ground_truth).skip(1) {
                            ok += usize::from(reset_error(&mut t, f, gt) < 0.5);
                            total += 1;
                        }
                    }
                    (label.clone(), *name, ok as f64 / total as f64)
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

fn print(rows: &[(String, &str, f64)]) {
    for (label, name, frac) in rows {
        println!("{label:26} {name:18} {:5.1}% of frames within 0.5 px (sigma 1-4)", 100.0 * frac);
    }
}

/// How many of the images a configuration must reach the bar on.
#[derive(Clone, Copy, Debug)]
enum Want {
    AtLeast(usize),
    AtMost(usize),
}

/// Asserts, for every `(label, want)`, the number of images on which the configuration `label`
/// reaches `bar` (a share of frames within 0.5 px), listing every miss.
fn assert_image_counts<'a>(rows: &[(String, &str, f64)], bar: f64, wants: impl IntoIterator<Item = (&'a str, Want)>) {
    let failures: Vec<String> = wants
        .into_iter()
        .filter_map(|(label, want)| {
            let passed = rows.iter().filter(|r| r.0 == label && r.2 >= bar).count();
            let ok = match want {
                Want::AtLeast(n) => passed >= n,
                Want::AtMost(n) => passed <= n,
            };
            (!ok)
                .then(|| format!("{label}: {passed} of {} images reach {:.0}% ({want:?})", FIXTURES.len(), 100.0 * bar))
        })
        .collect();
    assert!(failures.is_empty(), "{failures:?}");
}

#[test]
fn every_differentiable_am_tracks_synthetic_homographies() {
    let pixelwise = [AmKind::Ssd, AmKind::Zncc, AmKind::Ncc, AmKind::Ssim, AmKind::Spss, AmKind::Riu];
    let mut configs = Vec::new();
    for sm in SmKind::ALL {
        for lm in [false, true] {
            configs.extend(pixelwise.iter().map(|&am| config(sm, am, lm, NGF_ETA)));
        }
    }
    configs.extend(SmKind::ALL.iter().map(|&sm| config(sm, AmKind::Ngf, true, NGF_ETA)));
    // ICLK + NGF with the current and the summed self Hessians too.
    for hessian in [HessianKind::CurrentSelf, HessianKind::SumOfSelf] {
        let (label, cfg) = config(SmKind::Iclk, AmKind::Ngf, true, NGF_ETA);
        configs.push((format!("{label} {hessian}"), TrackerConfig { hessian: Some(hessian), ..cfg }));
    }
    // IALK + NGF does not reach the bar (55-75 % on the textured images), as the thesis found:
    // "IALK ... does not work at all with this AM" (§9.2). IALK's approximate pixel Jacobian is
    // 20 % off NGF's even 0.16 px from alignment (measured in `sm::forward::tests`). Asserted
    // as measured: on no image.
    let open_item = config(SmKind::Ialk, AmKind::Ngf, true, NGF_ETA).0;
    let rows = fractions(&configs);
    print(&rows);
    // The image counts measured (docs/RESULTS.md, "Convergence: the image counts asserted"):
    // RIU misses camera.png with ICLK and ESM; NGF misses clock_motion.png's plain background
    // and, with some methods, rocket.jpg's sky.
    let measured = |label: &str| match label {
        "iclk riu" | "iclk riu+lm" | "esm riu" => 6,
        "iclk ngf+lm (eta 1x)" | "esm ngf+lm (eta 1x)" => 6,
        "falk ngf+lm (eta 1x)" | "fclk ngf+lm (eta 1x)" | "iclk ngf+lm (eta 1x) current" => 5,
        "iclk ngf+lm (eta 1x) sum" => 4,
        _ => FIXTURES.len(),
    };
    let wants = configs.iter().map(|(label, _)| {
        (label.as_str(), if *label == open_item { Want::AtMost(0) } else { Want::AtLeast(measured(label)) })
    });
    assert_image_counts(&rows, 0.9, wants);
}

/// NGF's default η (the template's mean grid-gradient norm) with ICLK, FCLK and ESM (LM), at the
/// issue's bar of 95 % of frames within 0.5 px: the image counts measured are asserted
/// (docs/RESULTS.md; clock_motion.png, a motion-blurred image, fails with every η tried), and
/// the thesis's η = 100 (ICLK) tracks no image better than the default and five worse.
#[test]
fn ngf_default_eta_tracks_and_the_thesis_eta_tracks_worse() {
    let expected = [(SmKind::Iclk, 5), (SmKind::Fclk, 5), (SmKind::Esm, 5)];
    let mut configs: Vec<_> = expected.iter().map(|&(sm, _)| config(sm, AmKind::Ngf, true, NGF_ETA)).collect();
    configs.push(config(SmKind::Iclk, AmKind::Ngf, true, AmParams::thesis(AmKind::Ngf).ngf_eta));
    let rows = fractions(&configs);
    print(&rows);
    assert_image_counts(
        &rows,
        0.95,
        configs.iter().zip(&expected).map(|((l, _), (_, n))| (l.as_str(), Want::AtLeast(*n))),
    );
    let (default, thesis) = (&configs[0].0, &configs[3].0);
    let share = |label: &String, name: &str| rows.iter().find(|r| &r.0 == label && r.1 == name).unwrap().2;
    let better = FIXTURES.iter().filter(|n| share(thesis, n) > share(default, n)).count();
    let worse = FIXTURES.iter().filter(|n| share(thesis, n) < share(default, n)).count();
    assert!(
        better == 0 && worse >= 5,
        "the thesis's η is better on {better} images and worse on {worse} (measured 0 and 5)"
    );
}

/// The conditional-variance family (SCV, RSCV, LSCV; 64 bins) with every search method, with
/// Gauss-Newton and Levenberg-Marquardt steps: every configuration on all 7 images (what
/// docs/RESULTS.md reports; issue 15 asks it of ICLK, FCLK and ESM). LSCV with MTF's
/// once-per-frame maps reaches 5 of 7 images (asserted).
#[test]
fn the_conditional_variance_family_tracks_synthetic_homographies() {
    let family = [AmKind::Scv, AmKind::Rscv, AmKind::Lscv];
    let mut configs = Vec::new();
    for sm in SmKind::ALL {
        for lm in [false, true] {
            configs.extend(family.iter().map(|&am| config(sm, am, lm, NGF_ETA)));
        }
    }
    // MTF's schedule for LSCV, its maps fitted on a frame's first iteration only.
    for sm in [SmKind::Iclk, SmKind::Fclk, SmKind::Esm] {
        let (label, mut cfg) = config(sm, AmKind::Lscv, true, NGF_ETA);
        cfg.am_params = Some(AmParams { lscv_once_per_frame: true, ..AmParams::thesis(AmKind::Lscv) });
        configs.push((format!("{label} once/frame"), cfg));
    }
    let rows = fractions(&configs);
    print(&rows);
    // (MTF's schedule: 5 of 7, rocket.jpg and clock_motion.png at 80-83 % and 73 %.)
    let wants = configs.iter().map(|(label, cfg)| {
        let once = cfg.am_params.is_some_and(|p| p.lscv_once_per_frame);
        (label.as_str(), Want::AtLeast(if once { 5 } else { FIXTURES.len() }))
    });
    assert_image_counts(&rows, 0.9, wants);
}

/// MI (10 bins, pre-seed 10: Table 8.5 and §8.3) with every search method, GN and LM, asserting
/// the image counts measured (5 of 7; ESM 7, with LM 6). With 10 bins the B-spline window is a tenth of
/// the intensity range, and on the low-contrast rocket.jpg and clock_motion.png the optimum of
/// ICLK, FCLK, FALK and IALK (which differentiate one patch only, and with it its own smoothed
/// entropy) sits 0.5-1 px off the true warp; ESM's difference of Jacobians cancels most of it.
/// With 24 bins (ICLK, FCLK and ESM) the window is narrower and the bias smaller: 7 of 7
/// (docs/RESULTS.md).
#[test]
fn mi_tracks_synthetic_homographies() {
    let mut configs = Vec::new();
    for sm in SmKind::ALL {
        for lm in [false, true] {
            configs.push(config(sm, AmKind::Mi, lm, NGF_ETA));
        }
    }
    let fine = AmParams { bins: 24, ..AmParams::thesis(AmKind::Mi) };
    for sm in [SmKind::Iclk, SmKind::Fclk, SmKind::Esm] {
        let (label, cfg) = config(sm, AmKind::Mi, true, NGF_ETA);
        configs.push((format!("{label} 24 bins"), TrackerConfig { am_params: Some(fine), ..cfg }));
    }
    let rows = fractions(&configs);
    print(&rows);
    let measured = |label: &str| match label {
        "esm mi" => 7,
        "esm mi+lm" => 6,
        l if l.ends_with("24 bins") => 7,
        _ => 5,
    };
    assert_image_counts(&rows, 0.9, configs.iter().map(|(label, _)| (label.as_str(), Want::AtLeast(measured(label)))));
}

/// CCRE (Table 8.5's bins: 12 for ICLK, 16 for the others; pre-seed 10) with every search
/// method, GN and LM, asserting the image counts measured (docs/RESULTS.md). On rocket.jpg the
/// model's maximum is not at the true warp (f grows as the patch moves down onto more varied
/// content: f ≤ the current patch's own cumulative residual entropy), on clock_motion.png it
/// sits at a 1-2 % smaller scale, and on brick.png the pre-seed biases ICLK by 0.55 px and IALK
/// by 0.5 px (with a pre-seed of 1: 0.1 px, but the undamped forward methods then diverge
/// there); every other image reaches 90 % with every method but IALK on chelsea.png.
#[test]
fn ccre_tracks_synthetic_homographies() {
    // (method, LM, images at >= 90 %)
    let expected = [
        (SmKind::Falk, false, 5),
        (SmKind::Falk, true, 5),
        (SmKind::Ialk, false, 3),
        (SmKind::Ialk, true, 3),
        (SmKind::Fclk, false, 5),
        (SmKind::Fclk, true, 5),
        (SmKind::Iclk, false, 4),
        (SmKind::Iclk, true, 4),
        (SmKind::Esm, false, 5),
        (SmKind::Esm, true, 4),
    ];
    let configs: Vec<_> = expected.iter().map(|&(sm, lm, _)| config(sm, AmKind::Ccre, lm, NGF_ETA)).collect();
    let rows = fractions(&configs);
    print(&rows);
    let wants = configs.iter().zip(&expected).map(|((label, _), (_, _, n))| (label.as_str(), Want::AtLeast(*n)));
    assert_image_counts(&rows, 0.9, wants);
}

/// KLD (16 bins, pre-seed 10), which the thesis excluded as weak with high-DOF SSMs: with the
/// homography its fractions are printed (docs/RESULTS.md: 0 % on every image); with the
/// translation SSM, which the sequences' homographies exceed, its mean error is asserted to be
/// within 1.5× (+ 0.1 px) of SSD's on all 7 images (measured: 0.98-1.50×, gravel.png the
/// highest).
#[test]
fn kld_follows_translations_but_not_homographies() {
    let configs: Vec<_> =
        [SmKind::Iclk, SmKind::Fclk, SmKind::Esm].iter().map(|&sm| config(sm, AmKind::Kld, true, NGF_ETA)).collect();
    print(&fractions(&configs));
    let errors: Vec<(f64, f64)> = FIXTURES
        .par_iter()
        .enumerate()
        .map(|(i, name)| {
            let src = fixture(name);
            let object = default_box(src.width(), src.height());
            let f0 = frame(&src);
            let seqs = sequences(i, &src, &object, 2);
            let mean = |am: AmKind| {
                let cfg = TrackerConfig {
                    am,
                    lm: true,
                    ssm: regtrack::SsmKind::Translation,
                    par: Par::Seq,
                    ..Default::default()
                };
                let mut t = Tracker::new(cfg).unwrap();
                t.initialize(&f0, &object).unwrap();
                let (mut sum, mut count) = (0.0, 0);
                for seq in &seqs {
                    for (f, gt) in seq.frames.iter().zip(&seq.ground_truth).skip(1) {
                        sum += reset_error(&mut t, &frame(f), gt).min(100.0);
                        count += 1;
                    }
                }
                sum / count as f64
            };
            (mean(AmKind::Kld), mean(AmKind::Ssd))
        })
        .collect();
    for (name, (kld, ssd)) in FIXTURES.iter().zip(&errors) {
        println!("translation SSM, sigma 1-2: {name:18} kld {kld:.3} px, ssd {ssd:.3} px");
    }
    let close = errors.iter().filter(|(k, s)| *k <= 1.5 * s + 0.1).count();
    assert!(close == FIXTURES.len(), "KLD is within 1.5x of SSD on {close} of {} images", FIXTURES.len());
}

/// LKLD (KLD over windows of the grid; not in the thesis) with ICLK, FCLK and ESM (GN): with the
/// engine's windows (8 × 8 windows of 8 × 8 points, 6 apart; 6 bins, pre-seed 3) every image
/// reaches 90 % with each method (measured: 98.6-99.3 % on average; with other sequence seeds
/// ICLK misses rocket.jpg, docs/RESULTS.md); with MTF's (3 × 3 windows of 30 × 30 points,
/// 8 bins, its pre-seed), whose windows are large enough to keep KLD's blindness to warps that
/// keep their histograms, at most one image with any of them (measured: none, 22-28 % on
/// average, clock_motion.png the highest at 87-88 %).
#[test]
fn lkld_tracks_synthetic_homographies_with_small_windows() {
    let methods = [SmKind::Iclk, SmKind::Fclk, SmKind::Esm];
    let mut configs: Vec<_> = methods.iter().map(|&sm| config(sm, AmKind::Lkld, false, NGF_ETA)).collect();
    for &sm in &methods {
        let (label, cfg) = config(sm, AmKind::Lkld, false, NGF_ETA);
        let mtf = TrackerConfig { am_params: Some(AmParams::thesis(AmKind::Lkld)), ..cfg };
        configs.push((format!("{label} MTF's windows"), mtf));
    }
    let rows = fractions(&configs);
    print(&rows);
    let wants = configs.iter().enumerate().map(|(x, (label, _))| {
        (label.as_str(), if x < methods.len() { Want::AtLeast(FIXTURES.len()) } else { Want::AtMost(1) })
    });
    assert_image_counts(&rows, 0.9, wants);
}

/// Sums of models (SumOfAMs, `f = f_1 + f_2`) with ICLK, FCLK and ESM: SSD + NCC (a sum in
/// which SSD's scale dominates), NCC + MI and ZNCC + SSIM (terms of alike weight), at the
/// project's bar: the image counts docs/RESULTS.md reports, all 7 but for NCC + MI with ICLK
/// and FCLK, which inherit MI's biased optimum on the blurred clock_motion.png (0 % of its
/// frames within 0.5 px; `mi_tracks_synthetic_homographies`); ESM's difference of Jacobians
/// cancels it.
#[test]
fn sums_of_models_track_synthetic_homographies() {
    let sums = [(AmKind::Ssd, AmKind::Ncc), (AmKind::Ncc, AmKind::Mi), (AmKind::Zncc, AmKind::Ssim)];
    let mut configs = Vec::new();
    for sm in [SmKind::Iclk, SmKind::Fclk, SmKind::Esm] {
        for (a, b) in sums {
            let cfg = TrackerConfig { sm, par: Par::Seq, ..Default::default() }.with_sum(a, b);
            configs.push((format!("{sm} {}", cfg.am_name()), cfg));
        }
    }
    let rows = fractions(&configs);
    print(&rows);
    let biased = |cfg: &TrackerConfig| cfg.sm != SmKind::Esm && cfg.has_am(|k| k == AmKind::Mi);
    let wants = configs.iter().map(|(label, cfg)| {
        (label.as_str(), Want::AtLeast(if biased(cfg) { FIXTURES.len() - 1 } else { FIXTURES.len() }))
    });
    assert_image_counts(&rows, 0.9, wants);
}
