//! Synthetic sequences (thesis §8.1.1, first set "clean"; `evaluation.md` §1.4): frame 1 is the
//! source image; every later frame is the source warped by an independent random warp of the
//! chosen kind. The homography perturbs each of the 8 coordinates of the original box with
//! `N(0, σ²)` px and solves the DLT; the low-DOF motions perturb the SSM's characteristic points
//! (affine: bottom-left, bottom-right, top-centre; similitude, isometry, IST, AST: top-left and
//! bottom-right; translation: the centroid) and fit the SSM by least squares (isometry: the
//! similitude with its scale dropped). The whole image is warped with bilinear interpolation
//! (inverse mapping; pixels that map outside the source are 0) and quantised to 8 bits, as it
//! is when saved.
use std::path::Path;

use glam::{DMat3, DVec2};

use crate::error::{Error, Result};
use crate::geometry::{project, Quad};
use crate::image::Plane;
use crate::io::{write_atomic, write_corners, CornerRow};
use crate::rng::{gaussian, seeded};
use crate::ssm::{estimate::fit, sampler::characteristic_points, SsmKind};

/// The thesis's RBF illumination change (§5.3.3, `evaluation.md` §1.4): `R × R` control points at
/// the centres of the sub-regions of a `grid × grid` patch grid, per-control-point gains
/// `α_j ~ N(0, gain_sigma²)` and one bias `β ~ N(0, bias_sigma²)`; a pixel of the object at
/// patch-grid position `k` becomes `(1 + Σ_j W_jk α_j / Σ_j W_jk) I + β`,
/// `W_jk = 1/(1 + ‖k − c_j‖²)`. Only the object region changes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RbfIllumination {
    /// Control points per axis (thesis: 3).
    pub regions: usize,
    /// Patch-grid resolution the control points live on (thesis: 50).
    pub grid: usize,
    /// Standard deviation of the gains (the thesis scripts' 0.2).
    pub gain_sigma: f64,
    /// Standard deviation of the bias, 8-bit units (20).
    pub bias_sigma: f64,
}

impl Default for RbfIllumination {
    fn default() -> Self {
        Self { regions: 3, grid: 50, gain_sigma: 0.2, bias_sigma: 20.0 }
    }
}

/// A textured occluder sliding over the object (the occlusion set of issue 14, where single
/// trackers fail and robust grids should not): a band across the object, `width` of its width
/// and from beyond its top to beyond its bottom, in the object's own (ground-truth) frame. In
/// frame `i` of `n` (`i ≥ 1`) the band's centre sits at `−½ + (i − 1)/(n − 2)` object widths
/// from the object's centre, so it slides from the left edge to the right one and covers
/// between `width/2` and `width` of the object (40 % at most by default). Its texture moves
/// with it: seeded value noise of 8-bit gray levels on a lattice of `block` px, bilinearly
/// interpolated, as textured as the fixtures, so sub-trackers under it track it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occluder {
    /// The band's width as a fraction of the object's (default 0.4).
    pub width: f64,
    /// Lattice spacing of the texture, pixels (default 6).
    pub block: f64,
}

impl Default for Occluder {
    fn default() -> Self {
        Self { width: 0.4, block: 6.0 }
    }
}

impl Occluder {
    /// Gray level of the texture at `(x, y)` px of its own frame.
    fn texture(&self, x: f64, y: f64) -> f32 {
        let lattice = |i: i64, j: i64| {
            // SplitMix64 of the lattice point: fixed, so the set needs no random state.
            let mut z = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 56) as f64
        };
        let (u, v) = (x / self.block, y / self.block);
        let (i, j) = (u.floor(), v.floor());
        let (a, b) = (u - i, v - j);
        let (i, j) = (i as i64, j as i64);
        let top = lattice(i, j) * (1.0 - a) + lattice(i + 1, j) * a;
        let bottom = lattice(i, j + 1) * (1.0 - a) + lattice(i + 1, j + 1) * a;
        (top * (1.0 - b) + bottom * b) as f32
    }

    /// Paints the occluder into `data` (`w × h`) for an object at `object`, at slide position
    /// `s ∈ [0, 1]`.
    fn paint(&self, data: &mut [f32], w: usize, h: usize, object: &Quad, s: f64) -> Result<()> {
        let to_unit = crate::geometry::homography_from_quads(object, &Quad::UNIT_SQUARE)?;
        let c = -0.5 + s;
        let side = object.0[0].distance(object.0[1]).max(1.0);
        let tall = object.0[0].distance(object.0[3]).max(1.0);
        for y in 0..h {
            for x in 0..w {
                let u = project(&to_unit, DVec2::new(x as f64, y as f64));
                if (u.x - c).abs() <= self.width / 2.0 && u.y.abs() <= 0.6 {
                    data[y * w + x] = self.texture((u.x - c) * side, u.y * tall);
                }
            }
        }
        Ok(())
    }
}

