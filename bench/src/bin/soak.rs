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
//! the tracked patches against the truth, their mean iterations per update). A last line
//! compares the intervals after warm-up (the first `--warmup` frames, default 200): the RSS
//! range relative to its first value, and of the intervals' median update times (patches +
//! points) the median over the first and over the last third, their ratio, and the
//! least-squares slope (ms per 1000 frames); and the same
//! thirds of the intervals' patches-over-points ratio (the points are a fixed workload, so the
//! ratio takes out the machine's changes of speed, which move both).
//!
//! Then the long-lived patch tracker against a fresh one on the next `--compare` frames
//! (default 100): the same patches at their current corners, alternating which goes first; the
//! median per-frame ratio of their `next_frame` times is the long run's own cost.
//!
//! `cargo run --release -p regtrack-bench --bin soak -- [--frames N] [--patches P] [--points Q]
//! [--every K] [--warmup W] [--seed S] [--tracker SPEC] [--compare K]` (defaults 3000, 10000,
//! 2000, 100, 200, 1, `iclk/ssd/homography,res=16`, 100). With `REGTRACK_TRACE_ALLOCS` set, each frame with more
//! allocations than the fewest so far prints their sizes to stderr, and with
//! `REGTRACK_TRACE_SIZE=N` as well every allocation of N bytes its backtrace.
use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use regtrack::composite::{PatchId, PatchTracks};
use regtrack::geometry::project;
use regtrack::glam::DMat3;
use regtrack::points::{KltConfig, PointTracks};
use regtrack::rng::{seeded, uniform};
use regtrack::synth::FrameStream;
use regtrack::{Plane, Quad, SsmKind};
use regtrack_bench::quantile;
use regtrack_e2e::fixture;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

/// With `REGTRACK_TRACE_ALLOCS` set, the sizes of the first [`SIZES`] allocations of each
/// frame's two calls are kept (without allocating) and printed for every frame with more
/// allocations than the fewest seen.
static TRACE: AtomicBool = AtomicBool::new(false);
const SIZES: usize = 64;
static SIZE_OF: [AtomicUsize; SIZES] = [const { AtomicUsize::new(0) }; SIZES];

/// With `REGTRACK_TRACE_SIZE=N` too, every allocation of `N` bytes prints its backtrace
/// (`BACKTRACING` keeps the backtrace's own allocations out).
static TRACE_SIZE: AtomicUsize = AtomicUsize::new(usize::MAX);
static BACKTRACING: AtomicBool = AtomicBool::new(false);

