//! The nearest-neighbour search method (thesis §4.2.1.1, Alg. 6, A.2.1; spec
//! `search-methods.md` §4.2): warps sampled once around the template, the template image's
//! patch under each warp's inverse stored as a distance feature, and one index lookup per
//! frame.
//!
//! ```text
//! initialise on I_0:   for i in 1..K:  Δ_i ~ N_hom(k)  (equal counts per component for a mixture)
//!                                      row i = D(I_0(w(x, Δ_i⁻¹)))     the AM's distance feature
//!                      build the index over the K rows
//! per frame:           q  = D(I_t(w(x, p_{t−1})))
//!                      i* = index.search(q)                        (GNN: from the last i*)
//!                      p_t = p_{t−1} ∘ Δ_{i*}                      (Eq. 4.21)
//! ```
//! `I_t(w(x, p)) ≈ I_0(w(x, Δ⁻¹))` means `I_t(w(x, p ∘ Δ)) ≈ I_0(x)`, so the update moves the
//! patch onto the template. The first stored sample is the identity (MTF draws all K): without
//! it an object that does not move is moved every frame by the sample nearest the identity. The states are template-frame parameters (`stochastic::region`),
//! so the samples drawn at the template apply wherever the object is. A stored patch must lie
//! inside the template image (a draw that leaves it is drawn again), and so must the patch at
//! the previous estimate: otherwise the frame fails with `LeftImage` and the estimate stays.
use std::fmt;

use glam::DMat3;

use super::index::{Features, Index, Neighbour, NnIndex, Query};
use super::region::{check_gray, grid_for, Patch, Region};
use super::StateSampler;
use crate::am::{Am, AmKind};
use crate::batch::{Failure, TrackResult, TrackStatus};
use crate::config::Par;
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::grid::SamplingGrid;
use crate::image::Frame;
use crate::rng::seeded;
use crate::sm::layout::Layout;
use crate::ssm::{Params, SsmKind};

/// The tracker's name in errors.
const WHO: &str = "nearest-neighbour tracker";

/// Draws per stored sample before the template is declared too close to the image border.
const MAX_DRAWS_PER_SAMPLE: usize = 50;

/// Everything that defines a nearest-neighbour tracker.
#[derive(Clone, Debug, PartialEq)]
pub struct NnConfig {
    /// The appearance model (`NnConfig::new` takes Table 8.5's NN bins: MI 24, CCRE 24).
    pub am: Am,
    /// State-space model (8 DOF: the `N_hom` sampler perturbs the corners).
    pub ssm: SsmKind,
    /// Sampling points per row of the grid (default 50).
    pub res_x: usize,
    /// Sampling points per column (default 50).
    pub res_y: usize,
    /// Stored samples (default 2,000).
    pub samples: usize,
    /// Their distribution (default `N_hom(4)`; `nhom-mix` draws equal counts from each).
    pub sampler: StateSampler,
    /// The index and its parameters (default the k-means tree).
    pub index: NnIndex,
    /// The generator's seed: the same seed gives the same samples, index and corners.
    pub seed: u64,
    /// Threading of the index's construction (the kNN graph); the result does not depend on it.
    pub par: Par,
}

impl NnConfig {
    /// `am` with the engine's default constants and Table 8.5's NN bins (MI 24, CCRE 24), on
    /// `ssm`, with every other setting at the thesis's default (§8.3).
    pub fn new(am: AmKind, ssm: SsmKind) -> Self {
        let mut am = Am { params: crate::config::default_am_params(am, crate::config::SmKind::Fclk), ..Am::new(am) };
        if matches!(am.kind, AmKind::Mi | AmKind::Ccre) {
            am.params.bins = 24;
        }
        Self {
            am,
            ssm,
            res_x: 50,
            res_y: 50,
            samples: 2000,
            sampler: StateSampler::Nhom(4),
            index: NnIndex::default(),
            seed: 0,
            par: Par::Rayon,
        }
    }

    /// Checks ranges and combinations.
    pub fn validate(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(Error::Config("a nearest-neighbour tracker needs at least 1 sample".into()));
        }
        if !matches!(self.sampler, StateSampler::Nhom(_) | StateSampler::NhomMix) {
            return Err(Error::Config(format!(
                "the sampler {} is tuned for the particle filter's AR(1) dynamics, not for NN (thesis §6.6): use nhom1 to nhom5 or nhom-mix",
                self.sampler
            )));
        }
        if self.ssm.dof() != 8 {
            return Err(Error::Config(format!(
                "the sampler {} perturbs the 4 corners: it needs an 8-DOF SSM, not {} (thesis §9.3)",
                self.sampler, self.ssm
            )));
        }
        self.index.validate()?;
        self.sampler.mixture(1.0)?;
        SamplingGrid::new(self.res_x, self.res_y)?;
        Ok(())
    }
}

