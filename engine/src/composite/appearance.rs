//! The appearance check of [`PatchTracks`](super::PatchTracks): after every update, each patch
//! that its tracker reports as tracked is compared with how it looked on its last accepted
//! frame. A frame a camera delivers without the object (black, saturated, noise) otherwise
//! gives corners with an ok status wherever the search stopped: the search methods' own
//! tests (convergence, guards, consensus) judge the steps, not the place they end at.
//!
//! ```text
//! reference R   the patch sampled at its corners on the frame it was added or set on, then on
//!               every frame whose result passed the check (a 24 × 24 grid, bilinear, gray)
//! current   C   the patch sampled at the tracker's result on the new frame
//! w             1 where both samples are inside their images
//! check         σ_C² < FLAT_VARIANCE                 → Failure::Flat
//!               ZNCC_w(R, C) < min_zncc               → Failure::Mismatch
//!               Σw < N / 4 (mostly outside)          → not judged (the trackers' LeftImage)
//! ```
//!
//! ZNCC is the thesis's (§5.1.1.3, Eq. 5.9) over the pixels valid in both. Comparing with the
//! last accepted frame, not the first, lets the appearance drift as the object turns or the
//! light changes; a frame without the object is unlike every earlier one (noise gives
//! `|ZNCC| ≈ 1/24`).
use regtrack_kernels::lincomb::{lincomb, mul_in_place};
use regtrack_kernels::reduce::dot;
use regtrack_kernels::sample::sample_bilinear;
use regtrack_kernels::stats::patch_stats;
use regtrack_kernels::warp::warp_projective;

use crate::batch::Failure;
use crate::error::{Error, Result};
use crate::geometry::{homography_from_quads, mat3_to_rows_f32, Quad};
use crate::grid::SamplingGrid;
use crate::image::Plane;

/// Points per side of the check's sampling grid.
const RES: usize = 24;

/// A current patch with less variance than this (intensity units squared: a standard
/// deviation of half a gray level) has no contrast left to compare.
pub const FLAT_VARIANCE: f64 = 0.25;

/// The default bar of [`AppearanceCheck`]: results whose ZNCC with the reference is lower are
/// failures. Measured in RESULTS ("Appearance check", `bench --bin appearance_check`): over
/// eight trackers on random walks of nine images in the thesis's hardest synthetic set (noise,
/// illumination change, JPEG 25), results within 2 px of the truth gave at least 0.40 (0.1 %
/// quantile 0.45, median 0.90), results on noise frames at most 0.13.
pub const DEFAULT_MIN_ZNCC: f64 = 0.25;

/// Reference patches and the scratch to compare new results with them, one reference per
/// patch, in the order of [`PatchTracks`](super::PatchTracks)'s patches.
#[derive(Clone, Debug)]
pub struct AppearanceCheck {
    min_zncc: f64,
    grid: SamplingGrid,
    /// Per patch: its reference values and in-image mask (`n_pad` each).
    refs: Vec<(Vec<f32>, Vec<f32>)>,
    /// Scratch: points, current values, mask, weights and the centred reference.
    xs: Vec<f32>,
    ys: Vec<f32>,
    cur: Vec<f32>,
    mask: Vec<f32>,
    w: Vec<f32>,
    centred: Vec<f32>,
}

impl AppearanceCheck {
    /// A check with the bar `min_zncc` (in `[-1, 1]`) and no patch.
    pub fn new(min_zncc: f64) -> Result<Self> {
        if !(min_zncc.is_finite() && (-1.0..=1.0).contains(&min_zncc)) {
            return Err(Error::Config(format!("min_zncc = {min_zncc}: must be in [-1, 1]")));
        }
        let grid = SamplingGrid::new(RES, RES)?;
        let np = grid.xs().len();
        let z = || vec![0.0f32; np];
        Ok(Self { min_zncc, grid, refs: Vec::new(), xs: z(), ys: z(), cur: z(), mask: z(), w: z(), centred: z() })
    }

    /// The bar.
    pub fn min_zncc(&self) -> f64 {
        self.min_zncc
    }

    /// Points of the check's sampling grid.
    pub fn points(&self) -> usize {
        self.grid.len()
    }

    /// Appends a reference: the patch at `corners` on `frame`.
    pub fn push(&mut self, frame: &Plane, corners: &Quad) {
        let np = self.grid.xs().len();
        let mut r = (vec![0.0; np], vec![0.0; np]);
        self.sample_into(frame, corners, &mut r.0, &mut r.1);
        self.refs.push(r);
    }

    /// Removes reference `i`.
    pub fn remove(&mut self, i: usize) {
        self.refs.remove(i);
    }

    /// Makes reference `i` the patch at `corners` on `frame`.
    pub fn set(&mut self, i: usize, frame: &Plane, corners: &Quad) {
        let (mut v, mut m) = std::mem::take(&mut self.refs[i]);
        self.sample_into(frame, corners, &mut v, &mut m);
        self.refs[i] = (v, m);
    }

