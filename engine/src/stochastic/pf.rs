//! The particle filter (thesis §4.2.1.2, Alg. 7; spec `search-methods.md` §4.3): SIR
//! (condensation) over SSM states, one iteration per frame.
//!
//! ```text
//! per frame:  for each particle i (sequentially, from the seeded generator):
//!                 d = categorical(mixture weights);  z ~ N(0, I)   the draws of N_d's ε
//!             for each particle (in parallel, one batch):
//!                 ε = N_d(z);  (p_i, v_i) = AR1(p_i, v_i, ε)   G' = G(p) G(v) G(ε),  v' = a · state(G(p)⁻¹ G')
//!                 x = N⁻¹ G(p_i) N B_0 n            warp the grid (SIMD kernels)
//!                 I_t(x), mask                      bilinear sampling (SIMD kernels)
//!                 w_i = L(f(I_0, I_t))              the AM's likelihood (Table 8.4; `Am::likelihood_of`)
//!             mixture weights = mean w of each distribution's particles, floored (spec §4.1)
//!             estimate = the highest-weight particle (or the SSM's weighted mean)
//!             resample (binary multinomial or residual), copying state and velocity
//! ```
//! All random draws happen in one sequential pass before the parallel evaluation, so the same
//! seed gives bit-identical corners with any number of threads. The states are template-frame
//! parameters (as in the batch: `W = G(p)` of the tracker's normalised frame), so one σ is the
//! same motion whatever the size of the box. A particle whose patch leaves the image (fewer
//! than `min_valid_fraction` of its points inside) or whose model is undefined there (a flat
//! patch for NCC) has weight 0; a frame where every particle has weight 0 fails
//! ([`Failure::Lost`]) and keeps the last estimate.
//!
//! The similarity of a particle is the `f64` reference model ([`Am`]) on its points inside the
//! image, so every AM with a likelihood works, SAD (no derivatives) included.
use std::cell::RefCell;
use std::fmt;
use std::str::FromStr;

use glam::DMat3;
use rayon::prelude::*;
use regtrack_kernels::reduce::{abs_dist_weighted, sq_dist_weighted};

use super::region::{check_gray, grid_for, Patch, Region};
use super::resample::Resampling;
use crate::am::{Am, AmKind};
use crate::batch::{Failure, TrackResult, TrackStatus};
use crate::config::Par;
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::grid::SamplingGrid;
use crate::image::Frame;
use crate::rng::{seeded, Rng};
use crate::sm::gradient::{pixel_gradient, reference_f, Role};
use crate::sm::layout::Layout;
use crate::ssm::sampler::{max_weight, weighted_mean, Dynamics, Mixture, Noise, Sampler};
use crate::ssm::{Params, Ssm, SsmKind};

/// The sampling distribution of the particles' perturbations (thesis Tables 8.2, 8.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StateSampler {
    /// The five `N_hom` distributions as one mixture (the thesis's default; 8-DOF SSMs).
    NhomMix,
    /// `N_hom(k)`, `k` in `1..=5`.
    Nhom(usize),
    /// The five `N_sl3` distributions as one mixture (the SL3 SSM).
    Nsl3Mix,
    /// `N_sl3(k)`, `k` in `1..=5`.
    Nsl3(usize),
}

impl StateSampler {
    /// The mixture it draws from (one component for a single distribution), for a template
    /// frame of `scale` units per image pixel. Table 8.3's `N_sl3` σ are MTF's, on pixel
    /// coordinates: the translation coefficients (σ5, σ6) in pixels, the projective ones (σ7,
    /// σ8) per pixel. They become template-frame σ by `scale` and `1/scale`; the linear ones
    /// have no unit. `N_hom` is in units of the box already (the unit square).
    pub fn mixture(self, scale: f64) -> Result<Mixture> {
        let family = |k: usize| match self {
            StateSampler::NhomMix | StateSampler::Nhom(_) => Sampler::nhom(k),
            StateSampler::Nsl3Mix | StateSampler::Nsl3(_) => match Sampler::nsl3(k)? {
                Sampler::Parameters(mut sigma) => {
                    (sigma[4], sigma[5]) = (sigma[4] * scale, sigma[5] * scale);
                    (sigma[6], sigma[7]) = (sigma[6] / scale, sigma[7] / scale);
                    Ok(Sampler::Parameters(sigma))
                }
                other => Ok(other),
            },
        };
        let ks: Vec<usize> = match self {
            StateSampler::NhomMix | StateSampler::Nsl3Mix => (1..=5).collect(),
            StateSampler::Nhom(k) | StateSampler::Nsl3(k) => vec![k],
        };
        Mixture::new(ks.into_iter().map(family).collect::<Result<Vec<_>>>()?)
    }
}

