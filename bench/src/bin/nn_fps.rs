//! The nearest-neighbour search method (`regtrack::stochastic::NearestNeighbour`) with each
//! index: build time, update-only frames per second, recall against the exact scan, and how
//! well it tracked. The random walk of `frames_per_s` (camera.png, σ = 2 px a step,
//! `walk_box`), 50×50 grid, homography, `N_hom(4)`, tracked continuously on one core.
//!
//! Recall: on every frame, every index is asked for the sample nearest to the same query (the
//! patch at the previous frame's true corners), and the answer counts when its distance equals
//! the exact scan's (ties are the same neighbour); GNN walks from its own previous answer.
//!
//! `cargo run --release -p regtrack-bench --bin nn_fps [-- --frames N --samples K --index I,... --checks C --no-recall AM...]`
//! (default 100 frames, 2,000 samples, every index at its default checks, `ssd`). One JSON line per AM and index;
//! `standing_still_error_px` is the mean error of the first frame's box, for scale;
//! `--no-recall` skips the recall (for instruction counts of the updates alone).
use std::time::Instant;

use regtrack::stochastic::{NearestNeighbour, NnConfig, NnIndex};
use regtrack::{AmKind, Par, SsmKind};
use regtrack_bench::{merged, walk, walk_box, Timed};
use regtrack_e2e::fixture;

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut samples, mut ams, mut checks, mut recall) = (100usize, 2000usize, vec![], None, true);
    let mut indexes = vec![NnIndex::Exact, NnIndex::KD_TREE, NnIndex::K_MEANS, NnIndex::GNN];
    while let Some(a) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{what} needs a value"));
        match a.as_str() {
            "--frames" => frames = value("--frames").parse().expect("--frames N"),
            "--no-recall" => recall = false,
            "--checks" => checks = Some(value("--checks").parse().expect("--checks C")),
            "--samples" => samples = value("--samples").parse().expect("--samples K"),
            "--index" => {
                indexes = value("--index").split(',').map(|s| s.parse().unwrap_or_else(|e| panic!("{e}"))).collect()
            }
            s => ams.push(s.parse::<AmKind>().unwrap_or_else(|e| panic!("{e}"))),
        }
    }
    if let Some(c) = checks {
        for i in indexes.iter_mut() {
            if let NnIndex::KdTree { checks } | NnIndex::KMeans { checks, .. } = i {
                *checks = c;
            }
        }
    }
    if ams.is_empty() {
        ams.push(AmKind::Ssd);
    }
    let src = fixture("camera.png");
    let object = walk_box(&src);
    let (seq, truth) = walk(&src, 2.0, frames, 13);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let still = truth.iter().skip(1).map(|gt| object.alignment_error(gt)).sum::<f64>() / (frames - 1) as f64;
    for am in ams {
        let make = |index| {
            let cfg = NnConfig { samples, index, par: Par::Seq, ..NnConfig::new(am, SsmKind::Homography) };
            let mut t = NearestNeighbour::new(cfg).expect("tracker");
            let start = Instant::now();
            t.initialize(&seq[0], &object).expect("init");
            (t, start.elapsed().as_secs_f64())
        };
        // Recall: every index on the same queries.
        let mut probes: Vec<NearestNeighbour> = indexes.iter().map(|&i| make(i).0).collect();
        let mut exact = make(NnIndex::Exact).0;
        let mut agree = vec![0usize; indexes.len()];
        for ((frame, _), prev) in seq.iter().zip(&truth).skip(1).zip(&truth).filter(|_| recall) {
            exact.set_corners(prev).expect("corners");
            let want = exact.nearest(frame).expect("search").expect("inside");
            for (p, a) in probes.iter_mut().zip(agree.iter_mut()) {
                p.set_corners(prev).expect("corners");
                let got = p.nearest(frame).expect("search").expect("inside");
                *a += usize::from(got.distance <= want.distance);
            }
        }
        for (k, &index) in indexes.iter().enumerate() {
            let (mut t, build_s) = make(index);
            let timed = pool.install(|| Timed::run(&seq, &truth, |f| t.update(f).expect("update")));
            let head = serde_json::json!({
                "am": am.name(), "index": index.name(), "samples": samples, "frames": frames,
                "simd": regtrack::simd::active_name(), "build_s": build_s,
                "recall": agree[k] as f64 / (frames - 1) as f64, "standing_still_error_px": still,
            });
            println!("{}", merged(head, timed.summary()));
        }
    }
}
