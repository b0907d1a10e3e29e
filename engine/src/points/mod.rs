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
mod tracks;

pub use detect::{shi_tomasi, shi_tomasi_avoiding};
pub use pyramid::PointPyramid;
pub use tracks::{PointId, PointTracks, DETECT_BLOCK, DETECT_QUALITY};

use glam::DVec2;
use rayon::prelude::*;
use regtrack_kernels::window::ROW_LANES as LANES;
use regtrack_kernels::window::{sample_window, window_correlations, window_moments, window_template};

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
    /// Flag a tracked point whose final window correlates with its template (ZNCC, in
    /// `[−1, 1]`) below this ([`PointStatus::LowCorrelation`]; default 0.5, `None` for no
    /// check). One pass over the final window, where the residual is summed anyway; the value
    /// is [`PointResult::correlation`].
    pub min_correlation: Option<f64>,
    /// Coarsest levels tracked once per cell of nearby points instead of once per point
    /// (default 0; at most `levels − 1`, the finest level is always tracked per point). At such
    /// a level `l` the points are binned into squares of half a window of that level
    /// (`window / 2 · 2^l` px), one window at each square's mean position is tracked from the
    /// mean offset of its points, and each point goes on from that result: at the coarse
    /// levels the windows of a dense set of points nearly coincide (a grid tracker's 25 px
    /// apart are 3 px apart at level 3), so the result is close to tracking each.
    pub shared_levels: usize,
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
            min_correlation: Some(DEFAULT_MIN_CORRELATION),
            shared_levels: 0,
            par: Par::Rayon,
        }
    }
}

/// The default [`KltConfig::min_correlation`], from `bench/compare_opencv`'s sweep on six
/// fixture images (docs/RESULTS.md, "Point tracking: statuses a front end can trust").
pub const DEFAULT_MIN_CORRELATION: f64 = 0.5;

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
        if self.shared_levels >= self.levels {
            return Err(Error::Config(format!(
                "shared_levels = {}: must be less than levels = {} (the finest level is tracked per point)",
                self.shared_levels, self.levels
            )));
        }
        if let Some(t) = self.fb_threshold {
            if !pos(t) {
                return Err(Error::Config(format!("fb_threshold = {t}: must be a positive number")));
            }
        }
        if let Some(c) = self.min_correlation {
            if !(-1.0..=1.0).contains(&c) {
                return Err(Error::Config(format!("min_correlation = {c}: a correlation is in [-1, 1]")));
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
    /// Tracked, but the final window correlates with the template below
    /// [`KltConfig::min_correlation`] (or not at all: a flat final window).
    LowCorrelation,
    /// The window left the part of the pyramid that was built for the search radius
    /// ([`PointPyramid::rebuild_around`]): the point moved farther than that.
    OutOfRange,
}

impl PointStatus {
    /// Whether the new position is a usable estimate.
    pub fn is_ok(self) -> bool {
        matches!(self, PointStatus::Converged | PointStatus::MaxIterations)
    }

    /// The status as one word, as `track-points` writes it and the Python bindings return it:
    /// `converged`, `max_iterations`, `left_image`, `flat`, `non_finite`, `diverged`,
    /// `forward_backward`, `low_correlation`, `out_of_range`.
    pub fn name(self) -> &'static str {
        match self {
            PointStatus::Converged => "converged",
            PointStatus::MaxIterations => "max_iterations",
            PointStatus::LeftImage => "left_image",
            PointStatus::Flat => "flat",
            PointStatus::NonFinite => "non_finite",
            PointStatus::Diverged => "diverged",
            PointStatus::ForwardBackward => "forward_backward",
            PointStatus::LowCorrelation => "low_correlation",
            PointStatus::OutOfRange => "out_of_range",
        }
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
    /// Mean absolute intensity difference over the window at the last level-0 iteration
    /// (OpenCV's `err`; NaN when the point failed before it).
    pub residual: f64,
    /// The zero-mean normalised cross-correlation of the final window with the template, in
    /// `[−1, 1]` (NaN when the point failed before it or a window is flat).
    pub correlation: f64,
    /// The smallest eigenvalue of the level-0 template window's structure tensor `Σ ∇T ∇Tᵀ`,
    /// per pixel, in squared 8-bit intensity units per pixel² (OpenCV's minimum eigenvalue
    /// × 1024, its derivative scale; NaN when the point failed before level 0).
    pub min_eigen: f64,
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
    /// The last tracked level's template `min_eigen` (see [`PointResult::min_eigen`]).
    min_eig: f64,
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
            min_eig: f64::NAN,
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

/// Where a point's search starts at the first level it tracks alone: the offset in that level's
/// pixels, and what the shared coarser levels did for it.
#[derive(Clone, Copy, Debug)]
struct Start {
    d: DVec2,
    iterations: u32,
    converged: bool,
    fail: Option<PointStatus>,
}

/// One cell of a shared coarse level: the mean position and offset of its points, which are
/// `keys[first..first + count]`, and the offset after tracking that level.
#[derive(Clone, Copy, Debug)]
struct Cell {
    p: DVec2,
    d: DVec2,
    first: u32,
    count: u32,
    iterations: u32,
    converged: bool,
    fail: Option<PointStatus>,
}

/// Tracks points from frame to frame with reusable scratch buffers: add and drop points every
/// frame by passing a different slice; nothing is allocated per point in steady state.
#[derive(Debug, Default)]
pub struct PointTracker {
    cfg: KltConfig,
    scratch: Vec<ScratchCell>,
    /// Sort keys of the points, `(band, x, index)` packed in a `u64` (see `track_into`).
    order: Vec<u64>,
    /// The results in that order.
    sorted: Vec<PointResult>,
    /// Per point, where its own levels start.
    starts: Vec<Start>,
    /// A shared level's `(group, cell row, cell column)` keys with the point index.
    keys: Vec<(u64, u32)>,
    /// A shared level's cells.
    cells: Vec<Cell>,
    /// The forward-backward check's points (the forward results) and results.
    back_points: Vec<DVec2>,
    back: Vec<PointResult>,
}

/// `Scratch` behind a type that `Debug` can print without its contents.
#[derive(Default)]
struct ScratchCell(Option<Scratch>);

impl std::fmt::Debug for ScratchCell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Scratch")
    }
}

