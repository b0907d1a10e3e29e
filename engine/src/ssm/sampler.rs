//! Stochastic sampling of SSM states (thesis §4.2.1, §6.5.1, §7.3.2, Tables 8.2-8.3): Gaussian
//! perturbations, the normalised-corner homography sampler `N_hom`, the SL3 sampler `N_sl3`,
//! the SSM-agnostic point sampler, Gaussian mixtures, random-walk and first-order
//! auto-regressive dynamics, and the estimates of a weighted sample set.
//!
//! All perturbations live in the tracker's template frame (see [`super`]), so one σ means the
//! same motion whatever the size or place of the box.
use glam::DVec2;

use super::{Params, Ssm, SsmKind, MAX_DOF};
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::rng::{gaussian, uniform, Rng};

/// One Gaussian sampling distribution of state perturbations `Δp`.
#[derive(Clone, Debug, PartialEq)]
pub enum Sampler {
    /// `Δp_j ~ N(0, σ_j²)` directly on the parameters (one σ broadcasts to all).
    Parameters(Vec<f64>),
    /// Thesis §6.5.1: the unit square's 8 corner coordinates get i.i.d. `N(0, σ_d²)`, all four
    /// a common `N(0, σ_t²)` translation; the perturbation maps the reference corners' unit
    /// square onto that (Eq. 6.29). For the 8-DOF SSMs.
    HomCorners {
        /// Per-coordinate standard deviation, unit-square units.
        sigma_d: f64,
        /// Common-translation standard deviation, unit-square units.
        sigma_t: f64,
    },
    /// Thesis §8.1.1 / Fig. 9.27: the SSM's characteristic points (4 corners; BL, BR and top
    /// centre for affine; TL and BR for the similarity family; the centroid for translation)
    /// get i.i.d. `N(0, σ²)` (template-frame units) and the warp is fitted by least squares.
    Points(f64),
}

/// Table 8.2: `(σ_d, σ_t)` of `N_hom(1..=5)`.
pub const NHOM: [(f64, f64); 5] = [(0.01, 0.015), (0.02, 0.03), (0.03, 0.045), (0.04, 0.06), (0.05, 0.075)];

/// Table 8.3: σ of the 8 SL3 coefficients for `N_sl3(1..=5)`.
pub const NSL3: [[f64; 8]; 5] = [
    [0.015, 0.015, 0.06, 0.015, 3.5, 3.5, 0.0003, 0.0003],
    [0.015, 0.015, 0.04, 0.015, 5.0, 5.0, 0.0002, 0.0002],
    [0.015, 0.015, 0.05, 0.015, 2.5, 2.5, 0.0004, 0.0004],
    [0.01, 0.01, 0.04, 0.01, 2.0, 2.0, 0.0002, 0.0002],
    [0.01, 0.01, 0.03, 0.01, 10.0, 10.0, 0.0001, 0.0001],
];

impl Sampler {
    /// `N_hom(k)`, `k` in `1..=5` (Table 8.2).
    pub fn nhom(k: usize) -> Result<Self> {
        let (sigma_d, sigma_t) =
            *NHOM.get(k.wrapping_sub(1)).ok_or_else(|| Error::Config(format!("N_hom({k}): k must be 1..=5")))?;
        Ok(Sampler::HomCorners { sigma_d, sigma_t })
    }

    /// `N_sl3(k)`, `k` in `1..=5` (Table 8.3); for the SL3 SSM.
    pub fn nsl3(k: usize) -> Result<Self> {
        let s = NSL3.get(k.wrapping_sub(1)).ok_or_else(|| Error::Config(format!("N_sl3({k}): k must be 1..=5")))?;
        Ok(Sampler::Parameters(s.to_vec()))
    }

    /// A random perturbation `Δp` for `ssm`: [`Sampler::noise`] mapped by
    /// [`Sampler::perturbation_from`].
    pub fn perturbation(&self, ssm: &Ssm, rng: &mut Rng) -> Result<Params> {
        self.perturbation_from(ssm, &self.noise(ssm, rng)?)
    }

