//! Steady state allocates nothing on the paths `no_alloc.rs` cannot see: rayon's worker
//! threads (the default `Par::Rayon`), the composites (grids, cascades, parallel and stochastic
//! trackers, pyramids) and the front ends (`PatchTracks` with its appearance check,
//! `PointTracks`), on frames that change every update. Every thread's allocations are counted,
//! so this test is a plain `main` without libtest's threads
//! (`cargo test --release -p regtrack-e2e --test no_alloc_parallel`).
//!
//! What it asserts:
//! * run inside a rayon pool (`ThreadPool::install`, as a front end's tracking thread would),
//!   the batch and every kind of composite allocate nothing;
//! * run from a thread outside the pool, the only allocations are rayon's: its injector queue
//!   takes a 1,520-byte block per 63 jobs sent into the pool (crossbeam's `Injector`), one job
//!   per parallel loop, so at most one block per several updates;
//! * the front ends, fed a new frame every update, allocate only that frame's own buffers (the
//!   frame set, its smoothed image and gradients, the pyramids): as many with 1 patch as with 6
//!   (and with 300, whose appearance check runs on the pool's threads), the same every frame,
//!   and for `esm/ncc/homography` exactly what making the frame set and its gradients
//!   allocates; `PointTracks` allocates nothing.
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use regtrack::composite::{CompositeBatch, FrameSet, PatchTracks};
use regtrack::points::{KltConfig, PointTracks};
use regtrack::{AmKind, Par, Plane, Quad, SmKind, TrackerBatch, TrackerConfig};
use regtrack_e2e::{frame, shifted_frames, KINDS_OF_TRACKER};

struct Counting;

/// All allocations, and those of another size than rayon's injector block.
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static NOT_RAYON: AtomicUsize = AtomicUsize::new(0);

/// The size of a block of rayon's injector queue (crossbeam-deque's `Injector<JobRef>`: 63
/// slots of a 16-byte job and an 8-byte state, and the next pointer) on 64-bit targets.
const INJECTOR_BLOCK: usize = 63 * 24 + 8;

/// With `REGTRACK_TRACE_ALLOCS` set, every counted allocation prints its backtrace (to find
/// one this test reports); `TRACING` guards against the backtrace's own allocations.
static TRACE: AtomicBool = AtomicBool::new(false);
static TRACING: AtomicBool = AtomicBool::new(false);
static COUNTING: AtomicBool = AtomicBool::new(false);

