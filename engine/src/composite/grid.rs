//! Grid trackers (thesis §4.2.2, Alg. 8; App. A.2.3; spec `search-methods.md` §5): an object
//! covered by `cols × rows` small sub-patches, each tracked from the previous frame by a
//! translation-only tracker; their motions are fitted to the object's SSM by a robust
//! estimator ([`fit_robust_into`]), the fit moves the object's corners, and every sub-tracker
//! starts again at the new grid points on the next frame (Alg. 8 l. 19, MTF's
//! `grid_reset_at_each_frame`).
//!
//! ```text
//! prev_k  = the grid points: cell centroids of a (cols+1) × (rows+1) lattice on the object
//! curr_k  = sub-tracker k's position on the new frame   (one point batch over all objects)
//! [fb]      drop the k whose round trip misses prev_k by more than `fb` px
//! Δ, mask = fit_robust(ssm, prev → curr)               (RANSAC, LMS or least squares)
//! corners ← Δ(corners);   prev_k ← the grid points of the new corners
//! ```
//!
//! A [`GridBatch`] runs many grid trackers of one configuration: with the default `klt`
//! sub-trackers (pyramidal translation ICLK + SSD, the thesis's best sub-tracker, SSD-CV,
//! [`crate::points`]) all objects' sub-trackers are one point batch over one pyramid per frame;
//! with [`SubTracker::Patch`] they are one [`TrackerBatch`] of any SM × AM with the
//! translation SSM. The robust fits run in parallel over the objects, each with its own seeded
//! generator, so an object's result does not depend on the others in its batch.
use glam::DVec2;
use rayon::prelude::*;

use super::FrameSet;
use crate::batch::{corner_guard, Failure, TrackResult, TrackStatus, TrackerBatch, TrackerId};
use crate::config::{Par, TrackerConfig};
use crate::error::{Error, Result};
use crate::geometry::{homography_from_quads, project, Quad};
use crate::image::Frame;
use crate::points::{KltConfig, PointPyramid, PointResult, PointStatus, PointTracker};
use crate::rng::{seeded, Rng};
use crate::ssm::estimate::{fit_robust_into, RobustMethod, RobustParams, RobustScratch};
use crate::ssm::SsmKind;

/// What tracks a grid's sub-patches.
#[derive(Clone, Debug, PartialEq)]
pub enum SubTracker {
    /// The `klt` point tracker with a window of the sub-patch's size: pyramidal translation
    /// ICLK + SSD over one pyramid per frame, shared by every sub-tracker of every object
    /// (thesis App. A.2.3.3: SSD-CV, OpenCV's pyramidal LK, is by far the best sub-tracker).
    Klt {
        /// Pyramid levels, the full image included (default 4).
        levels: usize,
        /// Iterations per level (default 30).
        max_iters: u32,
        /// Stop a level when the step is shorter than this, pixels (default 0.01).
        epsilon: f64,
        /// Minimum eigenvalue of a window's structure tensor, per pixel (default 1e-2).
        min_eigen: f64,
        /// Coarsest levels tracked once per cell of nearby sub-trackers of one object
        /// ([`KltConfig::shared_levels`]; default 0).
        shared: usize,
    },
    /// A patch tracker of any SM × AM with the translation SSM, sampled at the sub-patch's
    /// size (MTF's 25 × 25); its templates are taken again at the new grid points every frame.
    Patch(Box<TrackerConfig>),
}

impl SubTracker {
    /// The `klt` sub-tracker with the point tracker's defaults.
    pub fn klt() -> Self {
        let k = KltConfig::default();
        SubTracker::Klt {
            levels: k.levels,
            max_iters: k.max_iters,
            epsilon: k.epsilon,
            min_eigen: k.min_eigen,
            shared: k.shared_levels,
        }
    }
}

