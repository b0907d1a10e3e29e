//! ICLK + SSD recovers each SSM's own kind of synthetic motion on real images (thesis §8.1.1
//! low-DOF sets; SL3 and CBH track homography motion). Every frame starts from the initial box.
use rayon::prelude::*;
use regtrack::synth::{default_box, generate_motion};
use regtrack::{SsmKind, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, frame, reset_error, FIXTURES};

const FRAMES_PER_SIGMA: usize = 20;

#[test]
fn iclk_ssd_recovers_each_ssms_own_motion() {
    let kinds = [
        SsmKind::Translation,
        SsmKind::Isometry,
        SsmKind::Similitude,
        SsmKind::Affine,
        SsmKind::Sl3,
        SsmKind::Cbh,
        SsmKind::Ist,
        SsmKind::Ast,
    ];
    // (kind, image) -> worst fraction over sigma, and the worst error seen.
    let results: Vec<(SsmKind, &str, f64, f64)> = FIXTURES
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, name)| {
            let src = fixture(name);
            let object = default_box(src.width(), src.height());
            let f0 = frame(&src);
            kinds
                .iter()
                .map(move |&kind| {
                    let mut t =
                        Tracker::new(TrackerConfig { ssm: kind, par: regtrack::Par::Seq, ..Default::default() })
                            .unwrap();
                    t.initialize(&f0, &object).unwrap();
                    let (mut min_frac, mut worst) = (1.0f64, 0.0f64);
                    for sigma in 1..=4u64 {
                        let seed = 7000 + 100 * i as u64 + 10 * sigma + kind.dof() as u64;
                        let seq =
                            generate_motion(&src, &object, kind, sigma as f64, FRAMES_PER_SIGMA + 1, seed).unwrap();
                        let mut ok = 0;
                        for (f, gt) in seq.frames.iter().zip(&seq.ground_truth).skip(1) {
                            let e = reset_error(&mut t, &frame(f), gt);
                            worst = worst.max(e);
                            ok += usize::from(e < 0.1);
                        }
                        min_frac = min_frac.min(ok as f64 / FRAMES_PER_SIGMA as f64);
                    }
                    (kind, *name, min_frac, worst)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut failures = Vec::new();
    for kind in kinds {
        let rows: Vec<_> = results.iter().filter(|r| r.0 == kind).collect();
        for r in &rows {
            println!(
                "{kind:12} {:18} min over sigma 1-4: {:5.1}% within 0.1 px (worst {:.3} px)",
                r.1,
                100.0 * r.2,
                r.3
            );
        }
        // Measured (docs/RESULTS.md): every SSM on all 7 images.
        let passed = rows.iter().filter(|r| r.2 >= 0.95).count();
        if passed < FIXTURES.len() {
            failures.push(format!("{kind}: only {passed} images reach 95%"));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
