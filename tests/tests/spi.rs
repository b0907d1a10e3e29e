//! Selective pixel integration (thesis §4.3; spec §3.9): the pixels a tracker's mask drops take
//! no part in f or any of its derivatives. Checked end to end through the batch: garbage
//! painted into the image under every masked sampling point (and nowhere near an unmasked one)
//! leaves the tracker's steps, and so its corners, iterations and status, exactly as they are
//! on the clean image, for every gradient-descent SM with every appearance model that supports
//! a mask, Gauss-Newton and Levenberg-Marquardt, with an illumination model and in colour. The
//! same garbage without the mask moves the result (so the check can fail).
use regtrack::{AmKind, Frame, IlmKind, Par, Plane, Quad, SmKind, TrackResult, TrackerBatch, TrackerConfig};
use regtrack_e2e::fixture;

/// Sampling points per axis: 96 px / 11 gaps = 8.7 px between points, far wider than what a
/// point's step reads (bilinear taps of the image and of its central-difference gradient, 3 px)
/// plus the garbage's radius and the motion of three iterations.
const RES: usize = 12;
const GARBAGE_RADIUS: f64 = 3.0;
const TEMPLATE: (f64, f64, f64) = (120.0, 100.0, 96.0);
/// Where the tracker starts on the current frame (it moves back towards the template).
const OFFSET: (f64, f64) = (0.7, -0.5);

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// About 30 % of the sampling points, chosen at random, as `(u, v)` in the unit square.
fn masked_points(seed: u64) -> Vec<(f32, f32)> {
    let mut rng = Lcg(seed);
    let lin = |i: usize| (-0.5 + i as f64 / (RES - 1) as f64) as f32;
    (0..RES * RES).filter(|_| rng.next() < 0.3).map(|k| (lin(k % RES), lin(k / RES))).collect()
}

/// `img` with random values painted within `GARBAGE_RADIUS` of where each masked point starts.
fn with_garbage(img: &Plane, start: &Quad, masked: &[(f32, f32)], seed: u64) -> Plane {
    let mut rng = Lcg(seed);
    let (x0, y0) = (start.0[0].x, start.0[0].y);
    let side = start.0[1].x - x0;
    let centres: Vec<(f64, f64)> =
        masked.iter().map(|&(u, v)| (x0 + (u as f64 + 0.5) * side, y0 + (v as f64 + 0.5) * side)).collect();
    Plane::from_fn(img.width(), img.height(), |x, y| {
        let hit = centres.iter().any(|&(cx, cy)| (x as f64 - cx).hypot(y as f64 - cy) <= GARBAGE_RADIUS);
        if hit {
            (255.0 * rng.next()) as f32
        } else {
            img.at(x, y)
        }
    })
}

/// One frame of up to three iterations from `start` on `current`, after a template on
/// `template`; the mask drops `masked` (none when empty, and no mask is set at all).
fn track(cfg: &TrackerConfig, template: &Frame, start: &Quad, current: &Frame, masked: &[(f32, f32)]) -> TrackResult {
    let (x, y, s) = TEMPLATE;
    let mut b = TrackerBatch::new(cfg.clone()).expect("config");
    let id = b.add(template, &Quad::from_rect(x, y, s, s)).expect("template");
    if !masked.is_empty() {
        b.set_pixel_mask(id, |u, v| !masked.contains(&(u, v))).expect("spi batch");
    }
    b.set_corners(id, start).expect("start");
    b.update(current).expect("update");
    *b.result(id).expect("live")
}

