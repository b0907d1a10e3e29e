//! How far each tracker follows a random walk with large steps: the basin-of-convergence
//! study of issue 13 (thesis §9.1 and App. A.1.1 rank the GD methods by how often they keep
//! the object; ESM's basin is the widest).
//!
//! For every image, step size σ and seed, a `synth::FrameStream::random_walk` moves the
//! object's corners by `N(0, σ²)` px per frame from where they are (homography steps), and
//! each tracker spec follows it continuously from the first frame: 50×50 grid, homography, 30
//! iterations at most (`--max-iters`), ε = 1e-4 px, one core. A tracker **loses** the object at the first frame
//! whose alignment error exceeds 5 px or whose update fails; it has then **tracked** the frames
//! before it. One JSON line per (spec, image, σ, seed) run, then one summary line per spec and σ:
//! the runs, how many reached the end, and the mean and median frames tracked.
//!
//! `cargo run --release -p regtrack-bench --bin walk_basin -- [--frames N] [--sigma S]...
//! [--seeds K] [--max-iters N] [--image NAME]... SPEC...` (default: 100 frames, σ 4, 6 and 8 px, 5 seeds,
//! `chelsea.png` and `coffee.png`, the specs `esm/ssd` (its default Hessian, the mean of
//! Jacobians) and with each self Hessian, and the other GD methods with SSD).
use std::collections::BTreeMap;

use regtrack::{Tracker, TrackerSpec};
use regtrack_bench::{on_one_core, walk, walk_box};
use regtrack_e2e::fixture;

/// The alignment error (px) past which the object counts as lost.
const LOST_PX: f64 = 5.0;

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut seeds, mut max_iters) = (100usize, 5u64, 30u32);
    let (mut sigmas, mut images, mut specs) = (vec![], vec![], vec![]);
    while let Some(a) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{what} needs a value"));
        match a.as_str() {
            "--frames" => frames = value("--frames").parse().expect("--frames N"),
            "--seeds" => seeds = value("--seeds").parse().expect("--seeds K"),
            "--max-iters" => max_iters = value("--max-iters").parse().expect("--max-iters N"),
            "--sigma" => sigmas.push(value("--sigma").parse::<f64>().expect("--sigma S")),
            "--image" => images.push(value("--image")),
            s => specs.push(s.to_string()),
        }
    }
    if sigmas.is_empty() {
        sigmas = vec![4.0, 6.0, 8.0];
    }
    if images.is_empty() {
        images = ["chelsea.png", "coffee.png"].map(String::from).to_vec();
    }
    if specs.is_empty() {
        specs = [
            "esm/ssd",
            "esm/ssd,hessian=sum",
            "esm/ssd,hessian=current",
            "esm/ssd,hessian=initial",
            "fclk/ssd",
            "falk/ssd",
            "ialk/ssd",
            "iclk/ssd",
        ]
        .map(String::from)
        .to_vec();
    }
    let parsed: Vec<TrackerSpec> = specs.iter().map(|s| s.parse().unwrap_or_else(|e| panic!("{s}: {e}"))).collect();
    // (spec index, σ) → frames tracked per run
    let mut tracked: BTreeMap<(usize, u64), Vec<usize>> = BTreeMap::new();
    for image in &images {
        let src = fixture(image);
        let object = walk_box(&src);
        for &sigma in &sigmas {
            for seed in 0..seeds {
                let (seq, truth) = walk(&src, sigma, frames, seed);
                for (i, spec) in parsed.iter().enumerate() {
                    let mut t = Tracker::new(on_one_core(spec.config.clone(), max_iters)).expect("tracker");
                    t.initialize(&seq[0], &object).expect("init");
                    let lost = seq.iter().zip(&truth).skip(1).position(|(f, gt)| match t.update(f) {
                        Ok(r) => !r.status.is_ok() || r.corners.alignment_error(gt) > LOST_PX,
                        Err(_) => true,
                    });
                    let n = lost.unwrap_or(frames - 1);
                    println!(
                        "{}",
                        serde_json::json!({"spec": specs[i], "image": image, "sigma": sigma, "seed": seed,
                            "frames": frames, "max_iters": max_iters, "tracked": n, "kept": lost.is_none()})
                    );
                    tracked.entry((i, sigma.to_bits())).or_default().push(n);
                }
            }
        }
    }
    for ((i, sigma), mut runs) in tracked {
        runs.sort_unstable();
        let mean = runs.iter().sum::<usize>() as f64 / runs.len() as f64;
        println!(
            "{}",
            serde_json::json!({"summary": specs[i], "sigma": f64::from_bits(sigma), "max_iters": max_iters, "runs": runs.len(),
                "kept_to_end": runs.iter().filter(|&&n| n == frames - 1).count(),
                "mean_tracked": mean, "median_tracked": runs[runs.len() / 2]})
        );
    }
}
