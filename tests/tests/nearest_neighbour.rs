//! The nearest-neighbour search method (thesis §4.2.1.1) on real images: the approximate
//! indexes against the exact scan on real template features, continuous tracking of a random
//! walk with every AM, reproducibility, and bad configurations.
use regtrack::stochastic::{NearestNeighbour, NnConfig, NnIndex, StateSampler};
use regtrack::synth::SyntheticFrame;
use regtrack::{AmKind, Frame, Par, Plane, Quad, SsmKind, TrackStatus};
use regtrack_e2e::{composite_success_rate, frame, random_walk};

fn tracker(cfg: NnConfig, first: &SyntheticFrame, object: &Quad) -> NearestNeighbour {
    let mut t = NearestNeighbour::new(cfg).unwrap();
    t.initialize(&frame(&first.frame), object).unwrap();
    t
}

/// The fraction of queries where `index` finds a sample as near as the exact scan's. The
/// queries are the tracking queries of a random walk (2 px a step): each frame's patch at the
/// previous frame's true corners. GNN walks from its own previous answer.
fn recall(am: AmKind, name: &str, index: NnIndex) -> f64 {
    let (frames, object) = random_walk(name, 2.0, 81, 17);
    let cfg = |index| NnConfig { index, ..NnConfig::new(am, SsmKind::Homography) };
    let mut exact = tracker(cfg(NnIndex::Exact), &frames[0], &object);
    let mut approx = tracker(cfg(index), &frames[0], &object);
    let mut agree = 0;
    for w in frames.windows(2) {
        let f = frame(&w[1].frame);
        exact.set_corners(&w[0].ground_truth).unwrap();
        approx.set_corners(&w[0].ground_truth).unwrap();
        let want = exact.nearest(&f).unwrap().expect("inside");
        let got = approx.nearest(&f).unwrap().expect("inside");
        assert!(got.distance >= want.distance, "{am} {name} {index}: nearer than the exact scan");
        agree += usize::from(got.distance == want.distance);
    }
    agree as f64 / (frames.len() - 1) as f64
}

/// The kd-tree and the k-means tree at their default checks return the exact nearest
/// neighbour in at least 95 % of queries on real template features (2,000 samples of
/// `N_hom(4)`, 50×50), for the L2 models on three images.
#[test]
fn approximate_indexes_find_the_exact_neighbour() {
    let mut low = Vec::new();
    for name in ["camera.png", "gravel.png", "chelsea.png"] {
        for am in [AmKind::Ssd, AmKind::Zncc] {
            for index in [NnIndex::KD_TREE, NnIndex::K_MEANS] {
                let r = recall(am, name, index);
                eprintln!("{am} {name} {index}: recall {r:.3}");
                if r < 0.95 {
                    low.push(format!("{am} {name} {index}: {r:.3}"));
                }
            }
        }
    }
    assert!(low.is_empty(), "recall below 0.95: {low:?}");
}

/// Continuous tracking of a random walk (3 px a step, 40 frames): with each AM (and a sum), NN follows the
/// object, over the last 20 frames much closer than the box it started from. NN alone is
/// coarse (its samples move a corner by several px on this box: docs/RESULTS.md); NN + ICLK
/// is what it is for. KLD runs but is not asked to follow: it compares the patches' intensity
/// histograms only, which every warp that keeps the histogram matches (`am::kld`), so a global
/// search cannot place the patch (measured: lost after 9 frames).
#[test]
fn nn_follows_a_random_walk_with_every_model() {
    let (frames, object) = random_walk("camera.png", 3.0, 41, 5);
    let late = &frames[21..];
    let still = late.iter().map(|f| object.alignment_error(&f.ground_truth)).sum::<f64>() / late.len() as f64;
    let mut bad = Vec::new();
    let mut cfgs: Vec<NnConfig> = AmKind::ALL.iter().map(|&am| NnConfig::new(am, SsmKind::Homography)).collect();
    let (ssd, ncc) = (NnConfig::new(AmKind::Ssd, SsmKind::Homography), NnConfig::new(AmKind::Ncc, SsmKind::Homography));
    cfgs.push(NnConfig { am: regtrack::config::Am::sum(ssd.am, ncc.am).unwrap(), ..ssd });
    for cfg in cfgs {
        let am = cfg.am.kind;
        let name = cfg.am.name();
        let mut t = tracker(cfg, &frames[0], &object);
        let (mut error, mut lost) = (0.0, 0);
        for (k, f) in frames[1..].iter().enumerate() {
            let r = t.update(&frame(&f.frame)).unwrap();
            lost += usize::from(!r.status.is_ok());
            if k >= 20 {
                error += r.corners.alignment_error(&f.ground_truth) / late.len() as f64;
            }
        }
        eprintln!("{name}: mean error {error:.2} px, standing still {still:.2} px, {lost} frames lost");
        if am != AmKind::Kld && (error >= 0.5 * still || lost > 0) {
            bad.push(format!("{name}: {error:.2} px, {lost} lost"));
        }
    }
    assert!(bad.is_empty(), "mean error over half the standing-still {still:.2} px: {bad:?}");
}

