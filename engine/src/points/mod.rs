//! Pyramidal point tracking (the `klt` preset): many small translation-only trackers, the SLAM /
//! VIO front-end use of the engine. Each point is an ICLK tracker with the translation SSM and
//! SSD on a square window (thesis §4.1.1 Eq. 4.7 and §6 translation; §7.1 pyramidal tracking),
//! run coarse to fine over a Gaussian pyramid that is built once per frame and shared by every
//! point. Per level and point:
//!
//! ```text
//! T, ∇T  = template window of the previous frame around p/2^l (and its central differences)
//! H      = Σ ∇Tᵀ∇T                           (2×2, once per level: ICLK's constant Hessian)
//! repeat: r = I(x + d) − T(x)                 (one window sample: shared bilinear weights, row loads)
//!         Δ = H⁻¹ Σ ∇Tᵀ r,  d ← d − Δ          (inverse compositional update of a translation)
//! until |Δ| < ε or max_iters;  d ← 2d for the next finer level
//! ```
//!
//! An optional forward-backward check (thesis App. A.2.3.5, after median flow) tracks each point
//! back from the new frame and flags it when the round trip misses the start by more than a
//! threshold.
mod detect;
mod pyramid;

pub use detect::{shi_tomasi, shi_tomasi_avoiding};
pub use pyramid::PointPyramid;

use glam::DVec2;
use rayon::prelude::*;
use regtrack_kernels::window::ROW_LANES as LANES;
use regtrack_kernels::window::{sample_window, window_correlations, window_jtr, window_template};

use crate::config::Par;
use crate::error::{Error, Result};

/// Configuration of the point tracker; the defaults are the `klt` preset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KltConfig {
    /// Window side in pixels (odd; default 21).
    pub window: usize,
    /// Pyramid levels, the full image included (default 4).
    pub levels: usize,
    /// Iterations per level (default 30).
    pub max_iters: u32,
    /// Stop a level when the step is shorter than this, in pixels of that level (default 0.01).
    pub epsilon: f64,
    /// A window whose structure tensor has a smaller eigenvalue than this, per pixel and in
    /// squared 8-bit intensity units, cannot be tracked (default 1e-2).
    pub min_eigen: f64,
    /// Forward-backward check: flag a point whose round trip misses by more than this many
    /// pixels (default: off).
    pub fb_threshold: Option<f64>,
    /// Threading (default: rayon).
    pub par: Par,
}

impl Default for KltConfig {
    fn default() -> Self {
        Self {
            window: 21,
            levels: 4,
            max_iters: 30,
            epsilon: 0.01,
            min_eigen: 1e-2,
            fb_threshold: None,
            par: Par::Rayon,
        }
    }
}

impl KltConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<()> {
        if self.window < 3 || self.window.is_multiple_of(2) || self.window > 255 {
            return Err(Error::Config(format!("window = {}: must be odd, 3..=255", self.window)));
        }
        if !(1..=12).contains(&self.levels) {
            return Err(Error::Config(format!("levels = {}: must be 1..=12", self.levels)));
        }
        if self.max_iters == 0 {
            return Err(Error::Config("max_iters must be at least 1".into()));
        }
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(self.epsilon) && self.min_eigen.is_finite() && self.min_eigen >= 0.0) {
            return Err(Error::Config(format!(
                "epsilon = {}, min_eigen = {}: must be positive (min_eigen may be 0) and finite",
                self.epsilon, self.min_eigen
            )));
        }
        if let Some(t) = self.fb_threshold {
            if !pos(t) {
                return Err(Error::Config(format!("fb_threshold = {t}: must be a positive number")));
            }
        }
        Ok(())
    }
}

/// Row stride of the trackers' window buffers: the side rounded up to the SIMD width.
pub(crate) fn window_stride(w: usize) -> usize {
    w.div_ceil(LANES) * LANES
}

/// How a point's tracking ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointStatus {
    /// Every level converged (step below `epsilon`).
    Converged,
    /// Some level used all its iterations; the last estimate is returned.
    MaxIterations,
    /// The point left the image.
    LeftImage,
    /// The template window is too flat to track (`min_eigen`).
    Flat,
    /// The estimate became NaN or infinite.
    NonFinite,
    /// Within the finest level the estimate moved by more than half a window: no convergence.
    Diverged,
    /// Tracked, but the forward-backward round trip missed by more than the threshold.
    ForwardBackward,
    /// The window left the part of the pyramid that was built for the search radius
    /// ([`PointPyramid::rebuild_around`]): the point moved farther than that.
    OutOfRange,
}

