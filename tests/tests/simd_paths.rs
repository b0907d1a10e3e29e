//! The results of a batch do not depend on the SIMD path beyond rounding: 100 trackers (and 500
//! `klt` points) run on every path this CPU supports, and every path's results are set against
//! the scalar references'.
//!
//! The bounds: a tracker that converged on both paths at the same iteration ends within
//! 1e-5 px of the reference; one that converged at different iterations (one path took one more
//! step, below the stopping threshold `ε = 1e-4` px) within `ε`; one that stopped at the
//! iteration limit (an ill-conditioned box, still moving) within 0.05 px; `klt` points within
//! 1e-5 px. The 1e-5 needs the patches' points relative to an integer pixel of the patch
//! (`PatchOrigin`): in image coordinates their `f32` resolution is 3e-5 px at 256-512 px, and
//! the fixed points of the paths, which round differently, were up to 6e-5 px apart.
//!
//! This file holds one test, so forcing the process-wide path (`regtrack::simd::set_active`)
//! cannot race with another test.
use regtrack::geometry::mat3_from_rows;
use regtrack::points::{KltConfig, PointPyramid, PointResult, PointTracker};
use regtrack::simd::{set_active, Isa};
use regtrack::synth::warp_image;
use regtrack::DVec2;
use regtrack::{AmKind, Par, Quad, SmKind, TrackerBatch, TrackerConfig};
use regtrack_e2e::{fixture, frame};

/// Corners, "converged", iterations.
type Outcome = ([f64; 8], bool, u32);

/// Corners of 100 trackers (10×10 boxes of 40 px on `gravel.png`) after one update on a warped
/// frame, with `cfg`.
fn batch_corners(cfg: &TrackerConfig, f0: &regtrack::Frame, f1: &regtrack::Frame) -> Vec<Outcome> {
    let mut batch = TrackerBatch::new(TrackerConfig { par: Par::Seq, ..cfg.clone() }).unwrap();
    let ids: Vec<_> = (0..100)
        .map(|k| {
            let (x, y) = (40.0 + 42.0 * (k % 10) as f64, 40.0 + 42.0 * (k / 10) as f64);
            batch.add(f0, &Quad::from_rect(x, y, 40.0, 40.0)).unwrap()
        })
        .collect();
    batch.update(f1).unwrap();
    ids.iter()
        .map(|&id| {
            let r = batch.result(id).unwrap();
            (r.corners.to_flat(), r.status == regtrack::TrackStatus::Converged, r.iterations)
        })
        .collect()
}

#[test]
fn every_path_gives_the_scalar_results() {
    let src = fixture("gravel.png");
    let warp = mat3_from_rows([1.01, 0.01, 1.3, -0.008, 0.995, -0.9, 1e-5, -2e-5, 1.0]);
    let (f0, f1) = (frame(&src), frame(&warp_image(&src, &warp)));
    let paths = Isa::supported();
    println!("paths: {paths:?}");
    let methods = [
        TrackerConfig::default(),
        TrackerConfig { sm: SmKind::Fclk, ..Default::default() },
        TrackerConfig { sm: SmKind::Esm, am: AmKind::Ncc, ..Default::default() },
        TrackerConfig { sm: SmKind::Falk, ..Default::default() },
        TrackerConfig { sm: SmKind::Ialk, ..Default::default() },
    ];
    for cfg in &methods {
        set_active(Isa::Scalar).unwrap();
        let reference = batch_corners(cfg, &f0, &f1);
        for &isa in &paths[1..] {
            set_active(isa).unwrap();
            let got = batch_corners(cfg, &f0, &f1);
            // (difference, class): 0 converged at the same iteration, 1 at different ones, 2 not.
            let diffs: Vec<(f64, usize)> = got
                .iter()
                .zip(&reference)
                .map(|(a, b)| {
                    let d = a.0.iter().zip(&b.0).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
                    (
                        d,
                        if !(a.1 && b.1) {
                            2
                        } else if a.2 == b.2 {
                            0
                        } else {
                            1
                        },
                    )
                })
                .collect();
            let worst = |class| diffs.iter().filter(|d| d.1 == class).map(|d| d.0).fold(0.0, f64::max);
            let count = |class| diffs.iter().filter(|d| d.1 == class).count();
            let what = format!("{} {} (ε {:e}) on {isa}", cfg.sm, cfg.am, cfg.epsilon);
            println!(
                "{what}: worst corner difference {:.2e} px over the {} trackers converged at the same iteration, \
                 {:.2e} px over the {} at different ones, {:.2e} px over the {} others",
                worst(0),
                count(0),
                worst(1),
                count(1),
                worst(2),
                count(2)
            );
            assert!(count(0) + count(1) >= 50, "{what}: only {} trackers converged", count(0) + count(1));
            assert!(worst(0) <= 1e-5, "{what}: converged corners differ from the scalar path by {:.3e} px", worst(0));
            assert!(worst(1) <= cfg.epsilon, "{what}: converged corners differ by {:.3e} px", worst(1));
            assert!(worst(2) <= 0.05, "{what}: corners differ from the scalar path by {:.3e} px", worst(2));
        }
    }
    // The point tracker: 500 points on a grid.
    let cfg = KltConfig::default();
    let pts: Vec<DVec2> =
        (0..500).map(|k| DVec2::new(30.3 + 18.0 * (k % 25) as f64, 30.6 + 22.0 * (k / 25) as f64)).collect();
    let run = |isa: Isa| {
        set_active(isa).unwrap();
        let mut tracker = PointTracker::new(cfg).unwrap();
        let (p0, p1) = (PointPyramid::new(f0.image(), &cfg), PointPyramid::new(f1.image(), &cfg));
        let blank = PointResult {
            position: DVec2::ZERO,
            status: regtrack::points::PointStatus::Converged,
            iterations: 0,
            residual: 0.0,
            correlation: 0.0,
            min_eigen: 0.0,
            fb_error: 0.0,
        };
        let mut out = vec![blank; pts.len()];
        tracker.track_into(&p0, &p1, &pts, None, &mut out).unwrap();
        out
    };
    let reference = run(Isa::Scalar);
    for &isa in &paths[1..] {
        let got = run(isa);
        let worst =
            got.iter().zip(&reference).map(|(a, b)| (a.position - b.position).abs().max_element()).fold(0.0, f64::max);
        println!("klt {isa}: worst point difference {worst:.2e} px");
        assert!(worst <= 1e-5, "klt on {isa}: points differ from the scalar path by {worst:.3e} px");
    }
    set_active(Isa::detect()).unwrap();
}
