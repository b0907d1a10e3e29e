//! Update-only frames per second of grid trackers on one core (issue 14): 640×480 frames made by
//! mirroring a fixture image (`camera.png` by default) to that size, a random walk of a 200×200
//! object (`synth::FrameStream::random_walk`, corners moved by N(0, σ²) px per frame), tracked
//! from the first frame by a [`GridBatch`] of one object (default: 10×10 `klt` sub-trackers of
//! 25×25 px, 4 levels, RANSAC, homography). Only `GridBatch::update` is timed, the pyramid it
//! builds included; the frames are made before (and, for `lmes`, the ESM layer's smoothed frame
//! and its gradients, as `frames_per_s` makes them). Prints one JSON line per configuration: the
//! SIMD path, mean and median update time, frames/s (1 / mean), the time of the pyramid build
//! alone on the same frames, and how well it tracked (frames over 5 px, error on the last frame).
//!
//! `cargo run --release -p regtrack-bench --bin grid_fps [-- --frames N --sigma S --image NAME
//! --repeat K --objects N EST...]` with `EST` among `ransac lms ls` (a grid with that estimator)
//! and `lmes` (the `lmes` cascade: the LMS grid, then ESM + NCC at 50 × 50) (default: `ransac
//! lms lmes`); `--objects N` tracks N copies of the object in one batch and reports sub-tracker
//! updates per second; `--threads T` runs the batch on a rayon pool of T threads (`Par::Rayon`)
//! instead of on the calling thread (`Par::Seq`, the default); `--radius PX|off` sets the
//! grid's search radius (the part of the pyramid built; default the grid's); `--share N` the
//! `klt` sub-trackers' shared coarse levels (`KltConfig::shared_levels`; default the grid's).
use std::time::Instant;

use regtrack::composite::{CascadeBatch, CascadeConfig, FrameSet, GridBatch, GridConfig, LayerConfig, SubTracker};
use regtrack::points::{KltConfig, PointPyramid};
use regtrack::ssm::estimate::RobustParams;
use regtrack::synth::FrameStream;
use regtrack::{Par, Plane, Quad, SsmKind};
use regtrack_e2e::fixture;

