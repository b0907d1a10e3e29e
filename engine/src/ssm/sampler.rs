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
use crate::geometry::{homography_from_quads, project, Quad};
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

    /// A random perturbation `Δp` for `ssm`.
    pub fn perturbation(&self, ssm: &Ssm, rng: &mut Rng) -> Result<Params> {
        match self {
            Sampler::Parameters(sigma) => {
                let d = ssm.dof();
                if !(sigma.len() == 1 || sigma.len() == d) || sigma.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
                    return Err(Error::Config(format!(
                        "{} sampler needs 1 or {d} non-negative sigmas, got {sigma:?}",
                        ssm.kind()
                    )));
                }
                Ok(std::array::from_fn(|j| if j < d { sigma[j.min(sigma.len() - 1)] * gaussian(rng) } else { 0.0 }))
            }
            Sampler::HomCorners { sigma_d, sigma_t } => {
                if ssm.dof() != 8 {
                    return Err(Error::Config(format!(
                        "the corner sampler N_hom needs an 8-DOF SSM; {} cannot map the unit square (thesis §9.3)",
                        ssm.kind()
                    )));
                }
                let (d, t) = (*sigma_d, *sigma_t);
                let shift = DVec2::new(t * gaussian(rng), t * gaussian(rng));
                let moved =
                    Quad(Quad::UNIT_SQUARE.0.map(|c| c + DVec2::new(d * gaussian(rng), d * gaussian(rng)) + shift));
                // Unit square → reference corners (B), so the perturbation in the SSM's frame is
                // B D B⁻¹ with D = DLT(c_norm → c'_norm); its corners are B c'_norm.
                let b = homography_from_quads(&Quad::UNIT_SQUARE, ssm.corners_ref())?;
                ssm.params_from_corners(&Quad(moved.0.map(|c| project(&b, c))))
            }
            Sampler::Points(sigma) => {
                let src = characteristic_points(ssm.kind(), ssm.corners_ref());
                let dst: Vec<DVec2> =
                    src.iter().map(|p| *p + DVec2::new(sigma * gaussian(rng), sigma * gaussian(rng))).collect();
                ssm.params(&super::estimate::fit(ssm.kind(), &src, &dst)?)
            }
        }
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
        let k = self.pick(rng);
        Ok((self.components[k].perturbation(ssm, rng)?, k))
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
