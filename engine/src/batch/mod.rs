//! The batch engine: many trackers of one configuration sharing struct-of-arrays buffers.
//!
//! A [`TrackerBatch`] owns one arena (`Vec<f32>`) of per-tracker blocks (layout in
//! `sm/layout.rs` and `docs/ARCHITECTURE.md`) plus a vector of small per-tracker states. One
//! frame update:
//!
//! 1. every live tracker is marked *running*;
//! 2. the slots are cut into chunks of [`CHUNK`] trackers, handed to rayon (or run in turn);
//! 3. inside a chunk, iteration `k` runs the search method's kernel sequence on every tracker
//!    still running; a tracker that converged, failed or used its iterations drops out of the
//!    later iterations' kernel calls;
//! 4. guards (non-finite step, degenerate or runaway quad, patch leaving the image) run after
//!    each iteration, in this orchestration layer, never in the kernels.
//!
//! Trackers can be added and removed between frames; slots are recycled and the arena grows
//! (doubling) only when all slots are taken, so steady-state frames allocate nothing.
mod slot;

use glam::DMat3;
use rayon::prelude::*;
use regtrack_kernels::ImageView;

use crate::config::{Par, SmKind, TrackerConfig};
use crate::error::{Error, Result};
use crate::geometry::{cholesky_in_place, homography_from_quads, isotropic_normalization, Quad, MAX_PARAMS};
use crate::grid::SamplingGrid;
use crate::image::Frame;
use crate::sm::conditional::f_scale;
pub use crate::sm::failure::Failure;
use crate::sm::layout::Layout;
use crate::sm::spi;
use crate::sm::{forward, iclk, newton};
use slot::SlotState;

/// Trackers per unit of parallel work. 2 balances the load of two threads better than 4 at 100
/// trackers (measured with `bench/src/bin/throughput.rs`: 1.83-1.89× against 1.58-1.77× with 4)
/// and costs nothing at 1000.
pub const CHUNK: usize = 2;

/// Levenberg-Marquardt damping at the start of every frame (thesis §4.1.2.1, MTF's default).
pub const LM_DELTA_INIT: f64 = 0.01;
/// Factor by which the damping grows after a worse step and shrinks after a better one.
pub const LM_DELTA_FACTOR: f64 = 10.0;

/// Handle of a tracker in a batch; stale handles (of removed trackers) are detected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TrackerId {
    slot: u32,
    generation: u32,
}

impl std::fmt::Display for TrackerId {
    /// `#SLOT.GENERATION`, as error messages name a tracker.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "#{}.{}", self.slot, self.generation)
    }
}

/// Outcome of the last update of a tracker.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackStatus {
    /// Initialised, not updated yet.
    Initialized,
    /// The corner change fell below `epsilon`.
    Converged,
    /// `max_iters` iterations ran without meeting `epsilon`; the last estimate is returned.
    MaxIterations,
    /// The tracker failed on this frame.
    Failed(Failure),
}

impl TrackStatus {
    /// Whether the corners are a fresh estimate (converged or out of iterations).
    pub fn is_ok(self) -> bool {
        !matches!(self, TrackStatus::Failed(_))
    }

    /// The status as one word: `initialized`, `converged`, `max_iterations`, or the failure's
    /// [`Failure::name`].
    pub fn name(self) -> &'static str {
        match self {
            TrackStatus::Initialized => "initialized",
            TrackStatus::Converged => "converged",
            TrackStatus::MaxIterations => "max_iterations",
            TrackStatus::Failed(f) => f.name(),
        }
    }
}

/// The corners and status a tracker returns for a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackResult {
    /// Estimated corners (UL, UR, LR, LL), image coordinates.
    pub corners: Quad,
    /// How the update ended.
    pub status: TrackStatus,
    /// Iterations run in the last update.
    pub iterations: u32,
}

