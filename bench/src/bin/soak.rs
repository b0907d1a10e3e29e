//! The soak test: a front end that runs for thousands of frames keeps its memory and its speed.
//! 10,000 patches (`PatchTracks`, default `iclk/ssd/homography,res=16`, with the appearance
//! check) and 2,000 points (`PointTracks`, `klt`) follow a long synthetic sequence; every frame
//! 1 % of the patches and points are dropped at random, so are the failed and lost ones, and as
//! many new ones are added where the texture is (patches at random places, points by
//! `detect`), so the sets turn over about every 100 frames.
//!
//! The sequence: six fixture images tiled into one 1536 × 1024 scene, moved by a random
//! walk of homographies (`FrameStream::random_walk`, σ 0.5 px per corner of the central half
//! per frame); a patch's truth is its corners on the frame it was added, carried by the walk.
//!
//! Every `--every` frames (default 100) one JSON line: the frame, the resident memory (VmRSS,
//! /proc/self/status), the median and 90th-percentile `next_frame` time of the patches and of
//! the points over the interval, allocations per `next_frame` (median and maximum: the frame's
//! own buffers, nothing per patch), and how the trackers did (live, failed, mean corner error of
//! the tracked patches against the truth). A last line compares the intervals after warm-up
//! (the first `--warmup` frames, default 200): the RSS range relative to its first value, and
//! of the intervals' median update times (patches + points) the median over the first and over
//! the last third, their ratio, and the least-squares slope (ms per 1000 frames).
//!
//! `cargo run --release -p regtrack-bench --bin soak -- [--frames N] [--patches P] [--points Q]
//! [--every K] [--warmup W] [--seed S] [--tracker SPEC]` (defaults 3000, 10000, 2000, 100, 200,
//! 1, `iclk/ssd/homography,res=16`).
use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use regtrack::composite::{PatchId, PatchTracks};
use regtrack::geometry::project;
use regtrack::glam::DMat3;
use regtrack::points::{KltConfig, PointTracks};
use regtrack::synth::FrameStream;
use regtrack::{Plane, Quad, SsmKind};
use regtrack_bench::quantile;
use regtrack_e2e::fixture;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Side of a patch, pixels.
const PATCH: f64 = 24.0;

/// Six fixture images tiled 3 × 2 (each repeated to fill its 512 × 512 tile).
fn scene() -> Plane {
    let names = ["camera.png", "coins.png", "gravel.png", "brick.png", "chelsea.png", "coffee.png"];
    let tiles: Vec<Plane> = names.iter().map(|n| fixture(n)).collect();
    Plane::from_fn(1536, 1024, |x, y| {
        let t = &tiles[(y / 512) * 3 + x / 512];
        t.at((x % 512) % t.width(), (y % 512) % t.height())
    })
}

/// Resident memory in KiB.
fn rss_kib() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// xorshift64: the drops and the new patches' places, seeded.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn median_p90(v: &mut [f64]) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (quantile(v, 0.5), quantile(v, 0.9))
}

