//! Tracking a template that is partly outside the frame (issue 19): how close each search
//! method comes to the truth when only part of the object is in view, the case in which the
//! smoothed frame's border band (where it reads its border policy's pixels, not the scene)
//! matters. The measurement behind the batch's exact margin (`Frame::exact_margin`): run it on
//! a build before and after that change to compare.
//!
//! For each fixture image and trial, a tracker is initialised on the whole image with a
//! 100 × 80 box, and a 200 × 150 camera view is rendered (`synth::warp_to`) so that a fraction
//! of 40-90 % of the box's width is in view (the rest beyond the view's right edge). In the
//! `shift` set the view is an exact crop (integer translation); in the `turn` set it is also
//! turned by up to ±4.3° and scaled by up to ±5 %, so the view is resampled. Each update
//! starts from the truth with every corner moved by up to ±2 px and is scored by its mean
//! corner error. One line per spec and set: successes, failures, the median, 90 % quantile and
//! largest error, and how many results came within 0.1 and 1 px.
//!
//! `cargo run --release -p regtrack-bench --bin border -- [--trials N] [SPEC...]`
//! (default 20 trials per image, the five GD methods with SSD and ESM with NCC, homography).
use regtrack::glam::{DMat3, DVec2};
use regtrack::rng::{seeded, uniform};
use regtrack::synth::warp_to;
use regtrack::{Quad, Tracker, TrackerSpec};
use regtrack_bench::quantile;
use regtrack_e2e::{fixture, frame, FIXTURES};

const VIEW: (usize, usize) = (200, 150);
const BOX: (f64, f64) = (100.0, 80.0);

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut trials, mut specs) = (20usize, Vec::new());
    while let Some(a) = args.next() {
        match a.as_str() {
            "--trials" => trials = args.next().and_then(|v| v.parse().ok()).expect("--trials N"),
            _ => specs.push(a),
        }
    }
    if specs.is_empty() {
        specs = ["iclk/ssd", "fclk/ssd", "esm/ssd", "falk/ssd", "ialk/ssd", "esm/ncc"].map(String::from).to_vec();
    }
    let images: Vec<_> = FIXTURES.iter().map(|n| fixture(n)).collect();
    for spec in &specs {
        let parsed: TrackerSpec = spec.parse().unwrap_or_else(|e| panic!("{spec}: {e}"));
        for set in ["shift", "turn"] {
            // The same trials for every spec and build.
            let mut rng = seeded(19);
            let (mut errors, mut failures) = (Vec::new(), 0);
            for src in &images {
                let (w, h) = (src.width() as f64, src.height() as f64);
                let f0 = frame(src);
                for _ in 0..trials {
                    let (x, y) = (w * 0.3 + uniform(&mut rng) * w * 0.2, h * 0.3 + uniform(&mut rng) * h * 0.2);
                    let object = Quad::from_rect(x, y, BOX.0, BOX.1);
                    let in_view = 0.4 + 0.5 * uniform(&mut rng);
                    let (angle, scale) = match set {
                        "shift" => (0.0, 1.0),
                        _ => ((uniform(&mut rng) - 0.5) * 0.15, 1.0 + (uniform(&mut rng) - 0.5) * 0.1),
                    };
                    // View pixel → image pixel: the box's top-left corner at (vx, 35) in the view.
                    let vx = (VIEW.0 as f64 - in_view * BOX.0).round();
                    let camera = DMat3::from_translation(object.0[0])
                        * DMat3::from_angle(angle)
                        * DMat3::from_scale(DVec2::splat(scale))
                        * DMat3::from_translation(-DVec2::new(vx, 35.0));
                    let view = frame(&warp_to(src, &camera.inverse(), VIEW.0, VIEW.1));
                    let truth = object.warped(&camera.inverse());
                    let mut jitter = || (uniform(&mut rng) - 0.5) * 4.0;
                    let start = Quad(truth.0.map(|c| c + DVec2::new(jitter(), jitter())));
                    let mut t = Tracker::new(parsed.config.clone()).expect("a valid tracker");
                    t.initialize(&f0, &object).expect("the box is inside the image");
                    t.set_corners(&start).expect("a valid quad");
                    let r = t.update(&view).expect("a gray frame");
                    if r.status.is_ok() {
                        errors.push(r.corners.alignment_error(&truth));
                    } else {
                        failures += 1;
                    }
                }
            }
            errors.sort_by(f64::total_cmp);
            let within = |b: f64| errors.iter().filter(|&&e| e < b).count();
            println!(
                "{spec:12} {set:5} tracked {:3} failed {failures:2} median {:.3} q90 {:.3} max {:6.2} px; within 0.1 px {:3}, 1 px {:3}",
                errors.len(),
                quantile(&errors, 0.5),
                quantile(&errors, 0.9),
                errors.last().copied().unwrap_or(f64::NAN),
                within(0.1),
                within(1.0)
            );
        }
    }
}