/// Configuration of a grid tracker (defaults: thesis §8.3 and App. A.2.3).
#[derive(Clone, Debug, PartialEq)]
pub struct GridConfig {
    /// Sub-trackers per row (default 10).
    pub cols: usize,
    /// Sub-trackers per column (default 10).
    pub rows: usize,
    /// Side of a sub-patch in pixels (default 25; odd for `klt`).
    pub patch: usize,
    /// The object's SSM, fitted to the sub-trackers' motions (default homography).
    pub ssm: SsmKind,
    /// The sub-trackers (default `klt`).
    pub sub: SubTracker,
    /// Forward-backward filter: a sub-tracker whose track back to the previous frame misses
    /// its start by more than this many pixels is left out of the fit (thesis App. A.2.3.5;
    /// default off, 1 px when on).
    pub fb: Option<f64>,
    /// The robust estimator (default RANSAC, 5 px, at most 1000 subsets, confidence 0.995,
    /// refinement on).
    pub estimator: RobustParams,
    /// A fit needs at least this fraction of the sub-trackers as inliers, and at least twice
    /// the SSM's minimal subset; fewer is [`Failure::NoConsensus`] (default 0.1).
    pub min_inlier_fraction: f64,
    /// Seed of every object's estimator generator (each object starts from it, so a batch
    /// gives what single trackers give).
    pub seed: u64,
    /// `klt` sub-trackers: build each frame's pyramid only where their windows can read when
    /// they move at most this many pixels (a sub-tracker that moves farther is lost,
    /// `PointStatus::OutOfRange`); `None` builds whole pyramids. Default 64 px.
    pub radius: Option<f64>,
    /// Threading of the sub-trackers and of the fits (default rayon).
    pub par: Par,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            cols: 10,
            rows: 10,
            patch: 25,
            ssm: SsmKind::Homography,
            sub: SubTracker::klt(),
            fb: None,
            estimator: RobustParams::default(),
            min_inlier_fraction: 0.1,
            seed: 0,
            radius: Some(64.0),
            par: Par::Rayon,
        }
    }
}

impl GridConfig {
    /// Sub-trackers per object.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// Whether the grid has no sub-tracker (never, once validated).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The fewest inliers a fit must have.
    fn min_inliers(&self) -> usize {
        ((self.min_inlier_fraction * self.len() as f64).ceil() as usize).max(2 * self.ssm.min_points())
    }

    /// Checks ranges and combinations.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::Config(m));
        if !(1..=200).contains(&self.cols) || !(1..=200).contains(&self.rows) {
            return bad(format!("grid {}x{}: each side must be 1..=200", self.cols, self.rows));
        }
        if !(3..=255).contains(&self.patch) {
            return bad(format!("patch = {}: must be 3..=255 px", self.patch));
        }
        if self.len() < self.min_inliers() {
            return bad(format!(
                "a {}x{} grid cannot give the {} inliers a {} fit needs (grid of at least {} sub-trackers)",
                self.cols,
                self.rows,
                self.min_inliers(),
                self.ssm,
                self.min_inliers()
            ));
        }
        if !(self.min_inlier_fraction.is_finite() && (0.0..=1.0).contains(&self.min_inlier_fraction)) {
            return bad(format!("min_inlier_fraction = {}: must be in [0, 1]", self.min_inlier_fraction));
        }
        if let Some(t) = self.fb {
            if !(t.is_finite() && t > 0.0) {
                return bad(format!("fb = {t}: must be a positive number of pixels"));
            }
        }
        if let Some(r) = self.radius {
            if !(r.is_finite() && r > 0.0) {
                return bad(format!("radius = {r}: must be a positive number of pixels"));
            }
        }
        let e = &self.estimator;
        if !(e.threshold.is_finite() && e.threshold > 0.0)
            || e.max_iters == 0
            || !(e.confidence > 0.0 && e.confidence < 1.0)
            || e.max_subset_attempts == 0
        {
            return bad(format!(
                "estimator: threshold {} must be positive, max_iters {} and subset attempts {} at least 1, confidence {} in (0, 1)",
                e.threshold, e.max_iters, e.max_subset_attempts, e.confidence
            ));
        }
        match &self.sub {
            SubTracker::Klt { .. } => {
                if self.patch.is_multiple_of(2) {
                    return bad(format!("patch = {}: klt sub-trackers need an odd window", self.patch));
                }
                self.klt().expect("klt").validate()
            }
            SubTracker::Patch(c) => {
                if c.ssm != SsmKind::Translation {
                    return bad(format!("grid sub-trackers track translation only, not {}", c.ssm));
                }
                self.patch_config().expect("patch").validate()
            }
        }
    }

    /// The point tracker's configuration for `klt` sub-trackers.
    fn klt(&self) -> Option<KltConfig> {
        match self.sub {
            SubTracker::Klt { levels, max_iters, epsilon, min_eigen, shared } => Some(KltConfig {
                window: self.patch,
                levels,
                max_iters,
                epsilon,
                min_eigen,
                fb_threshold: self.fb,
                // The grid's robust estimator rejects wrong sub-trackers itself (and its
                // figures in docs/RESULTS.md were measured without this check).
                min_correlation: None,
                shared_levels: shared,
                par: self.par,
            }),
            SubTracker::Patch(_) => None,
        }
    }

    /// The patch trackers' configuration: sampled at the sub-patch's size.
    fn patch_config(&self) -> Option<TrackerConfig> {
        match &self.sub {
            SubTracker::Patch(c) => {
                Some(TrackerConfig { res_x: self.patch, res_y: self.patch, par: self.par, ..(**c).clone() })
            }
            SubTracker::Klt { .. } => None,
        }
    }

    /// The grid points on the unit square: the cell centroids of a `(cols+1) × (rows+1)`
    /// lattice (MTF's `patch_centroid_inside`), row-major.
    fn unit_points(&self) -> Vec<DVec2> {
        let (c, r) = (self.cols as f64, self.rows as f64);
        (0..self.rows)
            .flat_map(|j| {
                (0..self.cols).map(move |i| DVec2::new((i as f64 + 0.5) / c - 0.5, (j as f64 + 0.5) / r - 0.5))
            })
            .collect()
    }
}