impl fmt::Display for StateSampler {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StateSampler::NhomMix => f.write_str("nhom-mix"),
            StateSampler::Nhom(k) => write!(f, "nhom{k}"),
            StateSampler::Nsl3Mix => f.write_str("nsl3-mix"),
            StateSampler::Nsl3(k) => write!(f, "nsl3{k}"),
        }
    }
}

impl FromStr for StateSampler {
    type Err = String;
    /// `nhom-mix`, `nhom1` … `nhom5`, `nsl3-mix`, `nsl31` … `nsl35`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let s = s.trim().to_ascii_lowercase();
        let bad = || format!("unknown sampler '{s}' (expected nhom-mix, nhom1 to nhom5, nsl3-mix, nsl31 to nsl35)");
        let k = |rest: &str| rest.parse::<usize>().ok().filter(|k| (1..=5).contains(k)).ok_or_else(bad);
        match s.as_str() {
            "nhom-mix" => Ok(StateSampler::NhomMix),
            "nsl3-mix" => Ok(StateSampler::Nsl3Mix),
            _ => match (s.strip_prefix("nsl3"), s.strip_prefix("nhom")) {
                (Some(rest), _) => Ok(StateSampler::Nsl3(k(rest)?)),
                (None, Some(rest)) => Ok(StateSampler::Nhom(k(rest)?)),
                _ => Err(bad()),
            },
        }
    }
}

/// The particle filter's estimate of a frame's state (thesis §4.2.1.2, A.2.2.4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PfEstimate {
    /// The highest-weight particle (the thesis's default).
    #[default]
    MaxWeight,
    /// The SSM's weighted mean of the particles (`ssm::sampler::weighted_mean`: the Lie-group
    /// mean for SL3).
    Mean,
}

/// Everything that defines a particle-filter tracker.
#[derive(Clone, Debug, PartialEq)]
pub struct PfConfig {
    /// The appearance model, its likelihood constants (Table 8.4) and bins (`PfConfig::new`
    /// takes Table 8.5's for PF: MI 24, CCRE 16).
    pub am: Am,
    /// State-space model.
    pub ssm: SsmKind,
    /// Sampling points per row and column of the grid (default 50 × 50).
    pub res_x: usize,
    /// Sampling points per column.
    pub res_y: usize,
    /// Particles (default 500).
    pub particles: usize,
    /// The perturbations' distribution (default `N_hom(mix)`).
    pub sampler: StateSampler,
    /// The first-order auto-regression's `a` (0.5; 0 is a compositional random walk).
    pub ar: f64,
    /// The floor of a mixture component's selection weight (MTF's `pf_min_distr_wt`, 0.1).
    pub min_distribution_weight: f64,
    /// Resampling scheme (binary multinomial).
    pub resampling: Resampling,
    /// The frame's estimate (the highest-weight particle).
    pub estimate: PfEstimate,
    /// The generator's seed: the same seed gives the same corners.
    pub seed: u64,
    /// A particle needs this fraction of its sampling points inside the image (0.25).
    pub min_valid_fraction: f64,
    /// Threading of the particles' evaluation.
    pub par: Par,
}

impl PfConfig {
    /// `am` with the engine's default constants (`config::default_am_params`: NGF's
    /// template-relative η, LKLD's small windows) and Table 8.5's PF bins (MI 24, CCRE 16), on
    /// `ssm`, with every other setting at the thesis's default (§8.3).
    pub fn new(am: AmKind, ssm: SsmKind) -> Self {
        let mut am = Am { params: crate::config::default_am_params(am, crate::config::SmKind::Fclk), ..Am::new(am) };
        if am.kind == AmKind::Mi {
            am.params.bins = 24;
        }
        let sampler = if ssm == SsmKind::Sl3 { StateSampler::Nsl3Mix } else { StateSampler::NhomMix };
        Self {
            am,
            ssm,
            res_x: 50,
            res_y: 50,
            particles: 500,
            sampler,
            ar: 0.5,
            min_distribution_weight: 0.1,
            resampling: Resampling::Multinomial,
            estimate: PfEstimate::MaxWeight,
            seed: 0,
            min_valid_fraction: 0.25,
            par: Par::Rayon,
        }
    }