    /// The standard normal draws a perturbation for `ssm` is made of, in the order the
    /// sampler consumes them: `N_hom`'s common shift (x, y), then the four corners' (x, y);
    /// the SSM's parameters; the characteristic points' (x, y). The draw is the only part of a
    /// perturbation that reads the generator, so a particle filter draws its particles'
    /// noise in one sequential pass and maps them in parallel (the same stream either way). An
    /// error, before any draw, for an SSM the sampler cannot perturb.
    pub fn noise(&self, ssm: &Ssm, rng: &mut Rng) -> Result<Noise> {
        let count = match self {
            Sampler::Parameters(sigma) => {
                let d = ssm.dof();
                if !(sigma.len() == 1 || sigma.len() == d) || sigma.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
                    return Err(Error::Config(format!(
                        "{} sampler needs 1 or {d} non-negative sigmas, got {sigma:?}",
                        ssm.kind()
                    )));
                }
                d
            }
            Sampler::HomCorners { .. } => {
                if ssm.dof() != 8 {
                    return Err(Error::Config(format!(
                        "the corner sampler N_hom needs an 8-DOF SSM; {} cannot map the unit square (thesis §9.3)",
                        ssm.kind()
                    )));
                }
                10
            }
            Sampler::Points(_) => 2 * characteristic_points(ssm.kind(), ssm.corners_ref()).len(),
        };
        let mut z = Noise { z: [0.0; NOISE_MAX], len: count };
        z.z[..count].iter_mut().for_each(|v| *v = gaussian(rng));
        Ok(z)
    }

    /// The perturbation `Δp` for `ssm` made of the draws `z` ([`Sampler::noise`] for the same
    /// SSM); reads no generator.
    pub fn perturbation_from(&self, ssm: &Ssm, z: &Noise) -> Result<Params> {
        let z = z.values();
        match self {
            Sampler::Parameters(sigma) => {
                let d = ssm.dof();
                if z.len() != d || sigma.is_empty() {
                    return Err(Error::Config(format!("{} sampler: {} draws for {d} parameters", ssm.kind(), z.len())));
                }
                Ok(std::array::from_fn(|j| if j < d { sigma[j.min(sigma.len() - 1)] * z[j] } else { 0.0 }))
            }
            Sampler::HomCorners { sigma_d, sigma_t } => {
                if z.len() != 10 || ssm.dof() != 8 {
                    return Err(Error::Config("the corner sampler N_hom: 10 draws for an 8-DOF SSM".into()));
                }
                let (d, t) = (*sigma_d, *sigma_t);
                let shift = DVec2::new(t * z[0], t * z[1]);
                let moved = Quad(std::array::from_fn(|i| {
                    Quad::UNIT_SQUARE.0[i] + DVec2::new(d * z[2 + 2 * i], d * z[3 + 2 * i]) + shift
                }));
                // Unit square → reference corners (B), so the perturbation in the SSM's frame is
                // B D B⁻¹ with D = DLT(c_norm → c'_norm); its corners are B c'_norm.
                let b = ssm.unit_to_corners()?;
                ssm.params_from_corners(&moved.warped(&b))
            }
            Sampler::Points(sigma) => {
                let src = characteristic_points(ssm.kind(), ssm.corners_ref());
                if z.len() != 2 * src.len() {
                    return Err(Error::Config(format!(
                        "the point sampler: {} draws for {} points",
                        z.len(),
                        src.len()
                    )));
                }
                let dst: Vec<DVec2> = src
                    .iter()
                    .enumerate()
                    .map(|(i, p)| *p + DVec2::new(sigma * z[2 * i], sigma * z[2 * i + 1]))
                    .collect();
                ssm.params(&super::estimate::fit(ssm.kind(), &src, &dst)?)
            }
        }
    }
}

/// The most standard normal draws one perturbation takes (`N_hom`'s 10).
pub const NOISE_MAX: usize = 10;

/// The standard normal draws of one perturbation ([`Sampler::noise`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Noise {
    z: [f64; NOISE_MAX],
    len: usize,
}

impl Noise {
    /// The draws, in the order the sampler consumes them.
    pub fn values(&self) -> &[f64] {
        &self.z[..self.len]
    }
}

