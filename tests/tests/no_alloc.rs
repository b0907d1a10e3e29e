//! Steady-state frames allocate nothing: a sequential batch update runs under a counting
//! allocator and must not allocate after warm-up.
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use regtrack::{AmKind, IlmKind, Par, Quad, SsmKind, TrackerBatch, TrackerConfig};
use regtrack_e2e::{frame, shifted_frames};

struct Counting;

thread_local! {
    /// Allocations made by this thread. Only the test's own thread is counted: the batch runs
    /// with `Par::Seq` on it, and other threads (libtest's main thread prints "has been running
    /// for over 60 seconds" on a slow machine, which allocates) must not count.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// 20 steady-state batch updates with `cfg` (5 rounds of the 4 frames) must not allocate:
/// an allocation per update, per frame or per round shows in the first rounds already (the
/// count is exact), so more rounds only cost time (25 rounds made this test take 117 s of CI
/// on the dispatched path and 366 s on the scalar one).
fn check(cfg: TrackerConfig, frames: &[regtrack::Frame]) {
    let mut batch = TrackerBatch::new(TrackerConfig { par: Par::Seq, ..cfg.clone() }).unwrap();
    for k in 0..12 {
        let (x, y) = (40.0 + 25.0 * (k % 4) as f64, 40.0 + 60.0 * (k / 4) as f64);
        batch.add(&frames[0], &Quad::from_rect(x, y, 80.0, 70.0)).unwrap();
    }
    // One warm-up pass: a frame computes its image gradients (which the forward search
    // methods sample) on first use; that is per-frame preprocessing, like the smoothing done
    // when the frame is built, not per-tracker work.
    for f in frames {
        batch.update(f).unwrap();
    }
    let before = allocs();
    for _ in 0..5 {
        for f in frames {
            batch.update(f).unwrap();
        }
    }
    let n = allocs() - before;
    assert_eq!(n, 0, "{n} allocations in 20 steady-state batch updates with {cfg:?}");
}

#[test]
fn batch_updates_do_not_allocate() {
    let warped = shifted_frames("coins.png");
    let gray: Vec<_> = warped.iter().map(frame).collect();
    let rgb: Vec<_> = warped
        .iter()
        .map(|p| regtrack::Frame::new_rgb(&[p.clone(), p.clone(), p.clone()], Some(&Default::default())).unwrap())
        .collect();
    for am in
        [AmKind::Ssd, AmKind::Ncc, AmKind::Ssim, AmKind::Spss, AmKind::Riu, AmKind::Scv, AmKind::Rscv, AmKind::Lscv]
    {
        check(TrackerConfig { am, ..Default::default() }, &gray);
    }
    // (LSCV's blending weights are made once per thread and grid, in the warm-up pass.)
    check(TrackerConfig { sm: regtrack::SmKind::Esm, am: AmKind::Lscv, rgb: true, ..Default::default() }, &rgb);
    check(TrackerConfig { sm: regtrack::SmKind::Fclk, am: AmKind::Rscv, lm: true, ..Default::default() }, &gray);
    // (MI's, CCRE's, KLD's and LKLD's scratch is made once per thread, for the largest patch,
    // in the warm-up pass; LKLD's cells once per grid.)
    for sm in [regtrack::SmKind::Iclk, regtrack::SmKind::Fclk, regtrack::SmKind::Esm] {
        for am in [AmKind::Mi, AmKind::Ccre, AmKind::Kld, AmKind::Lkld] {
            check(TrackerConfig { sm, am, lm: true, ..Default::default() }, &gray);
        }
    }
    check(TrackerConfig { am: AmKind::Mi, rgb: true, ..Default::default() }, &rgb);
    check(TrackerConfig { sm: regtrack::SmKind::Esm, am: AmKind::Ccre, rgb: true, ..Default::default() }, &rgb);
    check(TrackerConfig { sm: regtrack::SmKind::Fclk, am: AmKind::Lkld, rgb: true, ..Default::default() }, &rgb);
    check(TrackerConfig { ilm: Some(IlmKind::Rbf), ..Default::default() }, &gray);
    check(TrackerConfig { ssm: SsmKind::Sl3, ..Default::default() }, &gray);
    check(TrackerConfig { lm: true, ..Default::default() }, &gray);
    for sm in [regtrack::SmKind::Falk, regtrack::SmKind::Ialk, regtrack::SmKind::Fclk, regtrack::SmKind::Esm] {
        check(TrackerConfig { sm, lm: true, am: AmKind::Ncc, ..Default::default() }, &gray);
    }
    check(TrackerConfig { sm: regtrack::SmKind::Esm, am: AmKind::Ssim, rgb: true, ..Default::default() }, &rgb);
    check(TrackerConfig { sm: regtrack::SmKind::Esm, am: AmKind::Ngf, lm: true, ..Default::default() }, &gray);
    check(TrackerConfig { am: AmKind::Ngf, lm: true, ..Default::default() }, &gray);
    check(TrackerConfig { am: AmKind::Ncc, rgb: true, ..Default::default() }, &rgb);
    // Sums of models (the second term's gradient lane is made once per thread).
    for sm in [regtrack::SmKind::Iclk, regtrack::SmKind::Fclk, regtrack::SmKind::Esm] {
        check(TrackerConfig { sm, lm: true, ..Default::default() }.with_sum(AmKind::Ssd, AmKind::Ncc), &gray);
        check(TrackerConfig { sm, ..Default::default() }.with_sum(AmKind::Zncc, AmKind::Mi), &gray);
    }
    check(
        TrackerConfig { sm: regtrack::SmKind::Fclk, rgb: true, ..Default::default() }
            .with_sum(AmKind::Ssim, AmKind::Lkld),
        &rgb,
    );
}

/// Point tracking in steady state allocates nothing: the two pyramids rebuilt around the
/// points every frame, the points tracked there and back (forward-backward check) with and
/// without shared coarse levels, in one run and in runs of one object each.
#[test]
fn point_tracking_does_not_allocate() {
    use regtrack::glam::DVec2;
    use regtrack::points::{KltConfig, PointPyramid, PointResult, PointTracker};
    let frames = shifted_frames("coins.png");
    let points: Vec<DVec2> =
        (0..200).map(|i| DVec2::new(60.0 + 9.0 * (i % 20) as f64, 50.0 + 11.0 * (i / 20) as f64)).collect();
    let mut out = vec![PointResult::BLANK; points.len()];
    for (shared, fb, group) in [(0, None, 0), (2, None, 0), (2, Some(1.0), 100), (3, Some(1.0), 0)] {
        let cfg =
            KltConfig { window: 25, shared_levels: shared, fb_threshold: fb, par: Par::Seq, ..Default::default() };
        let mut tracker = PointTracker::new(cfg).unwrap();
        let (mut prev, mut next) = (PointPyramid::default(), PointPyramid::default());
        let mut step = |k: usize, prev: &mut PointPyramid, next: &mut PointPyramid| {
            prev.rebuild_around(&frames[k % 4], &cfg, &points, 32.0);
            next.rebuild_around(&frames[(k + 1) % 4], &cfg, &points, 32.0);
            tracker.track_groups_into(prev, next, &points, None, group, &mut out).unwrap();
        };
        for k in 0..4 {
            step(k, &mut prev, &mut next);
        }
        let before = allocs();
        for k in 0..40 {
            step(k, &mut prev, &mut next);
        }
        let n = allocs() - before;
        assert_eq!(n, 0, "{n} allocations in 40 steady-state point-tracking steps with {cfg:?}, runs of {group}");
        assert!(out.iter().filter(|r| r.status.is_ok()).count() > 150, "shared {shared}: {:?}", out[0]);
    }
}

/// Allocations of `step` over `rounds` passes of `frames`, after one warm-up pass.
fn steady_allocations(frames: &[regtrack::Frame], rounds: usize, mut step: impl FnMut(&regtrack::Frame)) -> usize {
    frames.iter().for_each(&mut step);
    let before = allocs();
    (0..rounds).for_each(|_| frames.iter().for_each(&mut step));
    allocs() - before
}

/// The nearest-neighbour search in steady state allocates nothing with the exact scan, the
/// k-means tree and GNN (the patch, the feature, the query and the search's heap are grown once);
/// the kd-tree allocates kiddo's candidate heap (its result vector) on every query. For the models
/// whose distance is the model itself (SSIM, MI, the SCV family, ...) `Am::distance`, the `f64`
/// reference, builds its histograms for every pair it compares: those allocate (ARCHITECTURE).
#[test]
fn nearest_neighbour_updates_do_not_allocate() {
    use regtrack::stochastic::{NearestNeighbour, NnConfig, NnIndex};
    let frames: Vec<regtrack::Frame> = shifted_frames("coins.png").iter().map(frame).collect();
    for (index, per_update) in [(NnIndex::Exact, 0), (NnIndex::K_MEANS, 0), (NnIndex::GNN, 0), (NnIndex::KD_TREE, 1)] {
        for am in [AmKind::Ssd, AmKind::Ncc, AmKind::Sad] {
            let cfg = NnConfig { samples: 300, index, par: Par::Seq, ..NnConfig::new(am, SsmKind::Homography) };
            let mut t = NearestNeighbour::new(cfg).unwrap();
            t.initialize(&frames[0], &Quad::from_rect(90.0, 70.0, 110.0, 100.0)).unwrap();
            let n = steady_allocations(&frames, 5, |f| {
                t.update(f).unwrap();
            });
            assert_eq!(n, 20 * per_update, "{n} allocations in 20 steady-state updates of NN {index} with {am}");
        }
    }
}

/// The particle filter in steady state allocates nothing: the moves (the samplers' fits, the
/// AR(1) step), the evaluation's scratch, the mixture's weights, the estimate and the
/// resampling all reuse their buffers; with the default `N_hom(mix)` and the max-weight
/// estimate, and with `N_sl3(mix)` on SL3 and the Lie-group mean.
#[test]
fn particle_filter_updates_do_not_allocate() {
    use regtrack::stochastic::{ParticleFilter, PfConfig, PfEstimate};
    let frames: Vec<regtrack::Frame> = shifted_frames("coins.png").iter().map(frame).collect();
    let hom = PfConfig { particles: 100, par: Par::Seq, ..PfConfig::new(AmKind::Ssd, SsmKind::Homography) };
    let sl3 = PfConfig {
        estimate: PfEstimate::Mean,
        ..PfConfig { ssm: SsmKind::Sl3, ..PfConfig::new(AmKind::Ssd, SsmKind::Sl3) }
    };
    for cfg in [hom, PfConfig { particles: 100, par: Par::Seq, ..sl3 }] {
        let mut t = ParticleFilter::new(cfg.clone()).unwrap();
        t.initialize(&frames[0], &Quad::from_rect(90.0, 70.0, 110.0, 100.0)).unwrap();
        let n = steady_allocations(&frames, 3, |f| {
            t.update(f).unwrap();
        });
        assert_eq!(n, 0, "{n} allocations in 12 steady-state updates of the particle filter with {cfg:?}");
    }
}