/// The same seed gives the same samples, index and corners, whatever the threads building the
/// kNN graph; another seed, other samples.
#[test]
fn the_same_seed_gives_the_same_corners() {
    let (frames, object) = random_walk("gravel.png", 2.0, 8, 3);
    let run = |seed, par, index| {
        let cfg = NnConfig { seed, par, index, samples: 400, ..NnConfig::new(AmKind::Ssd, SsmKind::Homography) };
        let mut t = tracker(cfg, &frames[0], &object);
        frames[1..].iter().map(|f| t.update(&frame(&f.frame)).unwrap().corners).collect::<Vec<_>>()
    };
    for index in [NnIndex::KD_TREE, NnIndex::K_MEANS, NnIndex::GNN] {
        let seq = run(1, Par::Seq, index);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        assert_eq!(pool.install(|| run(1, Par::Rayon, index)), seq, "{index}: two threads");
        assert_eq!(run(1, Par::Seq, index), seq, "{index}: a second run");
        assert_ne!(run(2, Par::Seq, index), seq, "{index}: another seed");
    }
}

#[test]
fn bad_configurations_and_inputs_are_errors() {
    let hom = NnConfig { samples: 50, ..NnConfig::new(AmKind::Ssd, SsmKind::Homography) };
    for (cfg, needle) in [
        (NnConfig { samples: 0, ..hom.clone() }, "at least 1 sample"),
        (NnConfig { sampler: StateSampler::Nsl3(1), ..hom.clone() }, "not for NN"),
        (NnConfig { ssm: SsmKind::Affine, ..hom.clone() }, "8-DOF"),
        (NnConfig { index: NnIndex::KdTree { checks: 0 }, ..hom.clone() }, "checks"),
        (NnConfig { res_x: 0, ..hom.clone() }, "sampling resolution"),
    ] {
        let e = NearestNeighbour::new(cfg).expect_err("refused").to_string();
        assert!(e.contains(needle), "{needle}: {e}");
    }
    let (frames, object) = random_walk("camera.png", 2.0, 2, 1);
    let f = frame(&frames[0].frame);
    let mut t = NearestNeighbour::new(hom.clone()).unwrap();
    assert!(t.update(&f).unwrap_err().to_string().contains("not been initialised"));
    assert!(t.initialize(&f, &Quad::from_rect(-10.0, 5.0, 50.0, 50.0)).is_err(), "outside");
    let (w, h) = (f.image().width() as f64, f.image().height() as f64);
    // The whole image: nearly every draw moves a corner out of it.
    let e = t.initialize(&f, &Quad::from_rect(0.0, 0.0, w - 1.0, h - 1.0)).unwrap_err().to_string();
    assert!(e.contains("too close to its border"), "{e}");
    let flat = Frame::new(&Plane::from_fn(200, 200, |_, _| 9.0), None);
    let mut n =
        NearestNeighbour::new(NnConfig { samples: 20, ..NnConfig::new(AmKind::Ncc, SsmKind::Homography) }).unwrap();
    assert!(n.initialize(&flat, &Quad::from_rect(50.0, 50.0, 80.0, 80.0)).is_err(), "a flat NCC template");
    t.initialize(&f, &object).unwrap();
    // The object pushed out of the image: the frame fails, the estimate stays.
    let out = Quad::from_rect(-30.0, 10.0, 60.0, 60.0);
    t.set_corners(&out).unwrap();
    let r = t.update(&f).unwrap();
    assert_eq!(r.status, TrackStatus::Failed(regtrack::Failure::LeftImage));
    assert_eq!(r.corners, out);
}

/// NN + ICLK against ICLK alone on the synthetic set at σ = 8, 9 and 10 px (7 images, 15
/// frames each, reset-to-init, SSD; the NN index built once per image, reset in place). With
/// the sampler matched to this set's motion, `N_hom(2)` (a corner moved by σ ≈ 9 px on these
/// 256-pixel boxes, about the motion's 8-10 px), NNIC beats ICLK at every σ and passes 0.95 at
/// σ = 10. The thesis's `N_hom(4)` (the `nnic` preset, σ ≈ 18 px) spreads its samples about
/// twice as wide as the motion and does not beat ICLK at σ = 9 and 10 on this set; its figures
/// are reported in docs/RESULTS.md. Measured: ICLK (with LM, as in NNIC) 88.6 / 94.3 / 88.6 %, NNIC with
/// `N_hom(2)` 98.1 / 97.1 / 98.1 %.
#[test]
fn nnic_beats_iclk_on_large_motion() {
    for sigma in [8.0, 9.0, 10.0] {
        let iclk = composite_success_rate("iclk/ssd,lm", sigma);
        let nnic = composite_success_rate("nn/ssd,sampler=nhom2 + iclk/ssd,lm", sigma);
        println!("sigma {sigma}: ICLK {:5.1} %, NNIC (N_hom(2)) {:5.1} %", 100.0 * iclk, 100.0 * nnic);
        assert!(nnic > iclk, "sigma {sigma}: NNIC {nnic:.3} against ICLK {iclk:.3}");
        if sigma == 10.0 {
            assert!(nnic >= 0.95, "NNIC at sigma 10: {nnic:.3}");
        }
    }
}

/// Measurement (ignored: `-- --ignored --nocapture`): the thesis's NN cascades, `nnic` and
/// `nn3ic` (`N_hom(4)` → …), on the same set, for docs/RESULTS.md.
#[test]
#[ignore]
fn thesis_nn_cascades_on_large_motion() {
    for sigma in [8.0, 9.0, 10.0] {
        for spec in ["iclk/ssd", "iclk/ssd,lm", "nnic", "nn3ic", "nn/ssd,sampler=nhom-mix + iclk/ssd,lm"] {
            println!("sigma {sigma}: {spec}: {:5.1} %", 100.0 * composite_success_rate(spec, sigma));
        }
    }
}
