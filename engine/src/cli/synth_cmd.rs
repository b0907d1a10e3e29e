//! `regtrack synth IMAGE OUT_DIR --sigma S --frames N --seed K`.
use std::path::PathBuf;

use clap::Args;
use regtrack::image::load_gray;
use regtrack::synth::{default_box, degrade, generate_motion, write_sequence, Degradation, RbfIllumination};
use regtrack::{Quad, Result, SsmKind};

#[derive(Args, Debug)]
pub struct SynthArgs {
    /// Source image (any common format; converted to grayscale).
    pub image: PathBuf,
    /// Output folder (created): frame00001.png, ... and groundtruth.txt.
    pub out_dir: PathBuf,
    /// Standard deviation of the corner perturbation, pixels.
    #[arg(long, default_value_t = 4.0)]
    pub sigma: f64,
    /// Number of frames (frame 1 is the unwarped image).
    #[arg(long, default_value_t = 100)]
    pub frames: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Kind of motion: homography (the 4 corners perturbed), or a low-DOF SSM whose
    /// characteristic points are perturbed (thesis §8.1.1): translation, isometry, similitude,
    /// affine, ist, ast.
    #[arg(long, default_value = "homography")]
    pub motion: SsmKind,
    /// Additive Gaussian pixel noise, 8-bit units (the thesis's sets 2 and 3: 10).
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// RBF illumination change on the object (3x3 control points, gain sigma 0.2, bias sigma 20:
    /// the thesis's set 3).
    #[arg(long)]
    pub illumination: bool,
    /// Compress every frame as JPEG with this quality (the thesis: 25).
    #[arg(long)]
    pub jpeg_quality: Option<u8>,
    /// Object box x1,y1,...,x4,y4 (UL, UR, LR, LL); default: centred, half the image size.
    #[arg(long = "box", value_parser = super::parse_quad, allow_hyphen_values = true)]
    pub object: Option<Quad>,
}

pub fn run(a: SynthArgs) -> Result<()> {
    let src = load_gray(&a.image)?;
    let object = a.object.unwrap_or_else(|| default_box(src.width(), src.height()));
    let seq = generate_motion(&src, &object, a.motion, a.sigma, a.frames, a.seed)?;
    let degradation = Degradation {
        noise_sigma: a.noise,
        illumination: a.illumination.then(RbfIllumination::default),
        jpeg_quality: a.jpeg_quality,
    };
    let seq = if degradation == Degradation::default() { seq } else { degrade(&seq, &degradation, a.seed)? };
    write_sequence(&a.out_dir, &seq)?;
    println!(
        "wrote {} frames and groundtruth.txt to {} ({} motion, sigma {} px, seed {})",
        seq.frames.len(),
        a.out_dir.display(),
        a.motion,
        a.sigma,
        a.seed
    );
    Ok(())
}
