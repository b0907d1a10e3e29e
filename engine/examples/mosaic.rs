//! Online mosaicing (thesis §7.5 / Ch. 10): a camera pans, turns and zooms over a large image;
//! a homography tracker on the central patch measures each frame-to-frame homography, their
//! chain maps every frame into the first one's coordinates, and the frames are warped into one
//! mosaic. The chain's drift is measured against the known camera path.
//!
//! `cargo run --release -p regtrack-core --example mosaic -- [OUT.png] [TRACKER_SPEC]`
//! (default `mosaic.png`, `esm/ncc/homography`).
use regtrack_core::composite::PatchTracks;
use regtrack_core::draw::{draw_quad, to_rgb, write_png};
use regtrack_core::geometry::{homography_from_quads, project};
use regtrack_core::image::load_gray;
use regtrack_core::mosaic::Mosaic;
use regtrack_core::synth::warp_to;
use regtrack_core::{DMat3, DVec2, Error, Quad};

/// Frames of the camera.
const FRAMES: usize = 100;
const W: usize = 320;
const H: usize = 240;

/// Camera `k`: frame pixel → source pixel. The centre sweeps 600 px to the right along a slow
/// wave, the camera turns by up to ±6° and zooms by ±8 %.
fn camera(k: usize) -> DMat3 {
    let t = k as f64 / (FRAMES - 1) as f64;
    let centre = DVec2::new(200.0 + 600.0 * t, 436.0 + 120.0 * (std::f64::consts::TAU * t).sin());
    let angle = 6f64.to_radians() * (std::f64::consts::PI * 2.0 * t).sin();
    let scale = 1.0 + 0.08 * (std::f64::consts::PI * 3.0 * t).sin();
    DMat3::from_translation(centre)
        * DMat3::from_angle(angle)
        * DMat3::from_scale(DVec2::splat(scale))
        * DMat3::from_translation(-DVec2::new((W - 1) as f64 / 2.0, (H - 1) as f64 / 2.0))
}

/// Mean distance of the frame corners mapped by `a` and by `b`.
fn corner_error(a: &DMat3, b: &DMat3) -> f64 {
    Quad::frame(W, H).0.iter().map(|&c| (project(a, c) - project(b, c)).length()).sum::<f64>() / 4.0
}

fn main() -> regtrack_core::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = std::path::PathBuf::from(args.first().map_or("mosaic.png", String::as_str));
    let spec = args.get(1).map_or("esm/ncc/homography", String::as_str);
    let src = load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/hubble_deep_field.jpg"))?;
    // The camera's view of the source: out(x) = src(camera · x).
    let frames: Vec<_> = (0..FRAMES).map(|k| warp_to(&src, &camera(k).inverse(), W, H)).collect();
    // The tracked patch: the central half of the frame, re-taken from each frame.
    let patch = Quad::from_rect(W as f64 / 4.0, H as f64 / 4.0, W as f64 / 2.0, H as f64 / 2.0);
    let mut tracks = PatchTracks::new(spec.parse().map_err(Error::Config)?)?;
    tracks.next_frame(frames[0].clone())?;
    let mut to_mosaic = vec![DMat3::IDENTITY];
    for frame in &frames[1..] {
        let id = tracks.add(&patch)?;
        tracks.next_frame(frame.clone())?;
        let r = tracks.result(id)?;
        if !r.status.is_ok() {
            return Err(Error::Config(format!("the tracker lost the patch at frame {}", to_mosaic.len() + 1)));
        }
        tracks.remove(id)?;
        // Previous frame → this frame, measured on the patch; this frame → mosaic by the chain.
        let step = homography_from_quads(&patch, &r.corners)?;
        to_mosaic.push(*to_mosaic.last().expect("the first frame's") * step.inverse());
    }
    // The truth: frame k → frame 0 is camera(0)⁻¹ · camera(k).
    let truth = |k: usize| camera(0).inverse() * camera(k);
    let drift: Vec<f64> = (0..FRAMES).map(|k| corner_error(&to_mosaic[k], &truth(k))).collect();
    let mut mosaic = Mosaic::covering((W, H), &to_mosaic, 4 << 20)?;
    for (f, m) in frames.iter().zip(&to_mosaic) {
        mosaic.add(f, m);
    }
    let mut img = to_rgb(&mosaic.to_plane());
    let shift = DMat3::from_translation(-mosaic.origin());
    for k in [0, FRAMES / 2, FRAMES - 1] {
        let q = |m: &DMat3| Quad::frame(W, H).warped(&(shift * *m));
        draw_quad(&mut img, &q(&truth(k)), [0, 220, 0]);
        draw_quad(&mut img, &q(&to_mosaic[k]), [255, 0, 0]);
    }
    write_png(&out, &img)?;
    let (mw, mh) = mosaic.size();
    println!(
        "mosaic: {FRAMES} frames of {W}x{H} tracked with {spec}, {mw}x{mh} canvas ({:.0} % covered) -> {}",
        100.0 * mosaic.coverage(),
        out.display()
    );
    println!(
        "chained drift (mean corner error against the camera path): frame 10 {:.3} px, frame 50 {:.3} px, frame {FRAMES} {:.3} px",
        drift[9],
        drift[49],
        drift[FRAMES - 1]
    );
    assert!(drift[FRAMES - 1] < 5.0, "the chain drifted {} px", drift[FRAMES - 1]);
    Ok(())
}