    /// Checks ranges and combinations.
    pub fn validate(&self) -> Result<()> {
        if self.particles == 0 {
            return Err(Error::Config("a particle filter needs at least 1 particle".into()));
        }
        if !(0.0..=1.0).contains(&self.ar) {
            return Err(Error::Config(format!("pf ar = {}: the auto-regression coefficient is in [0, 1]", self.ar)));
        }
        if !(0.0..1.0).contains(&self.min_distribution_weight) {
            return Err(Error::Config(format!(
                "pf min-distribution-weight = {}: in [0, 1)",
                self.min_distribution_weight
            )));
        }
        if !(self.min_valid_fraction > 0.0 && self.min_valid_fraction <= 1.0) {
            return Err(Error::Config(format!("min_valid_fraction = {}: must be in (0, 1]", self.min_valid_fraction)));
        }
        let hom = matches!(self.sampler, StateSampler::NhomMix | StateSampler::Nhom(_));
        if hom && self.ssm.dof() != 8 {
            return Err(Error::Config(format!(
                "the sampler {} perturbs the 4 corners: it needs an 8-DOF SSM, not {} (thesis §9.3)",
                self.sampler, self.ssm
            )));
        }
        if !hom && self.ssm != SsmKind::Sl3 {
            return Err(Error::Config(format!(
                "the sampler {} draws sl(3) coefficients: it needs --ssm sl3",
                self.sampler
            )));
        }
        self.sampler.mixture(1.0)?;
        SamplingGrid::new(self.res_x, self.res_y)?;
        Ok(())
    }
}

/// The tracker's name in errors.
const WHO: &str = "particle filter";

/// One particle: its state, its auto-regressive velocity and the mixture component that drew
/// its last perturbation.
#[derive(Clone, Copy, Debug)]
struct Particle {
    p: Params,
    v: Params,
    distribution: usize,
    /// False when its last move was degenerate (its weight is then 0).
    moved: bool,
}

/// The template: its geometry and pixel values.
#[derive(Clone, Debug)]
struct Template {
    region: Region,
    /// `I_0` on the grid, a lane (zero padding).
    i0: Vec<f32>,
    /// `1/(I_0 + C)` (RIU's, a lane; 0 on padding).
    inv_c0: Vec<f32>,
    /// `f* = f(I_0, I_0)`, for the likelihoods that need it (NGF, CCRE).
    f_star: f64,
}