/// What the tracker stores at the template.
#[derive(Clone, Debug)]
struct Template {
    region: Region,
    /// `Δ_i`, one per stored feature.
    deltas: Vec<Params>,
    features: Features,
    index: Index,
}

/// Buffers of one query (grown once, then reused).
#[derive(Clone, Debug, Default)]
struct Scratch {
    patch: Patch,
    x: Vec<f64>,
    feature: Vec<f64>,
    row: Vec<f32>,
    query: Query,
}

/// A nearest-neighbour tracker of one object.
pub struct NearestNeighbour {
    cfg: NnConfig,
    grid: SamplingGrid,
    layout: Layout,
    template: Option<Template>,
    /// The current state and the last search's neighbour.
    p: Params,
    last: usize,
    scratch: Scratch,
    result: Option<TrackResult>,
}

impl fmt::Debug for NearestNeighbour {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("NearestNeighbour").field("cfg", &self.cfg).field("result", &self.result).finish()
    }
}

impl NearestNeighbour {
    /// A tracker for `cfg` (checked), not initialised yet.
    pub fn new(cfg: NnConfig) -> Result<Self> {
        cfg.validate()?;
        let mut cfg = cfg;
        let (grid, layout) = grid_for(&mut cfg.am, cfg.ssm, cfg.res_x, cfg.res_y)?;
        Ok(Self {
            cfg,
            grid,
            layout,
            template: None,
            p: [0.0; crate::ssm::MAX_DOF],
            last: 0,
            scratch: Scratch::default(),
            result: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &NnConfig {
        &self.cfg
    }

    /// Takes the template `corners` of `frame` (gray): draws the samples, stores their
    /// features and builds the index.
    pub fn initialize(&mut self, frame: &Frame, corners: &Quad) -> Result<()> {
        let region = Region::new(self.cfg.ssm, frame, corners, WHO)?;
        let n = self.layout.n;
        let t = region.sample_template(&self.cfg.am, &self.layout, &self.grid, frame, corners)?;
        let (am, s) = (t.am, &mut self.scratch);
        let width = am.dist_feature_len(n);
        let mixture = self.cfg.sampler.mixture(region.scale())?;
        let mut rng = seeded(self.cfg.seed);
        let (k, parts) = (self.cfg.samples, mixture.components.len());
        let mut deltas = Vec::with_capacity(k);
        let mut rows = Vec::with_capacity(k * width);
        // The identity is the first sample, so that an object that did not move stays put.
        s.patch = t.patch;
        patch_feature(&am, n, s).map_err(|f| Error::Textureless(format!("{f:?}")))?;
        deltas.push(region.ssm.identity());
        rows.extend_from_slice(&s.row);
        let mut draws = 0;
        while deltas.len() < k {
            if draws == k * MAX_DRAWS_PER_SAMPLE {
                return Err(Error::Config(format!(
                    "only {} of {k} nearest-neighbour samples of {corners} stay inside the {}x{} image: the template is too close to its border",
                    deltas.len(),
                    frame.image().width(),
                    frame.image().height()
                )));
            }
            draws += 1;
            // Equal counts per component of a mixture (spec §4.1).
            let sampler = &mixture.components[deltas.len() % parts];
            let Ok(delta) = sampler.perturbation(&region.ssm, &mut rng) else { continue };
            let Some(m) = region.ssm.matrix(&delta).ok().and_then(|g| region.grid_to_image(&g.inverse())) else {
                continue;
            };
            if feature(&am, &self.layout, &self.grid, frame, &m, s).is_ok() {
                deltas.push(delta);
                rows.extend_from_slice(&s.row);
            }
        }
        let features = Features::new(&am, width, rows)?;
        let index = Index::build(self.cfg.index, &features, &mut rng, self.cfg.par == Par::Rayon)?;
        self.cfg.am = am;
        self.p = region.ssm.identity();
        // (GNN's first walk starts at the identity, the template's own patch.)
        self.last = 0;
        self.template = Some(Template { region, deltas, features, index });
        self.result = Some(TrackResult { corners: *corners, status: TrackStatus::Initialized, iterations: 0 });
        Ok(())
    }

    fn template(&self) -> Result<&Template> {
        self.template.as_ref().ok_or(Error::NotInitialized)
    }

    /// Puts the estimate back at the template's corners.
    pub fn reset(&mut self) -> Result<()> {
        let t = self.template()?;
        let p = t.region.ssm.identity();
        let corners = t.region.corners(&p)?;
        (self.p, self.last) = (p, 0);
        self.result = Some(TrackResult { corners, status: TrackStatus::Initialized, iterations: 0 });
        Ok(())
    }

    /// Puts the estimate at `corners` (image coordinates).
    pub fn set_corners(&mut self, corners: &Quad) -> Result<()> {
        self.p = self.template()?.region.state(corners)?;
        if let Some(r) = self.result.as_mut() {
            r.corners = *corners;
        }
        Ok(())
    }

    /// The last update's result (the template's corners, `Initialized`, before the first).
    pub fn result(&self) -> Result<TrackResult> {
        self.result.ok_or(Error::NotInitialized)
    }

    /// The stored sample nearest (by the index) to the patch of `frame` at the current estimate:
    /// the search of an update without its move (GNN's next walk starts at the neighbour
    /// found). `Err(failure)` when the patch leaves the image or the model is undefined on it.
    pub fn nearest(&mut self, frame: &Frame) -> Result<std::result::Result<Neighbour, Failure>> {
        check_gray(frame, WHO)?;
        let t = self.template.as_ref().ok_or(Error::NotInitialized)?;
        let s = &mut self.scratch;
        let Some(m) = t.region.state_to_image(&self.p) else { return Ok(Err(Failure::NonFinite)) };
        if let Err(f) = feature(&self.cfg.am, &self.layout, &self.grid, frame, &m, s) {
            return Ok(Err(f));
        }
        t.features.set_query(&mut s.query, &s.row);
        let found = t.index.search(&t.features, &mut s.query, self.last).ok_or(Failure::Lost);
        if let Ok(nb) = found {
            self.last = nb.index;
        }
        Ok(found)
    }

    /// Tracks the object into `frame` (gray): one search, `p ← p ∘ Δ_{i*}`.
    pub fn update(&mut self, frame: &Frame) -> Result<TrackResult> {
        let last = self.result()?;
        let found = self.nearest(frame)?;
        let t = self.template()?;
        let fail = |f| TrackResult { corners: last.corners, status: TrackStatus::Failed(f), iterations: 1 };
        let r = match found {
            Err(f) => fail(f),
            Ok(nb) => match t.region.ssm.compositional_update(&self.p, &t.deltas[nb.index]) {
                Ok(p) => match t.region.corners(&p) {
                    Ok(corners) => {
                        self.p = p;
                        TrackResult { corners, status: TrackStatus::Converged, iterations: 1 }
                    }
                    Err(_) => fail(Failure::Degenerate),
                },
                Err(_) => fail(Failure::NonFinite),
            },
        };
        self.result = Some(r);
        Ok(r)
    }
}

/// The distance feature of `frame` on the grid mapped by `m` into `s.row` (every point must be
/// inside the image). The models whose feature is the patch itself take it as sampled; the
/// others go through `Am::dist_feature`.
fn feature(
    am: &Am,
    layout: &Layout,
    grid: &SamplingGrid,
    frame: &Frame,
    m: &DMat3,
    s: &mut Scratch,
) -> std::result::Result<(), Failure> {
    s.patch.sample(layout, grid, frame, m, layout.n)?;
    patch_feature(am, layout.n, s)
}

/// The distance feature of the `n` points sampled in `s.patch`, into `s.row`.
fn patch_feature(am: &Am, n: usize, s: &mut Scratch) -> std::result::Result<(), Failure> {
    s.row.clear();
    if am.dist_feature_is_patch() {
        s.row.extend_from_slice(&s.patch.it[..n]);
        return Ok(());
    }
    s.x.clear();
    s.x.extend(s.patch.it[..n].iter().map(|&v| v as f64));
    s.feature.resize(am.dist_feature_len(n), 0.0);
    am.dist_feature(&s.x, &mut s.feature).map_err(|_| Failure::Flat)?;
    s.row.extend(s.feature.iter().map(|&v| v as f32));
    Ok(())
}