/// Handle of a grid tracker in a [`GridBatch`]; stale handles are detected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct GridId {
    slot: u32,
    generation: u32,
}

impl std::fmt::Display for GridId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "grid #{}.{}", self.slot, self.generation)
    }
}

/// One object's state and its fit's buffers (sized at `add`, reused every frame).
#[derive(Clone, Debug)]
struct GridSlot {
    generation: u32,
    live: bool,
    init: Quad,
    result: TrackResult,
    /// Per sub-tracker: whether its motion agreed with the last fit.
    inliers: Vec<bool>,
    /// Sub-trackers that tracked (before the forward-backward filter) in the last update.
    tracked: usize,
    rng: Rng,
    scratch: RobustScratch,
    src: Vec<DVec2>,
    dst: Vec<DVec2>,
    used: Vec<usize>,
    fit_mask: Vec<bool>,
}

/// The sub-trackers of all objects.
#[derive(Debug)]
enum Engine {
    Klt(Box<KltSubs>),
    Patch(Box<PatchSubs>),
}

/// `klt` sub-trackers of all objects.
#[derive(Debug)]
struct KltSubs {
    tracker: PointTracker,
    cfg: KltConfig,
    /// The pyramid of the frame the batch was last on, and the one being built.
    prev: PointPyramid,
    next: PointPyramid,
    /// The image `prev` is of (its region is built again when the starts leave it); only the
    /// image is kept, not the frame's smoothed planes.
    last: Option<std::sync::Arc<crate::image::Plane>>,
    /// Build only what the sub-trackers can read within this many pixels of their starts.
    radius: Option<f64>,
}

/// Patch sub-trackers of all objects.
#[derive(Debug)]
struct PatchSubs {
    batch: TrackerBatch,
    /// Per slot and sub-tracker, its patch tracker (absent where the sub-patch left the image
    /// or is flat).
    ids: Vec<Option<TrackerId>>,
    /// The frame the templates were taken on.
    last: Option<Frame>,
    /// Tracks back for the forward-backward filter.
    back: Option<TrackerBatch>,
    /// The (sub-tracker, back tracker) pairs of one update's forward-backward check.
    back_ids: Vec<(usize, TrackerId)>,
}