/// `src` mirrored at its right and bottom edges to `w × h`.
fn mirrored(src: &Plane, w: usize, h: usize) -> Plane {
    let fold = |i: usize, n: usize| {
        let p = i % (2 * n);
        if p < n {
            p
        } else {
            2 * n - 1 - p
        }
    };
    Plane::from_fn(w, h, |x, y| src.at(fold(x, src.width()), fold(y, src.height())))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut sigma, mut image, mut ests) = (300usize, 2.0f64, "camera.png".to_string(), vec![]);
    let (mut repeat, mut objects, mut threads) = (1usize, 1usize, 0usize);
    let mut radius = GridConfig::default().radius;
    let mut share = None;
    while let Some(a) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{what} needs a value"));
        match a.as_str() {
            "--frames" => frames = value("--frames").parse().expect("--frames N"),
            "--sigma" => sigma = value("--sigma").parse().expect("--sigma S"),
            "--image" => image = value("--image"),
            "--repeat" => repeat = value("--repeat").parse().expect("--repeat N"),
            "--objects" => objects = value("--objects").parse().expect("--objects N"),
            "--threads" => threads = value("--threads").parse().expect("--threads T"),
            "--share" => share = Some(value("--share").parse().expect("--share N")),
            "--radius" => {
                let v = value("--radius");
                radius = (v != "off").then(|| v.parse().expect("--radius PX|off"));
            }
            s => ests.push(s.to_string()),
        }
    }
    if ests.is_empty() {
        ests = vec!["ransac".into(), "lms".into(), "lmes".into()];
    }
    let canvas = mirrored(&fixture(&image), 640, 480);
    let object = Quad::from_rect(220.0, 140.0, 200.0, 200.0);
    let made: Vec<_> = FrameStream::new(&canvas, &object, SsmKind::Homography, sigma, frames, 13, None)
        .and_then(FrameStream::random_walk)
        .expect("walk")
        .map(|f| f.expect("frame"))
        .collect();
    let truth: Vec<Quad> = made.iter().map(|f| f.ground_truth).collect();
    // The pyramid alone, as the grid builds it (one per frame).
    let klt = KltConfig { window: 25, ..Default::default() };
    let mut pyr = PointPyramid::default();
    let start = Instant::now();
    made.iter().for_each(|f| pyr.rebuild(&f.frame, &klt));
    let pyramid_us = 1e6 * start.elapsed().as_secs_f64() / frames as f64;
    let par = if threads == 0 { Par::Seq } else { Par::Rayon };
    if threads > 0 {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().expect("rayon pool");
    }
    for est in &ests {
        let lmes = est == "lmes";
        let estimator = if lmes {
            RobustParams::default()
        } else {
            RobustParams { method: est.parse().expect("estimator"), ..Default::default() }
        };
        let mut cfg = GridConfig { estimator, par, radius, ..Default::default() };
        let with_share = |sub: &mut SubTracker| {
            if let (SubTracker::Klt { shared, .. }, Some(n)) = (sub, share) {
                *shared = n;
            }
        };
        with_share(&mut cfg.sub);
        let mut cascade = CascadeConfig::lmes();
        for layer in cascade.layers.iter_mut() {
            match layer {
                LayerConfig::Grid(g) => {
                    (g.par, g.radius) = (par, radius);
                    with_share(&mut g.sub);
                }
                LayerConfig::Template(t) => t.par = par,
                _ => {}
            }
        }
        let mut times = Vec::with_capacity(frames * repeat);
        let mut lost = 0usize;
        let mut last = f64::NAN;
        for _ in 0..repeat {
            let first = FrameSet::new(made[0].frame.clone());
            // One of the two, a grid batch or the cascade.
            let (mut grids, mut casc) = (GridBatch::new(cfg.clone()).expect("grid"), None);
            let mut ids = vec![];
            let mut cids = vec![];
            if lmes {
                let mut c = CascadeBatch::new(cascade.clone()).expect("lmes");
                cids = (0..objects).map(|_| c.add(&first, &object).expect("add")).collect();
                casc = Some(c);
            } else {
                ids = (0..objects).map(|_| grids.add(&first, &object).expect("add")).collect();
            }
            for (f, gt) in made.iter().zip(&truth).skip(1) {
                let fs = FrameSet::new(f.frame.clone());
                if lmes {
                    // The template layer's frame (smoothed, with its gradients) is made before
                    // the clock, as `frames_per_s` makes it: update-only.
                    fs.frame().gradients();
                }
                let start = Instant::now();
                match &mut casc {
                    Some(c) => c.update(&fs).expect("update"),
                    None => grids.update(&fs).expect("update"),
                }
                times.push(start.elapsed().as_secs_f64());
                let r = match &casc {
                    Some(c) => *c.result(cids[0]).expect("result"),
                    None => *grids.result(ids[0]).expect("result"),
                };
                if !r.status.is_ok() || r.corners.alignment_error(gt) > 5.0 {
                    lost += 1;
                }
                last = r.corners.alignment_error(gt);
            }
        }
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        times.sort_by(f64::total_cmp);
        println!(
            "{}",
            serde_json::json!({
                "estimator": est, "simd": regtrack::simd::active_name(), "image": image, "frames": frames,
                "sigma": sigma, "radius": radius, "share": share, "objects": objects, "threads": threads.max(1), "sub_trackers": objects * cfg.len(),
                "mean_us": 1e6 * mean, "median_us": 1e6 * times[times.len() / 2], "frames_per_s": 1.0 / mean,
                "sub_tracker_updates_per_s": (objects * cfg.len()) as f64 / mean,
                "pyramid_only_us": pyramid_us, "frames_lost_or_over_5px": lost, "last_error_px": last,
            })
        );
    }
}
