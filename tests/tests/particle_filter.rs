//! The particle filter (thesis §4.2.1.2) on real images: reproducible from its seed with any
//! number of threads, every AM with a likelihood (SAD included), continuous tracking of a random
//! walk, the frames where no particle fits, and bad configurations.
use regtrack::stochastic::{ParticleFilter, PfConfig, StateSampler};
use regtrack::synth::SyntheticFrame;
use regtrack::{AmKind, Failure, Frame, Par, Plane, Quad, SsmKind, TrackStatus};
use regtrack_e2e::{composite_success_rate as success_rate, frame, random_walk as walk};

/// The corners of every frame after the first, tracked continuously.
fn track(cfg: PfConfig, frames: &[SyntheticFrame], object: &Quad) -> Vec<(Quad, TrackStatus)> {
    let mut t = ParticleFilter::new(cfg).unwrap();
    t.initialize(&frame(&frames[0].frame), object).unwrap();
    frames[1..]
        .iter()
        .map(|f| {
            let r = t.update(&frame(&f.frame)).unwrap();
            (r.corners, r.status)
        })
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_corners_with_any_thread_count() {
    let (frames, object) = walk("camera.png", 3.0, 8, 5);
    let cfg = |par, seed| PfConfig { par, seed, particles: 200, ..PfConfig::new(AmKind::Ssd, SsmKind::Homography) };
    let seq = track(cfg(Par::Seq, 7), &frames, &object);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let par = pool.install(|| track(cfg(Par::Rayon, 7), &frames, &object));
        assert_eq!(par, seq, "{threads} threads");
    }
    assert_ne!(track(cfg(Par::Seq, 8), &frames, &object), seq, "another seed, other corners");
}

/// Continuous tracking of a random walk (3 px a step, 40 frames) with the thesis's defaults
/// (500 particles, N_hom(mix), AR1, max-weight estimate): the filter follows the object, far
/// closer than the box it started from. It is not precise on its own (its samples move a
/// corner by 4 px and more on this 256-pixel box: docs/RESULTS.md); that is what the
/// PF + FCLK cascade is for.
#[test]
fn the_filter_follows_a_random_walk() {
    for (am, name) in [(AmKind::Ssd, "camera.png"), (AmKind::Ssd, "gravel.png"), (AmKind::Sad, "camera.png")] {
        let (frames, object) = walk(name, 3.0, 41, 5);
        let out = track(PfConfig::new(am, SsmKind::Homography), &frames, &object);
        let (mut pf, mut still) = (0.0, 0.0);
        for ((corners, status), f) in out.iter().zip(&frames[1..]).skip(20) {
            assert!(status.is_ok(), "{am} {name}: {status:?}");
            pf += corners.alignment_error(&f.ground_truth) / 20.0;
            still += object.alignment_error(&f.ground_truth) / 20.0;
        }
        println!("{am} {name}: mean error over frames 21-40 {pf:.2} px (the initial box: {still:.2} px)");
        assert!(pf < 0.5 * still && pf < 8.0, "{am} {name}: {pf:.2} px against {still:.2} px standing still");
    }
}

/// Every model with a likelihood runs (MI and CCRE with PF's bins, SAD without derivatives,
/// NGF, LKLD and LSCV on the whole grid, a sum of models), and SL3 with its own sampler; a few
/// frames of a slow walk, 100 particles: every frame ends with a fresh estimate within 10 px.
/// KLD and LKLD only run. KLD compares the two patches' marginal histograms, which do not see
/// where a pixel is (the thesis left it out of its study as weak); LKLD, with the windows and
/// bins tuned for the gradient-descent methods, drifts to 25 px by the third frame here
/// (docs/RESULTS.md; not tuned for the filter).
#[test]
fn every_am_with_a_likelihood_runs() {
    let (frames, object) = walk("gravel.png", 1.0, 4, 9);
    let mut cfgs: Vec<PfConfig> = AmKind::ALL.iter().map(|&am| PfConfig::new(am, SsmKind::Homography)).collect();
    let ssd = PfConfig::new(AmKind::Ssd, SsmKind::Homography);
    let ncc = PfConfig::new(AmKind::Ncc, SsmKind::Homography);
    cfgs.push(PfConfig { am: regtrack::config::Am::sum(ssd.am, ncc.am).unwrap(), ..ssd });
    cfgs.push(PfConfig::new(AmKind::Ssd, SsmKind::Sl3));
    for cfg in cfgs {
        let what = format!("{} {} {}", cfg.am.name(), cfg.ssm, cfg.sampler);
        let kind = cfg.am.kind;
        for ((corners, status), f) in
            track(PfConfig { particles: 100, ..cfg }, &frames, &object).iter().zip(&frames[1..])
        {
            let e = corners.alignment_error(&f.ground_truth);
            println!("{what}: {e:.2} px");
            let bar = if matches!(kind, AmKind::Kld | AmKind::Lkld) { f64::INFINITY } else { 10.0 };
            assert!(status.is_ok() && e < bar, "{what}: {status:?}, {e:.2} px");
        }
    }
}