/// Many grid trackers of one configuration.
///
/// ```
/// use regtrack_core::composite::{FrameSet, GridBatch, GridConfig};
/// use regtrack_core::{Plane, Quad};
/// let img = Plane::from_fn(160, 140, |x, y| ((x as f32 * 0.4).sin() * (y as f32 * 0.3).cos()) * 80.0 + 128.0);
/// let frame = FrameSet::new(img);
/// let mut grids = GridBatch::new(GridConfig { cols: 5, rows: 5, patch: 15, ..Default::default() }).unwrap();
/// let id = grids.add(&frame, &Quad::from_rect(40.0, 35.0, 80.0, 70.0)).unwrap();
/// grids.update(&frame).unwrap();
/// let r = grids.result(id).unwrap();
/// assert!(r.status.is_ok());
/// assert!(r.corners.alignment_error(&Quad::from_rect(40.0, 35.0, 80.0, 70.0)) < 0.05);
/// ```
#[derive(Debug)]
pub struct GridBatch {
    cfg: GridConfig,
    unit: Vec<DVec2>,
    engine: Engine,
    slots: Vec<GridSlot>,
    free: Vec<u32>,
    /// Per slot, the sub-trackers' positions on the last frame (NaN for free slots).
    starts: Vec<DVec2>,
    /// Per slot, the sub-trackers' results of the last update.
    subs: Vec<PointResult>,
    /// Id and size of the frame the batch was last on.
    frame: Option<(u64, (usize, usize))>,
}

fn blank_point() -> PointResult {
    PointResult::failed(DVec2::NAN, PointStatus::NonFinite)
}