/// Per-thread scratch of the evaluation (grown once, then reused).
#[derive(Default)]
struct Scratch {
    patch: Patch,
    out: Vec<f32>,
    r: Vec<f32>,
    x0: Vec<f64>,
    xt: Vec<f64>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

/// A particle-filter tracker of one object.
pub struct ParticleFilter {
    cfg: PfConfig,
    grid: SamplingGrid,
    layout: Layout,
    dynamics: Dynamics,
    rng: Rng,
    mixture: Mixture,
    template: Option<Template>,
    particles: Vec<Particle>,
    next: Vec<Particle>,
    /// Each particle's draws of this frame and the mixture component they are from (`None`
    /// when the draw failed; reused).
    draws: Vec<Draw>,
    weights: Vec<f64>,
    cumulative: Vec<f64>,
    picks: Vec<usize>,
    /// The particles' states, for the estimate (reused).
    states: Vec<Params>,
    result: Option<TrackResult>,
}

impl ParticleFilter {
    /// A filter for `cfg` (checked), not initialised yet.
    pub fn new(cfg: PfConfig) -> Result<Self> {
        cfg.validate()?;
        let mut cfg = cfg;
        let (grid, layout) = grid_for(&mut cfg.am, cfg.ssm, cfg.res_x, cfg.res_y)?;
        Ok(Self {
            dynamics: Dynamics::CompositionalAr1(cfg.ar),
            rng: seeded(cfg.seed),
            mixture: cfg.sampler.mixture(1.0)?,
            grid,
            layout,
            template: None,
            particles: Vec::new(),
            next: Vec::new(),
            draws: Vec::new(),
            weights: Vec::new(),
            cumulative: Vec::new(),
            picks: Vec::new(),
            states: Vec::new(),
            result: None,
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PfConfig {
        &self.cfg
    }

    /// Takes the template `corners` of `frame` (gray) and starts every particle there.
    pub fn initialize(&mut self, frame: &Frame, corners: &Quad) -> Result<()> {
        let region = Region::new(self.cfg.ssm, frame, corners, WHO)?;
        let t = region.sample_template(&self.cfg.am, &self.layout, &self.grid, frame, corners)?;
        let Patch { it, valid, .. } = t.patch;
        let c = self.cfg.am.params.riu_c;
        let inv_c0 =
            it.iter().zip(&valid).map(|(&v, &m)| if m > 0.0 { (1.0 / (v as f64 + c)) as f32 } else { 0.0 }).collect();
        let f_star = t.f_star;
        self.cfg.am = t.am;
        self.rng = seeded(self.cfg.seed);
        self.mixture = self.cfg.sampler.mixture(region.scale())?;
        self.template = Some(Template { region, i0: it, inv_c0, f_star });
        self.reset()?;
        self.result = Some(TrackResult { corners: *corners, status: TrackStatus::Initialized, iterations: 0 });
        Ok(())
    }

    fn template(&self) -> Result<&Template> {
        self.template.as_ref().ok_or(Error::NotInitialized)
    }

    /// Puts every particle back at the template's state, with zero velocity and equal weights
    /// (MTF's `setRegion` at the initial corners).
    pub fn reset(&mut self) -> Result<()> {
        let id = self.template()?.region.ssm.identity();
        self.set_state(id)
    }

    /// Puts every particle at the state whose corners are `corners` (image coordinates).
    pub fn set_corners(&mut self, corners: &Quad) -> Result<()> {
        let p = self.template()?.region.state(corners)?;
        self.set_state(p)?;
        if let Some(r) = self.result.as_mut() {
            r.corners = *corners;
        }
        Ok(())
    }

    fn set_state(&mut self, p: Params) -> Result<()> {
        // (The auto-regression's velocity at rest is the identity warp's state.)
        let zero = self.template()?.region.ssm.identity();
        let particle = Particle { p, v: zero, distribution: 0, moved: true };
        self.particles.clear();
        self.particles.resize(self.cfg.particles, particle);
        Ok(())
    }

    /// The corners of the last estimate.
    pub fn corners(&self) -> Result<Quad> {
        self.result().map(|r| r.corners)
    }

    /// The last update's result (the template's corners, `Initialized`, before the first).
    pub fn result(&self) -> Result<TrackResult> {
        self.result.ok_or(Error::NotInitialized)
    }

    /// Tracks the object into `frame` (gray): one iteration of the filter.
    pub fn update(&mut self, frame: &Frame) -> Result<TrackResult> {
        check_gray(frame, WHO)?;
        let t = self.template.take().ok_or(Error::NotInitialized)?;
        let r = self.step(&t, frame);
        self.template = Some(t);
        let r = r?;
        self.result = Some(r);
        Ok(r)
    }

    fn step(&mut self, t: &Template, frame: &Frame) -> Result<TrackResult> {
        let last = self.result.expect("initialised");
        // The draws, from the seeded generator in one sequential pass.
        self.draws.clear();
        let (ssm, mixture, rng) = (&t.region.ssm, &self.mixture, &mut self.rng);
        self.draws.extend(self.particles.iter().map(|_| mixture.noise(ssm, rng).ok()));
        // The moves and the particles' likelihoods, one batch over the threads.
        self.weights.clear();
        self.weights.resize(self.particles.len(), 0.0);
        let ctx = Evaluation {
            t,
            am: &self.cfg.am,
            layout: &self.layout,
            grid: &self.grid,
            frame,
            min_valid: ((self.cfg.min_valid_fraction * self.layout.n as f64).ceil() as usize).max(self.layout.dof + 1),
        };
        let (mixture, dynamics) = (&self.mixture, &self.dynamics);
        let particle = |((q, draw), w): ((&mut Particle, &Draw), &mut f64)| {
            move_particle(q, draw.as_ref(), ssm, mixture, dynamics);
            *w = ctx.weight(q);
        };
        let work = self.particles.iter_mut().zip(&self.draws).zip(self.weights.iter_mut());
        match self.cfg.par {
            Par::Seq => work.for_each(particle),
            Par::Rayon => self
                .particles
                .par_iter_mut()
                .zip(self.draws.par_iter())
                .zip(self.weights.par_iter_mut())
                .with_min_len(16)
                .for_each(particle),
        }
        // The mixture follows the mean weight of each component's particles.
        let k = self.mixture.weights.len();
        let (mut sums, mut counts) = ([0.0f64; 5], [0usize; 5]);
        for (q, w) in self.particles.iter().zip(&self.weights).filter(|(q, _)| q.moved) {
            sums[q.distribution] += w;
            counts[q.distribution] += 1;
        }
        let means: [Option<f64>; 5] = std::array::from_fn(|d| (counts[d] > 0).then(|| sums[d] / counts[d] as f64));
        self.mixture.update_weights(&means[..k], self.cfg.min_distribution_weight);
        let total: f64 = self.weights.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return Ok(TrackResult {
                corners: last.corners,
                status: TrackStatus::Failed(Failure::Lost),
                iterations: 1,
            });
        }
        self.states.clear();
        self.states.extend(self.particles.iter().map(|q| q.p));
        let estimate = match self.cfg.estimate {
            PfEstimate::MaxWeight => max_weight(&self.states, &self.weights)?,
            PfEstimate::Mean => weighted_mean(&t.region.ssm, &self.states, &self.weights)?,
        };
        let Ok(corners) = t.region.corners(&estimate) else {
            return Ok(TrackResult {
                corners: last.corners,
                status: TrackStatus::Failed(Failure::Degenerate),
                iterations: 1,
            });
        };
        // Resample: the next frame starts from copies of the weighted particles.
        self.cfg.resampling.draw(
            &self.weights,
            self.cfg.particles,
            &mut self.rng,
            &mut self.cumulative,
            &mut self.picks,
        );
        self.next.clear();
        self.next.extend(self.picks.iter().map(|&i| self.particles[i]));
        std::mem::swap(&mut self.particles, &mut self.next);
        Ok(TrackResult { corners, status: TrackStatus::Converged, iterations: 1 })
    }
}

/// A particle's draws of a frame and the mixture component they are from (`None` when the draw
/// failed).
type Draw = Option<(Noise, usize)>;

/// Moves particle `q` by the perturbation its draws `draw` make and the dynamics (thesis
/// Alg. 7, line 4); a failed draw or a degenerate or non-finite move leaves it unmoved, with
/// weight 0 this frame.
fn move_particle(q: &mut Particle, draw: Option<&(Noise, usize)>, ssm: &Ssm, mixture: &Mixture, dynamics: &Dynamics) {
    let Some((z, d)) = draw else {
        q.moved = false;
        return;
    };
    let Ok(eps) = mixture.perturbation_from(ssm, *d, z) else {
        q.moved = false;
        return;
    };
    match dynamics.step(ssm, &q.p, &q.v, &eps) {
        Ok((p, v)) if p.iter().chain(&v).all(|x| x.is_finite()) => {
            *q = Particle { p, v, distribution: *d, moved: true }
        }
        _ => q.moved = false,
    }
}

/// What the evaluation of a particle reads.
struct Evaluation<'a> {
    t: &'a Template,
    am: &'a Am,
    layout: &'a Layout,
    grid: &'a SamplingGrid,
    frame: &'a Frame,
    min_valid: usize,
}

impl Evaluation<'_> {
    /// The particle's likelihood: the grid warped by its state, the frame sampled there, and
    /// `L(f(I_0, I_t))` over the points inside the image (0 for a degenerate move, a patch that
    /// left the image, or a model undefined on it).
    fn weight(&self, q: &Particle) -> f64 {
        if !q.moved {
            return 0.0;
        }
        let Some(m) = self.t.region.state_to_image(&q.p) else {
            return 0.0;
        };
        SCRATCH.with(|s| {
            let s = &mut *s.borrow_mut();
            let n = self.layout.n;
            let Ok(count) = self.sample(s, &m) else {
                return 0.0;
            };
            // NGF differentiates along the grid and LSCV's and LKLD's windows lie on it.
            if count < n && self.am.any_part(|k| matches!(k, AmKind::Ngf | AmKind::Lscv | AmKind::Lkld)) {
                return 0.0;
            }
            if let Some(f) = self.lane_similarity(s, count) {
                return f.map_or(0.0, |f| self.am.likelihood_at(f, self.t.f_star, count));
            }
            s.x0.clear();
            s.xt.clear();
            for k in (0..n).filter(|&k| s.patch.valid[k] > 0.0) {
                s.x0.push(self.t.i0[k] as f64);
                s.xt.push(s.patch.it[k] as f64);
            }
            self.am.likelihood_of(&s.x0, &s.xt).unwrap_or(0.0)
        })
    }

