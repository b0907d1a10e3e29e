//! Aerial-image registration (thesis §7.5 / Ch. 10): the frames of a moving UAV camera,
//! registered into a larger reference image (a satellite view) by a tracker whose template is
//! taken from the reference itself. The camera tilts (perspective), climbs and descends (scale),
//! turns, and the light changes (gain and bias); the tracker follows the template into each
//! frame, and the inverse of its warp maps the frame's footprint onto the reference. The
//! footprints are drawn on the reference, and the registration error is measured against the
//! known camera path.
//!
//! `cargo run --release -p regtrack-core --example aerial -- [OUT.png] [TRACKER_SPEC]`
//! (default `aerial.png`, `esm/ncc/homography,res=100`).
use regtrack_core::draw::{draw_quad, to_rgb, write_png};
use regtrack_core::geometry::homography_from_quads;
use regtrack_core::image::{load_gray, Smoothing};
use regtrack_core::synth::warp_to;
use regtrack_core::{DMat3, DVec2, Error, Frame, Plane, Quad, Tracker, TrackerSpec};

const FRAMES: usize = 60;
const W: usize = 320;
const H: usize = 240;

/// Camera `k`: frame pixel → reference pixel. Around the reference's centre the camera drifts
/// ±60 px, turns ±10°, changes its height by ±15 % and tilts (a projective term up to 4e-4).
fn camera(k: usize, centre: DVec2) -> DMat3 {
    let t = k as f64 / (FRAMES - 1) as f64;
    let tau = std::f64::consts::TAU;
    let c = centre + DVec2::new(60.0 * (tau * t).sin(), 40.0 * (tau * t * 0.5).sin());
    let angle = 10f64.to_radians() * (tau * t * 0.75).sin();
    let scale = 1.0 + 0.15 * (tau * t * 0.5).sin();
    let tilt =
        DMat3::from_cols_array(&[1.0, 0.0, 4e-4 * (tau * t).cos(), 0.0, 1.0, 3e-4 * (tau * t).sin(), 0.0, 0.0, 1.0]);
    DMat3::from_translation(c)
        * DMat3::from_angle(angle)
        * DMat3::from_scale(DVec2::splat(scale))
        * tilt
        * DMat3::from_translation(-DVec2::new((W - 1) as f64 / 2.0, (H - 1) as f64 / 2.0))
}

/// The frame's gain and bias: the light changes over the flight.
fn light(k: usize) -> (f32, f32) {
    let t = k as f32 / (FRAMES - 1) as f32;
    (1.0 + 0.25 * (std::f32::consts::TAU * t).sin(), 20.0 * (std::f32::consts::TAU * t * 1.5).cos())
}

fn main() -> regtrack_core::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = std::path::PathBuf::from(args.first().map_or("aerial.png", String::as_str));
    let spec: TrackerSpec =
        args.get(1).map_or("esm/ncc/homography,res=100", String::as_str).parse().map_err(Error::Config)?;
    let reference = load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/rocket.jpg"))?;
    let centre = DVec2::new(reference.width() as f64 / 2.0, reference.height() as f64 / 2.0);
    // The template: the part of the reference under the central 70 % of the first frame (more
    // leaves the frame when the camera turns and climbs; less extrapolates its error to the
    // footprint's corners).
    let first = camera(0, centre);
    let inner = Quad::from_rect(W as f64 * 0.15, H as f64 * 0.15, W as f64 * 0.7, H as f64 * 0.7);
    let template = inner.warped(&first);
    let smoothing = Smoothing::default();
    let mut tracker = Tracker::new(spec.config.clone())?;
    tracker.initialize(&Frame::new(&reference, Some(&smoothing)), &template)?;
    // The first frame's registration is known (where the flight starts): the template is at
    // the frame's centre.
    tracker.set_corners(&inner)?;
    let mut img = to_rgb(&reference);
    let mut errors = Vec::new();
    for k in 0..FRAMES {
        let cam = camera(k, centre);
        let (gain, bias) = light(k);
        let view = warp_to(&reference, &cam.inverse(), W, H);
        let view = Plane::from_fn(W, H, |x, y| (gain * view.at(x, y) + bias).round().clamp(0.0, 255.0));
        let r = tracker.update(&Frame::new(&view, Some(&smoothing)))?;
        if !r.status.is_ok() {
            return Err(Error::Config(format!("the tracker lost the reference patch at frame {}", k + 1)));
        }
        // Frame → reference: the template's corners in the frame go to its corners in the reference.
        let to_reference = homography_from_quads(&r.corners, &template)?;
        let footprint = Quad::frame(W, H).warped(&to_reference);
        let truth = Quad::frame(W, H).warped(&cam);
        errors.push(footprint.0.iter().zip(&truth.0).map(|(a, b)| (*a - *b).length()).sum::<f64>() / 4.0);
        if k % 15 == 0 || k == FRAMES - 1 {
            draw_quad(&mut img, &truth, [0, 220, 0]);
            draw_quad(&mut img, &footprint, [255, 0, 0]);
        }
    }
    write_png(&out, &img)?;
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    println!(
        "aerial: {FRAMES} frames of {W}x{H} registered into the {}x{} reference with {spec} -> {}",
        reference.width(),
        reference.height(),
        out.display()
    );
    println!(
        "registration error (mean footprint corner error): mean {mean:.3} px, median {:.3} px, max {:.3} px",
        sorted[FRAMES / 2],
        sorted[FRAMES - 1]
    );
    let per_frame: Vec<String> = errors.iter().map(|e| format!("{e:.2}")).collect();
    println!("per frame: {}", per_frame.join(" "));
    assert!(sorted[FRAMES - 1] < 3.0, "registration error up to {} px", sorted[FRAMES - 1]);
    Ok(())
}