/// Many trackers of one configuration, updated together on each frame.
///
/// ```
/// use regtrack_core::{Frame, Plane, Quad, TrackerBatch, TrackerConfig};
/// let img = Plane::from_fn(120, 100, |x, y| (((x as f32) * 0.3).sin() * 60.0 + ((y as f32) * 0.2).cos() * 60.0 + 128.0));
/// let frame = Frame::new(&img, Some(&Default::default()));
/// let mut batch = TrackerBatch::new(TrackerConfig::default()).unwrap();
/// let id = batch.add(&frame, &Quad::from_rect(30.0, 25.0, 50.0, 40.0)).unwrap();
/// batch.update(&frame).unwrap();
/// let r = batch.result(id).unwrap();
/// assert!(r.status.is_ok());
/// assert!(r.corners.alignment_error(&Quad::from_rect(30.0, 25.0, 50.0, 40.0)) < 1e-3);
/// ```
#[derive(Debug)]
pub struct TrackerBatch {
    cfg: TrackerConfig,
    grid: SamplingGrid,
    layout: Layout,
    blocks: Vec<f32>,
    states: Vec<SlotState>,
    free: Vec<u32>,
    live: usize,
    dw_scratch: Vec<f32>,
    /// Per-slot `f64` matrices, [`Layout::mats_len`] values each: `−H` of the template and its
    /// Cholesky factor, then `−Ĥ` and `Ĵᵀ` of the last accepted state (Levenberg-Marquardt).
    mats: Vec<f64>,
}

impl TrackerBatch {
    /// An empty batch.
    pub fn new(cfg: TrackerConfig) -> Result<Self> {
        Self::with_capacity(cfg, 0)
    }

    /// An empty batch with room for `capacity` trackers before its arena grows.
    pub fn with_capacity(cfg: TrackerConfig, capacity: usize) -> Result<Self> {
        crate::simd::init()?;
        cfg.validate()?;
        if cfg.am == crate::am::AmKind::Ngf && !cfg.lm {
            return Err(Error::Config(
                "ngf diverges with undamped Gauss-Newton steps; enable Levenberg-Marquardt (`lm`, --lm) as the thesis does (App. A.1.1)".into(),
            ));
        }
        if !cfg.appearance_model().is_differentiable() {
            return Err(Error::Config(format!(
                "{} has no derivatives, so it cannot be used with the gradient-descent search method {}",
                cfg.am_name(),
                cfg.sm
            )));
        }
        let grid = SamplingGrid::new(cfg.res_x, cfg.res_y)?;
        let mut layout = Layout::new(grid.len(), grid.padded_len(), cfg.ssm.dof());
        if let Some(ilm) = cfg.ilm {
            layout.photometric = ilm.state_size();
            layout.basis = ilm.regions();
        }
        layout.channels = cfg.channels();
        // ICLK with NGF's current self Hessian needs the current-patch planes as scratch.
        layout.forward = cfg.sm.is_forward()
            || (cfg.am == crate::am::AmKind::Ngf && cfg.hessian_kind() != crate::config::HessianKind::InitialSelf);
        layout.pixel_hessians = cfg.sm == SmKind::Iclk && cfg.second_order;
        layout.image_hessians = cfg.sm == SmKind::Ialk && cfg.second_order;
        layout.template_factor =
            cfg.sm == SmKind::Esm && forward::direct_sums(cfg.sm, cfg.hessian_kind(), cfg.am, &layout);
        layout.spi = cfg.spi || cfg.spi_residual.is_some();
        layout.spi_residual = cfg.spi_residual.is_some();
        let mut b = Self {
            dw_scratch: vec![0.0; 2 * layout.dof * layout.n_pad],
            cfg,
            grid,
            layout,
            blocks: Vec::new(),
            states: Vec::new(),
            free: Vec::new(),
            live: 0,
            mats: Vec::new(),
        };
        b.grow_to(capacity);
        Ok(b)
    }

    /// The shared configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }
    /// Number of live trackers.
    pub fn len(&self) -> usize {
        self.live
    }
    /// Whether the batch has no live tracker.
    pub fn is_empty(&self) -> bool {
        self.live == 0
    }
    /// Slots allocated in the arena.
    pub fn capacity(&self) -> usize {
        self.states.len()
    }

