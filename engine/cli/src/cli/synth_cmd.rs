//! `regtrack synth IMAGE OUT_DIR --sigma S --frames N --seed K [--walk]`.
use std::path::{Path, PathBuf};

use clap::Args;
use regtrack::image::load_gray;
use regtrack::io::{check_output_dir, is_image_file, same_path, Input};
use regtrack::progress::Progress;
use regtrack::synth::{
    default_box, write_frame, write_ground_truth, Degradation, FrameStream, Occluder, RbfIllumination,
};
use regtrack::{Error, Quad, Result, SsmKind};

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Source image (any common format; converted to grayscale).
    pub image: PathBuf,
    /// Output folder (created): frame00001.png, ... and groundtruth.txt. A folder that already
    /// holds frames or a ground truth is refused (see --force).
    pub out_dir: PathBuf,
    /// Replace the frames (image files) and groundtruth.txt already in OUT_DIR; other files
    /// stay.
    #[arg(long)]
    pub force: bool,
    /// No progress output on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Standard deviation of the corner perturbation, pixels.
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub sigma: f64,
    /// Number of frames (frame 1 is the unwarped image; at least 1).
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    pub frames: i64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Kind of motion: homography (the 4 corners perturbed), or a low-DOF SSM whose
    /// characteristic points are perturbed (thesis §8.1.1). sl3 and cbh are other
    /// parametrisations of the homography's motion: use homography.
    #[arg(long, default_value = "homography",
          value_parser = super::names_parser(&["homography", "affine", "similitude", "isometry", "ast", "ist", "translation"]))]
    pub motion: String,
    /// Additive Gaussian pixel noise, 8-bit units (the thesis's sets 2 and 3: 10).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub noise: f64,
    /// RBF illumination change on the object (3x3 control points, gain sigma 0.2, bias sigma 20:
    /// the thesis's set 3).
    #[arg(long)]
    pub illumination: bool,
    /// A textured occluder sliding over the object from its left edge to its right one,
    /// covering 20-40 % of it (frames 2 on).
    #[arg(long)]
    pub occluder: bool,
    /// Compress every frame as JPEG with this quality (the thesis: 25).
    #[arg(long)]
    pub jpeg_quality: Option<u8>,
    /// A random walk: each frame moves the object from where it is in the previous frame (the
    /// steps accumulate, so a tracker must follow them frame to frame), instead of from the
    /// initial box. The walk stays 2 px inside the image and within half to twice the initial
    /// area.
    #[arg(long)]
    pub walk: bool,
    /// Object box x1,y1,...,x4,y4 (UL, UR, LR, LL); default: centred, half the image size.
    #[arg(long = "box", value_parser = super::parse_quad, allow_hyphen_values = true)]
    pub object: Option<Quad>,
}

pub fn run(a: SynthArgs) -> Result<()> {
    let motion: SsmKind = a.motion.parse().map_err(Error::Config)?;
    if a.frames < 1 {
        return Err(Error::Config(format!("--frames {}: the sequence needs at least one frame", a.frames)));
    }
    let n = a.frames as usize;
    check_output_dir(&a.out_dir, &[Input { what: "the source image", path: &a.image }])?;
    let existing = old_sequence_files(&a.out_dir)?;
    if existing.iter().any(|p| same_path(p, &a.image)) {
        return Err(Error::Output {
            path: a.out_dir.clone(),
            msg: format!("holds the source image {}; write the sequence to another folder", a.image.display()),
        });
    }
    if !existing.is_empty() && !a.force {
        return Err(Error::Output {
            path: a.out_dir.clone(),
            msg: format!(
                "already holds a sequence ({} frames or ground-truth files, e.g. {}); give another folder, or --force to replace them",
                existing.len(),
                existing[0].file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
            ),
        });
    }
    let src = load_gray(&a.image)?;
    let object = a.object.unwrap_or_else(|| default_box(src.width(), src.height()));
    let degradation = Degradation {
        noise_sigma: a.noise,
        illumination: a.illumination.then(RbfIllumination::default),
        jpeg_quality: a.jpeg_quality,
        occluder: a.occluder.then(Occluder::default),
    };
    let degrade = (degradation != Degradation::default()).then_some(&degradation);
    let stream = FrameStream::new(&src, &object, motion, a.sigma, n, a.seed, degrade)?;
    let stream = if a.walk { stream.random_walk()? } else { stream };
    for p in &existing {
        std::fs::remove_file(p).map_err(|e| Error::io(p, e))?;
    }
    std::fs::create_dir_all(&a.out_dir).map_err(|e| Error::io(&a.out_dir, e))?;
    // Each frame is written as soon as it is made; the ground truth last.
    let progress = Progress::new("synth", "frames", n as u64, a.quiet);
    let mut ground_truth = Vec::with_capacity(n);
    for (i, f) in stream.enumerate() {
        let f = f?;
        write_frame(&a.out_dir, i, &f.frame)?;
        ground_truth.push(f.ground_truth);
        progress.inc(1);
    }
    progress.finish();
    write_ground_truth(&a.out_dir, &ground_truth)?;
    println!(
        "wrote {n} frames and groundtruth.txt to {} ({motion} {}, sigma {} px, seed {})",
        a.out_dir.display(),
        if a.walk { "random walk" } else { "motion" },
        a.sigma,
        a.seed
    );
    Ok(())
}

/// The files of a sequence already in `dir`: image files and `groundtruth.txt`.
fn old_sequence_files(dir: &Path) -> Result<Vec<PathBuf>> {
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        if is_image_file(&p) || p.file_name().is_some_and(|n| n == "groundtruth.txt") {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}
