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
use rayon::prelude::*;
use regtrack_kernels::lincomb::{lincomb, mul_in_place};
use regtrack_kernels::reduce::dot;
use regtrack_kernels::sample::sample_bilinear;
use regtrack_kernels::stats::patch_stats;
use regtrack_kernels::warp::warp_projective;

use crate::batch::Failure;
use crate::error::{Error, Result};
use crate::geometry::{mat3_to_rows_f32, try_homography_from_quads, Quad};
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

/// A patch's reference: its values and in-image mask (`n_pad` each).
type Reference = (Vec<f32>, Vec<f32>);

/// The check's verdict on one result.
type Verdict = std::result::Result<(), Failure>;

/// One job of [`AppearanceCheck::check_all`]: a chunk's references, its scratch, results and
/// verdicts.
type Chunk<'a> = (((&'a mut [Reference], &'a mut Scratch), &'a [Option<Quad>]), &'a mut [Verdict]);

/// Patches per job of [`AppearanceCheck::check_all`]: 16 comparisons take 50-75 µs, so one job
/// outlasts a worker's wake-up, and each job has its own scratch.
const CHUNK: usize = 16;

/// [`AppearanceCheck::check_all`] runs on rayon's threads from this many patches (about 0.7 ms
/// of checks) on. Right after a batch update on the 2-core VM (`bench --bin appearance_check
/// --cost --patches N`, medians): 128 patches took as long on two threads as on one, 256 took
/// 0.40-0.52 ms against 0.71-0.73 ms, 1024 took 1.62-1.67 ms against 2.95-3.01 ms (RESULTS).
const PARALLEL_FROM: usize = 256;

/// Reference patches and the scratch to compare new results with them, one reference per
/// patch, in the order of [`PatchTracks`](super::PatchTracks)'s patches.
#[derive(Clone, Debug)]
pub struct AppearanceCheck {
    min_zncc: f64,
    grid: SamplingGrid,
    /// Per patch: its reference.
    refs: Vec<Reference>,
    /// One scratch per [`CHUNK`] of references (at least one), made as patches are added.
    scratch: Vec<Scratch>,
}

/// What one comparison works in: points, current values, mask, weights and the centred
/// reference (`n_pad` each).
#[derive(Clone, Debug)]
struct Scratch {
    xs: Vec<f32>,
    ys: Vec<f32>,
    cur: Vec<f32>,
    mask: Vec<f32>,
    w: Vec<f32>,
    centred: Vec<f32>,
}

impl Scratch {
    fn new(np: usize) -> Self {
        let z = || vec![0.0f32; np];
        Self { xs: z(), ys: z(), cur: z(), mask: z(), w: z(), centred: z() }
    }

    /// Samples the patch at `corners` on `frame` into `cur` and `mask` (all invalid when the
    /// quad has no homography from the unit square).
    fn sample(&mut self, grid: &SamplingGrid, frame: &Plane, corners: &Quad) {
        let Self { xs, ys, cur, mask, .. } = self;
        sample_into(grid, xs, ys, frame, corners, cur, mask);
    }

    /// Compares the patch at `corners` on `frame` with the reference `(rv, rm)` (the patch
    /// stays in `cur` and `mask`). Allocates nothing.
    fn compare(
        &mut self,
        grid: &SamplingGrid,
        (rv, rm): (&[f32], &[f32]),
        frame: &Plane,
        corners: &Quad,
    ) -> Comparison {
        if !corners.is_finite() {
            return Comparison { weight: 0.0, variance: f64::NAN, zncc: f64::NAN, finite: false };
        }
        self.sample(grid, frame, corners);
        // w = both masks; centred = w ⊙ (R − r̄).
        self.w.copy_from_slice(rm);
        mul_in_place(&mut self.w, &self.mask, 1.0);
        let (r, c) = (patch_stats(rv, &self.w), patch_stats(&self.cur, &self.w));
        lincomb(&mut self.centred, 1.0, rv, 0.0, rv, -(r.mean as f32), &self.w);
        // Σ w (R − r̄)(C − c̄) = Σ w (R − r̄) C, since Σ w (R − r̄) = 0.
        let cov = if c.weight > 0.0 { dot(&self.centred, &self.cur) / c.weight } else { 0.0 };
        let zncc = cov / (r.variance * c.variance).sqrt().max(f64::MIN_POSITIVE);
        Comparison { weight: c.weight, variance: c.variance, zncc, finite: true }
    }