    /// Checks the result `corners` of patch `i` on `frame`: `Ok` (and the patch there becomes
    /// the reference) or the failure. Allocates nothing.
    pub fn check(&mut self, i: usize, frame: &Plane, corners: &Quad) -> std::result::Result<(), Failure> {
        let verdict = self.compare(i, frame, corners).verdict(self.min_zncc, self.points());
        if verdict.is_ok() {
            self.accept(i);
        }
        verdict
    }

    /// Compares the patch at `corners` on `frame` with reference `i` (the patch stays in the
    /// scratch for [`Self::accept`]). Allocates nothing.
    pub fn compare(&mut self, i: usize, frame: &Plane, corners: &Quad) -> Comparison {
        if !corners.is_finite() {
            return Comparison { weight: 0.0, variance: f64::NAN, zncc: f64::NAN, finite: false };
        }
        let (mut cur, mut mask) = (std::mem::take(&mut self.cur), std::mem::take(&mut self.mask));
        self.sample_into(frame, corners, &mut cur, &mut mask);
        let (rv, rm) = &self.refs[i];
        // w = both masks; centred = w ⊙ (R − r̄).
        self.w.copy_from_slice(rm);
        mul_in_place(&mut self.w, &mask, 1.0);
        let (r, c) = (patch_stats(rv, &self.w), patch_stats(&cur, &self.w));
        lincomb(&mut self.centred, 1.0, rv, 0.0, rv, -(r.mean as f32), &self.w);
        // Σ w (R − r̄)(C − c̄) = Σ w (R − r̄) C, since Σ w (R − r̄) = 0.
        let cov = if c.weight > 0.0 { dot(&self.centred, &cur) / c.weight } else { 0.0 };
        let zncc = cov / (r.variance * c.variance).sqrt().max(f64::MIN_POSITIVE);
        (self.cur, self.mask) = (cur, mask);
        Comparison { weight: c.weight, variance: c.variance, zncc, finite: true }
    }

    /// Makes the patch of the last [`Self::compare`] reference `i`.
    pub fn accept(&mut self, i: usize) {
        std::mem::swap(&mut self.refs[i].0, &mut self.cur);
        std::mem::swap(&mut self.refs[i].1, &mut self.mask);
    }

    /// Samples the patch at `corners` on `frame` into `out` with its in-image mask (all
    /// invalid when the quad has no homography from the unit square).
    fn sample_into(&mut self, frame: &Plane, corners: &Quad, out: &mut [f32], mask: &mut [f32]) {
        match homography_from_quads(&Quad::UNIT_SQUARE, corners) {
            Ok(h) => {
                warp_projective(&mut self.xs, &mut self.ys, self.grid.xs(), self.grid.ys(), &mat3_to_rows_f32(&h));
                sample_bilinear(out, mask, &frame.view(), &self.xs, &self.ys);
            }
            Err(_) => {
                out.fill(0.0);
                mask.fill(0.0);
            }
        }
    }
}

/// A result compared with its reference ([`AppearanceCheck::compare`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Comparison {
    /// Points inside the image in both patches.
    pub weight: f64,
    /// The current patch's variance over them (intensity units squared).
    pub variance: f64,
    /// Their ZNCC (`[-1, 1]`).
    pub zncc: f64,
    /// Whether the corners were finite (else nothing was sampled).
    pub finite: bool,
}

