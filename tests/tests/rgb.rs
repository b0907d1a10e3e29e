//! Multi-channel (RGB) tracking: channels are concatenated (thesis §A.3.3). Three identical
//! channels must reproduce the gray result (spec §17 test (g)); real colour images track.
use regtrack::image::{load_rgb, Smoothing};
use regtrack::synth::{default_box, generate, warp_rgb};
use regtrack::{AmKind, Error, Frame, Par, Plane, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, fixture_path, frame, reset_error};

fn rgb_frame(p: &[Plane; 3]) -> Frame {
    Frame::new_rgb(p, Some(&Smoothing::default())).unwrap()
}

#[test]
fn identical_channels_give_the_gray_result() {
    // An image on which every AM converges (RIU does not on all of camera.png, and two
    // non-converged runs may part ways on rounding alone).
    let src = fixture("gravel.png");
    let object = default_box(src.width(), src.height());
    let seq = generate(&src, &object, 3.0, 4, 21).unwrap();
    let singles = [
        AmKind::Ssd,
        AmKind::Zncc,
        AmKind::Ncc,
        AmKind::Ssim,
        AmKind::Spss,
        AmKind::Riu,
        AmKind::Scv,
        AmKind::Rscv,
        AmKind::Lscv,
    ]
    .map(|am| TrackerConfig { am, par: Par::Seq, ..Default::default() });
    // A sum of models whose terms do not grow with the pixel count, so that three identical
    // channels give the same f: SSD's and ZNCC's treble, and MI's pre-seed weighs less against
    // three times the counts; NCC's and SSIM's stay.
    let sums = [(AmKind::Ncc, AmKind::Ssim)]
        .map(|(a, b)| TrackerConfig { par: Par::Seq, ..Default::default() }.with_sum(a, b));
    for cfg in singles.into_iter().chain(sums) {
        let am = cfg.am_name();
        let mut gray = Tracker::new(cfg.clone()).unwrap();
        let mut rgb = Tracker::new(TrackerConfig { rgb: true, ..cfg }).unwrap();
        gray.initialize(&frame(&seq.frames[0]), &object).unwrap();
        let p0 = seq.frames[0].clone();
        rgb.initialize(&rgb_frame(&[p0.clone(), p0.clone(), p0]), &object).unwrap();
        for f in &seq.frames[1..] {
            gray.reset().unwrap();
            rgb.reset().unwrap();
            let a = gray.update(&frame(f)).unwrap();
            let b = rgb.update(&rgb_frame(&[f.clone(), f.clone(), f.clone()])).unwrap();
            assert_eq!(a.status, regtrack::TrackStatus::Converged, "{am} gray ({} iterations)", a.iterations);
            assert_eq!(b.status, regtrack::TrackStatus::Converged, "{am} rgb");
            let e = a.corners.alignment_error(&b.corners);
            assert!(e < 1e-3, "{am}: gray and 3 identical channels differ by {e} px");
        }
    }
}

#[test]
fn colour_images_track_synthetic_homographies() {
    for name in ["chelsea.png", "coffee.png", "rocket.jpg"] {
        let rgb_src = load_rgb(fixture_path(name)).unwrap();
        let gray = fixture(name);
        let object = default_box(gray.width(), gray.height());
        let singles =
            [AmKind::Ssd, AmKind::Ncc, AmKind::Ssim, AmKind::Scv, AmKind::Rscv, AmKind::Lscv, AmKind::Mi, AmKind::Ccre]
                .map(|am| TrackerConfig { am, rgb: true, par: Par::Seq, ..Default::default() });
        let sum = TrackerConfig { rgb: true, par: Par::Seq, ..Default::default() }.with_sum(AmKind::Ssd, AmKind::Mi);
        for cfg in singles.into_iter().chain([sum]) {
            let am = cfg.am_name();
            // (CCRE's maximum is off the true warp on rocket.jpg, in gray as in colour:
            // `am_convergence::ccre_tracks_synthetic_homographies`.)
            if (cfg.am, name) == (AmKind::Ccre, "rocket.jpg") {
                continue;
            }
            let mut t = Tracker::new(cfg).unwrap();
            let (mut ok, mut total) = (0, 0);
            for sigma in 1..=4u64 {
                let seq = generate(&gray, &object, sigma as f64, 11, 300 + sigma).unwrap();
                let frames = warp_rgb(&rgb_src, &seq);
                t.initialize(&rgb_frame(&frames[0]), &object).unwrap();
                for (f, gt) in frames.iter().zip(&seq.ground_truth).skip(1) {
                    ok += usize::from(reset_error(&mut t, &rgb_frame(f), gt) < 0.5);
                    total += 1;
                }
            }
            let frac = ok as f64 / total as f64;
            println!("{am:5} rgb {name:12} {:5.1}% of frames within 0.5 px", 100.0 * frac);
            // Every frame, as docs/RESULTS.md states ("100 % of frames within 0.5 px").
            assert!(frac == 1.0, "{am} rgb on {name}: {:.1} % of frames within 0.5 px", 100.0 * frac);
        }
    }
}

#[test]
fn channel_mismatch_is_an_error() {
    let src = fixture("camera.png");
    let object = default_box(src.width(), src.height());
    let mut rgb = Tracker::new(TrackerConfig { rgb: true, ..Default::default() }).unwrap();
    assert!(matches!(rgb.initialize(&frame(&src), &object), Err(Error::Config(_))));
    let mut gray = Tracker::new(TrackerConfig::default()).unwrap();
    gray.initialize(&frame(&src), &object).unwrap();
    assert!(matches!(gray.update(&rgb_frame(&[src.clone(), src.clone(), src.clone()])), Err(Error::Config(_))));
    let with_ilm = TrackerConfig { rgb: true, ilm: Some(regtrack::IlmKind::Gb), ..Default::default() };
    assert!(Tracker::new(with_ilm).is_err());
}