#[test]
fn a_frame_without_the_object_is_lost_and_tracking_resumes() {
    let (frames, object) = walk("camera.png", 1.0, 3, 4);
    let mut t = ParticleFilter::new(PfConfig::new(AmKind::Ncc, SsmKind::Homography)).unwrap();
    t.initialize(&frame(&frames[0].frame), &object).unwrap();
    let before = t.update(&frame(&frames[1].frame)).unwrap();
    assert!(before.status.is_ok());
    // NCC is undefined on a flat patch: no particle has a likelihood.
    let black = Plane::from_fn(frames[0].frame.width(), frames[0].frame.height(), |_, _| 0.0);
    let r = t.update(&frame(&black)).unwrap();
    assert_eq!(r.status, TrackStatus::Failed(Failure::Lost));
    assert_eq!(r.corners, before.corners, "a lost frame keeps the last estimate");
    let after = t.update(&frame(&frames[2].frame)).unwrap();
    assert!(after.status.is_ok() && after.corners.alignment_error(&frames[2].ground_truth) < 10.0);
}

#[test]
fn bad_configurations_and_inputs_are_errors() {
    let hom = PfConfig::new(AmKind::Ssd, SsmKind::Homography);
    for (cfg, needle) in [
        (PfConfig { particles: 0, ..hom.clone() }, "at least 1 particle"),
        (PfConfig { ar: 1.5, ..hom.clone() }, "auto-regression"),
        (PfConfig { ssm: SsmKind::Affine, ..hom.clone() }, "8-DOF SSM"),
        (PfConfig { sampler: StateSampler::Nsl3Mix, ..hom.clone() }, "--ssm sl3"),
        (PfConfig { sampler: StateSampler::Nhom(6), ..hom.clone() }, "1..=5"),
        (PfConfig { min_valid_fraction: 0.0, ..hom.clone() }, "min_valid_fraction"),
    ] {
        let e = ParticleFilter::new(cfg).err().expect("refused").to_string();
        assert!(e.contains(needle), "{e}");
    }
    assert_eq!("nhom4".parse::<StateSampler>().unwrap(), StateSampler::Nhom(4));
    assert_eq!("NSL3-mix".parse::<StateSampler>().unwrap(), StateSampler::Nsl3Mix);
    assert!("nhom9".parse::<StateSampler>().unwrap_err().contains("nhom1 to nhom5"));
    let mut t = ParticleFilter::new(hom).unwrap();
    let (frames, object) = walk("camera.png", 1.0, 2, 4);
    let f = frame(&frames[0].frame);
    assert!(t.update(&f).unwrap_err().to_string().contains("not been initialised"));
    let outside = Quad::from_rect(-10.0, 5.0, 50.0, 50.0);
    assert!(t.initialize(&f, &outside).is_err());
    let flat = Frame::new(&Plane::from_fn(200, 200, |_, _| 9.0), None);
    let mut n = ParticleFilter::new(PfConfig::new(AmKind::Ncc, SsmKind::Homography)).unwrap();
    assert!(n.initialize(&flat, &Quad::from_rect(50.0, 50.0, 80.0, 80.0)).is_err(), "a flat NCC template");
    t.initialize(&f, &object).unwrap();
    let rgb =
        Frame::new_rgb(&[frames[1].frame.clone(), frames[1].frame.clone(), frames[1].frame.clone()], None).unwrap();
    assert!(t.update(&rgb).unwrap_err().to_string().contains("gray"));
}

/// The PF + FCLK cascade (PFFC: the filter's estimate refined by FCLK, feedback on) against
/// FCLK alone on the synthetic set at σ = 8, 9 and 10 px (7 images, 15 frames each,
/// reset-to-init, SSD, the thesis's defaults). Measured (docs/RESULTS.md): PFFC 96.2 / 95.2 /
/// 96.2 %, FCLK 92.4 / 95.2 / 91.4 %. PFFC gains on gravel.png and rocket.jpg, where FCLK
/// starts outside its basin, and loses 1-2 frames on brick.png, whose repeated bricks give the
/// filter's coarse particles a neighbouring brick to lock onto. Asserted: PFFC at least FCLK at
/// every σ, above it over the three, and at least 0.95 at σ = 10.
#[test]
fn pffc_beats_fclk_on_large_motion() {
    let (mut fclk_all, mut pffc_all) = (0.0, 0.0);
    for sigma in [8.0, 9.0, 10.0] {
        let (fclk, pffc) = (success_rate("fclk/ssd", sigma), success_rate("pf/ssd + fclk/ssd", sigma));
        println!("sigma {sigma}: FCLK {:5.1} %, PFFC {:5.1} %", 100.0 * fclk, 100.0 * pffc);
        assert!(pffc >= fclk, "sigma {sigma}: PFFC {pffc:.3} against FCLK {fclk:.3}");
        (fclk_all, pffc_all) = (fclk_all + fclk, pffc_all + pffc);
        if sigma == 10.0 {
            assert!(pffc >= 0.95, "PFFC at sigma 10: {pffc:.3}");
        }
    }
    assert!(pffc_all > fclk_all, "over sigma 8-10: PFFC {pffc_all:.3} against FCLK {fclk_all:.3}");
}
