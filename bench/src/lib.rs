//! Shared setup of the benches: realistic kernel inputs built from a real fixture image (a 50×50
//! grid warped by a homography onto `camera.png`, as in one ICLK iteration).
use regtrack::geometry::{homography_from_quads, mat3_to_rows_f32, Quad};
use regtrack::synth::{default_box, FrameStream};
use regtrack::{Frame, Par, Plane, SsmKind, TrackerConfig};
use regtrack_kernels::{pad_to_lanes, sample::sample_bilinear_scalar, warp::warp_projective_scalar};

/// Fixed seed of every bench input.
pub const SEED: u64 = 0x5eed_0000_0000_0b01;

/// The inputs of one ICLK + SSD + homography iteration on a `res × res` grid.
pub struct IterationData {
    /// The smoothed frame.
    pub frame: Frame,
    /// Grid points (padded).
    pub gx: Vec<f32>,
    /// Grid points (padded).
    pub gy: Vec<f32>,
    /// Grid → image matrix, row-major.
    pub m: [f32; 9],
    /// Template values.
    pub i0: Vec<f32>,
    /// Steepest-descent images, 8 planes.
    pub sd: Vec<f32>,
    /// Padded pixel count.
    pub n: usize,
}

impl IterationData {
    /// Builds the inputs for a `res × res` grid on `camera.png`.
    pub fn new(res: usize) -> Self {
        let img: Plane = regtrack_e2e::fixture("camera.png");
        let frame = regtrack_e2e::frame(&img);
        let grid = regtrack::grid::SamplingGrid::new(res, res).expect("grid");
        let n = pad_to_lanes(grid.len());
        let object = default_box(img.width(), img.height());
        let mut moved = object;
        moved.0[1].x += 3.0;
        moved.0[2].y -= 2.5;
        moved.0[3].x -= 1.5;
        let m = mat3_to_rows_f32(&homography_from_quads(&Quad::UNIT_SQUARE, &moved).expect("homography"));
        let (mut xs, mut ys, mut i0, mut mask) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        warp_projective_scalar(&mut xs, &mut ys, grid.xs(), grid.ys(), &m);
        sample_bilinear_scalar(&mut i0, &mut mask, &frame.image().view(), &xs, &ys);
        let mut s = SEED;
        let sd = (0..8 * n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 400.0
            })
            .collect();
        Self { frame, gx: grid.xs().to_vec(), gy: grid.ys().to_vec(), m, i0, sd, n }
    }
}

/// Scratch buffers of one iteration.
pub struct IterationBuffers {
    /// Warped x.
    pub xs: Vec<f32>,
    /// Warped y.
    pub ys: Vec<f32>,
    /// Sampled values.
    pub it: Vec<f32>,
    /// Mask.
    pub valid: Vec<f32>,
    /// Residual.
    pub r: Vec<f32>,
    /// `Jᵀr`.
    pub g: [f64; 8],
}

impl IterationBuffers {
    /// Buffers for `n` (padded) pixels.
    pub fn new(n: usize) -> Self {
        Self { xs: vec![0.0; n], ys: vec![0.0; n], it: vec![0.0; n], valid: vec![0.0; n], r: vec![0.0; n], g: [0.0; 8] }
    }
}

/// The object the random-walk benches track: the central box of 40 % of `src`'s size.
pub fn walk_box(src: &Plane) -> Quad {
    let (w, h) = (src.width() as f64, src.height() as f64);
    Quad::from_rect((w * 0.3).round(), (h * 0.3).round(), (w * 0.4).round(), (h * 0.4).round())
}

/// A random walk (`FrameStream::random_walk`, homography steps of `N(0, sigma²)` px per corner)
/// of [`walk_box`] over `src`: the smoothed frames and their ground truth.
pub fn walk(src: &Plane, sigma: f64, frames: usize, seed: u64) -> (Vec<Frame>, Vec<Quad>) {
    FrameStream::new(src, &walk_box(src), SsmKind::Homography, sigma, frames, seed, None)
        .and_then(FrameStream::random_walk)
        .expect("walk")
        .map(|f| f.expect("frame"))
        .map(|f| (regtrack_e2e::frame(&f.frame), f.ground_truth))
        .unzip()
}

/// `cfg` with the settings of the issue-13 walks: one core, homography, at most `max_iters`
/// iterations, ε = 1e-4 px.
pub fn on_one_core(mut cfg: TrackerConfig, max_iters: u32) -> TrackerConfig {
    (cfg.par, cfg.max_iters, cfg.epsilon, cfg.ssm) = (Par::Seq, max_iters, 1e-4, SsmKind::Homography);
    cfg
}

/// Update times and alignment errors of one tracker over a sequence.
pub struct Timed {
    /// Update times, seconds, sorted.
    pub sorted: Vec<f64>,
    /// Mean update time, seconds.
    pub mean: f64,
    /// Alignment error per frame (`∞` where the update reported failure).
    pub errors: Vec<f64>,
}

impl Timed {
    /// Times `update` on every frame after the first (only the call is timed), against `truth`;
    /// `update` returns the frame's result.
    pub fn run<F>(frames: &[F], truth: &[Quad], mut update: impl FnMut(&F) -> regtrack::TrackResult) -> Self {
        let (mut sorted, mut errors) = (Vec::with_capacity(frames.len()), Vec::with_capacity(frames.len()));
        for (f, gt) in frames.iter().zip(truth).skip(1) {
            let start = std::time::Instant::now();
            let r = update(f);
            sorted.push(start.elapsed().as_secs_f64());
            errors.push(if r.status.is_ok() { r.corners.alignment_error(gt) } else { f64::INFINITY });
        }
        let mean = sorted.iter().sum::<f64>() / sorted.len() as f64;
        sorted.sort_by(f64::total_cmp);
        Self { sorted, mean, errors }
    }

    /// The summary every bench prints: frames/s (1 / mean), mean and median update in µs, the
    /// mean error and the frames over 5 px.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "frames_per_s": 1.0 / self.mean, "mean_us": 1e6 * self.mean,
            "median_us": 1e6 * self.sorted[self.sorted.len() / 2],
            "mean_error_px": self.errors.iter().sum::<f64>() / self.errors.len() as f64,
            "frames_over_5px": self.errors.iter().filter(|e| **e > 5.0).count(),
        })
    }
}

/// The quantile `q` of sorted values (nearest rank; NaN when there are none).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

/// `a`'s fields and then `b`'s, one JSON object.
pub fn merged(mut a: serde_json::Value, b: serde_json::Value) -> serde_json::Value {
    if let (Some(a), serde_json::Value::Object(b)) = (a.as_object_mut(), b) {
        a.extend(b);
    }
    a
}