impl GridBatch {
    /// An empty batch with configuration `cfg` (checked here).
    pub fn new(cfg: GridConfig) -> Result<Self> {
        crate::simd::init()?;
        cfg.validate()?;
        let engine = match (cfg.klt(), cfg.patch_config()) {
            (Some(k), _) => Engine::Klt(Box::new(KltSubs {
                tracker: PointTracker::new(k)?,
                cfg: k,
                prev: PointPyramid::default(),
                next: PointPyramid::default(),
                last: None,
                radius: cfg.radius,
            })),
            (None, Some(p)) => Engine::Patch(Box::new(PatchSubs {
                back: cfg.fb.map(|_| TrackerBatch::new(p.clone())).transpose()?,
                batch: TrackerBatch::new(p)?,
                ids: Vec::new(),
                last: None,
                back_ids: Vec::new(),
            })),
            (None, None) => unreachable!("validated"),
        };
        Ok(Self {
            unit: cfg.unit_points(),
            cfg,
            engine,
            slots: Vec::new(),
            free: Vec::new(),
            starts: Vec::new(),
            subs: Vec::new(),
            frame: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GridConfig {
        &self.cfg
    }

    /// Number of live grid trackers.
    pub fn len(&self) -> usize {
        self.slots.iter().filter(|s| s.live).count()
    }

    /// Whether the batch holds no grid tracker.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The ids of the live grid trackers, in slot order.
    pub fn ids(&self) -> impl Iterator<Item = GridId> + '_ {
        self.slots
            .iter()
            .enumerate()
            .filter(|(_, s)| s.live)
            .map(|(i, s)| GridId { slot: i as u32, generation: s.generation })
    }

    fn slot(&self, id: GridId) -> Result<&GridSlot> {
        self.slots
            .get(id.slot as usize)
            .filter(|s| s.live && s.generation == id.generation)
            .ok_or_else(|| Error::Config(format!("unknown {id} (removed, or of another batch)")))
    }

    /// Makes `frame` the one the sub-trackers start from: its pyramid (`klt`) or a copy of its
    /// tracking frame (patch sub-trackers).
    fn start_on(&mut self, frame: &FrameSet) {
        self.frame = Some((frame.id(), frame.size()));
        match &mut self.engine {
            Engine::Klt(k) => {
                match k.radius {
                    // Built around the starts when they are known (`track_subs`).
                    Some(r) => k.prev.rebuild_around(frame.gray(), &k.cfg, &[], r),
                    None => k.prev.rebuild(frame.gray(), &k.cfg),
                }
                k.last = Some(frame.gray_shared());
            }
            Engine::Patch(p) => p.last = Some(frame.frame().clone()),
        }
    }

    /// Checks that `frame` continues the frames the batch is on (same size), and returns the
    /// image diagonal.
    fn check_frame(&self, frame: &FrameSet) -> Result<f64> {
        let (w, h) = frame.size();
        if let Some((_, (pw, ph))) = self.frame {
            if (pw, ph) != (w, h) {
                return Err(Error::InvalidImage(format!(
                    "a {w}x{h} frame for grid trackers on {pw}x{ph} frames (add them again on the new size)"
                )));
            }
        }
        Ok((w as f64).hypot(h as f64))
    }

    /// Adds a grid tracker on the region `corners` of `frame`. While the batch holds other
    /// trackers, `frame` must be the frame it was last updated on (their sub-trackers start
    /// from it); otherwise [`Error::Config`].
    ///
    /// Errors also: a degenerate quad, a quad not inside the image.
    pub fn add(&mut self, frame: &FrameSet, corners: &Quad) -> Result<GridId> {
        corners.validate()?;
        let (w, h) = frame.size();
        if !corners.is_inside(w, h) {
            return Err(Error::QuadOutsideImage { quad: corners.to_string(), width: w, height: h });
        }
        let same_frame = self.frame.is_some_and(|(id, _)| id == frame.id());
        if !self.is_empty() && !same_frame {
            return Err(Error::Config(
                "grid trackers are added on the frame their batch was last updated on (or before its first update)"
                    .into(),
            ));
        }
        let g = self.cfg.len();
        let mut pts = vec![DVec2::ZERO; g];
        grid_points(&self.unit, corners, &mut pts)?;
        if !same_frame {
            self.start_on(frame);
        }
        let slot = match self.free.pop() {
            Some(s) => s as usize,
            None => {
                self.slots.push(GridSlot {
                    generation: 0,
                    live: false,
                    init: *corners,
                    result: TrackResult { corners: *corners, status: TrackStatus::Initialized, iterations: 0 },
                    inliers: vec![false; g],
                    tracked: 0,
                    rng: seeded(self.cfg.seed),
                    scratch: RobustScratch::default(),
                    src: Vec::with_capacity(g),
                    dst: Vec::with_capacity(g),
                    used: Vec::with_capacity(g),
                    fit_mask: vec![false; g],
                });
                self.starts.resize(self.slots.len() * g, DVec2::NAN);
                self.subs.resize(self.slots.len() * g, blank_point());
                if let Engine::Patch(p) = &mut self.engine {
                    p.ids.resize(self.slots.len() * g, None);
                }
                self.slots.len() - 1
            }
        };
        let s = &mut self.slots[slot];
        s.generation = s.generation.wrapping_add(1);
        s.live = true;
        s.init = *corners;
        s.result = TrackResult { corners: *corners, status: TrackStatus::Initialized, iterations: 0 };
        s.inliers.fill(false);
        s.tracked = 0;
        s.rng = seeded(self.cfg.seed);
        let id = GridId { slot: slot as u32, generation: s.generation };
        self.starts[slot * g..(slot + 1) * g].copy_from_slice(&pts);
        self.subs[slot * g..(slot + 1) * g].fill(blank_point());
        self.place_patches(slot)?;
        Ok(id)
    }

    /// Patch sub-trackers: takes slot `slot`'s templates again at its starts, on the last frame.
    fn place_patches(&mut self, slot: usize) -> Result<()> {
        let g = self.cfg.len();
        let half = (self.cfg.patch - 1) as f64 / 2.0;
        let Engine::Patch(subs) = &mut self.engine else { return Ok(()) };
        let PatchSubs { batch, ids, last, .. } = &mut **subs;
        let frame = last.as_ref().expect("the batch holds the frame of its templates");
        for (id, p) in ids[slot * g..(slot + 1) * g].iter_mut().zip(&self.starts[slot * g..(slot + 1) * g]) {
            if let Some(old) = id.take() {
                batch.remove(old)?;
            }
            if self.slots[slot].live {
                // A sub-patch outside the image or without texture sits this frame out.
                *id = match batch.add(frame, &sub_patch(*p, half)) {
                    Ok(i) => Some(i),
                    Err(Error::QuadOutsideImage { .. } | Error::Textureless(_) | Error::DegenerateQuad { .. }) => None,
                    Err(e) => return Err(e),
                };
            }
        }
        Ok(())
    }

    /// Removes a grid tracker; its slot is reused by a later [`add`](Self::add).
    pub fn remove(&mut self, id: GridId) -> Result<()> {
        self.slot(id)?;
        let g = self.cfg.len();
        let slot = id.slot as usize;
        self.slots[slot].live = false;
        self.starts[slot * g..(slot + 1) * g].fill(DVec2::NAN);
        self.place_patches(slot)?;
        self.free.push(id.slot);
        Ok(())
    }

    /// Moves a grid tracker's estimate to `corners` on the frame the batch is on (a cascade's
    /// feedback); its sub-trackers start there on the next frame.
    pub fn set_corners(&mut self, id: GridId, corners: &Quad) -> Result<()> {
        self.slot(id)?;
        corners.validate()?;
        let g = self.cfg.len();
        let slot = id.slot as usize;
        grid_points(&self.unit, corners, &mut self.starts[slot * g..(slot + 1) * g])?;
        self.slots[slot].result.corners = *corners;
        self.place_patches(slot)
    }

    /// Puts a grid tracker back on its initial region (its sub-trackers start there on the next
    /// frame, from the frame the batch is on).
    pub fn reset(&mut self, id: GridId) -> Result<()> {
        let init = self.slot(id)?.init;
        self.set_corners(id, &init)?;
        self.slots[id.slot as usize].result.status = TrackStatus::Initialized;
        Ok(())
    }

    /// The result of a grid tracker's last update; `iterations` sums its sub-trackers'.
    pub fn result(&self, id: GridId) -> Result<&TrackResult> {
        Ok(&self.slot(id)?.result)
    }

    /// Per sub-tracker (row-major over the grid): whether its motion agreed with the last fit
    /// (all false after a failed update).
    pub fn inliers(&self, id: GridId) -> Result<&[bool]> {
        Ok(&self.slot(id)?.inliers)
    }

    /// Whether the object's point `(u, v)` of the unit square (`[−0.5, 0.5]²`) lies in the cell
    /// of an inlier sub-tracker: the grid's inlier mask as a pixel mask for a template tracker
    /// on the same object (selective pixel integration, spec §6.3; when the template's
    /// sampling resolution equals the grid's, one pixel per cell, the thesis's 1:1 mapping).
    pub fn inlier_at(&self, id: GridId, u: f32, v: f32) -> Result<bool> {
        Ok(self.inlier_mask(id)?(u, v))
    }

    /// [`Self::inlier_at`] for every point of one object, its handle checked once: the mask a
    /// cascade hands to its template layer ([`TrackerBatch::set_pixel_mask`]).
    pub fn inlier_mask(&self, id: GridId) -> Result<impl Fn(f32, f32) -> bool + '_> {
        let inliers = &self.slot(id)?.inliers;
        let (cols, rows) = (self.cfg.cols, self.cfg.rows);
        let cell = |t: f32, n: usize| (((t + 0.5) * n as f32).floor().max(0.0) as usize).min(n - 1);
        Ok(move |u: f32, v: f32| inliers[cell(v, rows) * cols + cell(u, cols)])
    }

    /// The sub-trackers' results of the last update (row-major), and the number that tracked.
    pub fn sub_results(&self, id: GridId) -> Result<(&[PointResult], usize)> {
        let s = self.slot(id)?;
        let g = self.cfg.len();
        Ok((&self.subs[id.slot as usize * g..(id.slot as usize + 1) * g], s.tracked))
    }

    /// Where the sub-trackers start on the next frame: the grid points of the current
    /// estimate (row-major).
    pub fn grid_points_of(&self, id: GridId) -> Result<&[DVec2]> {
        self.slot(id)?;
        let g = self.cfg.len();
        Ok(&self.starts[id.slot as usize * g..(id.slot as usize + 1) * g])
    }

    /// Tracks every grid tracker into `frame`: all sub-trackers as one batch, then the robust
    /// fits in parallel. Errors only on a frame of another size than the last one.
    pub fn update(&mut self, frame: &FrameSet) -> Result<()> {
        let diagonal = self.check_frame(frame)?;
        if self.is_empty() {
            // Nothing to track; the frame becomes the one new trackers start on.
            self.start_on(frame);
            return Ok(());
        }
        self.track_subs(frame)?;
        let (cfg, unit) = (&self.cfg, &self.unit);
        let g = cfg.len();
        let work = |((s, starts), subs): ((&mut GridSlot, &mut [DVec2]), &[PointResult])| {
            if s.live {
                fit_slot(cfg, unit, diagonal, s, starts, subs);
            }
        };
        match cfg.par {
            Par::Seq => self.slots.iter_mut().zip(self.starts.chunks_mut(g)).zip(self.subs.chunks(g)).for_each(work),
            Par::Rayon => self
                .slots
                .par_iter_mut()
                .zip(self.starts.par_chunks_mut(g))
                .zip(self.subs.par_chunks(g))
                .with_max_len(1)
                .for_each(work),
        }
        self.frame = Some((frame.id(), frame.size()));
        if let Engine::Patch(p) = &mut self.engine {
            p.last = Some(frame.frame().clone());
            for slot in 0..self.slots.len() {
                self.place_patches(slot)?;
            }
        }
        Ok(())
    }

    /// Every sub-tracker from its start on the last frame into `frame`, into `self.subs`.
    fn track_subs(&mut self, frame: &FrameSet) -> Result<()> {
        match &mut self.engine {
            Engine::Klt(subs) => {
                let KltSubs { tracker, cfg, prev, next, last, radius } = &mut **subs;
                match *radius {
                    Some(r) => {
                        // The previous frame's region follows the starts (a new object, a
                        // cascade's feedback, a reset), then the new frame's is built around them.
                        if !prev.covers(cfg, &self.starts) {
                            let last = last.as_ref().expect("a frame before the first update");
                            prev.rebuild_around(last, cfg, &self.starts, r);
                        }
                        next.rebuild_around(frame.gray(), cfg, &self.starts, r);
                    }
                    None => next.rebuild(frame.gray(), cfg),
                }
                // One object's sub-trackers are a run of the slot's length.
                let group = self.cfg.len();
                tracker.track_groups_into(prev, next, &self.starts, None, group, &mut self.subs)?;
                std::mem::swap(prev, next);
                *last = Some(frame.gray_shared());
            }
            Engine::Patch(subs) => {
                let PatchSubs { batch, ids, last, back, back_ids } = &mut **subs;
                let now = frame.frame();
                batch.update(now)?;
                let half = (self.cfg.patch - 1) as f64 / 2.0;
                for (k, (o, id)) in self.subs.iter_mut().zip(ids.iter()).enumerate() {
                    *o = blank_point();
                    let Some(id) = id else { continue };
                    let r = batch.result(*id)?;
                    o.iterations = r.iterations;
                    o.status = point_status(r.status);
                    o.position = if o.status.is_ok() { r.corners.centroid() } else { self.starts[k] };
                }
                if let (Some(t), Some(back), Some(prev)) = (self.cfg.fb, back.as_mut(), last.as_ref()) {
                    // Track each one back from where it went, on the new frame, into the last.
                    back_ids.clear();
                    for (k, o) in self.subs.iter().enumerate() {
                        if o.status.is_ok() {
                            back_ids.extend(back.add(now, &sub_patch(o.position, half)).ok().map(|i| (k, i)));
                        }
                    }
                    back.update(prev)?;
                    for &(k, i) in back_ids.iter() {
                        let r = *back.result(i)?;
                        let o = &mut self.subs[k];
                        o.fb_error = if r.status.is_ok() {
                            r.corners.centroid().distance(self.starts[k])
                        } else {
                            f64::INFINITY
                        };
                        if o.fb_error > t {
                            o.status = PointStatus::ForwardBackward;
                        }
                        back.remove(i)?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// A patch sub-tracker's status as a point status.
fn point_status(s: TrackStatus) -> PointStatus {
    match s {
        TrackStatus::Converged | TrackStatus::Initialized => PointStatus::Converged,
        TrackStatus::MaxIterations => PointStatus::MaxIterations,
        TrackStatus::Failed(Failure::LeftImage) => PointStatus::LeftImage,
        TrackStatus::Failed(Failure::Flat | Failure::Singular) => PointStatus::Flat,
        TrackStatus::Failed(Failure::NonFinite) => PointStatus::NonFinite,
        TrackStatus::Failed(_) => PointStatus::Diverged,
    }
}

/// One object's robust fit from its sub-trackers' motions, its new corners, and its new grid
/// points into `starts`.
fn fit_slot(
    cfg: &GridConfig,
    unit: &[DVec2],
    diagonal: f64,
    s: &mut GridSlot,
    starts: &mut [DVec2],
    subs: &[PointResult],
) {
    let GridSlot { result, inliers, tracked, rng, scratch, src, dst, used, fit_mask, .. } = s;
    let m = cfg.ssm.min_points();
    used.clear();
    used.extend((0..subs.len()).filter(|&k| subs[k].status.is_ok()));
    *tracked = used.len() + subs.iter().filter(|r| r.status == PointStatus::ForwardBackward).count();
    if cfg.fb.is_some() && used.len() < m {
        // Too few passed the round trip: take back the best of those that failed it (spec §5.3).
        let mut failed: Vec<usize> =
            (0..subs.len()).filter(|&k| subs[k].status == PointStatus::ForwardBackward).collect();
        failed.sort_by(|&a, &b| subs[a].fb_error.total_cmp(&subs[b].fb_error));
        used.extend(failed.into_iter().take(m - used.len()));
    }
    src.clear();
    dst.clear();
    src.extend(used.iter().map(|&k| starts[k]));
    dst.extend(used.iter().map(|&k| subs[k].position));
    inliers.fill(false);
    let iterations = subs.iter().map(|r| r.iterations).sum();
    let start = result.corners;
    let need = cfg.min_inliers();
    let fitted = if used.len() < need {
        None
    } else {
        let mask = &mut fit_mask[..used.len()];
        fit_robust_into(cfg.ssm, src, dst, &cfg.estimator, rng, scratch, mask).ok().filter(|_| {
            cfg.estimator.method == RobustMethod::LeastSquares || mask.iter().filter(|&&b| b).count() >= need
        })
    };
    let outcome = match fitted {
        None => Err(Failure::NoConsensus),
        Some((warp, _)) => {
            let corners = start.warped(&warp);
            match (warp.is_finite(), corner_guard(&corners, &start, diagonal)) {
                (false, _) => Err(Failure::NonFinite),
                (true, Some(f)) => Err(f),
                (true, None) => Ok(corners),
            }
        }
    };
    *result = match outcome {
        Ok(corners) => {
            for (j, &k) in used.iter().enumerate() {
                inliers[k] = fit_mask[j];
            }
            TrackResult { corners, status: TrackStatus::Converged, iterations }
        }
        Err(f) => TrackResult { corners: start, status: TrackStatus::Failed(f), iterations },
    };
    // The sub-trackers start again at the grid points of the (new or kept) estimate, which
    // the guards above keep a valid quad.
    let _ = grid_points(unit, &result.corners, starts);
}

/// The grid points of `corners` (the points `unit` on the unit square mapped onto it) into `out`.
fn grid_points(unit: &[DVec2], corners: &Quad, out: &mut [DVec2]) -> Result<()> {
    let b = homography_from_quads(&Quad::UNIT_SQUARE, corners)?;
    out.iter_mut().zip(unit).for_each(|(o, u)| *o = project(&b, *u));
    Ok(())
}

/// The axis-aligned sub-patch of half-side `half` centred at `p`.
fn sub_patch(p: DVec2, half: f64) -> Quad {
    Quad::from_rect(p.x - half, p.y - half, 2.0 * half, 2.0 * half)
}
