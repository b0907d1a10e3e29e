//! ICLK with every differentiable appearance model tracks synthetic homography sequences
//! (σ ≤ 4 px) of real images: E_AL < 0.5 px in at least 90 % of frames, on at least 5 of the 7
//! fixture images (the project's bar for synthetic convergence, as for the SSMs). Every
//! per-image figure is printed; docs/RESULTS.md records them.
use rayon::prelude::*;
use regtrack::synth::{default_box, generate};
use regtrack::{AmKind, Par, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, frame, reset_error, FIXTURES};

const FRAMES_PER_SIGMA: usize = 15;

#[test]
fn every_differentiable_am_tracks_synthetic_homographies_with_iclk() {
    let ams = [AmKind::Ssd, AmKind::Zncc, AmKind::Ncc, AmKind::Ssim, AmKind::Spss, AmKind::Riu];
    let rows: Vec<(AmKind, &str, f64)> = FIXTURES
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, name)| {
            let src = fixture(name);
            let object = default_box(src.width(), src.height());
            let f0 = frame(&src);
            let seqs: Vec<_> = (1..=4u64)
                .map(|sigma| {
                    generate(&src, &object, sigma as f64, FRAMES_PER_SIGMA + 1, 9000 + 10 * i as u64 + sigma).unwrap()
                })
                .collect();
            let frames: Vec<Vec<_>> = seqs.iter().map(|s| s.frames.iter().map(frame).collect()).collect();
            ams.iter()
                .map(|&am| {
                    let mut t = Tracker::new(TrackerConfig { am, par: Par::Seq, ..Default::default() }).unwrap();
                    t.initialize(&f0, &object).unwrap();
                    let (mut ok, mut total) = (0, 0);
                    for (seq, fr) in seqs.iter().zip(&frames) {
                        for (f, gt) in fr.iter().zip(&seq.ground_truth).skip(1) {
                            ok += usize::from(reset_error(&mut t, f, gt) < 0.5);
                            total += 1;
                        }
                    }
                    (am, *name, ok as f64 / total as f64)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut failures = Vec::new();
    for (am, name, frac) in &rows {
        println!("{am:5} {name:18} {:5.1}% of frames within 0.5 px (sigma 1-4)", 100.0 * frac);
    }
    for am in ams {
        let passed = rows.iter().filter(|r| r.0 == am && r.2 >= 0.9).count();
        if passed < 5 {
            failures.push(format!("{am}: {passed} of {} images reach 90%", FIXTURES.len()));
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}
