//! Composite tests: grid trackers on known warps of real images, with and without an occluder.
use glam::{DMat3, DVec2};

use super::*;
use crate::batch::{Failure, TrackStatus};
use crate::config::{Par, SmKind, TrackerConfig};
use crate::geometry::{mat3_from_rows, project, Quad};
use crate::image::{load_gray, Plane};
use crate::points::PointStatus;
use crate::ssm::estimate::{RobustMethod, RobustParams};
use crate::ssm::SsmKind;
use crate::synth::warp_image;

fn fixture(name: &str) -> Plane {
    load_gray(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/images").join(name)).unwrap()
}

/// The object of these tests on the 512 × 512 fixtures.
fn object() -> Quad {
    Quad::from_rect(150.0, 170.0, 220.0, 180.0)
}

/// A pixel-space warp of `kind` moving the object by 4-9 px.
fn warp_of(kind: SsmKind) -> DMat3 {
    let about = |m: DMat3| {
        // m about the object's centre.
        let c = object().centroid();
        let t = mat3_from_rows([1.0, 0.0, c.x, 0.0, 1.0, c.y, 0.0, 0.0, 1.0]);
        t * m * t.inverse()
    };
    match kind {
        SsmKind::Translation => mat3_from_rows([1.0, 0.0, 6.5, 0.0, 1.0, -4.25, 0.0, 0.0, 1.0]),
        SsmKind::Similitude => {
            let (s, a) = (1.03, 0.03f64);
            about(mat3_from_rows([s * a.cos(), -s * a.sin(), 5.0, s * a.sin(), s * a.cos(), 3.0, 0.0, 0.0, 1.0]))
        }
        SsmKind::Affine => about(mat3_from_rows([1.03, 0.02, -4.0, -0.025, 0.98, 5.0, 0.0, 0.0, 1.0])),
        _ => about(mat3_from_rows([1.02, 0.015, 4.0, -0.01, 0.99, -5.0, 5e-5, -4e-5, 1.0])),
    }
}

fn moved(q: &Quad, g: &DMat3) -> Quad {
    Quad(q.0.map(|c| project(g, c)))
}

/// Tracks `object()` from `a` into `b` with `cfg`; returns the result and the inlier mask.
fn track_once(cfg: &GridConfig, a: &Plane, b: &Plane) -> (crate::batch::TrackResult, Vec<bool>) {
    let mut grids = GridBatch::new(cfg.clone()).unwrap();
    let id = grids.add(&FrameSet::new(a.clone()), &object()).unwrap();
    grids.update(&FrameSet::new(b.clone())).unwrap();
    (*grids.result(id).unwrap(), grids.inliers(id).unwrap().to_vec())
}

fn seq() -> GridConfig {
    GridConfig { par: Par::Seq, ..Default::default() }
}

#[test]
fn grids_recover_known_warps_of_real_images() {
    let src = fixture("gravel.png");
    for kind in [SsmKind::Translation, SsmKind::Similitude, SsmKind::Affine, SsmKind::Homography] {
        let g = warp_of(kind);
        let next = warp_image(&src, &g);
        let truth = moved(&object(), &g);
        for method in RobustMethod::ALL {
            let cfg = GridConfig { ssm: kind, estimator: RobustParams { method, ..Default::default() }, ..seq() };
            let (r, inliers) = track_once(&cfg, &src, &next);
            let err = r.corners.alignment_error(&truth);
            let n_in = inliers.iter().filter(|&&b| b).count();
            println!("{kind} {method}: alignment error {err:.4} px, {n_in} inliers");
            assert!(r.status.is_ok(), "{kind} {method}: {:?}", r.status);
            assert!(err < 0.1, "{kind} {method}: alignment error {err} px");
            assert!(n_in >= 95, "{kind} {method}: {n_in} inliers");
        }
    }
}

#[test]
fn patch_sub_trackers_recover_a_homography() {
    let src = fixture("gravel.png");
    let g = warp_of(SsmKind::Homography);
    let next = warp_image(&src, &g);
    let truth = moved(&object(), &g);
    for sm in [SmKind::Iclk, SmKind::Fclk, SmKind::Esm] {
        for fb in [None, Some(1.0)] {
            let sub = TrackerConfig { sm, ssm: SsmKind::Translation, ..Default::default() };
            let cfg = GridConfig { sub: SubTracker::Patch(Box::new(sub)), fb, ..seq() };
            let (r, inliers) = track_once(&cfg, &src, &next);
            let err = r.corners.alignment_error(&truth);
            let n_in = inliers.iter().filter(|&&b| b).count();
            println!("{sm} sub-trackers, fb {fb:?}: alignment error {err:.4} px, {n_in} inliers");
            assert!(err < 0.2 && n_in >= 90, "{sm} fb {fb:?}: error {err} px, {n_in} inliers, {:?}", r.status);
        }
    }
}

/// `frame` with the region `rect` (x, y, w, h) replaced by the same region of `other`.
fn occlude(frame: &Plane, other: &Plane, rect: (usize, usize, usize, usize)) -> Plane {
    let (x0, y0, w, h) = rect;
    Plane::from_fn(frame.width(), frame.height(), |x, y| {
        if (x0..x0 + w).contains(&x) && (y0..y0 + h).contains(&y) {
            other.at(x, y)
        } else {
            frame.at(x, y)
        }
    })
}

/// An occluder over the left third of the object: the robust fits keep the object and mark
/// the covered sub-patches as outliers; least squares is pulled away (so the occluder bites).
/// The motion (12-17 px) is larger than RANSAC's 5 px threshold, so that sub-trackers stuck on
/// the occluder are not within it.
#[test]
fn the_inlier_mask_marks_the_occluded_sub_patches() {
    let (src, other) = (fixture("gravel.png"), fixture("brick.png"));
    let g = mat3_from_rows([1.0, 0.0, 14.0, 0.0, 1.0, -10.0, 0.0, 0.0, 1.0]) * warp_of(SsmKind::Homography);
    let rect = (120, 150, 120, 230); // covers x 120-240 of the object's 150-370 in the new frame
    let next = occlude(&warp_image(&src, &g), &other, rect);
    let truth = moved(&object(), &g);
    let covered = |p: DVec2| {
        let (x0, y0, w, h) = (rect.0 as f64, rect.1 as f64, rect.2 as f64, rect.3 as f64);
        // The whole 25 px window (±12) inside the occluder, in the new frame.
        let q = project(&g, p);
        q.x - 12.0 >= x0 && q.x + 12.0 < x0 + w && q.y - 12.0 >= y0 && q.y + 12.0 < y0 + h
    };
    let clear = |p: DVec2| {
        let q = project(&g, p);
        q.x - 12.0 >= rect.0 as f64 + rect.2 as f64 + 2.0
    };
    // (estimator, RANSAC threshold, fb filter, bar on the alignment error, share of the covered
    // sub-patches that must be outliers). RANSAC's inliers are, by definition, the sub-trackers
    // within its threshold: at the thesis's 5 px some of those half-tracked on the occluder are
    // (2-5 px off), and its least-squares refit follows them a little. LMS's threshold adapts
    // to the inliers' spread (about 1 px here), as does a tight RANSAC threshold.
    let cases = [
        (RobustMethod::Lms, 5.0, None, 0.3, 1.0),
        (RobustMethod::Lms, 5.0, Some(1.0), 0.3, 1.0),
        (RobustMethod::Ransac, 1.5, None, 0.3, 1.0),
        (RobustMethod::Ransac, 5.0, None, 1.0, 0.75),
    ];
    for (method, threshold, fb, bar, out_share) in cases {
        let estimator = RobustParams { method, threshold, ..Default::default() };
        let mut grids = GridBatch::new(GridConfig { estimator, fb, ..seq() }).unwrap();
        let id = grids.add(&FrameSet::new(src.clone()), &object()).unwrap();
        let starts = grids.grid_points_of(id).unwrap().to_vec();
        grids.update(&FrameSet::new(next.clone())).unwrap();
        let r = *grids.result(id).unwrap();
        let inliers = grids.inliers(id).unwrap();
        let err = r.corners.alignment_error(&truth);
        let under: Vec<usize> = (0..starts.len()).filter(|&k| covered(starts[k])).collect();
        let free: Vec<usize> = (0..starts.len()).filter(|&k| clear(starts[k])).collect();
        let out = under.iter().filter(|&&k| !inliers[k]).count();
        let kept = free.iter().filter(|&&k| inliers[k]).count();
        println!(
            "{method} {threshold} px, fb {fb:?}: alignment error {err:.3} px, {out} of {} covered are outliers, {kept} of {} clear are inliers",
            under.len(),
            free.len()
        );
        assert!(r.status.is_ok() && err < bar, "{method} fb {fb:?}: {:?}, error {err} px", r.status);
        assert!(under.len() >= 15 && free.len() >= 40, "{} covered, {} clear", under.len(), free.len());
        assert!(
            out as f64 >= out_share * under.len() as f64,
            "{method} {threshold}: {out} of {} covered are outliers",
            under.len()
        );
        assert!(kept * 100 >= free.len() * 95, "{method}: only {kept} of {} clear sub-patches are inliers", free.len());
        if fb.is_some() {
            let (subs, _) = grids.sub_results(id).unwrap();
            let flagged = under.iter().filter(|&&k| subs[k].status == PointStatus::ForwardBackward).count();
            assert!(flagged > 0, "the forward-backward check flags none of the covered sub-patches");
        }
    }
    let ls =
        GridConfig { estimator: RobustParams { method: RobustMethod::LeastSquares, ..Default::default() }, ..seq() };
    let (r, _) = track_once(&ls, &src, &next);
    assert!(!r.status.is_ok() || r.corners.alignment_error(&truth) > 1.0, "least squares should be pulled away");
}

/// N objects in one batch (one point batch, fits in parallel) give what N single grids give,
/// frame after frame.
#[test]
fn a_batch_gives_what_single_grids_give() {
    let src = fixture("camera.png");
    let frames: Vec<FrameSet> = (0..4)
        .map(|i| {
            let t = i as f64;
            let g = mat3_from_rows([1.0 + 0.004 * t, 0.003 * t, 3.0 * t, -0.002 * t, 1.0, -2.0 * t, 0.0, 0.0, 1.0]);
            FrameSet::new(warp_image(&src, &g))
        })
        .collect();
    let objects = [Quad::from_rect(60.0, 50.0, 150.0, 130.0), Quad::from_rect(250.0, 220.0, 180.0, 160.0), object()];
    for par in [Par::Seq, Par::Rayon] {
        let cfg = GridConfig {
            par,
            estimator: RobustParams { method: RobustMethod::Lms, ..Default::default() },
            ..Default::default()
        };
        let mut all = GridBatch::new(cfg.clone()).unwrap();
        let ids: Vec<GridId> = objects.iter().map(|q| all.add(&frames[0], q).unwrap()).collect();
        let mut singles: Vec<(GridBatch, GridId)> = objects
            .iter()
            .map(|q| {
                let mut b = GridBatch::new(cfg.clone()).unwrap();
                let id = b.add(&frames[0], q).unwrap();
                (b, id)
            })
            .collect();
        for f in &frames[1..] {
            all.update(f).unwrap();
            for (k, (b, id)) in singles.iter_mut().enumerate() {
                b.update(f).unwrap();
                let (one, many) = (b.result(*id).unwrap(), all.result(ids[k]).unwrap());
                assert!(one.status.is_ok(), "{par:?} object {k}: {:?}", one.status);
                assert_eq!(one.status, many.status);
                assert!(one.corners.alignment_error(&many.corners) < 1e-5, "{par:?} object {k}");
                assert_eq!(b.inliers(*id).unwrap(), all.inliers(ids[k]).unwrap());
            }
        }
    }
}

#[test]
fn bad_input_is_an_error_and_a_lost_object_a_failure() {
    let bad = |cfg: GridConfig| GridBatch::new(cfg).is_err();
    assert!(bad(GridConfig { patch: 24, ..seq() }), "even klt window");
    assert!(bad(GridConfig { cols: 2, rows: 2, ..seq() }), "too few sub-trackers for a homography");
    assert!(bad(GridConfig { fb: Some(-1.0), ..seq() }));
    assert!(bad(GridConfig { min_inlier_fraction: f64::NAN, ..seq() }));
    let affine_sub = TrackerConfig { ssm: SsmKind::Affine, ..Default::default() };
    assert!(bad(GridConfig { sub: SubTracker::Patch(Box::new(affine_sub)), ..seq() }), "sub-trackers are translations");

    let src = fixture("gravel.png");
    let (a, b) = (FrameSet::new(src.clone()), FrameSet::new(src.clone()));
    let mut grids = GridBatch::new(seq()).unwrap();
    assert!(grids.add(&a, &Quad::from_rect(400.0, 400.0, 200.0, 200.0)).is_err(), "outside the image");
    assert!(grids.add(&a, &Quad::from_flat([0.0, 0.0, 10.0, 10.0, 20.0, 20.0, 0.0, 20.0])).is_err(), "degenerate");
    let id = grids.add(&a, &object()).unwrap();
    assert!(grids.add(&b, &object()).is_err(), "added on another frame than the batch's");
    let small = FrameSet::new(Plane::from_fn(300, 200, |x, y| src.at(x, y)));
    assert!(grids.update(&small).is_err(), "a frame of another size");
    // The object leaves the image: no sub-tracker tracks, the object fails and keeps its corners.
    let gone = FrameSet::new(warp_image(&src, &mat3_from_rows([1.0, 0.0, 0.0, 0.0, 1.0, 300.0, 0.0, 0.0, 1.0])));
    grids.update(&gone).unwrap();
    let r = grids.result(id).unwrap();
    assert_eq!(r.status, TrackStatus::Failed(Failure::NoConsensus));
    assert_eq!(r.corners, object());
    assert!(grids.inliers(id).unwrap().iter().all(|&b| !b));
    grids.remove(id).unwrap();
    assert!(grids.result(id).is_err(), "a removed id");
}
