//! SLAM-style point tracking with the `klt` preset ([`PointTracks`], the type the C ABI and the
//! Python bindings drive too): Shi-Tomasi corners tracked through a synthetic sequence, lost
//! tracks replaced by new corners away from the live ones, so that the number of tracks stays
//! at the target.
//!
//! `cargo run --release -p regtrack-core --example point_tracking`
use regtrack_core::image::load_gray;
use regtrack_core::points::PointTracks;
use regtrack_core::synth::{default_box, FrameStream};
use regtrack_core::SsmKind;

fn main() -> regtrack_core::Result<()> {
    let src = load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/gravel.png"))?;
    let object = default_box(src.width(), src.height());
    let mut frames = FrameStream::new(&src, &object, SsmKind::Homography, 2.0, 6, 3, None)?;
    let target = 300;
    // A strict forward-backward check, so that tracks are lost and re-detection has work.
    let mut tracks = PointTracks::new("klt,fb=0.01".parse().map_err(regtrack_core::Error::Config)?)?;
    let first = frames.next().expect("a first frame")?;
    tracks.next_frame(first.frame)?;
    tracks.detect(target, 7.0)?;
    let (mut lost, mut detected) = (0, 0);
    for f in frames {
        tracks.next_frame(f?.frame)?;
        lost += tracks.last_update().filter(|(_, r)| !r.status.is_ok()).count();
        detected += tracks.detect(target - tracks.len(), 7.0)?.count();
    }
    println!("point tracking: {lost} tracks lost, {detected} re-detected, {} alive (target {target})", tracks.len());
    assert_eq!(tracks.len(), target, "re-detection keeps the target number of tracks");
    Ok(())
}