/// The points whose perturbation defines each SSM's motion (thesis §8.1.1): all 4 corners for
/// the 8-DOF SSMs; bottom-left, bottom-right and top-centre for affine; top-left and
/// bottom-right for similitude, isometry, IST and AST; the centroid for translation.
pub fn characteristic_points(kind: SsmKind, q: &Quad) -> Vec<DVec2> {
    let c = q.0;
    match kind {
        SsmKind::Translation => vec![q.centroid()],
        SsmKind::Isometry | SsmKind::Similitude | SsmKind::Ist | SsmKind::Ast => vec![c[0], c[2]],
        SsmKind::Affine => vec![c[3], c[2], (c[0] + c[1]) * 0.5],
        SsmKind::Homography | SsmKind::Sl3 | SsmKind::Cbh => c.to_vec(),
    }
}

/// A Gaussian mixture: each draw picks component `k` with probability `weights[k]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mixture {
    /// The components.
    pub components: Vec<Sampler>,
    /// Selection probabilities (normalised, each at least the floor given to
    /// [`update_weights`](Self::update_weights)).
    pub weights: Vec<f64>,
}

impl Mixture {
    /// Equal weights.
    pub fn new(components: Vec<Sampler>) -> Result<Self> {
        if components.is_empty() {
            return Err(Error::Config("a mixture needs at least one component".into()));
        }
        let k = components.len();
        Ok(Self { components, weights: vec![1.0 / k as f64; k] })
    }

    /// `N_hom(mix)`: the five `N_hom` distributions (the thesis default for NN and PF).
    pub fn nhom_mix() -> Self {
        Self::new((1..=5).map(|k| Sampler::nhom(k).expect("1..=5")).collect()).expect("non-empty")
    }

    /// A component index drawn by weight.
    pub fn pick(&self, rng: &mut Rng) -> usize {
        let u = uniform(rng) * self.weights.iter().sum::<f64>();
        let mut acc = 0.0;
        for (k, w) in self.weights.iter().enumerate() {
            acc += w;
            if u < acc {
                return k;
            }
        }
        self.weights.len() - 1
    }

    /// A perturbation from a component drawn by weight; returns it with the component index.
    pub fn perturbation(&self, ssm: &Ssm, rng: &mut Rng) -> Result<(Params, usize)> {
        let (z, k) = self.noise(ssm, rng)?;
        Ok((self.perturbation_from(ssm, k, &z)?, k))
    }

    /// A component drawn by weight and its draws ([`Sampler::noise`]): the part of
    /// [`perturbation`](Self::perturbation) that reads the generator.
    pub fn noise(&self, ssm: &Ssm, rng: &mut Rng) -> Result<(Noise, usize)> {
        let k = self.pick(rng);
        Ok((self.components[k].noise(ssm, rng)?, k))
    }

    /// Component `k`'s perturbation made of the draws `z` (an error for a `k` out of range).
    pub fn perturbation_from(&self, ssm: &Ssm, k: usize, z: &Noise) -> Result<Params> {
        let c = self.components.get(k).ok_or_else(|| Error::Config(format!("no mixture component {k}")))?;
        c.perturbation_from(ssm, z)
    }

    /// PF weight adaptation (thesis §4.2.1.2; MTF `pf_min_distr_wt`): each component's weight
    /// becomes the mean weight of the particles it produced, normalised, floored at
    /// `min_weight`, renormalised. A component that produced nothing keeps its weight.
    pub fn update_weights(&mut self, mean_particle_weight: &[Option<f64>], min_weight: f64) {
        assert_eq!(mean_particle_weight.len(), self.weights.len(), "one mean weight per component");
        // (In place, allocating nothing: this runs every frame.)
        let raw = |m: &Option<f64>, w: f64| m.unwrap_or(w).max(0.0);
        let s: f64 = mean_particle_weight.iter().zip(&self.weights).map(|(m, w)| raw(m, *w)).sum();
        if !(s > 0.0 && s.is_finite()) {
            return;
        }
        for (w, m) in self.weights.iter_mut().zip(mean_particle_weight) {
            *w = (raw(m, *w) / s).max(min_weight);
        }
        let t: f64 = self.weights.iter().sum();
        self.weights.iter_mut().for_each(|w| *w /= t);
    }
}

/// How a particle's state moves between frames (thesis §7.3.2; spec §5.3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Dynamics {
    /// `p' = p + ε`.
    AdditiveRandomWalk,
    /// `G' = G(p) G(ε)`.
    CompositionalRandomWalk,
    /// `p' = p + v + ε`, `v' = a (p' − p)`.
    AdditiveAr1(f64),
    /// `G' = G(p) G(v) G(ε)`, `v' = a · state(G(p)⁻¹ G')` (the PF default, `a = 0.5`).
    CompositionalAr1(f64),
}

