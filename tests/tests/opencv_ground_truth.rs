//! Accuracy on frames and ground truth made by an independent generator: OpenCV's
//! warpPerspective (`bench/opencv_sequence`, which wrote `fixtures/datasets/opencv/camera`:
//! 12 frames of a 256 × 256 crop of camera.png, each a homography moving the central box's
//! corners by N(0, 2²) px, and the box's corners through the same homographies). regtrack's own
//! synthetic sequences share its conventions with its trackers; these do not, so tracking them
//! closely checks the pixel-centre convention (centres at integers), the corner order and the
//! direction of the warps against OpenCV's: a mean corner error under 0.06 px and none over
//! 0.15 px (measured 0.04 and 0.097 px; OpenCV's bilinear weights are quantised to 1/32, its
//! frames to 8 bits). The same results against the ground truth moved by half a pixel, the
//! other pixel-centre convention, are 0.66 px off at best, and must be more than 0.5 px.
use std::path::PathBuf;

use regtrack::image::load_gray;
use regtrack::io::read_corners;
use regtrack::{Quad, SmKind, Tracker, TrackerConfig};
use regtrack_e2e::frame;

fn sequence() -> (Vec<regtrack::Frame>, Vec<Quad>) {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/datasets/opencv/camera");
    let gt: Vec<Quad> = read_corners(dir.join("groundtruth.txt"), false)
        .unwrap()
        .into_iter()
        .map(|r| r.corners.expect("every frame has its corners"))
        .collect();
    let frames = (1..=gt.len()).map(|k| frame(&load_gray(dir.join(format!("frame{k:05}.png"))).unwrap())).collect();
    (frames, gt)
}

#[test]
fn trackers_recover_opencv_warps() {
    let (frames, gt) = sequence();
    assert_eq!(frames.len(), 12);
    let half = |q: &Quad| Quad(q.0.map(|c| c + regtrack::glam::DVec2::splat(0.5)));
    for sm in [SmKind::Iclk, SmKind::Fclk, SmKind::Esm] {
        let mut t = Tracker::new(TrackerConfig { sm, ..Default::default() }).unwrap();
        t.initialize(&frames[0], &gt[0]).unwrap();
        let (mut errors, mut shifted) = (Vec::new(), Vec::new());
        for (f, g) in frames.iter().zip(&gt).skip(1) {
            t.reset().unwrap();
            let r = t.update(f).unwrap();
            assert!(r.status.is_ok(), "{sm}: {:?}", r.status);
            errors.push(r.corners.alignment_error(g));
            shifted.push(r.corners.alignment_error(&half(g)));
        }
        let worst = errors.iter().copied().fold(0.0, f64::max);
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let best_shifted = shifted.iter().copied().fold(f64::INFINITY, f64::min);
        println!(
            "{sm}: mean {mean:.4} px, worst {worst:.4} px; against the half-pixel shift at best {best_shifted:.3} px"
        );
        assert!(mean < 0.06 && worst < 0.15, "{sm}: {errors:?}");
        assert!(best_shifted > 0.5, "{sm}: the other convention fits too ({best_shifted} px)");
    }
}