/// Degradations of the harder synthetic sets (thesis §8.1.1): set 2 adds pixel noise, set 3
/// noise and an RBF illumination change; all frames are JPEG-compressed (quality 25 in the
/// thesis). Applied after the geometric warp, in this order: illumination (frames 2+, object
/// only), the occluder (frames 2+), noise (every pixel of every frame), 8-bit quantisation,
/// JPEG.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Degradation {
    /// Standard deviation of the additive Gaussian pixel noise, 8-bit units (thesis: 10).
    pub noise_sigma: f64,
    /// The RBF illumination change on the object, if any.
    pub illumination: Option<RbfIllumination>,
    /// JPEG quality (1..=100) every frame is compressed with, if any.
    pub jpeg_quality: Option<u8>,
    /// A textured occluder sliding over the object, if any.
    pub occluder: Option<Occluder>,
}

impl Degradation {
    /// The thesis's third set: noise σ 10, RBF illumination (gain σ 0.2, bias σ 20), JPEG 25.
    pub fn thesis_illumination() -> Self {
        Self {
            noise_sigma: 10.0,
            illumination: Some(RbfIllumination::default()),
            jpeg_quality: Some(25),
            occluder: None,
        }
    }

    fn check(&self) -> Result<()> {
        if !(self.noise_sigma.is_finite() && self.noise_sigma >= 0.0) {
            return Err(Error::Config(format!("noise sigma {} must be a non-negative number", self.noise_sigma)));
        }
        if let Some(q) = self.jpeg_quality {
            if !(1..=100).contains(&q) {
                return Err(Error::Config(format!("JPEG quality {q} must be in 1..=100")));
            }
        }
        if let Some(i) = self.illumination {
            if i.regions == 0 || i.grid < 2 || !(i.gain_sigma >= 0.0 && i.bias_sigma >= 0.0) {
                return Err(Error::Config(format!("invalid RBF illumination {i:?}")));
            }
        }
        if let Some(o) = self.occluder {
            if !(o.width > 0.0 && o.width <= 1.0 && o.block.is_finite() && o.block > 0.0) {
                return Err(Error::Config(format!("invalid occluder {o:?}: width in (0, 1], block > 0")));
            }
        }
        Ok(())
    }

    /// Applies the degradations to frame `i` of `n`, whose object lies at `object` (the
    /// template frame, `i = 0`, gets neither the illumination change nor the occluder).
    fn apply(&self, frame: &Plane, object: &Quad, (i, n): (usize, usize), rng: &mut crate::rng::Rng) -> Result<Plane> {
        let mut data = frame.data().to_vec();
        let (w, h) = (frame.width(), frame.height());
        let illuminate = i > 0;
        if let (Some(il), true) = (self.illumination, illuminate) {
            let alphas: Vec<f64> = (0..il.regions * il.regions).map(|_| il.gain_sigma * gaussian(rng)).collect();
            let beta = il.bias_sigma * gaussian(rng);
            let to_unit = crate::geometry::homography_from_quads(object, &Quad::UNIT_SQUARE)?;
            let n = il.grid as f64;
            let du = n / il.regions as f64;
            let centre = |j: usize| ((2 * j + 1) as f64 * du + 1.0) / 2.0;
            for y in 0..h {
                for x in 0..w {
                    let u = project(&to_unit, DVec2::new(x as f64, y as f64));
                    if !(u.x.abs() <= 0.5 && u.y.abs() <= 0.5) {
                        continue;
                    }
                    // Patch-grid coordinates in 1..=grid.
                    let (kx, ky) = ((u.x + 0.5) * (n - 1.0) + 1.0, (u.y + 0.5) * (n - 1.0) + 1.0);
                    let (mut num, mut den) = (0.0, 0.0);
                    for jy in 0..il.regions {
                        for jx in 0..il.regions {
                            let wgt = 1.0 / (1.0 + (kx - centre(jx)).powi(2) + (ky - centre(jy)).powi(2));
                            num += wgt * alphas[jy * il.regions + jx];
                            den += wgt;
                        }
                    }
                    let v = &mut data[y * w + x];
                    *v = ((1.0 + num / den) * *v as f64 + beta) as f32;
                }
            }
        }
        if let (Some(o), true) = (self.occluder, i > 0) {
            o.paint(&mut data, w, h, object, (i - 1) as f64 / n.saturating_sub(2).max(1) as f64)?;
        }
        if self.noise_sigma > 0.0 {
            data.iter_mut().for_each(|v| *v += (self.noise_sigma * gaussian(rng)) as f32);
        }
        let bytes: Vec<u8> = data.iter().map(|v| v.round().clamp(0.0, 255.0) as u8).collect();
        let bytes = match self.jpeg_quality {
            Some(q) => jpeg_round_trip(bytes, w, h, q)?,
            None => bytes,
        };
        Plane::new(w, h, bytes.into_iter().map(f32::from).collect())
    }
}