impl ScratchCell {
    fn get(&mut self, w: usize) -> &mut Scratch {
        self.0.get_or_insert_with(|| Scratch::new(w))
    }
}

/// Cells (of a shared level) per unit of parallel work.
const CELL_CHUNK: usize = 8;

impl PointTracker {
    /// A tracker with configuration `cfg` (checked here).
    pub fn new(cfg: KltConfig) -> Result<Self> {
        crate::simd::init()?;
        cfg.validate()?;
        Ok(Self { cfg, ..Default::default() })
    }

    /// The configuration.
    pub fn config(&self) -> &KltConfig {
        &self.cfg
    }

    /// Tracks `points` from `prev` into `next` (`out[i]` for `points[i]`). With `guesses`, the
    /// search starts from `guesses[i]` instead of `points[i]` (e.g. a motion prior). With
    /// [`KltConfig::shared_levels`], every point may share those levels with any other (see
    /// [`Self::track_groups_into`] to keep objects apart).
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
        self.track_groups_into(prev, next, points, guesses, 0, out)
    }

    /// As [`Self::track_into`], for points that come in runs of `group` (the sub-trackers of
    /// one object each; 0: one run): with [`KltConfig::shared_levels`], only points of one run
    /// share a coarse level's cell, so objects that overlap in the image do not move each other.
    pub fn track_groups_into(
        &mut self,
        prev: &PointPyramid,
        next: &PointPyramid,
        points: &[DVec2],
        guesses: Option<&[DVec2]>,
        group: usize,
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
        self.pass(prev, next, points, guesses, group, out);
        if let Some(t) = self.cfg.fb_threshold {
            // Back from each new position, with no prior; failed points are skipped (NaN).
            let mut back_points = std::mem::take(&mut self.back_points);
            let mut back = std::mem::take(&mut self.back);
            back_points.clear();
            back_points.extend(out.iter().map(|o| if o.status.is_ok() { o.position } else { DVec2::NAN }));
            back.resize(n, PointResult::BLANK);
            self.pass(next, prev, &back_points, None, group, &mut back);
            for ((o, b), p) in out.iter_mut().zip(&back).zip(points) {
                if o.status.is_ok() {
                    o.fb_error = if b.status.is_ok() { b.position.distance(*p) } else { f64::INFINITY };
                    if o.fb_error > t {
                        o.status = PointStatus::ForwardBackward;
                    }
                }
            }
            (self.back_points, self.back) = (back_points, back);
        }
        Ok(())
    }

    /// One tracking pass: the shared coarse levels cell by cell, then every point alone.
    fn pass(
        &mut self,
        prev: &PointPyramid,
        next: &PointPyramid,
        points: &[DVec2],
        guesses: Option<&[DVec2]>,
        group: usize,
        out: &mut [PointResult],
    ) {
        let n = points.len();
        let cfg = self.cfg;
        let nl = prev.levels.len();
        let shared = cfg.shared_levels.min(nl.saturating_sub(1));
        let top = nl.saturating_sub(1 + shared);
        let coarsest = (1u64 << nl.saturating_sub(1)) as f64;
        self.starts.clear();
        self.starts.extend((0..n).map(|i| Start {
            d: (guesses.map_or(points[i], |g| g[i]) - points[i]) / coarsest,
            iterations: 0,
            converged: true,
            fail: None,
        }));
        for l in (top + 1..nl).rev() {
            self.shared_level(prev, next, points, group, l);
        }
        let chunks = n.div_ceil(POINT_CHUNK);
        if self.scratch.len() < chunks {
            self.scratch.resize_with(chunks, ScratchCell::default);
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
        self.sorted.resize(n, PointResult::BLANK);
        let (order, starts) = (&self.order, &self.starts);
        let run = |(c, (out, sc)): (usize, (&mut [PointResult], &mut ScratchCell))| {
            let base = c * POINT_CHUNK;
            for (k, o) in out.iter_mut().enumerate() {
                let i = (order[base + k] & 0xFFFF_FFFF) as usize;
                *o = track_from(&cfg, prev, next, points[i], starts[i], top, sc.get(cfg.window));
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
    }

    /// Level `l`, shared: the points that can be tracked are put in square cells of half a
    /// window of that level (per run of `group` points), one window at each cell's mean
    /// position is tracked from the cell's mean offset, and every point of the cell takes the
    /// result for the next finer level.
    fn shared_level(&mut self, prev: &PointPyramid, next: &PointPyramid, points: &[DVec2], group: usize, l: usize) {
        let cfg = self.cfg;
        let side = ((cfg.window / 2).max(1) as f64) * (1u64 << l) as f64;
        self.keys.clear();
        for (i, (p, s)) in points.iter().zip(&self.starts).enumerate() {
            let trackable = p.is_finite() && s.d.is_finite() && s.fail.is_none();
            if !(trackable && in_image(*p, prev)) {
                continue;
            }
            let g = i.checked_div(group).unwrap_or(0) as u64;
            let (cy, cx) = (((p.y / side) as u64).min(0xFFFF), ((p.x / side) as u64).min(0xFFFF));
            self.keys.push(((g << 32) | (cy << 16) | cx, i as u32));
        }
        self.keys.sort_unstable();
        self.cells.clear();
        let mut first = 0;
        while first < self.keys.len() {
            let key = self.keys[first].0;
            let count = self.keys[first..].iter().take_while(|k| k.0 == key).count();
            let (mut p, mut d) = (DVec2::ZERO, DVec2::ZERO);
            for &(_, i) in &self.keys[first..first + count] {
                (p, d) = (p + points[i as usize], d + self.starts[i as usize].d);
            }
            let m = count as f64;
            self.cells.push(Cell {
                p: p / m,
                d: d / m,
                first: first as u32,
                count: count as u32,
                iterations: 0,
                converged: true,
                fail: None,
            });
            first += count;
        }
        let chunks = self.cells.len().div_ceil(CELL_CHUNK);
        if self.scratch.len() < chunks {
            self.scratch.resize_with(chunks, ScratchCell::default);
        }
        let run = |(cells, sc): (&mut [Cell], &mut ScratchCell)| {
            let s = sc.get(cfg.window);
            for c in cells.iter_mut() {
                match track_level(&cfg, prev, next, l, c.p, &mut c.d, &mut c.iterations, s) {
                    Ok(converged) => c.converged = converged,
                    Err(status) => c.fail = Some(status),
                }
            }
        };
        let (cells, scratch) = (&mut self.cells[..], &mut self.scratch[..chunks]);
        match cfg.par {
            Par::Seq => cells.chunks_mut(CELL_CHUNK).zip(scratch.iter_mut()).for_each(run),
            Par::Rayon => cells.par_chunks_mut(CELL_CHUNK).zip(scratch.par_iter_mut()).with_max_len(1).for_each(run),
        }
        // Points in no cell (they fail at their own first level) keep their own offset.
        for s in self.starts.iter_mut() {
            s.d *= 2.0;
        }
        for c in &self.cells {
            for &(_, i) in &self.keys[c.first as usize..(c.first + c.count) as usize] {
                let s = &mut self.starts[i as usize];
                s.d = 2.0 * c.d;
                s.iterations += c.iterations;
                s.converged &= c.converged;
                s.fail = c.fail;
            }
        }
    }
}

/// Whether `p` lies on the pyramid's full-resolution image (`0 ..= size − 1` on both axes).
fn in_image(p: DVec2, pyr: &PointPyramid) -> bool {
    let (w, h) = (pyr.sizes[0].0 as f64, pyr.sizes[0].1 as f64);
    p.x >= 0.0 && p.y >= 0.0 && p.x <= w - 1.0 && p.y <= h - 1.0
}

impl PointResult {
    /// A result slot before tracking writes it (for the caller's output buffer).
    pub const BLANK: PointResult = PointResult {
        position: DVec2::ZERO,
        status: PointStatus::Flat,
        iterations: 0,
        residual: 0.0,
        correlation: 0.0,
        min_eigen: 0.0,
        fb_error: 0.0,
    };

    /// A point that failed with `status` at `position` (its estimate kept): no iterations, every
    /// measurement NaN.
    pub const fn failed(position: DVec2, status: PointStatus) -> PointResult {
        PointResult {
            position,
            status,
            iterations: 0,
            residual: f64::NAN,
            correlation: f64::NAN,
            min_eigen: f64::NAN,
            fb_error: f64::NAN,
        }
    }
}

/// One point from `start` at level `top`, down to level 0.
fn track_from(
    cfg: &KltConfig,
    prev: &PointPyramid,
    next: &PointPyramid,
    p: DVec2,
    start: Start,
    top: usize,
    s: &mut Scratch,
) -> PointResult {
    let fail = |status| PointResult::failed(p, status);
    let (w, half) = (cfg.window, (cfg.window / 2) as f64);
    let bo = prev.border as f64;
    if !(p.is_finite() && start.d.is_finite()) {
        return fail(PointStatus::NonFinite);
    }
    if !in_image(p, prev) {
        return fail(PointStatus::LeftImage);
    }
    if let Some(status) = start.fail {
        return fail(status);
    }
    let (mut d, mut iterations, mut all_converged) = (start.d, start.iterations, start.converged);
    for l in (0..=top).rev() {
        match track_level(cfg, prev, next, l, p, &mut d, &mut iterations, s) {
            Ok(converged) => all_converged &= converged,
            Err(status) => return fail(status),
        }
        if l > 0 {
            d *= 2.0;
        }
    }
    let position = p + d;
    if !position.is_finite() {
        return fail(PointStatus::NonFinite);
    }
    // The final residual, once, at level 0 (`s` holds the level-0 template).
    let npx = (w * w) as f64;
    let q = p - DVec2::splat(half) + DVec2::splat(bo) + d;
    if !next.built[0].holds(q.x.floor() as isize, q.y.floor() as isize, w as isize + 1, w as isize + 1) {
        return fail(PointStatus::OutOfRange);
    }
    let Some(m) = window_moments(&next.view(0), q.x as f32, q.y as f32, w, w, s.ws, &s.t) else {
        return fail(PointStatus::NonFinite);
    };
    let (residual, correlation) = (m[0] / npx, correlation(&m, npx));
    if !in_image(position, prev) {
        return fail(PointStatus::LeftImage);
    }
    let status = match cfg.min_correlation {
        // (NaN, a flat final window, fails too.)
        Some(c) if correlation.is_nan() || correlation < c => PointStatus::LowCorrelation,
        _ if all_converged => PointStatus::Converged,
        _ => PointStatus::MaxIterations,
    };
    PointResult { position, status, iterations, residual, correlation, min_eigen: s.min_eig, fb_error: f64::NAN }
}

/// The ZNCC of a final window `I = T + r` with its template `T` from [`window_moments`]'
/// sums `m` over `n` pixels (`u = T − T[0]`, which moves neither variances nor covariances):
/// `cov(I, T) / √(var I · var T)` with `var T = var u`, `cov(I, T) = var u + cov(r, u)`,
/// `var I = var u + 2 cov(r, u) + var r`; NaN when a window is flat (its variance below 1e-9
/// of the other's).
fn correlation(m: &[f64; 6], n: f64) -> f64 {
    let [_, sr, srr, sru, su, suu] = *m;
    let (mr, mu) = (sr / n, su / n);
    let (var_u, cov_ru, var_r) = (suu / n - mu * mu, sru / n - mr * mu, srr / n - mr * mr);
    let (cov, var_i) = (var_u + cov_ru, var_u + 2.0 * cov_ru + var_r);
    // (A flat window's variance is rounding: relative to the other's.)
    if !(var_u > 0.0 && var_i > 1e-9 * var_u && var_u > 1e-9 * var_i) {
        return f64::NAN;
    }
    (cov / (var_u * var_i).sqrt()).clamp(-1.0, 1.0)
}

/// Level `l` of the point at `p` (full-resolution pixels): the offset `d` (in this level's
/// pixels) refined in place, `iterations` counted. `Ok(converged)`; a coarse level that cannot
/// be tracked (flat, outside its region, runaway) keeps `d` and is not converged; `Err` is the
/// point's failure (at level 0, or a non-finite step at any level).
#[allow(clippy::too_many_arguments)]
fn track_level(
    cfg: &KltConfig,
    prev: &PointPyramid,
    next: &PointPyramid,
    l: usize,
    p: DVec2,
    d: &mut DVec2,
    iterations: &mut u32,
    s: &mut Scratch,
) -> std::result::Result<bool, PointStatus> {
    let (w, half) = (cfg.window, (cfg.window / 2) as f64);
    let bo = prev.border as f64;
    let npx = (w * w) as f64;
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
        // Outside the region built at this level: the finer levels go on from the estimate.
        return if l == 0 { Err(PointStatus::OutOfRange) } else { Ok(false) };
    }
    sample_window(&mut s.ext, &pi, (tl.x - 1.0) as f32, (tl.y - 1.0) as f32, e, w + 2);
    let [a, b, c, tgx, tgy] = window_template(&s.ext, e, w, s.ws, &mut s.t, &mut s.gx, &mut s.gy);
    let min_eig = 0.5 * (a + c - ((a - c) * (a - c) + 4.0 * b * b).sqrt()) / npx;
    s.min_eig = min_eig;
    if min_eig.is_nan() || min_eig < cfg.min_eigen || min_eig <= 0.0 {
        // A coarse level too blurred to track: keep the estimate for the finer ones.
        return if l == 0 { Err(PointStatus::Flat) } else { Ok(false) };
    }
    let det = a * c - b * b;
    let (lw, lh) = (next.sizes[l].0 as f64, next.sizes[l].1 as f64);
    let d_start = *d;
    // Σ I(x + d) ∇T is linear in the four integer-shifted windows' correlations with ∇T
    // (`window_correlations`); they are reused while the integer part of the offset stays.
    let mut cached: Option<((isize, isize), [f64; 8])> = None;
    for _ in 0..cfg.max_iters {
        let q = tl + *d;
        let centre = pl + *d;
        // The window may overlap the border (it is sampled with a replicated border); a
        // point whose window has left a coarse level keeps its estimate for the finer ones,
        // and only level 0 decides that the point left the image.
        let m = if l == 0 { 0.0 } else { half };
        if !(centre.x >= -m && centre.y >= -m && centre.x <= lw - 1.0 + m && centre.y <= lh - 1.0 + m) {
            return if l == 0 { Err(PointStatus::LeftImage) } else { Ok(false) };
        }
        let (fx, fy) = (q.x.floor(), q.y.floor());
        let key = (fx as isize, fy as isize);
        if !next.built[l].holds(key.0, key.1, wi + 1, wi + 1) {
            return if l == 0 { Err(PointStatus::OutOfRange) } else { Ok(false) };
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
        *iterations += 1;
        let step = DVec2::new((c * bx - b * by) / det, (a * by - b * bx) / det);
        if !step.is_finite() {
            return Err(PointStatus::NonFinite);
        }
        *d -= step;
        // Runaway within a level (typically a window sliding into the replicated border of
        // a small coarse level): a coarse level's update is dropped, the finest fails.
        if d.distance(d_start) > half {
            if l == 0 {
                return Err(PointStatus::Diverged);
            }
            *d = d_start;
            return Ok(false);
        }
        if step.length() < cfg.epsilon {
            return Ok(true);
        }
    }
    Ok(false)
}

#[cfg(test)]
mod tests;