    /// Makes the patch of the last comparison the reference `r`.
    fn accept(&mut self, r: &mut Reference) {
        std::mem::swap(&mut r.0, &mut self.cur);
        std::mem::swap(&mut r.1, &mut self.mask);
    }

    /// Checks `corners` against the reference `r` with the bar `min_zncc`, which the patch
    /// replaces when it passes.
    fn check(
        &mut self,
        grid: &SamplingGrid,
        min_zncc: f64,
        r: &mut Reference,
        frame: &Plane,
        corners: &Quad,
    ) -> Verdict {
        let verdict = self.compare(grid, (&r.0, &r.1), frame, corners).verdict(min_zncc, grid.len());
        if verdict.is_ok() {
            self.accept(r);
        }
        verdict
    }
}

/// Warps the grid by the homography from the unit square to `corners` into `xs`, `ys` and
/// samples `frame` there into `out` with its in-image mask (all invalid when there is no such
/// homography).
fn sample_into(
    grid: &SamplingGrid,
    xs: &mut [f32],
    ys: &mut [f32],
    frame: &Plane,
    corners: &Quad,
    out: &mut [f32],
    mask: &mut [f32],
) {
    // (Not `homography_from_quads`: its error formats a message, an allocation per frame.)
    match try_homography_from_quads(&Quad::UNIT_SQUARE, corners) {
        Some(h) => {
            warp_projective(xs, ys, grid.xs(), grid.ys(), &mat3_to_rows_f32(&h));
            sample_bilinear(out, mask, &frame.view(), xs, ys);
        }
        None => {
            out.fill(0.0);
            mask.fill(0.0);
        }
    }
}

impl AppearanceCheck {
    /// A check with the bar `min_zncc` (in `[-1, 1]`) and no patch.
    pub fn new(min_zncc: f64) -> Result<Self> {
        if !(min_zncc.is_finite() && (-1.0..=1.0).contains(&min_zncc)) {
            return Err(Error::Config(format!("min_zncc = {min_zncc}: must be in [-1, 1]")));
        }
        let grid = SamplingGrid::new(RES, RES)?;
        let scratch = vec![Scratch::new(grid.xs().len())];
        Ok(Self { min_zncc, grid, refs: Vec::new(), scratch })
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
        let s = &mut self.scratch[0];
        sample_into(&self.grid, &mut s.xs, &mut s.ys, frame, corners, &mut r.0, &mut r.1);
        self.refs.push(r);
        if self.scratch.len() * CHUNK < self.refs.len() {
            self.scratch.push(Scratch::new(np));
        }
    }

    /// Removes reference `i`.
    pub fn remove(&mut self, i: usize) {
        self.refs.remove(i);
    }

    /// Makes reference `i` the patch at `corners` on `frame`.
    pub fn set(&mut self, i: usize, frame: &Plane, corners: &Quad) {
        let (r, s) = (&mut self.refs[i], &mut self.scratch[0]);
        sample_into(&self.grid, &mut s.xs, &mut s.ys, frame, corners, &mut r.0, &mut r.1);
    }

    /// Checks the result `corners` of patch `i` on `frame`: `Ok` (and the patch there becomes
    /// the reference) or the failure. Allocates nothing.
    pub fn check(&mut self, i: usize, frame: &Plane, corners: &Quad) -> std::result::Result<(), Failure> {
        self.scratch[0].check(&self.grid, self.min_zncc, &mut self.refs[i], frame, corners)
    }