/// Compresses an 8-bit gray image to JPEG at quality `q` and decodes it again.
fn jpeg_round_trip(bytes: Vec<u8>, w: usize, h: usize, q: u8) -> Result<Vec<u8>> {
    let img = image::GrayImage::from_raw(w as u32, h as u32, bytes).expect("size matches");
    let mut buf = Vec::new();
    let err = |e: image::ImageError| Error::Decode { path: "<jpeg round trip>".into(), msg: e.to_string() };
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, q).encode_image(&img).map_err(err)?;
    let back = image::load_from_memory_with_format(&buf, image::ImageFormat::Jpeg).map_err(err)?;
    Ok(back.to_luma8().into_raw())
}

/// Applies `degradation` to a generated sequence (deterministically from `seed`): frame 1 gets
/// noise and JPEG, later frames also the illumination change on their ground-truth object.
pub fn degrade(seq: &SyntheticSequence, degradation: &Degradation, seed: u64) -> Result<SyntheticSequence> {
    degradation.check()?;
    let mut rng = seeded(seed ^ DEGRADATION_SEED);
    let frames = seq
        .frames
        .iter()
        .zip(&seq.ground_truth)
        .enumerate()
        .map(|(i, (f, gt))| degradation.apply(f, gt, (i, seq.frames.len()), &mut rng))
        .collect::<Result<Vec<_>>>()?;
    Ok(SyntheticSequence { frames, ground_truth: seq.ground_truth.clone(), warps: seq.warps.clone() })
}

/// Mixed into the seed of the degradations' random numbers.
const DEGRADATION_SEED: u64 = 0xde6a_d000;

/// A generated sequence: frames and their ground-truth corners.
#[derive(Clone, Debug)]
pub struct SyntheticSequence {
    /// The frames (8-bit values stored as `f32`).
    pub frames: Vec<Plane>,
    /// Ground-truth corners per frame.
    pub ground_truth: Vec<Quad>,
    /// The warp of the whole image that made each frame (identity for frame 1).
    pub warps: Vec<DMat3>,
}

/// The colour planes `src` warped as the frames of `seq` were (no degradations): the colour
/// version of a sequence made from their gray image.
pub fn warp_rgb(src: &[Plane; 3], seq: &SyntheticSequence) -> Vec<[Plane; 3]> {
    seq.warps
        .iter()
        .map(|g| {
            let q = |p: &Plane| Plane::from_fn(p.width(), p.height(), |x, y| p.at(x, y).round().clamp(0.0, 255.0));
            if *g == DMat3::IDENTITY {
                [q(&src[0]), q(&src[1]), q(&src[2])]
            } else {
                [warp_image(&q(&src[0]), g), warp_image(&q(&src[1]), g), warp_image(&q(&src[2]), g)]
            }
        })
        .collect()
}

/// The default object box of an image: centred, half its width and height.
pub fn default_box(width: usize, height: usize) -> Quad {
    let (w, h) = (width as f64, height as f64);
    Quad::from_rect((w / 4.0).round(), (h / 4.0).round(), (w / 2.0).round(), (h / 2.0).round())
}

/// A frame of uniform 8-bit noise (whole gray levels 0..=255), the frame a camera gives without
/// the object in view: xorshift64 from `state`, which it advances, so consecutive calls on one
/// state give different frames and one seed gives the same ones.
pub fn uniform_noise(width: usize, height: usize, state: &mut u64) -> Plane {
    Plane::from_fn(width, height, |_, _| {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 56) as f32
    })
}

/// `src` warped by the homography `g` (source → destination): `out(x) = src(g⁻¹ x)`, bilinear,
/// 0 outside the source, rounded and clamped to 0..=255.
pub fn warp_image(src: &Plane, g: &DMat3) -> Plane {
    warp_to(src, g, src.width(), src.height())
}

