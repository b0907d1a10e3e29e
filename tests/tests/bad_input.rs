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

#[test]
fn a_patch_that_leaves_the_image_reports_failure_not_garbage() {
    let src = fixture("camera.png");
    let init = Quad::from_rect(380.0, 200.0, 120.0, 120.0);
    let mut t = tracker();
    t.initialize(&frame(&src), &init).unwrap();
    // The next frame is the image shifted far left: the object is gone from the frame.
    let shifted = Plane::from_fn(512, 512, |x, y| if x + 300 < 512 { src.at(x + 300, y) } else { 0.0 });
    let shifted = Plane::from_fn(512, 512, |x, y| if x < 200 { shifted.at(x, y) } else { 0.0 });
    let r = t.update(&frame(&shifted)).unwrap();
    match r.status {
        TrackStatus::Failed(f) => {
            assert!(matches!(
                f,
                Failure::LeftImage | Failure::Diverged | Failure::Degenerate | Failure::NonFinite | Failure::Singular
            ));
            assert!(r.corners.alignment_error(&init) < 1e-9, "a failed tracker keeps its last good corners");
        }
        // If it claims success, the answer must not be garbage: the quad stays valid.
        s => {
            r.corners.validate().unwrap();
            assert!(r.corners.is_finite(), "{s:?}");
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