    /// Ids of the live trackers, in slot order.
    pub fn ids(&self) -> impl Iterator<Item = TrackerId> + '_ {
        self.states
            .iter()
            .enumerate()
            .filter(|(_, s)| s.occupied)
            .map(|(i, s)| TrackerId { slot: i as u32, generation: s.generation })
    }

    fn grow_to(&mut self, capacity: usize) {
        let old = self.states.len();
        if capacity <= old {
            return;
        }
        self.blocks.resize(capacity * self.layout.block_len(), 0.0);
        self.mats.resize(capacity * self.layout.mats_len(), 0.0);
        self.states.resize_with(capacity, SlotState::vacant);
        self.free.extend((old..capacity).rev().map(|i| i as u32));
    }

    fn slot(&self, id: TrackerId) -> Result<&SlotState> {
        self.states
            .get(id.slot as usize)
            .filter(|s| s.occupied && s.generation == id.generation)
            .ok_or(Error::UnknownTracker(id))
    }

    /// Adds a tracker whose template is the region `corners` of `frame`.
    ///
    /// Errors: a degenerate quad ([`Error::DegenerateQuad`]), a quad not inside the image
    /// ([`Error::QuadOutsideImage`]), a textureless template ([`Error::Textureless`]).
    pub fn add(&mut self, frame: &Frame, corners: &Quad) -> Result<TrackerId> {
        self.check_channels(frame)?;
        corners.validate()?;
        let (w, h) = (frame.image().width(), frame.image().height());
        if !corners.is_inside(w, h) {
            return Err(Error::QuadOutsideImage { quad: corners.to_string(), width: w, height: h });
        }
        let b0 = homography_from_quads(&Quad::UNIT_SQUARE, corners)?;
        let norm = isotropic_normalization(corners);
        let geom = iclk::TemplateGeometry { grid_to_image: b0, grid_to_frame: norm * b0, frame_scale: norm.x_axis.x };
        let frame_corners = Quad(corners.0.map(|c| crate::geometry::project(&norm, c)));
        let ssm = crate::ssm::Ssm::new(self.cfg.ssm, &frame_corners)?;
        if self.free.is_empty() {
            self.grow_to((2 * self.states.len()).max(1));
        }
        let slot = *self.free.last().expect("grown above");
        let bl = self.layout.block_len();
        let block = &mut self.blocks[slot as usize * bl..(slot as usize + 1) * bl];
        let ml = self.layout.mats_len();
        let hess = &mut self.mats[slot as usize * ml..(slot as usize + 1) * ml];
        // Every method starts from the template's lanes (ESM and IALK use them each
        // iteration, the others for the initial Hessian only).
        let template_stats = iclk::init_template(
            self.layout.split(block),
            &self.layout,
            &self.grid,
            frame,
            &geom,
            &ssm,
            &self.cfg.appearance_model(),
            self.cfg.ilm,
            &mut self.dw_scratch,
            hess,
        )?;
        // The template Hessian's factor, for the Gauss-Newton steps that use it unchanged.
        let p = self.layout.params();
        let (h0, rest) = hess.split_at_mut(p * p);
        rest[..p * p].copy_from_slice(h0);
        if !cholesky_in_place(&mut rest[..p * p], p, iclk::RCOND) {
            // init_template checks −H with the same threshold, so this is a backstop.
            return Err(Error::Textureless(format!("the {} Hessian of the template is singular", self.cfg.am_name())));
        }
        if self.layout.pixel_hessians || self.layout.image_hessians {
            self.template_pixel_hessians(slot, frame, &ssm, &geom)?;
        }
        self.free.pop();
        let st = &mut self.states[slot as usize];
        st.generation = st.generation.wrapping_add(1);
        st.occupied = true;
        st.frame_to_image = norm.inverse();
        st.grid_to_frame = geom.grid_to_frame;
        st.frame_corners = frame_corners.0;
        st.ssm = ssm;
        st.warp = DMat3::IDENTITY;
        st.frame_start_warp = DMat3::IDENTITY;
        st.p = ssm.identity();
        st.photometric = [0.0; 10];
        st.template_stats = template_stats;
        st.running = false;
        st.result = TrackResult { corners: *corners, status: TrackStatus::Initialized, iterations: 0 };
        self.live += 1;
        Ok(TrackerId { slot, generation: st.generation })
    }

    /// ICLK's second-order term: the template's pixel Hessians `∂²I_0/∂p²` (`sm::newton`) into
    /// the slot's matrix arena, from the lanes `init_template` left (the template points in
    /// the image, `xs`, `ys`, and `∇_u I_0`, `gx`, `gy`) and the points in the template frame.
    fn template_pixel_hessians(
        &mut self,
        slot: u32,
        frame: &Frame,
        ssm: &crate::ssm::Ssm,
        geom: &iclk::TemplateGeometry,
    ) -> Result<()> {
        let (bl, ml, n, np) = (self.layout.block_len(), self.layout.mats_len(), self.layout.n, self.layout.n_pad);
        let block = &mut self.blocks[slot as usize * bl..(slot as usize + 1) * bl];
        let l = self.layout.split(block);
        let warp = newton::PointWarp::iclk(ssm)
            .ok_or_else(|| Error::Config(format!("the {} second derivatives are not available", ssm.kind())))?;
        let mut planes = vec![[vec![0.0f32; np], vec![0.0f32; np], vec![0.0f32; np]]; self.layout.channels];
        let mut mask = vec![0.0f32; np];
        // The template step left its points relative to the patch's origin.
        let o = iclk::PatchOrigin::of(&geom.grid_to_image, &frame.image().view());
        for (c, pl) in planes.iter_mut().enumerate() {
            let h = frame.hessians_of(c);
            for a in 0..3 {
                regtrack_kernels::sample::sample_bilinear(&mut pl[a], &mut mask, &o.view(&h[a].view()), l.xs, l.ys);
            }
        }
        let h: Vec<[&[f32]; 3]> = planes.iter().map(|p| [0, 1, 2].map(|a| &p[a][..n])).collect();
        let (mut ux, mut uy) = (vec![0.0f32; np], vec![0.0f32; np]);
        let to_frame = crate::geometry::mat3_to_rows_f32(&geom.grid_to_frame);
        regtrack_kernels::warp::warp_projective(&mut ux, &mut uy, self.grid.xs(), self.grid.ys(), &to_frame);
        let mats = &mut self.mats[slot as usize * ml..(slot as usize + 1) * ml];
        let out = &mut mats[ml - self.layout.pixel_hessians_len()..];
        let s2 = 1.0 / (geom.frame_scale * geom.frame_scale);
        if self.layout.image_hessians {
            // IALK: the template's second derivatives themselves, in template-frame units.
            for a in 0..3 {
                for k in 0..n {
                    out[a * np + k] = h[0][a][k] as f64 * s2;
                }
            }
            return Ok(());
        }
        warp.pixel_hessians(&self.layout, &ux, &uy, l.gx, l.gy, &h, s2, l.valid, out);
        Ok(())
    }

    /// Removes a tracker; its slot is reused by a later [`add`](Self::add).
    pub fn remove(&mut self, id: TrackerId) -> Result<()> {
        self.slot(id)?;
        let st = &mut self.states[id.slot as usize];
        st.occupied = false;
        self.free.push(id.slot);
        self.live -= 1;
        Ok(())
    }

    /// Puts a tracker back on its initial region (the template is kept).
    pub fn reset(&mut self, id: TrackerId) -> Result<()> {
        self.slot(id)?;
        let st = &mut self.states[id.slot as usize];
        st.warp = DMat3::IDENTITY;
        st.p = st.ssm.identity();
        st.photometric = [0.0; 10];
        st.result.corners = st.corners_for(&DMat3::IDENTITY);
        Ok(())
    }

    /// Moves a tracker's current estimate to `corners` (the template is kept): the SSM's warp
    /// that best maps the initial corners onto `corners` (exact for 8-DOF SSMs, least squares
    /// otherwise). Used by coarse-to-fine and cascade trackers (thesis §7.1 `setRegion`).
    ///
    /// Errors: a stale id, or a degenerate or non-finite quad.
    pub fn set_corners(&mut self, id: TrackerId, corners: &Quad) -> Result<()> {
        self.slot(id)?;
        corners.validate()?;
        let st = &mut self.states[id.slot as usize];
        let n = st.frame_to_image.inverse();
        let target = Quad(corners.0.map(|c| crate::geometry::project(&n, c)));
        let p = st.ssm.params_from_corners(&target)?;
        let w = st.ssm.matrix(&p[..st.ssm.dof()])?;
        st.p = p;
        st.warp = w;
        st.result.corners = st.corners_for(&w);
        Ok(())
    }

    /// Sets a tracker's selective-pixel-integration mask (thesis §4.3; spec §3.9): `keep(u, v)`
    /// for every sampling point, at its position `(u, v)` in the template's unit square
    /// (`[−0.5, 0.5]²`, `u` along the top edge), says whether the pixel takes part in f and
    /// its derivatives from the next update on. The mask stays until it is set again or
    /// cleared ([`Self::clear_pixel_mask`]); a new template ([`Self::add`]) starts with every
    /// pixel. Allocates nothing.
    ///
    /// Errors: a stale id, or a batch configured without `spi` (or `spi_residual`).
    pub fn set_pixel_mask(&mut self, id: TrackerId, mut keep: impl FnMut(f32, f32) -> bool) -> Result<()> {
        self.slot(id)?;
        if !self.layout.spi {
            return Err(Error::Config("set_pixel_mask needs a batch configured with spi".into()));
        }
        let bl = self.layout.block_len();
        let block = &mut self.blocks[id.slot as usize * bl..(id.slot as usize + 1) * bl];
        let lanes = self.layout.split(block);
        // With the residual mask the caller's mask has its own lane.
        let mask = if lanes.user_mask.is_empty() { lanes.mask } else { lanes.user_mask };
        let (xs, ys) = (self.grid.xs(), self.grid.ys());
        for k in 0..self.layout.n {
            mask[k] = if keep(xs[k], ys[k]) { 1.0 } else { 0.0 };
        }
        Ok(())
    }

    /// The pixel mask a tracker's last update integrated over (1 = used, 0 = masked), per
    /// sampling point in grid order: the caller's mask, with `spi_residual` the pixels the
    /// residual dropped too. Errors: a stale id, or a batch without `spi` or `spi_residual`.
    pub fn pixel_mask(&self, id: TrackerId) -> Result<&[f32]> {
        self.slot(id)?;
        if !self.layout.spi {
            return Err(Error::Config("pixel_mask needs a batch configured with spi or spi_residual".into()));
        }
        // The iterations' mask is the block's last lane.
        let (bl, np) = (self.layout.block_len(), self.layout.n_pad);
        let start = (id.slot as usize + 1) * bl - np;
        Ok(&self.blocks[start..start + self.layout.n])
    }

    /// Puts every pixel of a tracker back into f (see [`Self::set_pixel_mask`]).
    pub fn clear_pixel_mask(&mut self, id: TrackerId) -> Result<()> {
        self.set_pixel_mask(id, |_, _| true)
    }

    /// The result of a tracker's last update (or its initial region before any update).
    pub fn result(&self, id: TrackerId) -> Result<&TrackResult> {
        Ok(&self.slot(id)?.result)
    }

    fn check_channels(&self, frame: &Frame) -> Result<()> {
        if frame.channels() != self.layout.channels {
            return Err(Error::Config(format!(
                "a frame with {} channel(s) for trackers configured for {}",
                frame.channels(),
                self.layout.channels
            )));
        }
        Ok(())
    }

    /// Tracks every live tracker into `frame`. Errors only when the frame's channel count
    /// differs from the configuration's.
    pub fn update(&mut self, frame: &Frame) -> Result<()> {
        self.check_channels(frame)?;
        let img = frame.image().view();
        let nc = frame.channels();
        // Every search method samples the current frame only where it is the scene's
        // (`Frame::exact_margin`): a point nearer the edge is outside the image. There the
        // smoothed pixels and their gradient read the border policy's made-up pixels
        // (reflect-101 makes the gradient across the edge zero): with a third of the patch in
        // view FCLK and FALK converged 25 px off, squeezing the patch into the view, and ICLK
        // 0.44 px (`tests/bad_input.rs`). Every image sampled is the inset view, and the
        // sampling matrix shifts to it (`FrameCtx::to_sampled`).
        let inset = frame.sampling_inset();
        let imgs = [0, 1, 2].map(|c| frame.channel(c.min(nc - 1)).view().inset(inset));
        // The forward methods sample the current image's gradient (computed once per frame).
        let grads = self.cfg.sm.is_forward().then(|| {
            [0, 1, 2].map(|c| {
                let (gx, gy) = frame.gradients_of(c.min(nc - 1));
                (gx.view().inset(inset), gy.view().inset(inset))
            })
        });
        for st in self.states.iter_mut().filter(|s| s.occupied) {
            st.running = true;
            st.frame_start_warp = st.warp;
            st.frame_start_p = st.p;
            st.frame_start_photometric = st.photometric;
            st.result.iterations = 0;
            st.delta = LM_DELTA_INIT;
            st.f_accepted = f64::NAN;
        }
        let hess_imgs = (self.cfg.second_order && self.cfg.sm.is_forward())
            .then(|| (0..nc).map(|c| frame.hessians_of(c).each_ref().map(|p| p.view().inset(inset))).collect());
        let ctx = FrameCtx {
            hess_imgs,
            cfg: &self.cfg,
            am: self.cfg.appearance_model(),
            grid: &self.grid,
            layout: self.layout,
            imgs,
            grads,
            to_sampled: frame.to_sampled(),
            min_valid: ((self.cfg.min_valid_fraction * self.layout.n as f64).ceil() as usize)
                .max(self.layout.params() + 1),
            diagonal: (img.width() as f64).hypot(img.height() as f64),
        };
        let (bl, ml) = (self.layout.block_len(), self.layout.mats_len());
        match self.cfg.par {
            Par::Seq => self
                .states
                .chunks_mut(CHUNK)
                .zip(self.blocks.chunks_mut(CHUNK * bl))
                .zip(self.mats.chunks_mut(CHUNK * ml))
                .for_each(|((s, b), m)| ctx.run_chunk(s, b, m)),
            Par::Rayon => self
                .states
                .par_chunks_mut(CHUNK)
                .zip(self.blocks.par_chunks_mut(CHUNK * bl))
                .zip(self.mats.par_chunks_mut(CHUNK * ml))
                // One job per chunk from the start, so that a worker that wakes late (50-70 µs
                // on the 2-core VM) takes single chunks instead of halves: at 100 trackers this
                // took 2 threads from 0.83-1.10 ms to 0.80-0.84 ms (`bin/throughput`).
                .with_max_len(1)
                .for_each(|((s, b), m)| ctx.run_chunk(s, b, m)),
        }
        Ok(())
    }
}