/// [`warp_image`] onto a `width` × `height` destination (a camera's view of a larger image, say).
///
/// # Panics
/// If the size is below 2×2.
pub fn warp_to(src: &Plane, g: &DMat3, width: usize, height: usize) -> Plane {
    let inv = g.inverse();
    Plane::from_fn(width, height, |x, y| {
        let p = project(&inv, DVec2::new(x as f64, y as f64));
        bilinear_or_zero(src, p).round().clamp(0.0, 255.0)
    })
}

/// Bilinear interpolation of `src` at `p`; 0 outside the image (pixel centres at integers).
pub(crate) fn bilinear_or_zero(src: &Plane, p: DVec2) -> f32 {
    let (w, h) = (src.width() as f64, src.height() as f64);
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0) {
        return 0.0;
    }
    let x0 = p.x.floor().min(w - 2.0);
    let y0 = p.y.floor().min(h - 2.0);
    let (fx, fy) = (p.x - x0, p.y - y0);
    let (x0, y0) = (x0 as usize, y0 as usize);
    let at = |x, y| src.at(x, y) as f64;
    let top = at(x0, y0) + fx * (at(x0 + 1, y0) - at(x0, y0));
    let bot = at(x0, y0 + 1) + fx * (at(x0 + 1, y0 + 1) - at(x0, y0 + 1));
    (top + fy * (bot - top)) as f32
}

/// Generates `n_frames` frames (frame 1 unwarped) of homography motion with corner noise
/// `sigma` px around `object`, deterministically from `seed`.
pub fn generate(src: &Plane, object: &Quad, sigma: f64, n_frames: usize, seed: u64) -> Result<SyntheticSequence> {
    generate_motion(src, object, SsmKind::Homography, sigma, n_frames, seed)
}

/// One random warp of kind `motion` of the image plane: the characteristic points of `object`
/// moved by `N(0, σ²)` px and the SSM fitted (8-DOF kinds: the homography of the 4 corners).
pub fn random_motion(object: &Quad, motion: SsmKind, sigma: f64, rng: &mut crate::rng::Rng) -> Result<DMat3> {
    let kind = if motion.dof() == 8 { SsmKind::Homography } else { motion };
    let pts = characteristic_points(kind, object);
    let moved: Vec<DVec2> = pts.iter().map(|c| *c + DVec2::new(sigma * gaussian(rng), sigma * gaussian(rng))).collect();
    fit(kind, &pts, &moved)
}

/// Generates `n_frames` frames (frame 1 unwarped) in which the object moves by independent
/// random warps of kind `motion` (see the module doc), deterministically from `seed`.
pub fn generate_motion(
    src: &Plane,
    object: &Quad,
    motion: SsmKind,
    sigma: f64,
    n_frames: usize,
    seed: u64,
) -> Result<SyntheticSequence> {
    let mut seq = SyntheticSequence { frames: vec![], ground_truth: vec![], warps: vec![] };
    for f in FrameStream::new(src, object, motion, sigma, n_frames, seed, None)? {
        let f = f?;
        seq.frames.push(f.frame);
        seq.ground_truth.push(f.ground_truth);
        seq.warps.push(f.warp);
    }
    Ok(seq)
}

/// One frame of a [`FrameStream`].
#[derive(Clone, Debug)]
pub struct SyntheticFrame {
    /// The frame (8-bit values stored as `f32`).
    pub frame: Plane,
    /// Its ground-truth corners.
    pub ground_truth: Quad,
    /// The warp of the whole image that made it (identity for frame 1).
    pub warp: DMat3,
}

/// The frames of a synthetic sequence made one at a time, so that a long sequence of a large
/// image never has to be in memory whole. With `degradation = None` it yields the frames of
/// [`generate_motion`]; with `Some(d)`, those of `degrade(&generate_motion(…), d, seed)`, for
/// the same arguments and seed.
#[derive(Debug)]
pub struct FrameStream {
    src: Plane,
    object: Quad,
    motion: SsmKind,
    sigma: f64,
    n_frames: usize,
    made: usize,
    rng: crate::rng::Rng,
    degradation: Option<(Degradation, crate::rng::Rng)>,
    /// A random walk ([`FrameStream::random_walk`]): the object's current corners and the
    /// warp of the image that put them there.
    walk: Option<(Quad, DMat3)>,
}