impl PointStatus {
    /// Whether the new position is a usable estimate.
    pub fn is_ok(self) -> bool {
        matches!(self, PointStatus::Converged | PointStatus::MaxIterations)
    }
}

/// The result of tracking one point into the next frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointResult {
    /// The new position (the old one when the point failed).
    pub position: DVec2,
    /// How it ended.
    pub status: PointStatus,
    /// Iterations used over all levels.
    pub iterations: u32,
    /// Mean absolute intensity difference over the window at the last level-0 iteration.
    pub residual: f64,
    /// Forward-backward error in pixels (NaN when the check is off or the point failed).
    pub fb_error: f64,
}

/// Points per unit of parallel work (units are runs of nearby points, see
/// [`PointTracker::track_into`]).
const POINT_CHUNK: usize = 32;

/// Window buffers of one unit of work. Rows have stride `ws` (the window side rounded up to
/// the SIMD width); the padding lanes of `gx`, `gy` are 0.
struct Scratch {
    ws: usize,
    ext: Vec<f32>,
    t: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
}

impl Scratch {
    fn new(w: usize) -> Self {
        let ws = window_stride(w);
        Self {
            ws,
            ext: vec![0.0; (ws + LANES) * (w + 2)],
            t: vec![0.0; ws * w],
            gx: vec![0.0; ws * w],
            gy: vec![0.0; ws * w],
        }
    }
}

/// Tracks `points` from `prev` into `next`, writing one result per point into `out`. The two
/// pyramids must have the same number of levels and level sizes.
pub fn track_points(
    cfg: &KltConfig,
    prev: &PointPyramid,
    next: &PointPyramid,
    points: &[DVec2],
    out: &mut [PointResult],
) -> Result<()> {
    let mut tracker = PointTracker::new(*cfg)?;
    tracker.track_into(prev, next, points, None, out)
}

/// Tracks points from frame to frame with reusable scratch buffers: add and drop points every
/// frame by passing a different slice; nothing is allocated per point in steady state.
#[derive(Debug)]
pub struct PointTracker {
    cfg: KltConfig,
    scratch: Vec<ScratchCell>,
    /// Sort keys of the points, `(band, x, index)` packed in a `u64` (see `track_into`).
    order: Vec<u64>,
    /// The results in that order.
    sorted: Vec<PointResult>,
}

/// `Scratch` behind a type that `Debug` can print without its contents.
struct ScratchCell(Scratch);

impl std::fmt::Debug for ScratchCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Scratch")
    }
}

impl PointTracker {
    /// A tracker with configuration `cfg` (checked here).
    pub fn new(cfg: KltConfig) -> Result<Self> {
        crate::simd::init()?;
        cfg.validate()?;
        Ok(Self { cfg, scratch: Vec::new(), order: Vec::new(), sorted: Vec::new() })
    }

    /// The configuration.
    pub fn config(&self) -> &KltConfig {
        &self.cfg
    }