/// Everything a chunk needs to run one frame.
struct FrameCtx<'a> {
    cfg: &'a TrackerConfig,
    am: crate::am::Am,
    grid: &'a SamplingGrid,
    layout: Layout,
    /// The frame's channels (unused entries repeat the last channel), inset by the frame's
    /// exact margin.
    imgs: [ImageView<'a>; 3],
    /// Their gradients (the forward methods only).
    grads: Option<[(ImageView<'a>, ImageView<'a>); 3]>,
    /// Their second derivatives (the forward methods' second-order term only).
    hess_imgs: Option<Vec<[ImageView<'a>; 3]>>,
    /// Image coordinates → those of the inset views above (`TrackerBatch::update`).
    to_sampled: DMat3,
    min_valid: usize,
    diagonal: f64,
}

impl FrameCtx<'_> {
    fn run_chunk(&self, states: &mut [SlotState], blocks: &mut [f32], mats: &mut [f64]) {
        let (bl, ml) = (self.layout.block_len(), self.layout.mats_len());

        for _ in 0..self.cfg.max_iters {
            let mut any = false;
            for ((st, block), mats) in states.iter_mut().zip(blocks.chunks_mut(bl)).zip(mats.chunks_mut(ml)) {
                if st.running {
                    any = true;
                    self.step(st, block, mats);
                }
            }
            if !any {
                break;
            }
        }
        for st in states.iter_mut().filter(|s| s.running) {
            st.running = false;
            st.result.status = TrackStatus::MaxIterations;
        }
    }

    /// One iteration of the search method on one tracker (evaluation at the current state,
    /// Levenberg-Marquardt acceptance, damped step), followed by the guards.
    fn step(&self, st: &mut SlotState, block: &mut [f32], mats: &mut [f64]) {
        // Grid → the sampled views (only sampling uses it).
        let m = self.to_sampled * st.grid_to_image(&st.warp);
        if let Some(c) = self.cfg.spi_residual {
            // This iteration's residual mask, at the current estimate.
            let l = self.layout.split(block);
            if let Err(f) =
                spi::residual_mask(l, &self.layout, self.grid, &self.imgs, &m, self.am.kind, c, self.min_valid)
            {
                return fail(st, f);
            }
        }
        let p = self.layout.params();
        let (hess_template, rest) = mats.split_at_mut(p * p);
        let (factor_template, rest) = rest.split_at_mut(p * p);
        let (hess_acc, rest) = rest.split_at_mut(p * p);
        let (jac_acc, template_d2) = rest.split_at_mut(p);
        let (mut jac, mut hess) = ([0.0f64; MAX_PARAMS], [0.0f64; MAX_PARAMS * MAX_PARAMS]);
        let first = st.result.iterations == 0;
        let eval = match self.cfg.sm {
            SmKind::Iclk => iclk::evaluate(
                self.layout.split(block),
                &self.layout,
                self.grid,
                &self.imgs,
                &m,
                hess_template,
                &st.template_stats,
                &self.am,
                &st.photometric[..self.layout.photometric],
                self.min_valid,
                self.cfg.lm,
                first,
                self.cfg.hessian_kind(),
                &mut jac,
                &mut hess,
            ),
            sm => {
                match forward::ForwardWarp::new(sm, &st.ssm, &st.p, &st.warp, &st.grid_to_frame, &st.frame_to_image) {
                    Some(fw) => forward::evaluate(
                        sm,
                        self.cfg.hessian_kind(),
                        self.layout.split(block),
                        &self.layout,
                        self.grid,
                        &self.imgs,
                        self.grads.as_ref().expect("forward methods have the gradients"),
                        &m,
                        &fw,
                        hess_template,
                        &st.template_stats,
                        &self.am,
                        &st.photometric[..self.layout.photometric],
                        self.min_valid,
                        self.cfg.lm,
                        first,
                        &mut jac,
                        &mut hess,
                    )
                    .map(|f| iclk::Evaluation { f, template_hessian: false }),
                    None => Err(Failure::NonFinite),
                }
            }
        };
        // (The SCV family's similarity in its bin units.)
        let eval = eval.map(|e| iclk::Evaluation { f: e.f * f_scale(&self.am), ..e });
        let eval = match eval {
            Ok(e) if self.cfg.hessian_kind() == crate::config::HessianKind::Std => self
                .std_hessian(st, &m, block, template_d2, &mut jac, &mut hess)
                .map(|()| iclk::Evaluation { template_hessian: false, ..e }),
            other => other,
        };
        let dp = if self.cfg.lm {
            // Levenberg-Marquardt (thesis §4.1.2.1): a trial state that is worse than the last
            // accepted one (or cannot be evaluated) is undone and the damping raised; a better
            // one is accepted and the damping lowered. A rejected trial uses up its iteration.
            let have_accepted = st.f_accepted.is_finite();
            match eval.map(|e| e.f) {
                Ok(f) if !have_accepted || f >= st.f_accepted => {
                    if have_accepted {
                        st.delta /= LM_DELTA_FACTOR;
                    }
                    st.f_accepted = f;
                    st.accepted_warp = st.warp;
                    st.accepted_p = st.p;
                    st.accepted_photometric = st.photometric;
                    st.accepted_corners = st.result.corners;
                    hess_acc.copy_from_slice(&hess[..p * p]);
                    jac_acc.copy_from_slice(&jac[..p]);
                }
                Err(f) if !have_accepted => return fail(st, f),
                _ => {
                    st.delta *= LM_DELTA_FACTOR;
                    st.warp = st.accepted_warp;
                    st.p = st.accepted_p;
                    st.photometric = st.accepted_photometric;
                    st.result.corners = st.accepted_corners;
                }
            }
            iclk::damped_step(hess_acc, jac_acc, st.delta)
        } else {
            match eval {
                Ok(e) if e.template_hessian => iclk::solve_factored(factor_template, &jac[..p]),
                Ok(_) => iclk::damped_step(&hess[..p * p], &jac[..p], 0.0),
                Err(f) => return fail(st, f),
            }
        };
        let Some(dp) = dp else {
            return fail(st, Failure::Singular);
        };
        let dof = self.layout.dof;
        let warp = match self.cfg.sm {
            SmKind::Iclk => iclk::update_warp(&st.warp, &dp[..dof], &st.ssm),
            SmKind::Fclk | SmKind::Esm => compose_warp(&st.warp, &dp[..dof], &st.ssm),
            SmKind::Falk | SmKind::Ialk => {
                // p ← p + Δp, checked here so that no error (which formats a message) is built in
                // the hot loop.
                let mut p = st.p;
                p[..dof].iter_mut().zip(&dp[..dof]).for_each(|(a, b)| *a += b);
                if p.iter().all(|v| v.is_finite()) {
                    st.ssm.matrix(&p[..dof]).ok().filter(|w| w.is_finite()).inspect(|_| st.p = p)
                } else {
                    None
                }
            }
        };
        let Some(warp) = warp else {
            return fail(st, Failure::NonFinite);
        };
        let corners = st.corners_for(&warp);
        if !warp.is_finite() {
            return fail(st, Failure::NonFinite);
        }
        if let Some(f) = corner_guard(&corners, &st.corners_for(&st.frame_start_warp), self.diagonal) {
            return fail(st, f);
        }
        let change = corners.l2_change(&st.result.corners);
        let (s, a) = (self.layout.dof, self.layout.photometric);
        for j in 0..a {
            st.photometric[j] += dp[s + j];
        }
        st.warp = warp;
        st.result.corners = corners;
        st.result.iterations += 1;
        if change < self.cfg.epsilon {
            st.running = false;
            st.result.status = TrackStatus::Converged;
        }
    }
}

