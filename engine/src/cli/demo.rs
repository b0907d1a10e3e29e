//! `regtrack demo`: a synthetic sequence from an embedded image, tracked with ICLK + SSD +
//! homography under the thesis's synthetic protocol; writes corners, ground truth and an
//! annotated preview.
use std::path::PathBuf;

use clap::Args;
use regtrack::draw::{draw_quad, to_rgb};
use regtrack::image::{load_gray_from_memory, Smoothing};
use regtrack::io::{write_atomic, write_corners, CornerRow};
use regtrack::synth::{default_box, generate};
use regtrack::{Error, Frame, Result, Tracker, TrackerConfig};

use super::run::{track_frames, Protocol};

/// "camera" from the scikit-image sample data (CC0, see fixtures/LICENSES.md).
const EMBEDDED: &[u8] = include_bytes!("../../../fixtures/images/camera.png");

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (created).
    #[arg(long, default_value = "regtrack-demo")]
    pub out: PathBuf,
    /// Frames in the synthetic sequence.
    #[arg(long, default_value_t = 100)]
    pub frames: usize,
    /// Corner perturbation, pixels.
    #[arg(long, default_value_t = 3.0)]
    pub sigma: f64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

pub fn run(a: DemoArgs) -> Result<()> {
    let src = load_gray_from_memory(EMBEDDED)?;
    let object = default_box(src.width(), src.height());
    let seq = generate(&src, &object, a.sigma, a.frames.max(2), a.seed)?;
    let smoothing = Smoothing::default();
    let cfg = TrackerConfig::default();
    let mut tracker = Tracker::new(cfg.clone())?;
    tracker.initialize(&Frame::new(&seq.frames[0], Some(&smoothing)), &object)?;
    let names = |i: usize| format!("frame{:05}.png", i + 1);
    let mut load = |i: usize| Ok(Frame::new(&seq.frames[i], Some(&smoothing)));
    let n = seq.frames.len();
    let (rows, summary) =
        track_frames(&mut tracker, n, &names, &mut load, &object, Some(&seq.ground_truth), Protocol::ResetToInit)?;

    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    write_corners(a.out.join("corners.txt"), &rows)?;
    let gt: Vec<CornerRow> =
        (0..n).map(|i| CornerRow { frame: names(i), corners: Some(seq.ground_truth[i]) }).collect();
    write_corners(a.out.join("groundtruth.txt"), &gt)?;
    // Preview: the frame with the largest perturbation; ground truth green, tracker red.
    let worst = (1..n)
        .max_by(|&i, &j| {
            seq.ground_truth[i].alignment_error(&object).total_cmp(&seq.ground_truth[j].alignment_error(&object))
        })
        .unwrap_or(0);
    let mut img = to_rgb(&seq.frames[worst]);
    draw_quad(&mut img, &object, [80, 80, 255]);
    draw_quad(&mut img, &seq.ground_truth[worst], [0, 220, 0]);
    if let Some(q) = rows[worst].corners {
        draw_quad(&mut img, &q, [255, 0, 0]);
    }
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Error::io(a.out.join("preview.png"), std::io::Error::other(e)))?;
    write_atomic(a.out.join("preview.png"), &png)?;

    println!("regtrack demo: {}+{}+{} on a synthetic sequence of the embedded 'camera' image", cfg.sm, cfg.am, cfg.ssm);
    println!(
        "  {n} frames, corner noise sigma = {} px, seed {}, every frame starts from the initial box",
        a.sigma, a.seed
    );
    println!("  SIMD backend: {}", regtrack_kernels::simd_backend());
    summary.print();
    println!(
        "wrote {0}/corners.txt, {0}/groundtruth.txt and {0}/preview.png (frame {1}: blue = initial box, green = truth, red = tracker)",
        a.out.display(),
        worst + 1
    );
    Ok(())
}
