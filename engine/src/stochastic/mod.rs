//! Stochastic search methods (thesis §4.2.1; spec `search-methods.md` §4): the particle filter
//! ([`ParticleFilter`], SIR over SSM states with the samplers of `ssm::sampler`) and its
//! resampling schemes. They need only the appearance model's similarity and likelihood, so
//! every AM works with them, SAD included. They sit beside the batch: they use the SM layer's
//! sampling steps and the SSMs, and nothing above.
mod batch;
mod pf;
mod resample;

pub use batch::{ParticleBatch, ParticleId};
pub use pf::{ParticleFilter, PfConfig, PfEstimate, PfSampler};
pub use resample::Resampling;
