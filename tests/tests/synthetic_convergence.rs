//! ICLK + SSD recovers known synthetic warps of real images (thesis §8.1.1 protocol: every
//! frame is an independent perturbation of the original box and the tracker starts each frame
//! from that box).
use glam::DVec2;
use regtrack::geometry::mat3_from_rows;
use regtrack::synth::{default_box, generate, warp_image};
use regtrack::{Quad, SsmKind, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, frame, reset_error, FIXTURES};

const FRAMES_PER_SIGMA: usize = 40;

/// Fraction of frames with E_AL < 0.1 px, tracking `frames[1..]` from `frames[0]`.
fn fraction_within(cfg: &TrackerConfig, frames: &[regtrack::Plane], gt: &[Quad], tol: f64) -> (f64, f64) {
    let mut t = Tracker::new(cfg.clone()).unwrap();
    t.initialize(&frame(&frames[0]), &gt[0]).unwrap();
    let mut ok = 0;
    let mut worst = 0.0f64;
    for (f, g) in frames.iter().zip(gt).skip(1) {
        let e = reset_error(&mut t, &frame(f), g);
        worst = worst.max(e);
        ok += usize::from(e < tol);
    }
    (ok as f64 / (frames.len() - 1) as f64, worst)
}

#[test]
fn iclk_ssd_homography_recovers_synthetic_homographies_on_real_images() {
    let cfg = TrackerConfig::default();
    let mut passed = Vec::new();
    let mut report = Vec::new();
    for (i, name) in FIXTURES.iter().enumerate() {
        let src = fixture(name);
        let object = default_box(src.width(), src.height());
        let mut all_ok = true;
        for sigma in 1..=4 {
            let seq = generate(&src, &object, sigma as f64, FRAMES_PER_SIGMA + 1, 1000 * i as u64 + sigma).unwrap();
            let (frac, worst) = fraction_within(&cfg, &seq.frames, &seq.ground_truth, 0.1);
            report.push(format!(
                "{name} sigma={sigma}: {:.1}% of frames within 0.1 px (worst {worst:.3} px)",
                100.0 * frac
            ));
            all_ok &= frac >= 0.95;
        }
        if all_ok {
            passed.push(*name);
        }
    }
    println!("{}", report.join("\n"));
    // Measured (docs/RESULTS.md): every image but rocket.jpg, whose σ = 4 sequence has 87.5 %.
    assert!(passed.len() >= 6, "only {passed:?} reach E_AL < 0.1 px in >= 95% of frames:\n{}", report.join("\n"));
}

#[test]
fn iclk_ssd_translation_recovers_synthetic_shifts() {
    let cfg = TrackerConfig { ssm: SsmKind::Translation, ..Default::default() };
    for name in ["camera.png", "gravel.png", "chelsea.png"] {
        let src = fixture(name);
        let object = default_box(src.width(), src.height());
        // Shifts up to 4 px in each direction, fractional.
        let shifts = [(0.0, 0.0), (2.3, -1.7), (-3.6, 0.4), (1.1, 3.9), (-0.6, -2.8), (3.2, 3.3)];
        let mut frames = vec![src.clone()];
        let mut gt = vec![object];
        for &(dx, dy) in &shifts[1..] {
            frames.push(warp_image(&src, &mat3_from_rows([1.0, 0.0, dx, 0.0, 1.0, dy, 0.0, 0.0, 1.0])));
            gt.push(Quad(object.0.map(|c| c + DVec2::new(dx, dy))));
        }
        let (frac, worst) = fraction_within(&cfg, &frames, &gt, 0.1);
        assert_eq!(frac, 1.0, "{name}: worst error {worst} px");
    }
}