impl Comparison {
    /// The check's verdict with the bar `min_zncc` on a grid of `n` points (see the module docs).
    pub fn verdict(&self, min_zncc: f64, n: usize) -> std::result::Result<(), Failure> {
        if !self.finite {
            Err(Failure::NonFinite)
        } else if self.weight < 0.25 * n as f64 {
            Ok(())
        } else if self.variance < FLAT_VARIANCE {
            Err(Failure::Flat)
        } else if self.zncc >= min_zncc {
            Ok(())
        } else {
            Err(Failure::Mismatch)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::composite::PatchTracks;

    fn textured(w: usize, h: usize, shift: f32) -> Plane {
        Plane::from_fn(w, h, |x, y| {
            let (x, y) = (x as f32 - shift, y as f32);
            128.0 + 50.0 * (x * 0.21).sin() * (y * 0.17).cos() + 30.0 * ((x + 2.0 * y) * 0.093).sin()
        })
    }

    fn noise(w: usize, h: usize) -> Plane {
        crate::synth::uniform_noise(w, h, &mut 0x853c_49e6_748f_ea9bu64)
    }

    #[test]
    fn the_check_tells_the_object_from_frames_without_it() {
        let img = textured(160, 120, 0.0);
        let q = Quad::from_rect(40.0, 30.0, 60.0, 50.0);
        let mut c = AppearanceCheck::new(DEFAULT_MIN_ZNCC).unwrap();
        c.push(&img, &q);
        // The same patch, and under a gain and bias: ZNCC 1.
        assert!((c.compare(0, &img, &q).zncc - 1.0).abs() < 1e-5);
        let lit = Plane::from_fn(160, 120, |x, y| 0.6 * img.at(x, y) + 40.0);
        assert!((c.compare(0, &lit, &q).zncc - 1.0).abs() < 1e-5);
        assert_eq!(c.check(0, &lit, &q), Ok(()));
        // Noise, a constant frame, corners that are not numbers.
        let z = c.compare(0, &noise(160, 120), &q).zncc;
        assert!(z.abs() < 0.15, "noise: {z}");
        assert_eq!(c.check(0, &noise(160, 120), &q), Err(Failure::Mismatch));
        assert_eq!(c.check(0, &Plane::from_fn(160, 120, |_, _| 255.0), &q), Err(Failure::Flat));
        let nan = Quad(q.0.map(|p| p * f64::NAN));
        assert_eq!(c.check(0, &img, &nan), Err(Failure::NonFinite));
        // Mostly outside the image (less than a quarter in): left to the trackers' LeftImage.
        let out = Quad::from_rect(150.0, 30.0, 60.0, 50.0);
        assert_eq!(c.check(0, &noise(160, 120), &out), Ok(()));
        // The wrong place on the object's frame is unlike it too.
        assert!(c.compare(0, &img, &Quad::from_rect(47.0, 36.0, 60.0, 50.0)).zncc < 0.9);
    }

    #[test]
    fn the_reference_follows_the_accepted_results_only() {
        let q = Quad::from_rect(40.0, 30.0, 60.0, 50.0);
        let mut c = AppearanceCheck::new(0.99).unwrap();
        c.push(&textured(160, 120, 0.0), &q);
        // Each frame moves the texture a little: every step is like the one before, the
        // last frame is unlike the first.
        let last = textured(160, 120, 6.0);
        let first_vs_last = {
            let mut d = c.clone();
            d.compare(0, &last, &q).zncc
        };
        assert!(first_vs_last < 0.99, "{first_vs_last}");
        for k in 1..=12 {
            assert_eq!(c.check(0, &textured(160, 120, 0.5 * k as f32), &q), Ok(()), "step {k}");
        }
        // A rejected frame leaves the reference alone; `set` replaces it.
        assert_eq!(c.check(0, &noise(160, 120), &q), Err(Failure::Mismatch));
        assert!((c.compare(0, &last, &q).zncc - 1.0).abs() < 1e-5);
        c.set(0, &noise(160, 120), &q);
        assert!((c.compare(0, &noise(160, 120), &q).zncc - 1.0).abs() < 1e-5);
        c.remove(0);
        assert_eq!(c.refs.len(), 0);
    }

    #[test]
    fn patch_tracks_fail_what_the_check_rejects_and_only_with_it() {
        let q = Quad::from_rect(40.0, 30.0, 60.0, 50.0);
        let mut unchecked_ok = 0;
        for spec in ["esm/ncc/homography", "iclk/ssd/translation", "esm/ssd/homography"] {
            let make = |bar| {
                let mut t = PatchTracks::with_min_zncc(spec.parse().unwrap(), bar).unwrap();
                assert_eq!(t.min_zncc(), bar);
                t.next_frame(textured(160, 120, 0.0)).unwrap();
                let id = t.add(&q).unwrap();
                t.next_frame(noise(160, 120)).unwrap();
                (t, id)
            };
            let ((mut checked, id), (unchecked, id0)) = (make(Some(DEFAULT_MIN_ZNCC)), make(None));
            let (r, r0) = (checked.result(id).unwrap(), unchecked.result(id0).unwrap());
            if r0.status.is_ok() {
                // The check turns what the tracker called tracked into a failure.
                unchecked_ok += 1;
                assert_eq!(r.status, crate::TrackStatus::Failed(Failure::Mismatch), "{spec}: {r:?}");
            } else {
                assert_eq!(r.status, r0.status, "{spec}");
            }
            assert!(r.corners.alignment_error(&q) < 1e-9, "{spec}: a failed result keeps the corners");
            // The object again, moved: tracked from where it was.
            checked.next_frame(textured(160, 120, 1.0)).unwrap();
            let r = checked.result(id).unwrap();
            let truth = Quad(q.0.map(|p| p + glam::DVec2::new(1.0, 0.0)));
            assert!(r.status.is_ok() && r.corners.alignment_error(&truth) < 0.05, "{spec}: {r:?}");
        }
        assert!(unchecked_ok > 0, "no tracker called the noise frame tracked: the test shows nothing");
        for bad in [1.5, f64::NAN, -2.0] {
            assert!(PatchTracks::with_min_zncc("esm/ssd".parse().unwrap(), Some(bad)).is_err());
        }
    }
}