    /// The frame sampled on the grid warped by `m` (grid → image) into `s` (its lanes sized
    /// first); the number of points inside the image, or `LeftImage` below `min_valid`.
    fn sample(&self, s: &mut Scratch, m: &DMat3) -> std::result::Result<usize, Failure> {
        let lane = self.layout.lane();
        s.out.resize(lane, 0.0);
        s.r.resize(lane, 0.0);
        s.patch.sample(self.layout, self.grid, self.frame, m, self.min_valid)
    }

    /// `f(I_0, I_t)` in the reference's units over the `count` pixels `valid` keeps, from the
    /// lanes with the batch's kernels (`sm::gradient`: SSD, ZNCC, NCC, SSIM, SPSS, RIU, MI, CCRE,
    /// KLD, LKLD) or directly (SAD); `Some(None)` where the model is undefined on the patch (a
    /// flat one for NCC), `None` for the models left to the reference (the SCV family, NGF, sums).
    fn lane_similarity(&self, s: &mut Scratch, count: usize) -> Option<Option<f64>> {
        let kind = self.am.kind;
        let (it, i0, valid) = (&s.patch.it[..], &self.t.i0[..], &s.patch.valid[..]);
        // SSD and SAD in one pass (their `f` needs neither the gradient nor the statistics).
        match kind {
            AmKind::Ssd => return Some(Some(-0.5 * sq_dist_weighted(it, i0, valid))),
            AmKind::Sad => return Some(Some(-abs_dist_weighted(it, i0, valid))),
            _ => {}
        }
        if kind.is_conditional() || matches!(kind, AmKind::Ngf | AmKind::Sum) {
            return None;
        }
        let w = count as f64;
        let f = pixel_gradient(self.am, Role::Current, &mut s.out, &mut s.r, it, i0, valid, &self.t.inv_c0, true, None);
        Some(f.ok().map(|f| reference_f(kind, f, w)).filter(|f| f.is_finite()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::gaussian;
    use crate::sm::iclk::test_support::smooth_frame;

    /// The lane path's `f` (the batch's kernels) equals the `f64` reference model's on the
    /// same sampled points, for every model it serves, at warps that keep the patch inside the
    /// image and warps that push part of it out (masked points): to 1e-4 relative.
    #[test]
    fn lane_similarities_match_the_reference() {
        let frame = smooth_frame();
        let quad = Quad::from_rect(40.0, 35.0, 70.0, 60.0);
        let kinds = [
            AmKind::Ssd,
            AmKind::Sad,
            AmKind::Zncc,
            AmKind::Ncc,
            AmKind::Ssim,
            AmKind::Spss,
            AmKind::Riu,
            AmKind::Mi,
            AmKind::Ccre,
            AmKind::Kld,
        ];
        let mut rng = seeded(3);
        for kind in kinds {
            let mut pf =
                ParticleFilter::new(PfConfig { res_x: 30, res_y: 24, ..PfConfig::new(kind, SsmKind::Homography) })
                    .unwrap();
            pf.initialize(&frame, &quad).unwrap();
            let t = pf.template.clone().unwrap();
            let ctx =
                Evaluation { t: &t, am: &pf.cfg.am, layout: &pf.layout, grid: &pf.grid, frame: &frame, min_valid: 10 };
            for shift in [0.0, 1.5] {
                let mut p = t.region.ssm.identity();
                p.iter_mut().take(8).for_each(|v| *v += 0.01 * gaussian(&mut rng));
                p[2] += shift;
                let m = t.region.state_to_image(&p).unwrap();
                SCRATCH.with(|s| {
                    let s = &mut *s.borrow_mut();
                    let n = ctx.layout.n;
                    let count = ctx.sample(s, &m).unwrap();
                    assert_eq!(count < n, shift > 0.0, "{kind}: shift {shift} leaves {count} of {n} points");
                    let keep: Vec<usize> = (0..n).filter(|&k| s.patch.valid[k] > 0.0).collect();
                    let x0: Vec<f64> = keep.iter().map(|&k| t.i0[k] as f64).collect();
                    let xt: Vec<f64> = keep.iter().map(|&k| s.patch.it[k] as f64).collect();
                    let want = ctx.am.similarity(&x0, &xt).unwrap();
                    let got = ctx.lane_similarity(s, count).unwrap().unwrap();
                    assert!((got - want).abs() <= 1e-4 * want.abs().max(1e-3), "{kind} shift {shift}: {got} vs {want}");
                });
            }
        }
    }
}