impl Dynamics {
    /// Moves `(p, v)` by the perturbation `eps`; returns the new state and velocity (`v` is
    /// ignored and returned as is by the random walks).
    pub fn step(&self, ssm: &Ssm, p: &Params, v: &Params, eps: &Params) -> Result<(Params, Params)> {
        let d = ssm.dof();
        let lin = |f: &dyn Fn(usize) -> f64| -> Params { std::array::from_fn(|j| if j < d { f(j) } else { 0.0 }) };
        match *self {
            Dynamics::AdditiveRandomWalk => Ok((ssm.additive_update(p, eps)?, *v)),
            Dynamics::CompositionalRandomWalk => Ok((ssm.compositional_update(p, eps)?, *v)),
            Dynamics::AdditiveAr1(a) => {
                let np = lin(&|j| p[j] + v[j] + eps[j]);
                Ok((np, lin(&|j| a * (np[j] - p[j]))))
            }
            Dynamics::CompositionalAr1(a) => {
                let np = ssm.compositional_update(&ssm.compositional_update(p, v)?, eps)?;
                let rel = ssm.params(&ssm.normalize(&(ssm.matrix(p)?.inverse() * ssm.matrix(&np)?))?)?;
                Ok((np, lin(&|j| a * rel[j])))
            }
        }
    }
}

/// The highest-weight sample (the thesis's PF estimate, §4.2.1.2).
pub fn max_weight(samples: &[Params], weights: &[f64]) -> Result<Params> {
    check_weighted(samples, weights)?;
    let i = (0..samples.len()).max_by(|&a, &b| weights[a].total_cmp(&weights[b])).expect("non-empty");
    Ok(samples[i])
}

fn check_weighted(samples: &[Params], weights: &[f64]) -> Result<f64> {
    let s: f64 = weights.iter().sum();
    if samples.is_empty()
        || samples.len() != weights.len()
        || weights.iter().any(|w| !(w.is_finite() && *w >= 0.0))
        || s <= 0.0
    {
        return Err(Error::Config(
            "a weighted mean needs as many finite non-negative weights as samples, not all 0".into(),
        ));
    }
    Ok(s)
}

/// The weighted mean of a sample set, as each SSM defines it: the arithmetic mean of the
/// parameters, with a circular mean for the isometry angle and the iterative Lie-group mean for
/// SL3 (Kwon et al., thesis \[1\] Alg. 1, stopping on `‖Δ‖_F < 1e-10`, at most 20 iterations).
pub fn weighted_mean(ssm: &Ssm, samples: &[Params], weights: &[f64]) -> Result<Params> {
    let total = check_weighted(samples, weights)?;
    let d = ssm.dof();
    let mut mean = [0.0; MAX_DOF];
    for (s, w) in samples.iter().zip(weights) {
        for j in 0..d {
            mean[j] += w * s[j] / total;
        }
    }
    match ssm.kind() {
        SsmKind::Isometry => {
            let (sn, cs) =
                samples.iter().zip(weights).fold((0.0, 0.0), |(a, b), (s, w)| (a + w * s[2].sin(), b + w * s[2].cos()));
            mean[2] = sn.atan2(cs);
            Ok(mean)
        }
        SsmKind::Sl3 => {
            // Start from the highest-weight sample.
            let mut m = ssm.matrix(&max_weight(samples, weights)?)?;
            for _ in 0..20 {
                let mi = m.inverse();
                let mut delta = glam::DMat3::ZERO;
                for (s, w) in samples.iter().zip(weights) {
                    let x = crate::geometry::expm::logm3(&(mi * ssm.matrix(s)?))
                        .ok_or_else(|| Error::Config("an SL3 sample has no logarithm relative to the mean".into()))?;
                    delta += x * (w / total);
                }
                m *= crate::geometry::expm::expm3(&delta);
                if delta.to_cols_array().iter().map(|v| v * v).sum::<f64>().sqrt() < 1e-10 {
                    break;
                }
            }
            ssm.params(&m)
        }
        _ => Ok(mean),
    }
}