fn count(size: usize) {
    ALLOCS.fetch_add(1, Ordering::Relaxed);
    if size != INJECTOR_BLOCK {
        NOT_RAYON.fetch_add(1, Ordering::Relaxed);
    }
    if TRACE.load(Ordering::Relaxed) && COUNTING.load(Ordering::Relaxed) && !TRACING.swap(true, Ordering::SeqCst) {
        eprintln!("allocation of {size} bytes:\n{}", std::backtrace::Backtrace::force_capture());
        TRACING.store(false, Ordering::SeqCst);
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

/// The template tracker of the many-patch check.
const SPEC: &str = "iclk/ssd/affine,res=30";

fn boxes(n: usize) -> Vec<Quad> {
    // (More than 36 repeat the places.)
    (0..n)
        .map(|k| Quad::from_rect(40.0 + 30.0 * (k % 6) as f64, 40.0 + 25.0 * (k / 6 % 6) as f64, 70.0, 60.0))
        .collect()
}

/// Allocations (all, and not rayon's) of `steps` calls of `step` after `warm` calls.
fn steady(warm: usize, steps: usize, mut step: impl FnMut(usize)) -> (usize, usize) {
    (0..warm).for_each(&mut step);
    let (a, b) = (ALLOCS.load(Ordering::SeqCst), NOT_RAYON.load(Ordering::SeqCst));
    COUNTING.store(true, Ordering::SeqCst);
    (warm..warm + steps).for_each(&mut step);
    COUNTING.store(false, Ordering::SeqCst);
    (ALLOCS.load(Ordering::SeqCst) - a, NOT_RAYON.load(Ordering::SeqCst) - b)
}

/// Steady-state updates of the template trackers' batch (rayon) and of every kind of
/// composite on prepared frame sets: (name, allocations, not rayon's) per configuration.
fn batches(planes: &[Plane]) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new();
    let frames: Vec<_> = planes.iter().map(frame).collect();
    for cfg in [TrackerConfig::default(), TrackerConfig { sm: SmKind::Esm, am: AmKind::Mi, ..Default::default() }] {
        let mut b = TrackerBatch::new(TrackerConfig { par: Par::Rayon, ..cfg.clone() }).unwrap();
        let ids: Vec<_> = boxes(12).iter().map(|q| b.add(&frames[0], q).unwrap()).collect();
        let (n, other) = steady(8, 40, |k| {
            b.update(&frames[k % 4]).unwrap();
            for &id in &ids {
                std::hint::black_box(b.result(id).unwrap());
            }
        });
        out.push((format!("TrackerBatch {:?} + {:?}", cfg.sm, cfg.am), n, other));
    }
    let sets: Vec<FrameSet> = planes.iter().cloned().map(FrameSet::new).collect();
    for spec in KINDS_OF_TRACKER {
        let mut b = CompositeBatch::new(spec.parse().unwrap()).unwrap();
        let ids: Vec<_> = boxes(6).iter().map(|q| b.add(&sets[0], q).unwrap()).collect();
        // (Reading the results counts too.)
        let (n, other) = steady(8, 40, |k| {
            b.update(&sets[k % 4]).unwrap();
            for &id in &ids {
                std::hint::black_box(b.result(id).unwrap());
            }
        });
        out.push((format!("CompositeBatch {spec}"), n, other));
    }
    out
}

/// Allocations per frame of `PatchTracks` of `spec` with `patches` patches, over 40 new frames
/// (made before counting) after 8; each must be the same.
fn patch_tracks_per_frame(spec: &str, patches: usize, planes: &[Plane]) -> Vec<usize> {
    let mut t = PatchTracks::new(spec.parse().unwrap()).unwrap();
    t.next_frame(planes[0].clone()).unwrap();
    for q in boxes(patches) {
        t.add(&q).unwrap();
    }
    let mut fresh: Vec<Option<Plane>> = (0..48).map(|k| Some(planes[k % 4].clone())).collect();
    let mut per_frame = Vec::with_capacity(fresh.len());
    for (k, p) in fresh.iter_mut().enumerate() {
        let before = ALLOCS.load(Ordering::SeqCst);
        COUNTING.store(k >= 8, Ordering::SeqCst);
        t.next_frame(p.take().unwrap()).unwrap();
        COUNTING.store(false, Ordering::SeqCst);
        if k >= 8 {
            per_frame.push(ALLOCS.load(Ordering::SeqCst) - before);
        }
    }
    per_frame
}

fn main() {
    TRACE.store(std::env::var_os("REGTRACK_TRACE_ALLOCS").is_some(), Ordering::SeqCst);
    let planes = shifted_frames("coins.png");
    let mut failures = Vec::new();
    let mut check = |what: String, ok: bool| {
        println!("{} {what}", if ok { "ok  " } else { "FAIL" });
        if !ok {
            failures.push(what);
        }
    };

    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    for (name, n, _) in pool.install(|| batches(&planes)) {
        check(format!("{name}, inside the pool: {n} allocations in 40 updates"), n == 0);
    }
    // Every worker of the global pool started and ran a job before anything is counted: a
    // worker that starts late (a loaded machine) allocates its deque and crossbeam's epoch
    // handle on its thread, and was counted in the first batch's updates.
    rayon::broadcast(|_| ());
    for (name, n, other) in batches(&planes) {
        check(
            format!("{name}, outside the pool: {n} allocations in 40 updates, {other} not rayon's injector blocks"),
            other == 0 && n <= 10,
        );
    }

    pool.install(|| {
        for spec in KINDS_OF_TRACKER {
            let (one, six) = (patch_tracks_per_frame(spec, 1, &planes), patch_tracks_per_frame(spec, 6, &planes));
            let steady = six.iter().all(|&n| n == six[0]) && one == six;
            check(format!("PatchTracks {spec}: {} allocations per frame with 1 patch and with 6", six[0]), steady);
            if !steady {
                println!("{one:?}\n{six:?}");
            }
        }
        // With 300 patches the appearance check runs on the pool's threads (from 256), as
        // allocation-free as on one.
        let (six, many) = (patch_tracks_per_frame(SPEC, 6, &planes), patch_tracks_per_frame(SPEC, 300, &planes));
        check(format!("PatchTracks {SPEC}: {} allocations per frame with 300 patches", many[0]), many == six);
        // For a single template tracker they are exactly the frame's own.
        let per_frame = patch_tracks_per_frame("esm/ncc/homography", 6, &planes);
        let mut fresh: Vec<Option<Plane>> = (0..8).map(|k| Some(planes[k % 4].clone())).collect();
        let (frame_own, _) = steady(0, 8, |k| {
            let set = FrameSet::new(fresh[k].take().unwrap());
            std::hint::black_box(set.frame().gradients_of(0));
        });
        check(
            format!("PatchTracks esm/ncc/homography: {} per frame, making the frame {}", per_frame[0], frame_own / 8),
            frame_own % 8 == 0 && per_frame[0] == frame_own / 8,
        );

        let mut t = PointTracks::new(KltConfig::default()).unwrap();
        t.next_frame(planes[0].clone()).unwrap();
        t.detect(300, 7.0).unwrap();
        let mut fresh: Vec<Option<Plane>> = (0..48).map(|k| Some(planes[k % 4].clone())).collect();
        let (n, _) = steady(8, 40, |k| t.next_frame(fresh[k].take().unwrap()).unwrap());
        check(format!("PointTracks: {n} allocations in 40 frames ({} points alive)", t.len()), n == 0 && t.len() > 200);
    });

    if !failures.is_empty() {
        eprintln!("{} failed: {failures:#?}", failures.len());
        std::process::exit(1);
    }
}
