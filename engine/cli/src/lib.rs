//! # regtrack
//!
//! The command line and the evaluation toolkit of regtrack, over the engine
//! ([`regtrack_core`], re-exported here whole, so `regtrack::Tracker`, `regtrack::stochastic`
//! and the rest name the same items as in the core).
//!
//! * [`eval`]: the thesis's evaluation (Ch. 8): the synthetic benchmark, dataset loaders,
//!   protocols, the resumable runner, results as JSON, reports and plots.
//! * [`diagnosis`]: `regtrack diagnose`'s charts and JSON.
//! * [`plot`]: charts as PNG and SVG.
//! * [`progress`]: progress bars of long runs.
//!
//! An application that only tracks depends on `regtrack-core`, which has none of this crate's
//! dependencies (clap, plotters, indicatif, serde_json).
#![deny(missing_docs)]

pub use regtrack_core::*;

pub mod diagnosis;
pub mod eval;
pub mod plot;
pub mod progress;
