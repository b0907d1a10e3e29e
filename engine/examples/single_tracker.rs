//! One tracker (ICLK + SSD + homography) through a synthetic sequence of a fixture image,
//! scored against the known warps: the library's simplest entry point.
//!
//! `cargo run --release -p regtrack-core --example single_tracker`
use regtrack_core::image::{load_gray, Smoothing};
use regtrack_core::metrics::alignment_error;
use regtrack_core::synth::{default_box, FrameStream};
use regtrack_core::{DMat3, Frame, SsmKind, Tracker, TrackerConfig};

fn main() -> regtrack_core::Result<()> {
    let src = load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/chelsea.png"))?;
    let object = default_box(src.width(), src.height());
    // 20 frames, each an independent random warp of the box (sigma 3 px), made one at a time.
    let frames = FrameStream::new(&src, &object, SsmKind::Homography, 3.0, 20, 7, None)?;
    let smoothing = Smoothing::default();
    let mut tracker = Tracker::new(TrackerConfig::default())?;
    let mut worst = 0.0f64;
    for (i, f) in frames.enumerate() {
        let f = f?;
        let frame = Frame::new(&f.frame, Some(&smoothing));
        if i == 0 {
            tracker.initialize(&frame, &object)?;
            continue;
        }
        tracker.reset()?; // every frame starts from the initial box (thesis §8.1.1)
        let r = tracker.update(&frame)?;
        let e = alignment_error(r.status.is_ok().then_some(&r.corners), &f.ground_truth);
        worst = worst.max(e);
        let _: DMat3 = f.warp; // the warp of the whole image, a glam matrix re-exported by regtrack
    }
    println!("single tracker: worst alignment error over 19 frames {worst:.4} px");
    assert!(worst < 1.0, "the tracker should converge on these small warps");
    Ok(())
}
