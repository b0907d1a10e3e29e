//! `regtrack demo`: a synthetic sequence from an embedded image, tracked with ICLK + SSD +
//! homography under the thesis's synthetic protocol; writes corners, ground truth and an
//! annotated preview.
use std::path::PathBuf;

use clap::Args;
use regtrack::draw::{draw_quad, to_rgb, write_png};
use regtrack::image::{load_gray_from_memory, Smoothing};
use regtrack::io::{check_output_dir, write_corners};
use regtrack::progress::Progress;
use regtrack::synth::{default_box, frame_name, write_ground_truth, FrameStream};
use regtrack::{Error, Frame, Result, SsmKind, Tracker, TrackerConfig};

use super::run::{track_frames, BadFrames, Protocol};

/// "camera" from the scikit-image sample data (CC0, see fixtures/LICENSES.md).
const EMBEDDED: &[u8] = include_bytes!("../../../../fixtures/images/camera.png");

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (created; checked before the work starts).
    #[arg(long, default_value = "regtrack-demo")]
    pub out: PathBuf,
    /// Frames in the synthetic sequence (at least 2).
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    pub frames: i64,
    /// Corner perturbation, pixels.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    pub sigma: f64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No progress output on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

pub fn run(a: DemoArgs) -> Result<()> {
    if a.frames < 2 {
        return Err(Error::Config(format!("--frames {}: the demo needs at least 2 frames", a.frames)));
    }
    let n = a.frames as usize;
    check_output_dir(&a.out, &[])?;
    let src = load_gray_from_memory(EMBEDDED)?;
    let object = default_box(src.width(), src.height());
    // Frames are made one at a time as the tracker asks for them: memory does not grow with
    // the sequence.
    let stream = FrameStream::new(&src, &object, SsmKind::Homography, a.sigma, n, a.seed, None)?;
    let ground_truth = stream.ground_truth();
    // Preview: the frame with the largest perturbation; ground truth green, tracker red.
    let worst = (1..n)
        .max_by(|&i, &j| ground_truth[i].alignment_error(&object).total_cmp(&ground_truth[j].alignment_error(&object)))
        .unwrap_or(0);
    let smoothing = Smoothing::default();
    let cfg = TrackerConfig::default();
    let mut tracker = Tracker::new(cfg.clone())?;
    let mut stream = stream;
    let mut preview = None;
    let mut next = |i: usize| -> Result<Frame> {
        let f = stream.next().expect("one frame per index")?;
        if i == worst {
            preview = Some(f.frame.clone());
        }
        Ok(Frame::from_plane(f.frame, Some(&smoothing)))
    };
    tracker.initialize(&next(0)?, &object)?;
    let names = |i: usize| frame_name(i);
    let progress = Progress::new("demo", "frames", (n - 1) as u64, a.quiet);
    let (rows, summary) = track_frames(
        &mut tracker,
        n,
        &names,
        &mut next,
        &object,
        Some(&ground_truth),
        Protocol::ResetToInit,
        BadFrames::Error,
        &progress,
    )?;
    progress.finish();

    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    write_corners(a.out.join("corners.txt"), &rows)?;
    write_ground_truth(&a.out, &ground_truth)?;
    let frame = preview.expect("the worst frame was made");
    let mut img = to_rgb(&frame);
    draw_quad(&mut img, &object, [80, 80, 255]);
    draw_quad(&mut img, &ground_truth[worst], [0, 220, 0]);
    if let Some(q) = rows[worst].corners {
        draw_quad(&mut img, &q, [255, 0, 0]);
    }
    write_png(&a.out.join("preview.png"), &img)?;

    println!(
        "regtrack demo: {}+{}+{} on a synthetic sequence of the embedded 'camera' image",
        cfg.sm,
        cfg.am_name(),
        cfg.ssm
    );
    println!(
        "  {n} frames, corner noise sigma = {} px, seed {}, every frame starts from the initial box",
        a.sigma, a.seed
    );
    println!(
        "  SIMD path: {} (chosen at run time; REGTRACK_SIMD=scalar|sse2|avx2|avx512 forces one)",
        regtrack::simd::active_name()
    );
    summary.print();
    println!(
        "wrote {0}/corners.txt, {0}/groundtruth.txt and {0}/preview.png (frame {1}: blue = initial box, green = truth, red = tracker)",
        a.out.display(),
        worst + 1
    );
    Ok(())
}
