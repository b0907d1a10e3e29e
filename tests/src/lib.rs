//! Helpers shared by the end-to-end tests: fixture images and synthetic sequences.
use std::path::PathBuf;

use regtrack::image::{load_gray, Smoothing};
use regtrack::synth::{default_box, FrameStream, SyntheticFrame};
use regtrack::{Frame, Plane, Quad, SsmKind, Tracker};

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

/// A random walk of `n` frames of fixture `name` (homography steps of `N(0, sigma²)` px per
/// corner, `FrameStream::random_walk`) and its object box (`synth::default_box`).
pub fn random_walk(name: &str, sigma: f64, n: usize, seed: u64) -> (Vec<SyntheticFrame>, Quad) {
    let src = fixture(name);
    let object = default_box(src.width(), src.height());
    let frames = FrameStream::new(&src, &object, SsmKind::Homography, sigma, n, seed, None)
        .and_then(FrameStream::random_walk)
        .expect("walk")
        .map(|f| f.expect("frame"))
        .collect();
    (frames, object)
}

/// Success rate at 2 px of a tracker spec (`composite::LayerConfig`: a template tracker or a
/// composite) on the 7 fixture images at `sigma` (`synth::generate`), reset-to-init, 15 frames
/// each; a failed frame counts as a miss.
pub fn composite_success_rate(spec: &str, sigma: f64) -> f64 {
    use regtrack::composite::{CompositeTracker, FrameSet, LayerConfig};
    let (mut ok, mut total) = (0, 0);
    for (i, name) in FIXTURES.iter().enumerate() {
        let src = fixture(name);
        let object = default_box(src.width(), src.height());
        let seq = regtrack::synth::generate(&src, &object, sigma, 16, 800 + 10 * i as u64 + sigma as u64).unwrap();
        let cfg: LayerConfig = spec.parse().unwrap();
        let mut t = CompositeTracker::new(cfg).unwrap();
        t.start(&FrameSet::new(seq.frames[0].clone()), &object).unwrap();
        for (f, gt) in seq.frames.iter().zip(&seq.ground_truth).skip(1) {
            t.reset().unwrap();
            let r = t.update(&FrameSet::new(f.clone())).unwrap();
            ok += usize::from(r.status.is_ok() && r.corners.alignment_error(gt) < 2.0);
            total += 1;
        }
    }
    ok as f64 / total as f64
}

/// Eight specs, one of each kind of tracker `PatchTracks` drives (single, pyramidal, grid
/// cascades, parallel, stochastic cascades): the adversarial-frame test and the appearance
/// check's measurement (`bench --bin appearance_check`) run these.
pub const KINDS_OF_TRACKER: [&str; 8] = [
    "esm/ncc/homography",
    "iclk/ssd/affine,res=30",
    "fclk/ssd/homography,pyramid=2",
    "lmes",
    "rklt",
    "(iclk/ssd | fclk/ssd),combine=median",
    "pffc",
    "nnic",
];

/// Four frames of fixture `name`, each shifted by 0.7 px more along each axis (what the
/// allocation tests cycle through: frames that change every update).
pub fn shifted_frames(name: &str) -> Vec<Plane> {
    let src = fixture(name);
    (0..4)
        .map(|i| {
            let d = i as f64 * 0.7;
            regtrack::synth::warp_image(
                &src,
                &regtrack::geometry::mat3_from_rows([1.0, 0.0, d, 0.0, 1.0, -d, 0.0, 0.0, 1.0]),
            )
        })
        .collect()
}