impl FrameCtx<'_> {
    /// Replaces the gradient and Hessian of an evaluation with the std ones (`sm::newton`).
    /// `template_d2`: ICLK's pixel Hessians of the template (the matrix arena's tail).
    fn std_hessian(
        &self,
        st: &SlotState,
        m: &DMat3,
        block: &mut [f32],
        template_d2: &[f64],
        jac: &mut [f64],
        hess: &mut [f64],
    ) -> std::result::Result<(), Failure> {
        let l = self.layout.split(block);
        let (lane, sm) = (self.layout.lane(), self.cfg.sm);
        let warp = if self.cfg.second_order && sm.is_forward() && sm != SmKind::Ialk {
            let w = newton::PointWarp::forward(sm, &st.ssm, &st.p, &st.warp, &st.grid_to_frame, &st.frame_to_image);
            Some(w.ok_or(Failure::NonFinite)?)
        } else {
            None
        };
        let ialk = if self.cfg.second_order && sm == SmKind::Ialk {
            Some(newton::PointWarp::ialk(&st.ssm, &st.p, &st.grid_to_frame).ok_or(Failure::NonFinite)?)
        } else {
            None
        };
        let second = match (&warp, sm) {
            (None, SmKind::Iclk) if self.cfg.second_order => newton::SecondOrder::Template(template_d2),
            (None, SmKind::Ialk) if self.cfg.second_order => {
                let (warp, local) = ialk.as_ref().ok_or(Failure::NonFinite)?;
                newton::SecondOrder::Approximate {
                    warp,
                    local,
                    b: st.grid_to_frame,
                    g0: (&l.aux[4 * lane..5 * lane], &l.aux[5 * lane..6 * lane]),
                    h0: template_d2,
                }
            }
            (None, _) => newton::SecondOrder::Off,
            (Some(warp), _) => newton::SecondOrder::Current {
                warp,
                grid: (self.grid.xs(), self.grid.ys()),
                gx: &l.aux[..lane],
                gy: &l.aux[lane..2 * lane],
                hess_imgs: self.hess_imgs.as_deref().ok_or(Failure::NonFinite)?,
            },
        };
        let inp = newton::StdInputs {
            sm,
            am: &self.am,
            layout: &self.layout,
            i0: l.i0,
            valid: l.valid,
            imgs: &self.imgs,
            grid: self.grid,
            m,
            sd: l.sd,
            sdt: sm.is_forward().then_some(&*l.sdt),
            second,
        };
        newton::std_step(&inp, jac, hess)
    }
}