fn check(cfg: TrackerConfig, img: &Plane, seed: u64) {
    let (x, y, s) = TEMPLATE;
    let start = Quad::from_rect(x + OFFSET.0, y + OFFSET.1, s, s);
    let masked = masked_points(seed);
    let garbage = with_garbage(img, &start, &masked, seed ^ 0x5eed);
    // In colour, three different channels (the image and two mirror images), each with
    // garbage of its own under the masked points.
    let (clean, dirty) = if cfg.rgb {
        let (w, h) = (img.width(), img.height());
        let mirror_x = Plane::from_fn(w, h, |px, py| img.at(w - 1 - px, py));
        let mirror_y = Plane::from_fn(w, h, |px, py| img.at(px, h - 1 - py));
        let g1 = with_garbage(&mirror_x, &start, &masked, seed ^ 1);
        let g2 = with_garbage(&mirror_y, &start, &masked, seed ^ 2);
        let clean = Frame::new_rgb(&[img.clone(), mirror_x.clone(), mirror_y.clone()], None).unwrap();
        let dirty = Frame::new_rgb(&[garbage.clone(), g1, g2], None).unwrap();
        (clean, dirty)
    } else {
        (Frame::new(img, None), Frame::new(&garbage, None))
    };
    let template = &clean;
    let a = track(&cfg, template, &start, &clean, &masked);
    let b = track(&cfg, template, &start, &dirty, &masked);
    let name = format!("{}/{}{}{}", cfg.sm, cfg.am, if cfg.lm { ",lm" } else { "" }, if cfg.rgb { ",rgb" } else { "" });
    assert!(a.status.is_ok(), "{name}: {:?} on the clean image", a.status);
    assert_eq!(a.status, b.status, "{name}");
    assert_eq!(a.iterations, b.iterations, "{name}");
    let d = a.corners.l2_change(&b.corners);
    assert!(d <= 1e-9, "{name}: the garbage under masked pixels moved the corners by {d:e} px");
    // The garbage matters without the mask, and the mask matters on the clean image.
    let unmasked = track(&cfg, template, &start, &dirty, &[]);
    let moved = a.corners.l2_change(&unmasked.corners);
    assert!(!unmasked.status.is_ok() || moved > 1e-3, "{name}: the garbage did not change the unmasked tracker");
    let clean_unmasked = track(&cfg, template, &start, &clean, &[]);
    assert!(a.corners.l2_change(&clean_unmasked.corners) > 1e-7, "{name}: the mask changed nothing on the clean image");
}

fn base() -> TrackerConfig {
    TrackerConfig { res_x: RES, res_y: RES, max_iters: 3, spi: true, par: Par::Seq, ..Default::default() }
}

#[test]
fn masked_pixels_change_neither_f_nor_its_derivatives() {
    let img = fixture("gravel.png");
    let ams = [AmKind::Ssd, AmKind::Ncc, AmKind::Zncc, AmKind::Ssim, AmKind::Spss, AmKind::Riu];
    let mut seed = 1;
    for sm in SmKind::ALL {
        for am in ams {
            for lm in [false, true] {
                seed += 1;
                check(TrackerConfig { sm, am, lm, ..base() }, &img, seed);
            }
        }
    }
}

#[test]
fn masked_pixels_drop_out_with_an_illumination_model_and_in_colour() {
    let img = fixture("gravel.png");
    for (i, sm) in SmKind::ALL.into_iter().enumerate() {
        let hessian = (sm == SmKind::Esm).then_some(regtrack::HessianKind::MeanOfJacobians);
        check(TrackerConfig { sm, ilm: Some(IlmKind::Gb), hessian, ..base() }, &img, 100 + i as u64);
        check(TrackerConfig { sm, am: AmKind::Ncc, rgb: true, ..base() }, &img, 200 + i as u64);
    }
    // The std Hessian (sm::newton) sums over the same pixels.
    for (i, sm) in [SmKind::Iclk, SmKind::Fclk, SmKind::Esm].into_iter().enumerate() {
        let cfg = TrackerConfig { sm, hessian: Some(regtrack::HessianKind::Std), ..base() };
        check(cfg, &img, 300 + i as u64);
    }
}

#[test]
fn a_mask_needs_an_spi_batch_and_ngf_refuses_spi() {
    let img = fixture("gravel.png");
    let f = Frame::new(&img, None);
    let mut b = TrackerBatch::new(TrackerConfig { spi: false, ..base() }).unwrap();
    let id = b.add(&f, &Quad::from_rect(100.0, 100.0, 60.0, 60.0)).unwrap();
    let e = b.set_pixel_mask(id, |_, _| true).unwrap_err();
    assert!(e.to_string().contains("spi"), "{e}");
    let e = TrackerBatch::new(TrackerConfig { am: AmKind::Ngf, lm: true, ..base() }).unwrap_err();
    assert!(e.to_string().contains("ngf"), "{e}");
}

