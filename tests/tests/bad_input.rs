//! Bad input gets a clear error, never a panic or a silent wrong answer (library level; the
//! command-line checks are in engine/cli/tests/cli.rs).
use regtrack::{Error, Failure, Plane, Quad, TrackStatus, Tracker, TrackerConfig};
use regtrack_e2e::{fixture, frame};

fn tracker() -> Tracker {
    Tracker::new(TrackerConfig::default()).unwrap()
}

#[test]
fn degenerate_quads_are_rejected() {
    let f = frame(&fixture("camera.png"));
    let collinear = Quad::from_flat([100.0, 100.0, 200.0, 100.0, 300.0, 100.0, 100.0, 200.0]);
    let bowtie = Quad::from_flat([100.0, 100.0, 200.0, 200.0, 200.0, 100.0, 100.0, 200.0]);
    for q in [collinear, bowtie] {
        assert!(matches!(tracker().initialize(&f, &q), Err(Error::DegenerateQuad { .. })), "{q}");
    }
}

#[test]
fn quads_outside_the_image_are_rejected() {
    let f = frame(&fixture("camera.png"));
    for q in [Quad::from_rect(-5.0, 10.0, 100.0, 100.0), Quad::from_rect(450.0, 450.0, 100.0, 100.0)] {
        let e = tracker().initialize(&f, &q).unwrap_err();
        assert!(matches!(e, Error::QuadOutsideImage { width: 512, height: 512, .. }), "{e}");
    }
}

#[test]
fn textureless_patches_are_rejected() {
    let flat = frame(&Plane::from_fn(100, 100, |_, _| 128.0));
    let e = tracker().initialize(&flat, &Quad::from_rect(20.0, 20.0, 50.0, 50.0)).unwrap_err();
    assert!(matches!(e, Error::Textureless(_)), "{e}");
    // Texture in x only: the Hessian is singular for the y translation.
    let stripes = frame(&Plane::from_fn(100, 100, |x, _| ((x as f32) * 0.7).sin() * 80.0 + 128.0));
    let e = tracker().initialize(&stripes, &Quad::from_rect(20.0, 20.0, 50.0, 50.0)).unwrap_err();
    assert!(matches!(e, Error::Textureless(_)), "{e}");
}

#[test]
fn non_finite_images_and_uninitialised_trackers_are_errors() {
    let mut d = vec![1.0f32; 16];
    d[5] = f32::NAN;
    assert!(matches!(Plane::new(4, 4, d), Err(Error::InvalidImage(_))));
    let f = frame(&fixture("camera.png"));
    assert!(matches!(tracker().update(&f), Err(Error::NotInitialized)));
}

/// The object moves out of the frame, 8 px a frame, to the right, and each update starts from
/// the truth of the frame before: while enough of it is in view (the `min-valid` fraction of
/// its points, which counts only points the search methods sample: 3 px or more inside the
/// edge, `Frame::exact_margin`), every update tracks it within 0.05 px of the truth, down to a
/// third of it in view; then it fails with the corners it had, never a "success" somewhere
/// else. Through `PatchTracks` (which adds the appearance check) and through a single
/// `Tracker`, for all five search methods, and at two `min-valid` fractions. Before the
/// methods sampled only the frame's exact part, FCLK and FALK ended 25.6 px off at 34 % in
/// view (they squeezed the patch into the view, reading the smoothed border's zero gradient),
/// and ICLK 0.8 px at 55 %.
#[test]
fn a_patch_that_leaves_the_image_reports_failure_not_garbage() {
    use regtrack::composite::PatchTracks;
    let src = fixture("camera.png");
    let init = Quad::from_rect(330.0, 210.0, 110.0, 100.0);
    let shift = |q: &Quad, dx: f64| Quad(q.0.map(|c| c + regtrack::glam::DVec2::new(dx, 0.0)));
    // The content moved right by dx; what enters from the left is black.
    let moved = |dx: usize| Plane::from_fn(512, 512, |x, y| if x >= dx { src.at(x - dx, y) } else { 0.0 });
    for sm in ["iclk", "fclk", "esm", "falk", "ialk"] {
        for min_valid in [0.25, 0.5] {
            for front_end in [true, false] {
                let spec = format!("{sm}/ssd/homography,min-valid={min_valid}");
                let mut pt = PatchTracks::new(spec.parse().unwrap()).unwrap();
                let mut t = Tracker::new(spec.parse::<regtrack::TrackerSpec>().unwrap().config).unwrap();
                pt.next_frame(src.clone()).unwrap();
                let id = pt.add(&init).unwrap();
                t.initialize(&frame(&src), &init).unwrap();
                let (mut tracked, mut failed) = (0, None);
                for step in 1..=20 {
                    let dx = 8 * step;
                    let (truth, start) = (shift(&init, dx as f64), shift(&init, dx as f64 - 8.0));
                    let r = if front_end {
                        pt.set_corners(id, &start).unwrap();
                        pt.next_frame(moved(dx)).unwrap();
                        pt.result(id).unwrap()
                    } else {
                        t.set_corners(&start).unwrap();
                        t.update(&frame(&moved(dx))).unwrap()
                    };
                    let inside = (511.0 - truth.0[0].x) / (truth.0[1].x - truth.0[0].x);
                    let what = format!("{spec} (front end: {front_end}) at {dx} px, {:.0} % in view", 100.0 * inside);
                    if let TrackStatus::Failed(f) = r.status {
                        assert!(matches!(f, Failure::LeftImage | Failure::Mismatch), "{what}: {f:?}");
                        assert!(r.corners.alignment_error(&start) < 1e-9, "{what}: a failure keeps the corners");
                        // The 3 px margin is 2.7 % of the patch's width.
                        assert!(inside < min_valid + 0.05, "{what}: gave up");
                        failed = Some(f);
                        break;
                    }
                    let e = r.corners.alignment_error(&truth);
                    assert!(e < 0.05, "{what}: {:?} {e} px from the truth", r.status);
                    tracked += 1;
                }
                assert!(failed.is_some(), "{spec} (front end: {front_end}): tracked {tracked} frames, never failed");
            }
        }
    }
}

/// A method that differentiates the current patch has no step on a textureless frame: its
/// Hessian is singular, and it says so.
#[test]
fn a_textureless_current_patch_is_a_singular_hessian() {
    let src = fixture("camera.png");
    let init = Quad::from_rect(180.0, 200.0, 120.0, 120.0);
    let cfg = TrackerConfig { sm: regtrack::SmKind::Fclk, ..Default::default() };
    let mut t = regtrack::Tracker::new(cfg).unwrap();
    t.initialize(&frame(&src), &init).unwrap();
    let flat = Plane::from_fn(512, 512, |_, _| 90.0);
    let r = t.update(&frame(&flat)).unwrap();
    assert_eq!(r.status, TrackStatus::Failed(Failure::Singular));
    assert!(r.corners.alignment_error(&init) < 1e-9, "a failed tracker keeps its last good corners");
}

#[test]
fn quads_touching_the_image_border_are_accepted() {
    let f = frame(&fixture("camera.png"));
    for q in [
        Quad::from_rect(0.0, 0.0, 511.0, 511.0),
        Quad::from_flat([0.0, 3.7, 511.0, 0.0, 509.3, 511.0, 1.1, 511.0]),
        Quad::from_rect(300.3, 411.7, 210.7, 99.3),
    ] {
        let mut t = tracker();
        t.initialize(&f, &q).unwrap_or_else(|e| panic!("{q}: {e}"));
        assert!(t.update(&f).unwrap().status.is_ok());
    }
}
