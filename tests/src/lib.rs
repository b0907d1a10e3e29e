//! Helpers shared by the end-to-end tests: fixture images and synthetic sequences.
use std::path::PathBuf;

use regtrack::image::{load_gray, Smoothing};
use regtrack::{Frame, Plane, Quad, Tracker};

/// The real images in `fixtures/images` (licences in `fixtures/LICENSES.md`).
pub const FIXTURES: &[&str] =
    &["camera.png", "brick.png", "chelsea.png", "coins.png", "gravel.png", "rocket.jpg", "clock_motion.png"];

/// Path of a fixture image.
pub fn fixture_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/images").join(name)
}

/// A fixture image as a grayscale plane.
pub fn fixture(name: &str) -> Plane {
    load_gray(fixture_path(name)).unwrap_or_else(|e| panic!("fixture {name}: {e}"))
}

/// A frame preprocessed with the thesis defaults (5x5 Gaussian, sigma 3).
pub fn frame(p: &Plane) -> Frame {
    Frame::new(p, Some(&Smoothing::default()))
}

/// A fresh temporary folder for one test.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regtrack-e2e-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create temp dir");
    d
}

/// One step of the thesis's synthetic protocol: put the tracker back on its initial box, track
/// into `f`, and return the alignment error against `gt` (`∞` when the tracker failed).
pub fn reset_error(t: &mut Tracker, f: &Frame, gt: &Quad) -> f64 {
    t.reset().expect("reset an initialised tracker");
    let r = t.update(f).expect("update an initialised tracker");
    if r.status.is_ok() {
        r.corners.alignment_error(gt)
    } else {
        f64::INFINITY
    }
}