/// Within one frame no edge of the quad may shrink or grow by more than this factor; a
/// larger change is divergence, not motion (it catches collapsed "sliver" quads that are
/// still convex).
pub const MAX_EDGE_RATIO: f64 = 2.0;

/// The guards on a new estimate `corners` of a region that started the frame at `start`, in an
/// image of diagonal `diagonal`: non-finite corners, a degenerate quad, or divergence (moved
/// farther than the diagonal, or an edge changed by more than [`MAX_EDGE_RATIO`]). Shared by
/// the batch's steps and the composites' fits.
pub(crate) fn corner_guard(corners: &Quad, start: &Quad, diagonal: f64) -> Option<Failure> {
    if !corners.is_finite() {
        Some(Failure::NonFinite)
    } else if corners.degeneracy().is_some() {
        Some(Failure::Degenerate)
    } else if corners.alignment_error(start) > diagonal || !edges_within(corners, start, MAX_EDGE_RATIO) {
        Some(Failure::Diverged)
    } else {
        None
    }
}

/// Whether every edge of `q` is within a factor `ratio` of the same edge of `start`.
fn edges_within(q: &Quad, start: &Quad, ratio: f64) -> bool {
    (0..4).all(|i| {
        let a = q.0[i].distance(q.0[(i + 1) % 4]);
        let b = start.0[i].distance(start.0[(i + 1) % 4]);
        a <= ratio * b && b <= ratio * a
    })
}

/// The forward compositional update `W ← W · G(Δp)` (Eq. 4.19), on the SSM's group.
fn compose_warp(w: &DMat3, dp: &[f64], ssm: &crate::ssm::Ssm) -> Option<DMat3> {
    if dp.iter().any(|v| !v.is_finite()) {
        return None;
    }
    ssm.normalize(&(*w * ssm.matrix(dp).ok()?)).ok()
}

fn fail(st: &mut SlotState, f: Failure) {
    st.warp = st.frame_start_warp;
    st.p = st.frame_start_p;
    st.photometric = st.frame_start_photometric;
    st.result.corners = st.corners_for(&st.warp);
    st.result.status = TrackStatus::Failed(f);
    st.running = false;
}