impl FrameStream {
    /// Checks the arguments (as [`generate_motion`] and [`degrade`] do) and sets up the stream.
    pub fn new(
        src: &Plane,
        object: &Quad,
        motion: SsmKind,
        sigma: f64,
        n_frames: usize,
        seed: u64,
        degradation: Option<&Degradation>,
    ) -> Result<Self> {
        object.validate()?;
        if !(sigma.is_finite() && sigma >= 0.0) {
            return Err(Error::Config(format!("sigma = {sigma}: must be a non-negative number")));
        }
        if n_frames == 0 {
            return Err(Error::Config("the sequence needs at least one frame".into()));
        }
        if let Some(d) = degradation {
            d.check()?;
        }
        Ok(Self {
            src: Plane::from_fn(src.width(), src.height(), |x, y| src.at(x, y).round().clamp(0.0, 255.0)),
            object: *object,
            motion,
            sigma,
            n_frames,
            made: 0,
            rng: seeded(seed),
            degradation: degradation.map(|d| (*d, seeded(seed ^ DEGRADATION_SEED))),
            walk: None,
        })
    }

    /// Makes the stream a random walk: each frame moves the object's **current** corners by
    /// `N(0, σ²)` px (a warp of kind `motion` fitted to them) and composes that step with the
    /// warp so far, so the motion accumulates and a tracker must follow it frame to frame
    /// (the continuous-tracking counterpart of the reset-to-init protocol). A step that would
    /// fold the quad, take a corner within 2 px of the image border, or scale the object's
    /// area outside [1/2, 2] of the initial one is redrawn.
    ///
    /// # Errors
    /// If a frame has already been made, or the object does not lie 2 px inside the image.
    pub fn random_walk(mut self) -> Result<Self> {
        if self.made > 0 {
            return Err(Error::Config("random_walk must be chosen before the first frame".into()));
        }
        if !Self::walkable(&self.object, &self.object, &self.src) {
            return Err(Error::Config(format!(
                "the object {} must lie 2 px inside the {}x{} image for a random walk",
                self.object,
                self.src.width(),
                self.src.height()
            )));
        }
        self.walk = Some((self.object, DMat3::IDENTITY));
        Ok(self)
    }

    /// Whether `q` is a valid walk position: a proper quad 2 px inside `src`, its area within
    /// [1/2, 2] of `initial`'s.
    fn walkable(q: &Quad, initial: &Quad, src: &Plane) -> bool {
        const MARGIN: f64 = 2.0;
        let (w, h) = (src.width() as f64, src.height() as f64);
        let inside =
            q.0.iter().all(|c| c.x >= MARGIN && c.y >= MARGIN && c.x <= w - 1.0 - MARGIN && c.y <= h - 1.0 - MARGIN);
        let area = |q: &Quad| {
            let c = &q.0;
            0.5 * (0..4).map(|i| c[i].x * c[(i + 1) % 4].y - c[(i + 1) % 4].x * c[i].y).sum::<f64>().abs()
        };
        let ratio = area(q) / area(initial);
        q.validate().is_ok() && inside && (0.5..=2.0).contains(&ratio)
    }

    /// The next walk step from `current` (with the warp so far `total`): the new corners and
    /// the new total warp.
    fn step(&self, current: &Quad, total: &DMat3, rng: &mut crate::rng::Rng) -> (Quad, DMat3) {
        loop {
            let (moved, g) = Self::draw(current, self.motion, self.sigma, rng);
            if Self::walkable(&moved, &self.object, &self.src) {
                return (moved, g * *total);
            }
        }
    }

    /// The next random warp and the object's corners under it. A draw that folds the quad is
    /// redrawn (only possible for sigma comparable to the box).
    fn draw(object: &Quad, motion: SsmKind, sigma: f64, rng: &mut crate::rng::Rng) -> (Quad, DMat3) {
        loop {
            let Ok(g) = random_motion(object, motion, sigma, rng) else { continue };
            let moved = object.warped(&g);
            if moved.validate().is_ok() {
                return (moved, g);
            }
        }
    }

    /// The ground truth of every frame still to come, without making the frames (the warps
    /// are drawn from a copy of the stream's random state).
    pub fn ground_truth(&self) -> Vec<Quad> {
        let mut rng = self.rng.clone();
        let mut walk = self.walk;
        (self.made..self.n_frames)
            .map(|i| match (&mut walk, i) {
                (_, 0) => self.object,
                (Some((q, total)), _) => {
                    (*q, *total) = self.step(q, total, &mut rng);
                    *q
                }
                (None, _) => Self::draw(&self.object, self.motion, self.sigma, &mut rng).0,
            })
            .collect()
    }

