//! SLAM-style point tracking with the `klt` preset: Shi-Tomasi corners tracked through a
//! synthetic sequence, lost tracks replaced by new corners away from the live ones, so that
//! the number of tracks stays at the target.
//!
//! `cargo run --release -p regtrack-core --example point_tracking`
use regtrack_core::image::load_gray;
use regtrack_core::points::{shi_tomasi_avoiding, KltConfig, PointPyramid, PointResult, PointTracker};
use regtrack_core::synth::{default_box, FrameStream};
use regtrack_core::{DVec2, SsmKind};

fn main() -> regtrack_core::Result<()> {
    let src = load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/gravel.png"))?;
    let object = default_box(src.width(), src.height());
    let frames: Vec<_> =
        FrameStream::new(&src, &object, SsmKind::Homography, 2.0, 6, 3, None)?.collect::<regtrack_core::Result<_>>()?;
    let target = 300;
    // A strict forward-backward check, so that tracks are lost and re-detection has work.
    let cfg = KltConfig { fb_threshold: Some(0.01), ..Default::default() };
    let mut tracker = PointTracker::new(cfg)?;
    let mut points: Vec<DVec2> = shi_tomasi_avoiding(&frames[0].frame, target, 0.01, 7.0, 3, &[])?;
    let mut prev = PointPyramid::new(&frames[0].frame, &cfg);
    let mut next = PointPyramid::default();
    let mut results = Vec::new();
    let (mut lost, mut detected) = (0, 0);
    for f in &frames[1..] {
        next.rebuild(&f.frame, &cfg);
        results.resize(points.len(), PointResult::BLANK);
        tracker.track_into(&prev, &next, &points, None, &mut results)?;
        let before = points.len();
        points = results.iter().filter(|r| r.status.is_ok()).map(|r| r.position).collect();
        lost += before - points.len();
        let new = shi_tomasi_avoiding(&f.frame, target - points.len(), 0.01, 7.0, 3, &points)?;
        detected += new.len();
        points.extend(new);
        std::mem::swap(&mut prev, &mut next);
    }
    println!("point tracking: {lost} tracks lost, {detected} re-detected, {} alive (target {target})", points.len());
    assert_eq!(points.len(), target, "re-detection keeps the target number of tracks");
    Ok(())
}
