//! Stochastic search methods (thesis §4.2.1; spec `search-methods.md` §4): the particle filter
//! ([`ParticleFilter`], SIR over SSM states with the samplers of `ssm::sampler`) and its
//! resampling schemes, and the nearest-neighbour search ([`NearestNeighbour`]) with its indexes
//! ([`NnIndex`]). They need only the appearance model's similarity, likelihood and distance
//! feature, so every AM works with them, SAD included. They sit beside the batch: they use the
//! SM layer's sampling steps and the SSMs, and nothing above.
mod batch;
mod index;
mod nn;
mod pf;
mod region;
mod resample;

pub use batch::{NearestBatch, ParticleBatch, Stochastic, StochasticBatch, StochasticId};
pub use index::{Neighbour, NnIndex};
pub use nn::{NearestNeighbour, NnConfig};
pub use pf::{ParticleFilter, PfConfig, PfEstimate, StateSampler};
pub use resample::Resampling;
