//! The evaluation toolkit of thesis Ch. 8 (`evaluation.md` §1-§3): every tracker
//! configuration on the same data with the same metrics.
//!
//! * [`synthetic`]: the synthetic benchmark (§8.1.1), written as a dataset;
//! * [`dataset`]: the MTF, POT and plain-folder layouts, strictly validated;
//! * [`protocol`]: the success-rate subsequences, the re-initialisation test and the
//!   reset-to-init convergence test, as state machines over the frames;
//! * [`runner`]: `regtrack eval`, parallel, resumable and shardable;
//! * [`results`]: per-pair results and the CSV / JSON tables;
//! * [`report`]: plots and the markdown summary (drawn with [`crate::plot`]).
//!
//! The metrics themselves are in [`crate::metrics`].
pub mod dataset;
pub mod protocol;
pub mod report;
pub mod results;
pub mod runner;
pub mod synthetic;