    /// The frames still to come.
    pub fn remaining(&self) -> usize {
        self.n_frames - self.made
    }

    fn next_frame(&mut self) -> Result<SyntheticFrame> {
        let (frame, gt, warp) = if self.made == 0 {
            (self.src.clone(), self.object, DMat3::IDENTITY)
        } else if let Some((q, total)) = self.walk {
            let mut rng = self.rng.clone();
            let (moved, g) = self.step(&q, &total, &mut rng);
            self.rng = rng;
            self.walk = Some((moved, g));
            (warp_image(&self.src, &g), moved, g)
        } else {
            let (moved, g) = Self::draw(&self.object, self.motion, self.sigma, &mut self.rng);
            (warp_image(&self.src, &g), moved, g)
        };
        let frame = match &mut self.degradation {
            Some((d, rng)) => d.apply(&frame, &gt, (self.made, self.n_frames), rng)?,
            None => frame,
        };
        self.made += 1;
        Ok(SyntheticFrame { frame, ground_truth: gt, warp })
    }
}

impl Iterator for FrameStream {
    type Item = Result<SyntheticFrame>;
    fn next(&mut self) -> Option<Self::Item> {
        (self.made < self.n_frames).then(|| self.next_frame())
    }
}

/// The file name of frame `i` (0-based) of a written sequence: `frame00001.png`, ...
pub fn frame_name(i: usize) -> String {
    format!("frame{:05}.png", i + 1)
}

/// Writes one frame as an 8-bit PNG named [`frame_name`]`(i)` in `dir`, atomically; returns
/// the name.
pub fn write_frame(dir: &Path, i: usize, frame: &Plane) -> Result<String> {
    let name = frame_name(i);
    let bytes: Vec<u8> = frame.data().iter().map(|&v| v.round().clamp(0.0, 255.0) as u8).collect();
    let img = image::GrayImage::from_raw(frame.width() as u32, frame.height() as u32, bytes).expect("size matches");
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Error::io(dir.join(&name), std::io::Error::other(e)))?;
    write_atomic(dir.join(&name), &png)?;
    Ok(name)
}

/// Writes the ground truth of frames named by [`frame_name`] as `dir/groundtruth.txt` (MTF
/// format), atomically.
pub fn write_ground_truth(dir: &Path, ground_truth: &[Quad]) -> Result<()> {
    let rows: Vec<CornerRow> =
        ground_truth.iter().enumerate().map(|(i, q)| CornerRow { frame: frame_name(i), corners: Some(*q) }).collect();
    write_corners(dir.join("groundtruth.txt"), &rows)
}

