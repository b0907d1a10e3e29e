//! Many trackers as one batch: 16 patches of one image tracked through a known translation,
//! added and removed while the batch runs.
//!
//! `cargo run --release -p regtrack-core --example batch`
use regtrack_core::image::{load_gray, Smoothing};
use regtrack_core::synth::warp_image;
use regtrack_core::{DMat3, DVec2, Frame, Quad, TrackerBatch, TrackerConfig};

fn main() -> regtrack_core::Result<()> {
    let src = load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/gravel.png"))?;
    let shift = DVec2::new(2.5, -1.5);
    let moved = warp_image(&src, &DMat3::from_translation(shift));
    let smoothing = Smoothing::default();
    let (f0, f1) = (Frame::new(&src, Some(&smoothing)), Frame::new(&moved, Some(&smoothing)));
    let mut batch = TrackerBatch::new(TrackerConfig::default())?;
    let mut ids = Vec::new();
    for gy in 0..4 {
        for gx in 0..4 {
            let (x, y) = (60.0 + 90.0 * gx as f64, 40.0 + 80.0 * gy as f64);
            ids.push((Quad::from_rect(x, y, 60.0, 50.0), batch.add(&f0, &Quad::from_rect(x, y, 60.0, 50.0))?));
        }
    }
    // One tracker leaves before the update.
    let (_, gone) = ids.pop().expect("16 trackers");
    batch.remove(gone)?;
    batch.update(&f1)?;
    let mut worst = 0.0f64;
    for (start, id) in &ids {
        let r = batch.result(*id)?;
        let want = Quad(start.0.map(|c| c + shift));
        let e = if r.status.is_ok() { r.corners.alignment_error(&want) } else { f64::INFINITY };
        worst = worst.max(e);
    }
    println!("batch: {} trackers, worst alignment error {worst:.4} px", ids.len());
    assert!(worst < 0.1, "every tracker should find the translation");
    Ok(())
}