    /// [`Self::check`] for every patch at once: `corners[i]` is patch `i`'s result (`None`:
    /// not checked, `Ok`), its verdict goes to `verdicts[i]`. Chunks of [`CHUNK`] patches run
    /// on rayon's threads from [`PARALLEL_FROM`] patches on. Allocates nothing.
    ///
    /// # Panics
    /// If `corners` or `verdicts` do not have one entry per patch.
    pub fn check_all(&mut self, frame: &Plane, corners: &[Option<Quad>], verdicts: &mut [Verdict]) {
        let n = self.refs.len();
        assert!(corners.len() == n && verdicts.len() == n, "check_all: one result and one verdict per patch");
        let (grid, min_zncc) = (&self.grid, self.min_zncc);
        let run = |(((refs, s), corners), verdicts): Chunk<'_>| {
            for ((r, q), v) in refs.iter_mut().zip(corners).zip(verdicts.iter_mut()) {
                *v = match q {
                    Some(q) => s.check(grid, min_zncc, r, frame, q),
                    None => Ok(()),
                };
            }
        };
        if n >= PARALLEL_FROM {
            self.refs
                .par_chunks_mut(CHUNK)
                .zip(self.scratch.par_iter_mut())
                .zip(corners.par_chunks(CHUNK))
                .zip(verdicts.par_chunks_mut(CHUNK))
                .with_max_len(1)
                .for_each(run);
        } else {
            self.refs
                .chunks_mut(CHUNK)
                .zip(self.scratch.iter_mut())
                .zip(corners.chunks(CHUNK))
                .zip(verdicts.chunks_mut(CHUNK))
                .for_each(run);
        }
    }

    /// Compares the patch at `corners` on `frame` with reference `i` (the patch stays in the
    /// scratch for [`Self::accept`]). Allocates nothing.
    pub fn compare(&mut self, i: usize, frame: &Plane, corners: &Quad) -> Comparison {
        let (rv, rm) = &self.refs[i];
        self.scratch[0].compare(&self.grid, (rv, rm), frame, corners)
    }

    /// Makes the patch of the last [`Self::compare`] reference `i`.
    pub fn accept(&mut self, i: usize) {
        self.scratch[0].accept(&mut self.refs[i]);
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
    fn checking_all_patches_at_once_gives_each_ones_verdict() {
        // 260 patches: 17 chunks, on rayon's threads; some on noise (mismatch), some with
        // corners that are not numbers, some not checked.
        let img = textured(300, 200, 0.0);
        let quads: Vec<Quad> = (0..45)
            .map(|k| Quad::from_rect(10.0 + 20.0 * (k % 9) as f64, 10.0 + 30.0 * (k / 9) as f64, 60.0, 50.0))
            .collect();
        let (mut one, mut all) = (AppearanceCheck::new(0.9).unwrap(), AppearanceCheck::new(0.9).unwrap());
        for q in &quads {
            one.push(&img, q);
            all.push(&img, q);
        }
        let moved = textured(300, 200, 0.4);
        let results: Vec<Option<Quad>> = quads
            .iter()
            .enumerate()
            .map(|(k, q)| match k % 5 {
                0 => None,
                1 => Some(Quad(q.0.map(|p| p * f64::NAN))),
                2 => Some(Quad(q.0.map(|p| p + glam::DVec2::new(9.0, 0.0)))),
                _ => Some(*q),
            })
            .collect();
        let mut verdicts = vec![Err(Failure::Singular); quads.len()];
        for frame in [&moved, &noise(300, 200), &moved] {
            all.check_all(frame, &results, &mut verdicts);
            for (i, r) in results.iter().enumerate() {
                let want = r.as_ref().map_or(Ok(()), |q| one.check(i, frame, q));
                assert_eq!(verdicts[i], want, "patch {i}");
            }
        }
        assert!(verdicts.iter().any(|v| v.is_ok()) && verdicts.contains(&Err(Failure::Mismatch)));
        assert!(verdicts.contains(&Err(Failure::NonFinite)));
        // The references moved alike.
        assert_eq!(all.refs, one.refs);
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
