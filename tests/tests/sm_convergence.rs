//! Every gradient-descent search method (FALK, IALK, FCLK, ICLK, ESM), with Gauss-Newton and
//! with Levenberg-Marquardt steps, recovers synthetic warps of real images (σ = 1-4 px, each
//! SSM's own kind of motion, every frame starting from the initial box): E_AL < 0.1 px in at
//! least 95 % of the frames of every σ, on as many of the 7 fixture images as docs/RESULTS.md
//! reports per row (7 with translation and affine; 5 or 6 with homographies, where rocket.jpg
//! and clock_motion.png have 91.7 % at some σ). SSD with translation, affine and homography;
//! NCC with FCLK, ICLK and ESM on homographies (issue 5). Every figure is printed.
use rayon::prelude::*;
use regtrack::synth::{default_box, generate_motion};
use regtrack::{AmKind, HessianKind, Par, SmKind, SsmKind, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, frame, reset_error, FIXTURES};

const FRAMES_PER_SIGMA: usize = 12;

fn label(c: &TrackerConfig) -> String {
    format!("{}{} {} {}", c.sm, if c.lm { "+lm" } else { "" }, c.am, c.ssm)
}

#[test]
fn every_search_method_converges_on_synthetic_warps() {
    let mut configs = Vec::new();
    for sm in SmKind::ALL {
        for lm in [false, true] {
            for ssm in [SsmKind::Translation, SsmKind::Affine, SsmKind::Homography] {
                configs.push(TrackerConfig { sm, lm, ssm, par: Par::Seq, ..Default::default() });
            }
            if matches!(sm, SmKind::Fclk | SmKind::Iclk | SmKind::Esm) {
                configs.push(TrackerConfig { sm, lm, am: AmKind::Ncc, par: Par::Seq, ..Default::default() });
            }
        }
    }
    // (config, image) -> the smallest share of frames within 0.1 px over σ = 1-4.
    let rows: Vec<(String, &str, f64)> = FIXTURES
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, name)| {
            let src = fixture(name);
            let object = default_box(src.width(), src.height());
            let f0 = frame(&src);
            // One set of sequences per motion kind, shared by the search methods.
            let seqs: Vec<(SsmKind, Vec<_>, Vec<_>)> = [SsmKind::Translation, SsmKind::Affine, SsmKind::Homography]
                .into_iter()
                .flat_map(|kind| {
                    let src = &src;
                    let object = &object;
                    (1..=4u64).map(move |sigma| {
                        let seed = 5000 + 100 * i as u64 + 10 * sigma + kind.dof() as u64;
                        let s = generate_motion(src, object, kind, sigma as f64, FRAMES_PER_SIGMA + 1, seed).unwrap();
                        (kind, s.frames.iter().skip(1).map(frame).collect(), s.ground_truth[1..].to_vec())
                    })
                })
                .collect();
            configs
                .iter()
                .map(|cfg| {
                    let mut t = Tracker::new(cfg.clone()).unwrap();
                    t.initialize(&f0, &object).unwrap();
                    let mut min_frac = 1.0f64;
                    for (_, frames, gt) in seqs.iter().filter(|s| s.0 == cfg.ssm) {
                        let ok = frames.iter().zip(gt).filter(|(f, g)| reset_error(&mut t, f, g) < 0.1).count();
                        min_frac = min_frac.min(ok as f64 / frames.len() as f64);
                    }
                    (label(cfg), *name, min_frac)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut failures = Vec::new();
    for cfg in &configs {
        let l = label(cfg);
        let mine: Vec<_> = rows.iter().filter(|r| r.0 == l).collect();
        let line: Vec<String> = mine.iter().map(|r| format!("{:5.1}", 100.0 * r.2)).collect();
        println!("{l:32} {}", line.join(" "));
        let passed = mine.iter().filter(|r| r.2 >= 0.95).count();
        let want = match l.as_str() {
            "falk+lm ssd homography" | "fclk ncc homography" | "fclk+lm ssd homography" | "fclk+lm ncc homography" => 6,
            l if l.ends_with("homography") => 5,
            _ => FIXTURES.len(),
        };
        if passed < want {
            failures.push(format!("{l}: {passed} of {} images reach 95% (measured {want})", FIXTURES.len()));
        }
    }
    println!("(columns: {})", FIXTURES.join(", "));
    assert!(failures.is_empty(), "{failures:?}");
}

/// Every search method with every Hessian (initial, current and sum of the self Hessians, ESM's
/// mean of Jacobians, and the std Hessian at the actual pair), SSD and NCC on homographies: printed for
/// docs/RESULTS.md; the test asserts that each converges (E_AL < 0.5 px in at least 90 % of
/// frames) on the images measured: all 7, but 6 for IALK's std Hessian with NCC (brick.png,
/// 60 %). The std Hessian with the second-order term (true Newton, SSD) reaches it on none
/// (asserted) but with IALK (all 7): far from the optimum its Hessian is indefinite and the
/// tracker reports `Singular` (spec §3.4: Baker-Matthews and the thesis found it worse).
#[test]
fn every_hessian_variant_converges() {
    let mut configs = Vec::new();
    let variants = [HessianKind::InitialSelf, HessianKind::CurrentSelf, HessianKind::SumOfSelf, HessianKind::Std];
    for sm in SmKind::ALL {
        let esm_mean = (sm == SmKind::Esm).then_some(HessianKind::MeanOfJacobians);
        for hessian in variants.into_iter().chain(esm_mean) {
            for am in [AmKind::Ssd, AmKind::Ncc] {
                configs.push(TrackerConfig { sm, am, hessian: Some(hessian), par: Par::Seq, ..Default::default() });
            }
        }
        let (hessian, second_order) = (Some(HessianKind::Std), true);
        configs.push(TrackerConfig { sm, hessian, second_order, par: Par::Seq, ..Default::default() });
    }
    let rows: Vec<(String, &str, f64, f64)> = FIXTURES
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, name)| {
            let src = fixture(name);
            let object = default_box(src.width(), src.height());
            let f0 = frame(&src);
            let seqs: Vec<(Vec<_>, Vec<_>)> = (1..=4u64)
                .map(|sigma| {
                    let s = generate_motion(
                        &src,
                        &object,
                        SsmKind::Homography,
                        sigma as f64,
                        11,
                        6000 + 10 * i as u64 + sigma,
                    )
                    .unwrap();
                    (s.frames.iter().skip(1).map(frame).collect(), s.ground_truth[1..].to_vec())
                })
                .collect();
            configs
                .iter()
                .map(|cfg| {
                    let mut t = Tracker::new(cfg.clone()).unwrap();
                    t.initialize(&f0, &object).unwrap();
                    let (mut fine, mut ok, mut total) = (0, 0, 0);
                    for (frames, gt) in &seqs {
                        for (f, g) in frames.iter().zip(gt) {
                            let e = reset_error(&mut t, f, g);
                            fine += usize::from(e < 0.1);
                            ok += usize::from(e < 0.5);
                            total += 1;
                        }
                    }
                    let l = hessian_label(cfg);
                    (l, *name, fine as f64 / total as f64, ok as f64 / total as f64)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut failures = Vec::new();
    for cfg in &configs {
        let l = hessian_label(cfg);
        let mine: Vec<_> = rows.iter().filter(|r| r.0 == l).collect();
        let line: Vec<String> = mine.iter().map(|r| format!("{:5.1}/{:5.1}", 100.0 * r.2, 100.0 * r.3)).collect();
        println!("{l:28} {}", line.join(" "));
        let passed = mine.iter().filter(|r| r.3 >= 0.9).count();
        let ok = match (cfg.second_order, l.as_str()) {
            (true, "ialk std+2nd ssd") => passed == FIXTURES.len(),
            (true, _) => passed == 0,
            (false, "ialk std ncc") => passed >= 6,
            (false, _) => passed == FIXTURES.len(),
        };
        if !ok {
            failures.push(format!("{l}: {passed} images"));
        }
    }
    println!("(cells: % within 0.1 px / % within 0.5 px; columns: {})", FIXTURES.join(", "));
    assert!(failures.is_empty(), "{failures:?}");
}

fn hessian_label(cfg: &TrackerConfig) -> String {
    let second = if cfg.second_order { "+2nd" } else { "" };
    format!("{} {}{second} {}", cfg.sm, cfg.hessian_kind(), cfg.am)
}