/// Writes `seq` to `dir` as `frame00001.png`, ... and `groundtruth.txt` (MTF format); every
/// file is written atomically. Returns the frame file names.
pub fn write_sequence(dir: impl AsRef<Path>, seq: &SyntheticSequence) -> Result<Vec<String>> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let names = seq.frames.iter().enumerate().map(|(i, f)| write_frame(dir, i, f)).collect::<Result<Vec<_>>>()?;
    write_ground_truth(dir, &seq.ground_truth)?;
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::geometry::homography_from_quads;

    /// The occluder slides from the object's left edge to its right one, covering between a
    /// half and all of its width fraction of the object, never the template frame, and the
    /// stream paints what `degrade` paints.
    #[test]
    fn the_occluder_slides_over_the_object() {
        let src = Plane::from_fn(200, 160, |x, y| 60.0 + ((x * 5 + y * 3) % 40) as f32 * 3.0);
        let object = Quad::from_rect(50.0, 40.0, 100.0, 80.0);
        let n = 7;
        let seq = generate(&src, &object, 0.0, n, 1).unwrap();
        let d = Degradation { occluder: Some(Occluder::default()), ..Default::default() };
        let occluded = degrade(&seq, &d, 3).unwrap();
        assert_eq!(occluded.frames[0], seq.frames[0], "the template frame is not occluded");
        let covered = |f: usize, x: usize, y: usize| (occluded.frames[f].at(x, y) - seq.frames[f].at(x, y)).abs() > 0.5;
        let mut centres = vec![];
        for f in 1..n {
            let cols: Vec<usize> =
                (50..=150).filter(|&x| (40..=120).filter(|&y| covered(f, x, y)).count() > 60).collect();
            let share = cols.len() as f64 / 101.0;
            assert!((0.17..=0.43).contains(&share), "frame {f}: {share:.2} of the object's width covered");
            centres.push(cols.iter().sum::<usize>() as f64 / cols.len() as f64);
            // Nothing far from the object changes.
            assert!(!covered(f, 5, 5) && !covered(f, 195, 155));
        }
        assert!(centres.windows(2).all(|w| w[1] > w[0]), "the band slides left to right: {centres:?}");
        assert!(centres[0] < 70.0 && centres[n - 2] > 130.0, "{centres:?}");
        let streamed: Vec<Plane> = FrameStream::new(&src, &object, SsmKind::Homography, 0.0, n, 1, Some(&d))
            .unwrap()
            .map(|f| f.unwrap().frame)
            .collect();
        assert_eq!(streamed, occluded.frames, "stream and degrade agree");
        let bad = Degradation { occluder: Some(Occluder { width: 1.5, ..Default::default() }), ..Default::default() };
        assert!(degrade(&seq, &bad, 3).is_err());
    }

    #[test]
    fn degradations_are_deterministic_and_do_what_they_say() {
        let src = Plane::from_fn(96, 80, |x, y| 60.0 + ((x * 5 + y * 3) % 40) as f32 * 3.0);
        let object = Quad::from_rect(24.0, 20.0, 48.0, 40.0);
        let seq = generate(&src, &object, 0.0, 3, 1).unwrap();
        let only_light = Degradation { illumination: Some(RbfIllumination::default()), ..Default::default() };
        let a = degrade(&seq, &only_light, 5).unwrap();
        assert_eq!(a.frames[0], seq.frames[0], "the template frame keeps its illumination");
        assert_eq!(degrade(&seq, &only_light, 5).unwrap().frames[2], a.frames[2]);
        // Outside the object nothing changes; inside, the pixels move.
        assert_eq!(a.frames[1].at(2, 2), seq.frames[1].at(2, 2));
        let changed = (30..60).filter(|&x| (a.frames[1].at(x, 40) - seq.frames[1].at(x, 40)).abs() > 0.5).count();
        assert!(changed > 20, "{changed}");
        let noisy = degrade(&seq, &Degradation { noise_sigma: 10.0, ..Default::default() }, 5).unwrap();
        let d: Vec<f64> =
            noisy.frames[0].data().iter().zip(seq.frames[0].data()).map(|(a, b)| (a - b) as f64).collect();
        let std = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
        assert!((std - 10.0).abs() < 1.0, "noise std {std}");
        let jpeg = degrade(&seq, &Degradation { jpeg_quality: Some(25), ..Default::default() }, 5).unwrap();
        assert_ne!(jpeg.frames[0], seq.frames[0]);
        assert!(degrade(&seq, &Degradation { jpeg_quality: Some(0), ..Default::default() }, 5).is_err());
    }

    #[test]
    fn the_stream_gives_the_frames_of_generate_then_degrade() {
        let src = Plane::from_fn(96, 80, |x, y| 60.0 + ((x * 5 + y * 3) % 40) as f32 * 3.0 + 0.4);
        let object = Quad::from_rect(24.0, 20.0, 48.0, 40.0);
        let d = Degradation::thesis_illumination();
        let whole = degrade(&generate_motion(&src, &object, SsmKind::Affine, 3.0, 4, 8).unwrap(), &d, 8).unwrap();
        let streamed: Vec<SyntheticFrame> = FrameStream::new(&src, &object, SsmKind::Affine, 3.0, 4, 8, Some(&d))
            .unwrap()
            .map(|f| f.unwrap())
            .collect();
        assert_eq!(streamed.len(), 4);
        let stream = FrameStream::new(&src, &object, SsmKind::Affine, 3.0, 4, 8, Some(&d)).unwrap();
        assert_eq!(stream.ground_truth(), whole.ground_truth, "ground truth without making the frames");
        for (i, f) in streamed.iter().enumerate() {
            assert_eq!(f.frame, whole.frames[i], "frame {i}");
            assert_eq!((f.ground_truth, f.warp), (whole.ground_truth[i], whole.warps[i]));
        }
        assert!(FrameStream::new(&src, &object, SsmKind::Affine, f64::NAN, 4, 8, None).is_err());
    }

    #[test]
    fn low_dof_motions_keep_their_kind() {
        let object = Quad::from_rect(100.0, 80.0, 200.0, 150.0);
        let mut rng = seeded(5);
        for kind in SsmKind::ALL {
            let g = random_motion(&object, kind, 4.0, &mut rng).unwrap();
            let e = |r: usize, c: usize| g.col(c)[r];
            let (lin, persp) = ((e(0, 0), e(0, 1), e(1, 0), e(1, 1)), (e(2, 0), e(2, 1)));
            match kind {
                SsmKind::Translation => {
                    assert!((lin.0 - 1.0).abs() + lin.1.abs() + lin.2.abs() + (lin.3 - 1.0).abs() < 1e-12)
                }
                SsmKind::Isometry => {
                    assert!(((lin.0 * lin.3 - lin.1 * lin.2) - 1.0).abs() < 1e-12 && (lin.0 - lin.3).abs() < 1e-12)
                }
                SsmKind::Similitude => assert!((lin.0 - lin.3).abs() < 1e-12 && (lin.1 + lin.2).abs() < 1e-12),
                SsmKind::Ist => assert!(lin.1.abs() + lin.2.abs() < 1e-12 && (lin.0 - lin.3).abs() < 1e-12),
                SsmKind::Ast => assert!(lin.1.abs() + lin.2.abs() < 1e-12 && (lin.0 - lin.3).abs() > 1e-6),
                _ => {}
            }
            if kind.dof() < 8 {
                assert!(persp.0.abs() + persp.1.abs() < 1e-15, "{kind} must be affine");
            }
        }
    }

    #[test]
    fn frames_are_deterministic_and_ground_truth_maps_the_box() {
        let src = Plane::from_fn(64, 48, |x, y| ((x * 7 + y * 3) % 50) as f32 * 5.0);
        let object = default_box(64, 48);
        let a = generate(&src, &object, 2.0, 4, 9).unwrap();
        let b = generate(&src, &object, 2.0, 4, 9).unwrap();
        assert_eq!(a.ground_truth, b.ground_truth);
        assert_eq!(a.frames[3], b.frames[3]);
        assert_eq!(a.ground_truth[0], object);
        assert_eq!(a.frames[0], src);
        let mean_shift: f64 = a.ground_truth[1..].iter().map(|q| q.alignment_error(&object)).sum::<f64>() / 3.0;
        assert!(mean_shift > 0.1 && mean_shift < 10.0);
        // A point of the source lands where the homography sends it.
        let g = homography_from_quads(&object, &a.ground_truth[1]).unwrap();
        let p = project(&g, DVec2::new(20.0, 20.0));
        let (px, py) = (p.x.round() as usize, p.y.round() as usize);
        let back = project(&g.inverse(), DVec2::new(px as f64, py as f64));
        assert!((a.frames[1].at(px, py) - bilinear_or_zero(&src, back).round()).abs() < 1e-3);
    }

    #[test]
    fn a_random_walk_accumulates_its_steps_and_stays_inside() {
        let src = Plane::from_fn(120, 100, |x, y| ((x * 7 + y * 3) % 50) as f32 * 5.0);
        let object = Quad::from_rect(40.0, 30.0, 40.0, 36.0);
        let walk =
            || FrameStream::new(&src, &object, SsmKind::Homography, 3.0, 40, 5, None).unwrap().random_walk().unwrap();
        let expected = walk().ground_truth();
        let frames: Vec<SyntheticFrame> = walk().map(|f| f.unwrap()).collect();
        let gt: Vec<Quad> = frames.iter().map(|f| f.ground_truth).collect();
        assert_eq!(gt, expected, "ground_truth() must predict the frames");
        assert_eq!(gt[0], object);
        let mut far = 0.0f64;
        for (k, f) in frames.iter().enumerate().skip(1) {
            // The warp so far maps the initial box onto this frame's corners.
            let mapped = object.warped(&f.warp);
            assert!(mapped.alignment_error(&f.ground_truth) < 1e-9, "frame {k}");
            // Each step is a small move of the previous corners, not of the initial ones.
            let step = f.ground_truth.alignment_error(&gt[k - 1]);
            assert!(step > 0.1 && step < 15.0, "frame {k}: step {step}");
            assert!(f.ground_truth.is_inside(120, 100), "frame {k}");
            far = far.max(f.ground_truth.alignment_error(&object));
        }
        // It wanders: after 40 steps of 3 px it has gone farther than one step.
        assert!(far > 6.0, "farthest {far}");
        // An object too close to the border, and a walk chosen too late, are errors.
        let edge = Quad::from_rect(0.0, 0.0, 30.0, 30.0);
        assert!(FrameStream::new(&src, &edge, SsmKind::Homography, 3.0, 4, 5, None).unwrap().random_walk().is_err());
        let mut started = FrameStream::new(&src, &object, SsmKind::Homography, 3.0, 4, 5, None).unwrap();
        started.next();
        assert!(started.random_walk().is_err());
    }
}
