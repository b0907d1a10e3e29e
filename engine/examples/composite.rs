//! Composite trackers: a grid tracker (10 × 10 `klt` sub-trackers, LMS fit) and the LMES cascade
//! (that grid, then ESM + NCC) on a frame where a textured occluder covers a third of the
//! object, with the grid's inlier mask.
//!
//! `cargo run --release -p regtrack-core --example composite`
use regtrack_core::composite::{CascadeBatch, CascadeConfig, FrameSet, GridBatch, GridConfig};
use regtrack_core::geometry::mat3_from_rows;
use regtrack_core::image::load_gray;
use regtrack_core::ssm::estimate::{RobustMethod, RobustParams};
use regtrack_core::synth::warp_image;
use regtrack_core::{Plane, Quad};

fn main() -> regtrack_core::Result<()> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/");
    let (src, other) = (load_gray(format!("{dir}gravel.png"))?, load_gray(format!("{dir}brick.png"))?);
    let g = mat3_from_rows([1.02, 0.015, 10.0, -0.01, 0.99, -12.0, 5e-5, -4e-5, 1.0]);
    let warped = warp_image(&src, &g);
    // The occluder: brick texture over x 120..240 of the new frame.
    let next = Plane::from_fn(512, 512, |x, y| {
        if (120..240).contains(&x) && (150..380).contains(&y) {
            other.at(x, y)
        } else {
            warped.at(x, y)
        }
    });
    let object = Quad::from_rect(150.0, 170.0, 220.0, 180.0);
    let truth = object.warped(&g);
    let (f0, f1) = (FrameSet::new(src), FrameSet::new(next));

    let lms = RobustParams { method: RobustMethod::Lms, ..Default::default() };
    let mut grids = GridBatch::new(GridConfig { estimator: lms, ..Default::default() })?;
    let id = grids.add(&f0, &object)?;
    grids.update(&f1)?;
    let r = grids.result(id)?;
    let outliers = grids.inliers(id)?.iter().filter(|&&b| !b).count();
    let grid_error = r.corners.alignment_error(&truth);
    println!("grid (LMS): {:?}, alignment error {grid_error:.3} px, {outliers} of 100 sub-trackers outliers", r.status);

    let mut lmes = CascadeBatch::new(CascadeConfig::lmes())?;
    let id = lmes.add(&f0, &object)?;
    lmes.update(&f1)?;
    let r = lmes.result(id)?;
    let lmes_error = r.corners.alignment_error(&truth);
    // The ESM + NCC layer still sees the occluder's pixels and is pulled by them (about a pixel
    // here); dropping the grid's outliers from its pixels (selective pixel integration) is what
    // the thesis adds for that.
    println!("lmes: {:?}, alignment error {lmes_error:.3} px", r.status);
    assert!(grid_error < 0.5 && outliers >= 25, "the grid should hold the object and reject the occluded sub-trackers");
    assert!(r.status.is_ok() && lmes_error < 5.0, "lmes should hold the object");
    Ok(())
}
