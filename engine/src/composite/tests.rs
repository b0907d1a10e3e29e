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
    q.warped(g)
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

/// The composite batches as the batch-against-singles check drives them.
trait Objects {
    type Id: Copy;
    fn put(&mut self, f: &FrameSet, q: &Quad) -> Self::Id;
    fn step(&mut self, f: &FrameSet);
    fn out(&self, id: Self::Id) -> crate::batch::TrackResult;
    /// The grid's inlier mask (empty for a cascade).
    fn mask(&self, id: Self::Id) -> Vec<bool>;
}

impl Objects for GridBatch {
    type Id = GridId;
    fn put(&mut self, f: &FrameSet, q: &Quad) -> GridId {
        self.add(f, q).unwrap()
    }
    fn step(&mut self, f: &FrameSet) {
        self.update(f).unwrap()
    }
    fn out(&self, id: GridId) -> crate::batch::TrackResult {
        *self.result(id).unwrap()
    }
    fn mask(&self, id: GridId) -> Vec<bool> {
        self.inliers(id).unwrap().to_vec()
    }
}

impl Objects for CascadeBatch {
    type Id = CascadeId;
    fn put(&mut self, f: &FrameSet, q: &Quad) -> CascadeId {
        self.add(f, q).unwrap()
    }
    fn step(&mut self, f: &FrameSet) {
        self.update(f).unwrap()
    }
    fn out(&self, id: CascadeId) -> crate::batch::TrackResult {
        *self.result(id).unwrap()
    }
    fn mask(&self, _: CascadeId) -> Vec<bool> {
        Vec::new()
    }
}

/// `n` frames of `camera.png` under a slowly growing affine motion.
fn drifting_frames(n: usize) -> Vec<FrameSet> {
    let src = fixture("camera.png");
    (0..n)
        .map(|i| {
            let t = i as f64;
            let g = mat3_from_rows([1.0 + 0.004 * t, 0.003 * t, 3.0 * t, -0.002 * t, 1.0, -2.0 * t, 0.0, 0.0, 1.0]);
            FrameSet::new(warp_image(&src, &g))
        })
        .collect()
}

/// One batch of `objects` against one single-object batch each, frame after frame: the same
/// statuses, corners (1e-5 px) and masks.
fn batch_equals_singles<B: Objects>(make: impl Fn() -> B, frames: &[FrameSet], objects: &[Quad], what: &str) {
    let mut all = make();
    let ids: Vec<B::Id> = objects.iter().map(|q| all.put(&frames[0], q)).collect();
    let mut singles: Vec<(B, B::Id)> = objects
        .iter()
        .map(|q| {
            let mut b = make();
            let id = b.put(&frames[0], q);
            (b, id)
        })
        .collect();
    for f in &frames[1..] {
        all.step(f);
        for (k, (b, id)) in singles.iter_mut().enumerate() {
            b.step(f);
            let (one, many) = (b.out(*id), all.out(ids[k]));
            assert!(one.status.is_ok(), "{what} object {k}: {:?}", one.status);
            assert_eq!(one.status, many.status);
            assert!(one.corners.alignment_error(&many.corners) < 1e-5, "{what} object {k}");
            assert_eq!(b.mask(*id), all.mask(ids[k]));
        }
    }
}