/// The residual mask (`spi_residual`): on a frame where another image covers the left third of
/// the object, the pixels under it are dropped at the frame's start (at least 75 % of them,
/// at most 10 % of the rest) and the trackers end at least 2.5 times closer to the truth than
/// without the mask, for ICLK + SSD, FCLK + SSD and ESM + NCC.
#[test]
fn the_residual_mask_drops_an_occluder() {
    use regtrack::geometry::{mat3_from_rows, project};
    use regtrack::synth::warp_image;
    let (src, other) = (fixture("gravel.png"), fixture("brick.png"));
    let object = Quad::from_rect(150.0, 170.0, 200.0, 160.0);
    let g = mat3_from_rows([1.01, 0.01, 2.0, -0.008, 0.995, -1.5, 0.0, 0.0, 1.0]);
    let warped = warp_image(&src, &g);
    let truth = Quad(object.0.map(|c| project(&g, c)));
    // The occluder: x below 220 (of the object's 152-352 in the new frame).
    let edge = 220.0;
    let occluded = Plane::from_fn(src.width(), src.height(), |x, y| {
        if (x as f64) < edge && (150..350).contains(&y) {
            other.at(x, y)
        } else {
            warped.at(x, y)
        }
    });
    let (f0, f1) = (regtrack_e2e::frame(&src), regtrack_e2e::frame(&occluded));
    for (sm, am) in [(SmKind::Iclk, AmKind::Ssd), (SmKind::Fclk, AmKind::Ssd), (SmKind::Esm, AmKind::Ncc)] {
        let (mut errors, mut shares) = (vec![], (0.0, 0.0));
        for residual in [None, Some(3.0)] {
            let cfg = TrackerConfig { sm, am, spi_residual: residual, par: Par::Seq, ..Default::default() };
            let mut b = TrackerBatch::new(cfg.clone()).unwrap();
            let id = b.add(&f0, &object).unwrap();
            b.update(&f1).unwrap();
            let r = *b.result(id).unwrap();
            errors.push(if r.status.is_ok() { r.corners.alignment_error(&truth) } else { f64::INFINITY });
            if residual.is_some() {
                // Where each sampling point lies in the new frame (at the truth).
                let mask = b.pixel_mask(id).unwrap();
                let to_image = regtrack::geometry::homography_from_quads(&Quad::UNIT_SQUARE, &truth).unwrap();
                let (mut under, mut under_masked, mut clear, mut clear_masked) = (0, 0, 0, 0);
                for (k, &m) in mask.iter().enumerate() {
                    let (u, v) = ((k % 50) as f64 / 49.0 - 0.5, (k / 50) as f64 / 49.0 - 0.5);
                    let p = project(&to_image, regtrack::DVec2::new(u, v));
                    if p.x < edge - 3.0 {
                        under += 1;
                        under_masked += usize::from(m == 0.0);
                    } else if p.x > edge + 3.0 {
                        clear += 1;
                        clear_masked += usize::from(m == 0.0);
                    }
                }
                println!(
                    "{sm}/{am}: {under_masked} of {under} points under the occluder masked, {clear_masked} of {clear} clear ones"
                );
                shares = (under_masked as f64 / under as f64, clear_masked as f64 / clear as f64);
            }
        }
        println!("{sm}/{am}: {:.3} px without the residual mask, {:.3} px with it", errors[0], errors[1]);
        assert!(shares.0 >= 0.75, "{sm}/{am}: {:.2} of the points under the occluder masked", shares.0);
        assert!(shares.1 <= 0.1, "{sm}/{am}: {:.2} of the clear points masked", shares.1);
        assert!(errors[1] * 2.5 < errors[0], "{sm}/{am}: {errors:?}");
    }
}
