//! The results of a batch do not depend on the SIMD path beyond rounding: 100 trackers (and 500
//! `klt` points) run on every path this CPU supports, and every path's results are set against
//! the scalar references'.
//!
//! The bounds: a tracker that converged on both paths (its last step under `ε = 1e-4` px) ends
//! within `ε` of the reference; one that stopped at the iteration limit (an ill-conditioned
//! box, still moving) within 0.05 px; `klt` points within 1e-5 px. Tracker corners cannot agree
//! to much better than 1e-4: the sample positions are `f32` image coordinates, whose resolution
//! is 3e-5 px at 256-512 px, and FMA, reciprocals and summation order move them by an ulp.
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

/// Corners of 100 trackers (10×10 boxes of 40 px on `gravel.png`) after one update on a warped
/// frame, with `cfg`.
fn batch_corners(cfg: &TrackerConfig, f0: &regtrack::Frame, f1: &regtrack::Frame) -> Vec<([f64; 8], bool)> {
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
            (r.corners.to_flat(), r.status == regtrack::TrackStatus::Converged)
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
    let configs = [
        TrackerConfig::default(),
        TrackerConfig { sm: SmKind::Fclk, ..Default::default() },
        TrackerConfig { sm: SmKind::Esm, am: AmKind::Ncc, ..Default::default() },
        TrackerConfig { sm: SmKind::Falk, ..Default::default() },
        TrackerConfig { sm: SmKind::Ialk, ..Default::default() },
    ];
    for cfg in &configs {
        set_active(Isa::Scalar).unwrap();
        let reference = batch_corners(cfg, &f0, &f1);
        for &isa in &paths[1..] {
            set_active(isa).unwrap();
            let got = batch_corners(cfg, &f0, &f1);
            let diffs: Vec<(f64, bool)> = got
                .iter()
                .zip(&reference)
                .map(|(a, b)| (a.0.iter().zip(&b.0).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max), a.1 && b.1))
                .collect();
            let worst = |converged: bool| diffs.iter().filter(|d| d.1 == converged).map(|d| d.0).fold(0.0, f64::max);
            let (wc, wn) = (worst(true), worst(false));
            let nc = diffs.iter().filter(|d| d.1).count();
            println!(
                "{} {} {isa}: worst corner difference {wc:.2e} px over the {nc} converged trackers, {wn:.2e} px over the others",
                cfg.sm, cfg.am
            );
            assert!(nc >= 50, "{} {} on {isa}: only {nc} trackers converged", cfg.sm, cfg.am);
            assert!(
                wc <= 1e-4,
                "{} {} on {isa}: converged corners differ from the scalar path by {wc:.3e} px",
                cfg.sm,
                cfg.am
            );
            assert!(wn <= 0.05, "{} {} on {isa}: corners differ from the scalar path by {wn:.3e} px", cfg.sm, cfg.am);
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