fn count(size: usize) {
    let k = ALLOCS.fetch_add(1, Ordering::Relaxed);
    if TRACE.load(Ordering::Relaxed) {
        SIZE_OF[k % SIZES].store(size, Ordering::Relaxed);
        if size == TRACE_SIZE.load(Ordering::Relaxed) && !BACKTRACING.swap(true, Ordering::SeqCst) {
            eprintln!("allocation of {size} bytes:\n{}", std::backtrace::Backtrace::force_capture());
            BACKTRACING.store(false, Ordering::SeqCst);
        }
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count(l.size());
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count(n);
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
    /// Iterations of the tracked patches' updates (the work per update: the walk changes it).
    iterations: u64,
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut patches, mut points, mut every, mut warmup, mut seed) = (3000, 10_000, 2000, 100, 200, 1u64);
    let mut compare = 100usize;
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
            "--compare" => compare = value("--compare").parse().expect("--compare K"),
            s => panic!("unknown argument {s}"),
        }
    }
    let src = scene();
    let (w, h) = (src.width() as f64, src.height() as f64);
    let object = Quad::from_rect(0.25 * w, 0.25 * h, 0.5 * w, 0.5 * h);
    let mut stream = FrameStream::new(&src, &object, SsmKind::Homography, 0.5, frames + compare + 1, seed, None)
        .and_then(FrameStream::random_walk)
        .expect("the walk");
    // The drops and the new patches' places.
    let mut rng = seeded(seed);
    let mut pt = PatchTracks::new(tracker.parse().expect("--tracker")).expect("tracker");
    let mut kp = PointTracks::new(KltConfig::default()).expect("klt");
    // Each patch's corners carried back to the scene (frame 0's coordinates).
    let mut base: HashMap<PatchId, Quad> = HashMap::new();
    let mut interval = Interval::default();
    let mut rss_after_warmup: Vec<u64> = Vec::new();
    let mut medians: Vec<f64> = Vec::new();
    // Per interval, the patches' median over the points': the points are a fixed workload, so
    // the ratio takes out the shared VM's changes of speed, which move both.
    let mut ratios: Vec<f64> = Vec::new();
    let mut to_drop: Vec<PatchId> = Vec::new();
    let mut fewest = usize::MAX;
    TRACE.store(std::env::var_os("REGTRACK_TRACE_ALLOCS").is_some(), Ordering::Relaxed);
    if let Some(n) = std::env::var("REGTRACK_TRACE_SIZE").ok().and_then(|v| v.parse().ok()) {
        TRACE_SIZE.store(n, Ordering::Relaxed);
    }
    for (k, f) in stream.by_ref().take(frames).enumerate() {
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
            fewest = fewest.min(a1 - a0);
            if TRACE.load(Ordering::Relaxed) && a1 - a0 > fewest {
                let sizes: Vec<usize> =
                    (a0..a1.min(a0 + SIZES)).map(|i| SIZE_OF[i % SIZES].load(Ordering::Relaxed)).collect();
                eprintln!("frame {k}: {} allocations, sizes {sizes:?}", a1 - a0);
            }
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
                interval.iterations += u64::from(r.iterations);
            }
            if uniform(&mut rng) < 0.01 {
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
            let (x, y) = (8.0 + uniform(&mut rng) * (w - PATCH - 16.0), 8.0 + uniform(&mut rng) * (h - PATCH - 16.0));
            let q = Quad::from_rect(x, y, PATCH, PATCH);
            // (A textureless place is refused: try another.)
            if let Ok(id) = pt.add(&q) {
                base.insert(id, Quad(q.0.map(|c| project(&inv, c))));
            }
        }
        // Points: drop 1 % (the lost ones are gone already), detect up to `points`.
        let drop: Vec<_> = kp.ids().iter().copied().filter(|_| uniform(&mut rng) < 0.01).collect();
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
                    "mean_iterations": interval.iterations as f64 / interval.tracked.max(1) as f64,
                })
            );
            if k >= warmup {
                rss_after_warmup.push(rss);
                medians.push(pm + qm);
                ratios.push(pm / qm);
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
        let (ratio_head, _) = median_p90(&mut ratios[..third].to_vec());
        let (ratio_tail, _) = median_p90(&mut ratios[ratios.len() - third..].to_vec());
        println!(
            "{}",
            serde_json::json!({
                "summary": true, "intervals": rss_after_warmup.len(),
                "rss_first_kib": first, "rss_min_kib": lo, "rss_max_kib": hi,
                "rss_range_pct": 100.0 * (hi - lo) as f64 / first as f64,
                "update_ms_first_third": head, "update_ms_last_third": tail, "last_over_first": tail / head,
                "slope_ms_per_1000_frames": slope,
                "patches_over_points_first_third": ratio_head, "patches_over_points_last_third": ratio_tail,
            })
        );
    }

    // The long-lived tracker against a fresh one: a new `PatchTracks` gets the same patches at
    // their current corners, and both track the next `compare` frames, alternating which goes
    // first. Work and machine are the same for both, so a ratio above 1 is the long run's own
    // cost (scattered slots, fragmented memory), what the interval medians above cannot tell
    // from the walk's changing work and the shared VM's changing speed.
    if compare > 0 {
        let first = stream.next().expect("the comparison's first frame").expect("frame").frame;
        pt.next_frame(first.clone()).expect("patch frame");
        let mut fresh = PatchTracks::new(tracker.parse().expect("--tracker")).expect("tracker");
        fresh.next_frame(first).expect("patch frame");
        let live: Vec<Quad> = pt.results().filter(|(_, r)| r.status.is_ok()).map(|(_, r)| r.corners).collect();
        for q in &live {
            let _ = fresh.add(q);
        }
        let (mut old_ms, mut new_ms, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
        let (mut old_it, mut new_it) = (0u64, 0u64);
        for (k, f) in stream.enumerate() {
            let f = f.expect("frame").frame;
            let time = |t: &mut PatchTracks, frame: Plane| {
                let t0 = Instant::now();
                t.next_frame(frame).expect("patch frame");
                1e3 * t0.elapsed().as_secs_f64()
            };
            let (a, b) = if k % 2 == 0 {
                let a = time(&mut pt, f.clone());
                (a, time(&mut fresh, f))
            } else {
                let b = time(&mut fresh, f.clone());
                (time(&mut pt, f), b)
            };
            old_ms.push(a);
            new_ms.push(b);
            ratio.push(a / b);
            old_it += pt.results().map(|(_, r)| u64::from(r.iterations)).sum::<u64>();
            new_it += fresh.results().map(|(_, r)| u64::from(r.iterations)).sum::<u64>();
        }
        let ((om, _), (nm, _), (rm, _)) = (median_p90(&mut old_ms), median_p90(&mut new_ms), median_p90(&mut ratio));
        let per = |it: u64, t: &PatchTracks| it as f64 / (old_ms.len().max(1) * t.len().max(1)) as f64;
        println!(
            "{}",
            serde_json::json!({
                "comparison": true, "frames": old_ms.len(), "patches_long_lived": pt.len(), "patches_fresh": fresh.len(),
                "long_lived_ms_median": om, "fresh_ms_median": nm, "long_lived_over_fresh_median": rm,
                "iterations_per_patch_long_lived": per(old_it, &pt), "iterations_per_patch_fresh": per(new_it, &fresh),
            })
        );
    }
}