    /// Tracks `points` from `prev` into `next` (`out[i]` for `points[i]`). With `guesses`, the
    /// search starts from `guesses[i]` instead of `points[i]` (e.g. a motion prior).
    ///
    /// The points are processed in image order (16-row bands, then columns), whatever order
    /// they come in: the windows of nearby points share cache lines, and the two threads of a
    /// pool work on different parts of the image. On 2000 Shi-Tomasi points (which come sorted
    /// by corner strength, so spread over the whole image) this took one run from 10.3 to
    /// 9.5 ms on one thread and from 5.8 to 4.9-5.3 ms on two (`bench/compare_opencv`, SSE2).
    pub fn track_into(
        &mut self,
        prev: &PointPyramid,
        next: &PointPyramid,
        points: &[DVec2],
        guesses: Option<&[DVec2]>,
        out: &mut [PointResult],
    ) -> Result<()> {
        let n = points.len();
        if out.len() != n || guesses.is_some_and(|g| g.len() != n) {
            return Err(Error::Config(format!(
                "{n} points, {} results and {} guesses: the lengths must match",
                out.len(),
                guesses.map_or(n, |g| g.len())
            )));
        }
        if prev.sizes != next.sizes
            || prev.border != next.border
            || prev.border < window_stride(self.cfg.window) + LANES + 2
        {
            return Err(Error::Config(
                "the two pyramids differ in levels, sizes or border, or were built for a smaller window".into(),
            ));
        }
        let chunks = n.div_ceil(POINT_CHUNK);
        while self.scratch.len() < chunks {
            self.scratch.push(ScratchCell(Scratch::new(self.cfg.window)));
        }
        // Work units of nearby points: sorted by 16-row band, then column, so that the windows
        // of one unit overlap in the caches and the two threads read different image regions.
        self.order.clear();
        self.order.extend(points.iter().enumerate().map(|(i, p)| {
            let band = (p.y.clamp(0.0, 1e9) as u64 / 16).min(0xFFFF);
            let col = (p.x.clamp(0.0, 1e9) as u64).min(0xFFFF);
            (band << 48) | (col << 32) | i as u64
        }));
        self.order.sort_unstable();
        let blank = PointResult {
            position: DVec2::ZERO,
            status: PointStatus::Flat,
            iterations: 0,
            residual: 0.0,
            fb_error: 0.0,
        };
        self.sorted.resize(n, blank);
        let (cfg, order) = (self.cfg, &self.order);
        let run = |(c, (out, sc)): (usize, (&mut [PointResult], &mut ScratchCell))| {
            let base = c * POINT_CHUNK;
            for (k, o) in out.iter_mut().enumerate() {
                let i = (order[base + k] & 0xFFFF_FFFF) as usize;
                let p = points[i];
                let g = guesses.map_or(p, |g| g[i]);
                *o = track_one(&cfg, prev, next, p, g, &mut sc.0);
                if let (Some(t), true) = (cfg.fb_threshold, o.status.is_ok()) {
                    // Back from the new position, with no prior.
                    let back = track_one(&cfg, next, prev, o.position, o.position, &mut sc.0);
                    o.fb_error = if back.status.is_ok() { back.position.distance(p) } else { f64::INFINITY };
                    if o.fb_error > t {
                        o.status = PointStatus::ForwardBackward;
                    }
                }
            }
        };
        let (scratch, sorted) = (&mut self.scratch[..chunks], &mut self.sorted[..n]);
        match cfg.par {
            Par::Seq => sorted.chunks_mut(POINT_CHUNK).zip(scratch.iter_mut()).enumerate().for_each(run),
            // One job per unit from the start, as in the tracker batch (a late worker then takes
            // single units): 1 % faster on 2 threads, 4 of 4 alternating runs.
            Par::Rayon => {
                sorted.par_chunks_mut(POINT_CHUNK).zip(scratch.par_iter_mut()).enumerate().with_max_len(1).for_each(run)
            }
        }
        for (key, r) in self.order.iter().zip(sorted.iter()) {
            out[(key & 0xFFFF_FFFF) as usize] = *r;
        }
        Ok(())
    }
}