#[derive(Default)]
struct Interval {
    patch_ms: Vec<f64>,
    point_ms: Vec<f64>,
    allocs: Vec<f64>,
    failed: usize,
    error_sum: f64,
    tracked: usize,
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut patches, mut points, mut every, mut warmup, mut seed) = (3000, 10_000, 2000, 100, 200, 1u64);
    let mut tracker = "iclk/ssd/homography,res=16".to_string();
    while let Some(a) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{what} needs a value"));
        match a.as_str() {
            "--frames" => frames = value("--frames").parse().expect("--frames N"),
            "--patches" => patches = value("--patches").parse().expect("--patches P"),
            "--points" => points = value("--points").parse().expect("--points Q"),
            "--every" => every = value("--every").parse().expect("--every K"),
            "--warmup" => warmup = value("--warmup").parse().expect("--warmup W"),
            "--seed" => seed = value("--seed").parse().expect("--seed S"),
            "--tracker" => tracker = value("--tracker"),
            s => panic!("unknown argument {s}"),
        }
    }
    let src = scene();
    let (w, h) = (src.width() as f64, src.height() as f64);
    let object = Quad::from_rect(0.25 * w, 0.25 * h, 0.5 * w, 0.5 * h);
    let stream = FrameStream::new(&src, &object, SsmKind::Homography, 0.5, frames, seed, None)
        .and_then(FrameStream::random_walk)
        .expect("the walk");
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ seed);
    let mut pt = PatchTracks::new(tracker.parse().expect("--tracker")).expect("tracker");
    let mut kp = PointTracks::new(KltConfig::default()).expect("klt");
    // Each patch's corners carried back to the scene (frame 0's coordinates).
    let mut base: HashMap<PatchId, Quad> = HashMap::new();
    let mut interval = Interval::default();
    let mut rss_after_warmup: Vec<u64> = Vec::new();
    let mut medians: Vec<f64> = Vec::new();
    let mut to_drop: Vec<PatchId> = Vec::new();
    for (k, f) in stream.enumerate() {
        let f = f.expect("frame");
        let warp: DMat3 = f.warp;
        let (fa, fb) = (f.frame.clone(), f.frame);
        // The patches, then the points; the allocations are those of the two calls.
        let a0 = ALLOCS.load(Ordering::Relaxed);
        let t0 = Instant::now();
        pt.next_frame(fa).expect("patch frame");
        let t1 = Instant::now();
        kp.next_frame(fb).expect("point frame");
        let t2 = Instant::now();
        let a1 = ALLOCS.load(Ordering::Relaxed);
        if k > 0 {
            interval.patch_ms.push(1e3 * (t1 - t0).as_secs_f64());
            interval.point_ms.push(1e3 * (t2 - t1).as_secs_f64());
            interval.allocs.push((a1 - a0) as f64);
        }
        // Drop the failed patches and 1 % of the others; score the tracked ones.
        to_drop.clear();
        for (id, r) in pt.results() {
            if !r.status.is_ok() {
                interval.failed += 1;
                to_drop.push(id);
                continue;
            }
            if k > 0 {
                let truth = Quad(base[&id].0.map(|c| project(&warp, c)));
                interval.error_sum += r.corners.alignment_error(&truth);
                interval.tracked += 1;
            }
            if rng.unit() < 0.01 {
                to_drop.push(id);
            }
        }
        for id in &to_drop {
            pt.remove(*id).expect("remove");
            base.remove(id);
        }
        // New patches where they fit, until there are `patches`.
        let inv = warp.inverse();
        let mut tries = 0;
        while pt.len() < patches && tries < 4 * patches {
            tries += 1;
            let (x, y) = (8.0 + rng.unit() * (w - PATCH - 16.0), 8.0 + rng.unit() * (h - PATCH - 16.0));
            let q = Quad::from_rect(x, y, PATCH, PATCH);
            // (A textureless place is refused: try another.)
            if let Ok(id) = pt.add(&q) {
                base.insert(id, Quad(q.0.map(|c| project(&inv, c))));
            }
        }
        // Points: drop 1 % (the lost ones are gone already), detect up to `points`.
        let drop: Vec<_> = kp.ids().iter().copied().filter(|_| rng.unit() < 0.01).collect();
        for id in drop {
            kp.remove(id).expect("remove point");
        }
        if kp.len() < points {
            kp.detect(points - kp.len(), 7.0).expect("detect");
        }
        if k > 0 && k % every == 0 {
            let rss = rss_kib();
            let (pm, p90) = median_p90(&mut interval.patch_ms);
            let (qm, q90) = median_p90(&mut interval.point_ms);
            let (am, _) = median_p90(&mut interval.allocs);
            let amax = interval.allocs.iter().copied().fold(0.0, f64::max);
            println!(
                "{}",
                serde_json::json!({
                    "frame": k, "rss_kib": rss,
                    "patches_ms": {"median": pm, "p90": p90}, "points_ms": {"median": qm, "p90": q90},
                    "allocs_per_frame": {"median": am, "max": amax},
                    "patches": pt.len(), "points": kp.len(), "failed": interval.failed,
                    "mean_error_px": interval.error_sum / interval.tracked.max(1) as f64,
                })
            );
            if k >= warmup {
                rss_after_warmup.push(rss);
                medians.push(pm + qm);
            }
            interval = Interval::default();
        }
    }
    if let (Some(&first), true) = (rss_after_warmup.first(), medians.len() >= 3) {
        let (lo, hi) = rss_after_warmup.iter().fold((u64::MAX, 0), |(a, b), &r| (a.min(r), b.max(r)));
        let third = medians.len() / 3;
        let (head, _) = median_p90(&mut medians[..third].to_vec());
        let (tail, _) = median_p90(&mut medians[medians.len() - third..].to_vec());
        // Least squares over (interval index, median), per 1000 frames.
        let n = medians.len() as f64;
        let mx = (n - 1.0) / 2.0;
        let my = medians.iter().sum::<f64>() / n;
        let sxy: f64 = medians.iter().enumerate().map(|(i, y)| (i as f64 - mx) * (y - my)).sum();
        let sxx: f64 = (0..medians.len()).map(|i| (i as f64 - mx).powi(2)).sum();
        let slope = sxy / sxx * 1000.0 / every as f64;
        println!(
            "{}",
            serde_json::json!({
                "summary": true, "intervals": rss_after_warmup.len(),
                "rss_first_kib": first, "rss_min_kib": lo, "rss_max_kib": hi,
                "rss_range_pct": 100.0 * (hi - lo) as f64 / first as f64,
                "update_ms_first_third": head, "update_ms_last_third": tail, "last_over_first": tail / head,
                "slope_ms_per_1000_frames": slope,
            })
        );
    }
}