/// N objects in one batch (one point batch, fits in parallel) give what N single grids give,
/// frame after frame; with shared coarse levels too, for objects that overlap (the first two)
/// and so have sub-trackers in the same cells.
#[test]
fn a_batch_gives_what_single_grids_give() {
    let objects = [
        Quad::from_rect(60.0, 50.0, 150.0, 130.0),
        Quad::from_rect(66.0, 57.0, 150.0, 130.0),
        Quad::from_rect(250.0, 220.0, 180.0, 160.0),
        object(),
    ];
    let frames = drifting_frames(4);
    for (par, n) in [(Par::Seq, 0), (Par::Rayon, 0), (Par::Seq, 2), (Par::Rayon, 3)] {
        let mut sub = SubTracker::klt();
        let SubTracker::Klt { shared, .. } = &mut sub else { unreachable!("klt") };
        *shared = n;
        let cfg = GridConfig {
            par,
            estimator: RobustParams { method: RobustMethod::Lms, ..Default::default() },
            sub,
            ..Default::default()
        };
        let what = format!("{par:?}, shared {n}");
        batch_equals_singles(|| GridBatch::new(cfg.clone()).unwrap(), &frames, &objects, &what);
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

/// A scripted layer result: a 30 × 40 box moved `dx` px along x.
fn scripted(dx: f64, status: TrackStatus, iterations: u32) -> crate::batch::TrackResult {
    crate::batch::TrackResult { corners: Quad::from_rect(10.0 + dx, 20.0, 30.0, 40.0), status, iterations }
}

/// The output rule of a cascade layer, on scripted results.
#[test]
fn a_later_layer_is_rejected_only_when_it_fails_or_strays() {
    use super::cascade::combine;
    let at = scripted;
    let ok = TrackStatus::Converged;
    // No rejection: the later layer's output, whatever it is.
    let mut out = at(0.0, ok, 3);
    assert!(!combine(&mut out, &at(40.0, TrackStatus::Failed(Failure::Diverged), 5), None));
    assert_eq!(
        (out.corners, out.status, out.iterations),
        (at(40.0, ok, 0).corners, TrackStatus::Failed(Failure::Diverged), 8)
    );
    // 15 px over the 8 coordinates: 4 corners moved by 7 px is 14 px (kept), by 8 px 16 px (rejected).
    let mut out = at(0.0, ok, 3);
    assert!(!combine(&mut out, &at(7.0, ok, 2), Some(15.0)));
    assert_eq!((out.corners, out.iterations), (at(7.0, ok, 0).corners, 5));
    let mut out = at(0.0, ok, 3);
    assert!(combine(&mut out, &at(8.0, ok, 2), Some(15.0)));
    assert_eq!((out.corners, out.status, out.iterations), (at(0.0, ok, 0).corners, ok, 5));
    let mut out = at(0.0, ok, 3);
    assert!(combine(&mut out, &at(0.5, TrackStatus::Failed(Failure::Singular), 2), Some(15.0)), "a failed layer");
    assert_eq!(out.status, ok);
}

fn lmes_on(a: &Plane, b: &Plane, truth: &Quad, cfg: CascadeConfig) -> (f64, f64) {
    let mut lmes = CascadeBatch::new(cfg).unwrap();
    let id = lmes.add(&FrameSet::new(a.clone()), &object()).unwrap();
    lmes.update(&FrameSet::new(b.clone())).unwrap();
    let r = *lmes.result(id).unwrap();
    let grid = lmes.layer_result(id, 0).unwrap();
    let esm = lmes.layer_result(id, 1).unwrap();
    println!(
        "  ESM layer: {:?} after {} iterations, {:.3} px from the truth, {:.2e} px from the grid, rejected {}",
        esm.status,
        esm.iterations,
        esm.corners.alignment_error(truth),
        esm.corners.alignment_error(&grid.corners),
        lmes.rejected(id).unwrap()
    );
    let err = if r.status.is_ok() { r.corners.alignment_error(truth) } else { f64::INFINITY };
    (err, grid.corners.alignment_error(truth))
}

/// The occluder pair of the cascade tests: `gravel.png`, the same moved by 12-17 px (a
/// homography), and that with `brick.png` over the left third of the object; the object's
/// true corners in the moved frame.
fn occluded_pair() -> (Plane, Plane, Plane, Quad) {
    let (src, other) = (fixture("gravel.png"), fixture("brick.png"));
    let g = mat3_from_rows([1.0, 0.0, 14.0, 0.0, 1.0, -10.0, 0.0, 0.0, 1.0]) * warp_of(SsmKind::Homography);
    let clean = warp_image(&src, &g);
    let occluded = occlude(&clean, &other, (120, 150, 120, 230));
    let truth = moved(&object(), &g);
    (src, clean, occluded, truth)
}

/// LMES (an LMS grid, then ESM + NCC from its region) keeps an occluded object that ESM + NCC
/// alone loses, and refines the grid's estimate on a clean one.
#[test]
fn lmes_keeps_an_occluded_object_that_esm_alone_loses() {
    let (src, clean, occluded, truth) = occluded_pair();
    let esm = TrackerConfig { sm: SmKind::Esm, am: crate::AmKind::Ncc, par: Par::Seq, ..Default::default() };
    let alone = |b: &Plane| {
        let mut t = crate::Tracker::new(esm.clone()).unwrap();
        t.initialize(&crate::Frame::new(&src, Some(&Default::default())), &object()).unwrap();
        let r = t.update(&crate::Frame::new(b, Some(&Default::default()))).unwrap();
        if r.status.is_ok() {
            r.corners.alignment_error(&truth)
        } else {
            f64::INFINITY
        }
    };
    let mut cfg = CascadeConfig::lmes();
    if let LayerConfig::Grid(g) = &mut cfg.layers[0] {
        g.par = Par::Seq;
    }
    let (lmes_clean, grid_clean) = lmes_on(&src, &clean, &truth, cfg.clone());
    let (lmes_occ, grid_occ) = lmes_on(&src, &occluded, &truth, cfg.clone());
    let (esm_clean, esm_occ) = (alone(&clean), alone(&occluded));
    println!(
        "clean: LMES {lmes_clean:.3} px (its grid {grid_clean:.3}), ESM + NCC {esm_clean:.3}; occluded: LMES {lmes_occ:.3} (grid {grid_occ:.3}), ESM + NCC {esm_occ:.3}"
    );
    assert!(lmes_clean < 0.05, "LMES on the clean frame: {lmes_clean} px");
    assert!(lmes_occ < 1.0, "LMES on the occluded frame: {lmes_occ} px");
    assert!(esm_occ > 2.0, "ESM + NCC alone should lose the occluded object: {esm_occ} px");
}

/// LMES with selective pixel integration: the ESM + NCC layer runs with the grid's inlier
/// cells as its pixel mask, exactly as a template tracker given that mask by hand does; the
/// mask changes its result on the occluded frame (whether for better is measured, not
/// assumed: see RESULTS); a template layer with `spi` needs a grid right before it.
#[test]
fn spi_gives_the_template_layer_the_grids_inlier_cells() {
    let (src, clean, occluded, truth) = occluded_pair();
    let mut cfg = CascadeConfig::lmes();
    if let LayerConfig::Grid(g) = &mut cfg.layers[0] {
        g.par = Par::Seq;
    }
    let plain = lmes_on(&src, &occluded, &truth, cfg.clone()).0;
    if let LayerConfig::Template(t) = &mut cfg.layers[1] {
        t.par = Par::Seq;
        t.spi = true;
    }
    let (spi, grid) = lmes_on(&src, &occluded, &truth, cfg.clone());
    let spi_clean = lmes_on(&src, &clean, &truth, cfg.clone()).0;
    println!("occluded: LMES {plain:.3} px, with SPI {spi:.3} px (grid {grid:.3}); clean with SPI {spi_clean:.3} px");
    assert!(spi_clean < 0.05, "LMES with SPI on the clean frame: {spi_clean} px");
    assert!((spi - plain).abs() > 1e-3, "the mask changed nothing: {spi} and {plain} px");
    // The same by hand: the grid, then ESM + NCC from its region with its inlier cells as mask.
    let (a, b) = (FrameSet::new(src.clone()), FrameSet::new(occluded.clone()));
    let mut lmes = CascadeBatch::new(cfg.clone()).unwrap();
    let id = lmes.add(&a, &object()).unwrap();
    lmes.update(&b).unwrap();
    let (LayerConfig::Grid(gc), LayerConfig::Template(tc)) = (&cfg.layers[0], &cfg.layers[1]) else {
        unreachable!("lmes is a grid and a template tracker")
    };
    let mut grids = GridBatch::new(gc.clone()).unwrap();
    let gi = grids.add(&a, &object()).unwrap();
    grids.update(&b).unwrap();
    let mut esm = crate::TrackerBatch::new(tc.clone()).unwrap();
    let ti = esm.add(a.frame(), &object()).unwrap();
    esm.set_corners(ti, &grids.result(gi).unwrap().corners).unwrap();
    esm.set_pixel_mask(ti, |u, v| grids.inlier_at(gi, u, v).unwrap()).unwrap();
    esm.update(b.frame()).unwrap();
    let (by_hand, layer) = (esm.result(ti).unwrap(), lmes.layer_result(id, 1).unwrap());
    assert!(by_hand.corners.l2_change(&layer.corners) < 1e-9, "{by_hand:?} against {layer:?}");
    assert_eq!((by_hand.status, by_hand.iterations), (layer.status, layer.iterations));
    cfg.layers.swap(0, 1);
    let e = CascadeBatch::new(cfg).unwrap_err().to_string();
    assert!(e.contains("spi") && e.contains("grid"), "{e}");
}

/// A cascade of a pyramidal ICLK (4 levels) and a single-level ESM follows a 46 px motion that the
/// single-level ESM alone cannot, and nests inside another cascade.
#[test]
fn cascades_nest_and_reach_what_their_last_layer_alone_cannot() {
    let src = fixture("camera.png");
    let q = Quad::from_rect(140.0, 60.0, 200.0, 200.0);
    let g = mat3_from_rows([1.0, 0.0, 36.0, 0.0, 1.0, -28.0, 0.0, 0.0, 1.0]);
    let (a, b) = (FrameSet::new(src.clone()), FrameSet::new(warp_image(&src, &g)));
    let truth = moved(&q, &g);
    let cfg = |sm| TrackerConfig { sm, par: Par::Seq, ..Default::default() };
    let pair =
        CascadeConfig::new(vec![LayerConfig::Pyramidal(cfg(SmKind::Iclk), 3), LayerConfig::Template(cfg(SmKind::Esm))]);
    let nested = CascadeConfig::new(vec![
        LayerConfig::Cascade(Box::new(pair.clone())),
        LayerConfig::Template(cfg(SmKind::Fclk)),
    ]);
    for (name, c) in [("pyramid + esm", pair.clone()), ("(pyramid + esm) + fclk", nested)] {
        let mut casc = CascadeBatch::new(c.clone()).unwrap();
        let id = casc.add(&a, &q).unwrap();
        casc.update(&b).unwrap();
        let r = *casc.result(id).unwrap();
        let err = r.corners.alignment_error(&truth);
        let l0 = casc.layer_result(id, 0).unwrap();
        println!("{name}: first layer {:?} {:.3} px", l0.status, l0.corners.alignment_error(&truth));
        assert!(r.status.is_ok() && err < 0.1, "{name}: {:?}, error {err} px", r.status);
        assert_eq!(casc.layer_result(id, c.layers.len() - 1).unwrap().corners, r.corners);
    }
    let mut esm = crate::Tracker::new(cfg(SmKind::Esm)).unwrap();
    esm.initialize(a.frame(), &q).unwrap();
    let r = esm.update(b.frame()).unwrap();
    assert!(!r.status.is_ok() || r.corners.alignment_error(&truth) > 2.0, "ESM alone should not follow 46 px");
    assert!(CascadeBatch::new(CascadeConfig::new(vec![LayerConfig::Template(cfg(SmKind::Esm))])).is_err());
    assert!(CascadeBatch::new(CascadeConfig { reject: Some(0.0), ..pair }).is_err());
}

/// With feedback the first layer starts each frame from the cascade's output; without, from its
/// own estimate: a one-iteration ICLK first layer under a converging ESM, on a frame shown
/// twice, ends the second frame at ESM's optimum only with feedback.
#[test]
fn feedback_starts_the_first_layer_from_the_output() {
    let src = fixture("gravel.png");
    let q = Quad::from_rect(180.0, 160.0, 120.0, 110.0);
    let g = mat3_from_rows([1.0, 0.0, 3.0, 0.0, 1.0, -2.0, 0.0, 0.0, 1.0]);
    let (a, b) = (FrameSet::new(src.clone()), FrameSet::new(warp_image(&src, &g)));
    let truth = moved(&q, &g);
    let one_step = TrackerConfig { max_iters: 1, par: Par::Seq, ..Default::default() };
    let esm = TrackerConfig { sm: SmKind::Esm, par: Par::Seq, ..Default::default() };
    let mut first_errors = vec![];
    for feedback in [true, false] {
        let cfg = CascadeConfig {
            feedback,
            ..CascadeConfig::new(vec![LayerConfig::Template(one_step.clone()), LayerConfig::Template(esm.clone())])
        };
        let mut casc = CascadeBatch::new(cfg).unwrap();
        let id = casc.add(&a, &q).unwrap();
        casc.update(&b).unwrap();
        assert!(casc.result(id).unwrap().corners.alignment_error(&truth) < 0.01, "ESM converges on frame 1");
        casc.update(&b).unwrap();
        first_errors.push(casc.layer_result(id, 0).unwrap().corners.alignment_error(&truth));
    }
    println!(
        "first layer on the second frame: with feedback {:.4} px, without {:.4} px",
        first_errors[0], first_errors[1]
    );
    assert!(first_errors[0] < 0.01, "with feedback: {} px", first_errors[0]);
    assert!(first_errors[1] > 0.05, "without feedback: {} px", first_errors[1]);
}

/// N cascades in one batch (each layer one batch over the N) give what N single cascades give.
#[test]
fn a_cascade_batch_gives_what_single_cascades_give() {
    let objects = [Quad::from_rect(60.0, 50.0, 150.0, 130.0), Quad::from_rect(250.0, 220.0, 180.0, 160.0)];
    let cfg = CascadeConfig::lmes();
    batch_equals_singles(|| CascadeBatch::new(cfg.clone()).unwrap(), &drifting_frames(3), &objects, "lmes");
}

/// The parallel tracker's combination on scripted member results.
#[test]
fn parallel_members_combine_by_mean_or_median_and_failures_drop_out() {
    use super::parallel::combine_members;
    let at = |dx: f64, status: TrackStatus| scripted(dx, status, 1);
    let (ok, max) = (TrackStatus::Converged, TrackStatus::MaxIterations);
    let failed = TrackStatus::Failed(Failure::Diverged);
    let members = [at(0.0, ok), at(1.0, max), at(5.0, max), at(100.0, failed)];
    let (mean, spread, status) = combine_members(&members, Combine::Mean, None).unwrap();
    assert!(mean.alignment_error(&at(2.0, ok).corners) < 1e-12, "the failed member is left out");
    assert!((spread - 3.0).abs() < 1e-12 && status == ok, "{spread} {status:?}");
    let (median, spread, _) = combine_members(&members, Combine::Median, None).unwrap();
    assert!(median.alignment_error(&at(1.0, ok).corners) < 1e-12 && (spread - 4.0).abs() < 1e-12);
    let (even, _, status) = combine_members(&members[1..3], Combine::Median, None).unwrap();
    assert!(even.alignment_error(&at(3.0, ok).corners) < 1e-12 && status == max);
    let (_, _, status) = combine_members(&members, Combine::Mean, Some(2.5)).unwrap();
    assert_eq!(status, TrackStatus::Failed(Failure::NoConsensus), "spread over the limit");
    assert!(combine_members(&[at(0.0, failed), at(1.0, failed)], Combine::Mean, None).is_none());
}

/// ICLK, FCLK and ESM in parallel on a known warp agree to a few hundredths of a pixel; a
/// member that cannot converge (one iteration) widens the spread, which `max_spread` turns into
/// a failure; a parallel tracker nests as a cascade's layer.
#[test]
fn parallel_trackers_agree_on_a_known_warp_and_report_their_spread() {
    let src = fixture("gravel.png");
    let g = warp_of(SsmKind::Homography);
    let (a, b) = (FrameSet::new(src.clone()), FrameSet::new(warp_image(&src, &g)));
    let truth = moved(&object(), &g);
    let cfg = |sm, max_iters| TrackerConfig { sm, max_iters, par: Par::Seq, ..Default::default() };
    let members = |weak: bool| {
        vec![
            LayerConfig::Template(cfg(SmKind::Iclk, 30)),
            LayerConfig::Template(cfg(SmKind::Fclk, 30)),
            LayerConfig::Template(cfg(SmKind::Esm, if weak { 1 } else { 30 })),
        ]
    };
    let run = |pc: ParallelConfig| {
        let mut p = ParallelBatch::new(pc).unwrap();
        let id = p.add(&a, &object()).unwrap();
        p.update(&b).unwrap();
        (*p.result(id).unwrap(), p.spread(id).unwrap())
    };
    let (good, tight) = run(ParallelConfig::new(members(false)));
    let err = good.corners.alignment_error(&truth);
    println!("parallel ICLK/FCLK/ESM: error {err:.4} px, spread {tight:.4} px");
    assert!(good.status.is_ok() && err < 0.05 && tight < 0.05, "{:?} {err} {tight}", good.status);
    let (_, wide) = run(ParallelConfig::new(members(true)));
    println!("with a one-iteration ESM: spread {wide:.4} px");
    assert!(wide > 0.2, "a one-iteration member should spread the estimates: {wide} px");
    let (flagged, _) = run(ParallelConfig { max_spread: Some(0.5 * wide), ..ParallelConfig::new(members(true)) });
    assert_eq!(flagged.status, TrackStatus::Failed(Failure::NoConsensus));
    let nested = CascadeConfig::new(vec![
        LayerConfig::Grid(seq()),
        LayerConfig::Parallel(Box::new(ParallelConfig::new(members(false)))),
    ]);
    let mut casc = CascadeBatch::new(nested).unwrap();
    let id = casc.add(&a, &object()).unwrap();
    casc.update(&b).unwrap();
    let r = casc.result(id).unwrap();
    assert!(r.status.is_ok() && r.corners.alignment_error(&truth) < 0.05, "grid + parallel: {r:?}");
    assert!(ParallelBatch::new(ParallelConfig::new(members(false)[..1].to_vec())).is_err());
}

/// The failure test of spec §6.2 on scripted layer results: a failed layer, non-finite
/// corners, or an alignment error to the output so far above the threshold.
#[test]
fn a_failure_is_flagged_when_a_layer_fails_or_disagrees() {
    use super::cascade::flags_failure;
    let at = |dx: f64, status: TrackStatus| scripted(dx, status, 1);
    let ok = TrackStatus::Converged;
    let out = at(0.0, ok);
    assert!(!flags_failure(&out, &at(0.5, ok), 1.0), "0.5 px is within 1 px");
    assert!(flags_failure(&out, &at(1.5, ok), 1.0), "1.5 px is beyond 1 px");
    assert!(flags_failure(&out, &at(0.0, TrackStatus::Failed(Failure::Singular)), 1.0), "a failed layer");
    let mut nan = at(0.0, ok);
    nan.corners.0[2].x = f64::NAN;
    assert!(flags_failure(&out, &nan, 1.0), "non-finite corners");
}

/// Re-initialisation (spec §6.2) with a one-frame ring: a one-iteration ICLK under ESM
/// disagrees with it by more than the threshold on a drifting sequence, so frames are flagged;
/// each flagged frame's result is exactly that of a cascade started on the previous frame at
/// the previous output and updated on this frame (the ring buffer and the replay), and the
/// count goes up. A batch of two objects with a three-frame ring gives what two single ones
/// give (a replay moves no other object).
#[test]
fn a_flagged_frame_is_replayed_from_the_ring_buffer() {
    let frames = drifting_frames(6);
    let q = Quad::from_rect(150.0, 130.0, 170.0, 150.0);
    let one_step = TrackerConfig { max_iters: 1, par: Par::Seq, ..Default::default() };
    let esm = TrackerConfig { sm: SmKind::Esm, am: crate::AmKind::Ncc, par: Par::Seq, ..Default::default() };
    let layers = vec![LayerConfig::Template(one_step), LayerConfig::Template(esm)];
    let plain = CascadeConfig { feedback: false, ..CascadeConfig::new(layers) };
    let reinit = super::Reinit { threshold: 0.05, frames: 1 };
    let cfg = CascadeConfig { reinit: Some(reinit), ..plain.clone() };
    let mut casc = CascadeBatch::new(cfg.clone()).unwrap();
    let id = casc.add(&frames[0], &q).unwrap();
    let (mut prev, mut flagged) = (q, 0);
    for t in 1..frames.len() {
        casc.update(&frames[t]).unwrap();
        let r = *casc.result(id).unwrap();
        assert!(r.status.is_ok(), "frame {t}: {:?}", r.status);
        if casc.flagged(id).unwrap() {
            flagged += 1;
            let mut fresh = CascadeBatch::new(plain.clone()).unwrap();
            let fid = fresh.add(&frames[t - 1], &prev).unwrap();
            fresh.update(&frames[t]).unwrap();
            let want = fresh.result(fid).unwrap();
            assert!(r.corners.l2_change(&want.corners) < 1e-9, "frame {t}: {r:?} against the replay {want:?}");
        }
        assert_eq!(casc.reinits(id).unwrap(), flagged);
        prev = r.corners;
    }
    println!("{flagged} of {} frames flagged and replayed", frames.len() - 1);
    assert!(flagged >= 2, "the disagreement should flag frames: {flagged}");
    let cfg3 = CascadeConfig { reinit: Some(super::Reinit { frames: 3, ..reinit }), ..plain };
    let objects = [Quad::from_rect(60.0, 50.0, 150.0, 130.0), Quad::from_rect(250.0, 220.0, 180.0, 160.0)];
    batch_equals_singles(|| CascadeBatch::new(cfg3.clone()).unwrap(), &frames, &objects, "reinit, 3 frames");
}

/// A grid on pyramids built only around its sub-trackers (`radius`) gives exactly what it gives
/// on whole pyramids, through an object added midway and a `set_corners` jump (the previous
/// frame's region follows the starts).
#[test]
fn a_grid_on_partial_pyramids_gives_what_whole_pyramids_give() {
    let frames = drifting_frames(5);
    let objects = [Quad::from_rect(60.0, 50.0, 150.0, 130.0), Quad::from_rect(250.0, 220.0, 180.0, 160.0)];
    let run = |radius: Option<f64>| {
        let mut g = GridBatch::new(GridConfig { radius, ..seq() }).unwrap();
        let a = g.add(&frames[0], &objects[0]).unwrap();
        let mut out = vec![];
        let mut b = None;
        for (t, f) in frames.iter().enumerate().skip(1) {
            g.update(f).unwrap();
            out.push(*g.result(a).unwrap());
            if let Some(b) = b {
                out.push(*g.result(b).unwrap());
            }
            if t == 1 {
                b = Some(g.add(f, &objects[1]).unwrap());
            }
            if t == 2 {
                // A jump of 30 px, out of the region built around the old starts.
                let q = g.result(a).unwrap().corners;
                g.set_corners(a, &Quad(q.0.map(|c| c + DVec2::new(30.0, 25.0)))).unwrap();
            }
        }
        out
    };
    let (whole, partial) = (run(None), run(Some(64.0)));
    assert_eq!(whole.len(), partial.len());
    for (k, (w, p)) in whole.iter().zip(&partial).enumerate() {
        assert_eq!((w.status, w.corners, w.iterations), (p.status, p.corners, p.iterations), "result {k}");
    }
}