/// One point, coarse to fine.
fn track_one(
    cfg: &KltConfig,
    prev: &PointPyramid,
    next: &PointPyramid,
    p: DVec2,
    guess: DVec2,
    s: &mut Scratch,
) -> PointResult {
    let fail = |status| PointResult { position: p, status, iterations: 0, residual: f64::NAN, fb_error: f64::NAN };
    let (w, half) = (cfg.window, (cfg.window / 2) as f64);
    let (w0, h0) = (prev.sizes[0].0 as f64, prev.sizes[0].1 as f64);
    let bo = prev.border as f64;
    if !(p.is_finite() && guess.is_finite()) {
        return fail(PointStatus::NonFinite);
    }
    if !(p.x >= 0.0 && p.y >= 0.0 && p.x <= w0 - 1.0 && p.y <= h0 - 1.0) {
        return fail(PointStatus::LeftImage);
    }
    let nl = prev.levels.len();
    let mut d = (guess - p) / (1u64 << (nl - 1)) as f64;
    let (mut iterations, mut all_converged) = (0u32, true);
    let npx = (w * w) as f64;
    for l in (0..nl).rev() {
        let scale = (1u64 << l) as f64;
        let (pi, ni) = (prev.view(l), next.view(l));
        let pl = p / scale;
        // Window top-left in the padded level.
        let tl = pl - DVec2::splat(half) + DVec2::splat(bo);
        // Template and its central differences from a window one pixel larger on each side.
        // The extended window is whole SIMD blocks wide (ws + 8 ≥ ws + 2 columns).
        let e = s.ws + LANES;
        let (ti, wi) = ((tl.x.floor() as isize - 1, tl.y.floor() as isize - 1), w as isize);
        if !prev.built[l].holds(ti.0, ti.1, wi + 3, wi + 3) {
            if l == 0 {
                return fail(PointStatus::OutOfRange);
            }
            // Outside the region built at this level: the finer levels go on from the estimate.
            d *= 2.0;
            all_converged = false;
            continue;
        }
        sample_window(&mut s.ext, &pi, (tl.x - 1.0) as f32, (tl.y - 1.0) as f32, e, w + 2);
        let [a, b, c, tgx, tgy] = window_template(&s.ext, e, w, s.ws, &mut s.t, &mut s.gx, &mut s.gy);
        let min_eig = 0.5 * (a + c - ((a - c) * (a - c) + 4.0 * b * b).sqrt()) / npx;
        if min_eig.is_nan() || min_eig < cfg.min_eigen || min_eig <= 0.0 {
            if l == 0 {
                return fail(PointStatus::Flat);
            }
            // A coarse level too blurred to track: keep the estimate for the finer ones.
            d *= 2.0;
            all_converged = false;
            continue;
        }
        let det = a * c - b * b;
        let (lw, lh) = (next.sizes[l].0 as f64, next.sizes[l].1 as f64);
        let mut converged = false;
        let d_start = d;
        // Σ I(x + d) ∇T is linear in the four integer-shifted windows' correlations with ∇T
        // (`window_correlations`); they are reused while the integer part of the offset stays.
        let mut cached: Option<((isize, isize), [f64; 8])> = None;
        for _ in 0..cfg.max_iters {
            let q = tl + d;
            let centre = pl + d;
            // The window may overlap the border (it is sampled with a replicated border); a
            // point whose window has left a coarse level keeps its estimate for the finer ones,
            // and only level 0 decides that the point left the image.
            let m = if l == 0 { 0.0 } else { half };
            if !(centre.x >= -m && centre.y >= -m && centre.x <= lw - 1.0 + m && centre.y <= lh - 1.0 + m) {
                if l == 0 {
                    return fail(PointStatus::LeftImage);
                }
                break;
            }
            let (fx, fy) = (q.x.floor(), q.y.floor());
            let key = (fx as isize, fy as isize);
            if !next.built[l].holds(key.0, key.1, wi + 1, wi + 1) {
                if l == 0 {
                    return fail(PointStatus::OutOfRange);
                }
                break;
            }
            let corr = match cached {
                Some((k, c)) if k == key => c,
                _ => {
                    let c = window_correlations(&ni, key.0, key.1, w, w, s.ws, &s.gx, &s.gy);
                    cached = Some((key, c));
                    c
                }
            };
            let (ax, ay) = (q.x - fx, q.y - fy);
            let wts = [(1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay];
            let bx = (0..4).map(|n| wts[n] * corr[n]).sum::<f64>() - tgx;
            let by = (0..4).map(|n| wts[n] * corr[4 + n]).sum::<f64>() - tgy;
            iterations += 1;
            let step = DVec2::new((c * bx - b * by) / det, (a * by - b * bx) / det);
            if !step.is_finite() {
                return fail(PointStatus::NonFinite);
            }
            d -= step;
            // Runaway within a level (typically a window sliding into the replicated border of
            // a small coarse level): a coarse level's update is dropped, the finest fails.
            if d.distance(d_start) > half {
                if l == 0 {
                    return fail(PointStatus::Diverged);
                }
                d = d_start;
                break;
            }
            if step.length() < cfg.epsilon {
                converged = true;
                break;
            }
        }
        all_converged &= converged;
        if l > 0 {
            d *= 2.0;
        }
    }
    let position = p + d;
    if !position.is_finite() {
        return fail(PointStatus::NonFinite);
    }
    // The final residual, once, at level 0.
    let q = p - DVec2::splat(half) + DVec2::splat(bo) + d;
    if !next.built[0].holds(q.x.floor() as isize, q.y.floor() as isize, w as isize + 1, w as isize + 1) {
        return fail(PointStatus::OutOfRange);
    }
    let residual = match window_jtr(&next.view(0), q.x as f32, q.y as f32, w, w, s.ws, &s.t, &s.gx, &s.gy) {
        Some([_, _, abs]) => abs / npx,
        None => return fail(PointStatus::NonFinite),
    };
    if !(position.x >= 0.0 && position.y >= 0.0 && position.x <= w0 - 1.0 && position.y <= h0 - 1.0) {
        return fail(PointStatus::LeftImage);
    }
    let status = if all_converged { PointStatus::Converged } else { PointStatus::MaxIterations };
    PointResult { position, status, iterations, residual, fb_error: f64::NAN }
}

#[cfg(test)]
mod tests;
