//! Composite trackers (thesis §4.2.2, §4.3, §7.1; spec `search-methods.md` §5, §6): trackers
//! made of other trackers. A composite is orchestration over batches: a grid of 100
//! sub-trackers is one point batch, N grid trackers are one batch of N × 100 points, and the
//! per-pixel work stays in the batches' kernels.
//!
//! * [`GridBatch`]: grid trackers, robust fits (RANSAC, LMS, least squares) of sub-tracker
//!   motions.
//! * [`CascadeBatch`]: cascades of layers (template, pyramidal, grid, cascade or parallel trackers), each
//!   layer one batch over the objects, with feedback and the RKLT rejection rule; the `lmes`
//!   and `rklt` presets.
//! * [`ParallelBatch`]: several trackers on one object, their corners combined (mean or
//!   median), their spread a failure cue.
//! * [`LayerConfig`]: what a cascade's stage or a parallel tracker's member is; composites nest.
//! * [`CompositeBatch`]: any of them (or a template tracker) behind one type, as a tracker spec
//!   names it at run time.
//! * [`PatchTracks`]: patches through a video, by any of them, with numeric ids (what the
//!   bindings drive).
//! * [`AppearanceCheck`]: `PatchTracks`' test of each result against the patch's last accepted
//!   appearance, which turns the frames without the object into failures.
//! * [`FrameSet`]: one frame as composites consume it (gray image, tracking frame on demand).
mod any;
mod appearance;
mod cascade;
mod frame_set;
mod grid;
mod layer;
mod parallel;
mod tracks;

pub use any::{CompositeBatch, CompositeId, CompositeTracker};
pub use appearance::{AppearanceCheck, Comparison, DEFAULT_MIN_ZNCC, FLAT_VARIANCE};
pub use cascade::{CascadeBatch, CascadeConfig, CascadeId, Reinit};
pub use frame_set::FrameSet;
pub use grid::{GridBatch, GridConfig, GridId, SubTracker};
pub use layer::LayerConfig;
pub use parallel::{Combine, ParallelBatch, ParallelConfig, ParallelId};
pub use tracks::{PatchId, PatchTracks};

#[cfg(test)]
mod tests;
