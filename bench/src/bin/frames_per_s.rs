//! Update-only frames per second of one tracker on one core: a random walk of a fixture image
//! (`synth::FrameStream::random_walk`, the object's corners moved by N(0, σ²) px per frame from
//! their current position), 50×50 grid, homography, 30 iterations at most, ε = 1e-4 px, tracked
//! continuously from the first frame. The frames are made, smoothed and their whole-image
//! gradients computed (what the forward methods sample; cached per frame) before the clock
//! starts; only `Tracker::update` is timed. The first line gives that per-frame preprocessing
//! time; then one JSON line per tracker spec: the SIMD path, mean and median update time,
//! frames/s (1 / mean), the least-squares split of an update into a per-frame and a
//! per-iteration cost, the mean iterations, and how well it tracked (frames whose alignment
//! error exceeds 5 px, error on the last frame).
//!
//! `cargo run --release -p regtrack-bench --bin frames_per_s [-- --frames N --sigma S --image NAME
//! --repeat K SPEC...]` (default: 300 frames, σ = 2 px, `camera.png`, once, and the issue-13
//! specs `iclk/ssd fclk/ssd esm/ssd esm/ncc iclk/ncc`). `--repeat K` tracks the sequence K times
//! from the first frame: more samples, and a profile dominated by the updates rather than by
//! making the frames. `REGTRACK_SIMD` forces a path.
use std::time::Instant;

use regtrack::synth::FrameStream;
use regtrack::{Quad, SsmKind, Tracker, TrackerSpec};
use regtrack_bench::{on_one_core, walk_box};
use regtrack_e2e::{fixture, frame};

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut sigma, mut image, mut specs) = (300usize, 2.0f64, "camera.png".to_string(), vec![]);
    let mut repeat = 1usize;
    while let Some(a) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{what} needs a value"));
        match a.as_str() {
            "--frames" => frames = value("--frames").parse().expect("--frames N"),
            "--sigma" => sigma = value("--sigma").parse().expect("--sigma S"),
            "--image" => image = value("--image"),
            "--repeat" => repeat = value("--repeat").parse().expect("--repeat N"),
            s => specs.push(s.to_string()),
        }
    }
    if specs.is_empty() {
        specs = ["iclk/ssd", "fclk/ssd", "esm/ssd", "esm/ncc", "iclk/ncc"].map(String::from).to_vec();
    }
    let src = fixture(&image);
    let (w, h) = (src.width() as f64, src.height() as f64);
    let object = walk_box(&src);
    // Made first, then smoothed under the clock (so not through `regtrack_bench::walk`, which
    // does both at once).
    let made: Vec<_> = FrameStream::new(&src, &object, SsmKind::Homography, sigma, frames, 13, None)
        .and_then(FrameStream::random_walk)
        .expect("walk")
        .map(|f| f.expect("frame"))
        .collect();
    let start = Instant::now();
    let seq: Vec<_> = made.iter().map(|f| frame(&f.frame)).collect();
    let smoothing = start.elapsed().as_secs_f64() / frames as f64;
    let start = Instant::now();
    seq.iter().for_each(|f| {
        f.gradients();
    });
    let gradients = start.elapsed().as_secs_f64() / frames as f64;
    println!(
        "{}",
        serde_json::json!({"image": image, "width": w, "height": h, "smoothing_us_per_frame": 1e6 * smoothing,
            "gradients_us_per_frame": 1e6 * gradients})
    );
    let truth: Vec<Quad> = made.iter().map(|f| f.ground_truth).collect();
    for spec in &specs {
        let parsed: TrackerSpec = spec.parse().unwrap_or_else(|e| panic!("{spec}: {e}"));
        let mut t = Tracker::new(on_one_core(parsed.config, 30)).expect("tracker");
        // (iterations, seconds) per update.
        let (mut updates, mut lost) = (Vec::with_capacity(frames * repeat), 0usize);
        for _ in 0..repeat {
            t.initialize(&seq[0], &object).expect("init");
            for (f, gt) in seq.iter().zip(&truth).skip(1) {
                let start = Instant::now();
                let r = t.update(f).expect("update");
                updates.push((r.iterations as f64, start.elapsed().as_secs_f64()));
                if r.corners.alignment_error(gt) > 5.0 {
                    lost += 1;
                }
            }
        }
        let n = updates.len() as f64;
        let (per_frame, per_iteration) = least_squares_line(&updates);
        let mean = updates.iter().map(|u| u.1).sum::<f64>() / n;
        let mut times: Vec<f64> = updates.iter().map(|u| u.1).collect();
        times.sort_by(f64::total_cmp);
        let last = t.corners().expect("corners").alignment_error(truth.last().expect("frames"));
        println!(
            "{}",
            serde_json::json!({
                "spec": spec, "simd": regtrack::simd::active_name(), "image": image, "frames": frames, "sigma": sigma,
                "mean_us": 1e6 * mean, "median_us": 1e6 * times[times.len() / 2], "frames_per_s": 1.0 / mean,
                "fit_us_per_frame": 1e6 * per_frame, "fit_us_per_iteration": 1e6 * per_iteration,
                "mean_iterations": updates.iter().map(|u| u.0).sum::<f64>() / n, "frames_over_5px": lost,
                "last_error_px": last,
            })
        );
    }
}

/// The least-squares line `time = a + b · iterations` through `(iterations, time)` pairs: `a`
/// is what an update costs besides its iterations (first touches of the frame, setup), `b` the
/// marginal iteration.
fn least_squares_line(xy: &[(f64, f64)]) -> (f64, f64) {
    let n = xy.len() as f64;
    let (mx, my) = (xy.iter().map(|p| p.0).sum::<f64>() / n, xy.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = xy.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xy.iter().map(|(x, _)| (x - mx) * (x - mx)).sum();
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
}
