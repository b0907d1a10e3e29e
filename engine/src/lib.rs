//! # regtrack-core
//!
//! The engine an application embeds. Registration-based visual tracking after the Modular Tracking Framework (MTF) thesis: a
//! tracker is a search method (SM) × appearance model (AM) × state-space model (SSM), and
//! regtrack runs many trackers at once as a data-oriented batch over SIMD kernels
//! (`regtrack-kernels`).
//!
//! * [`Tracker`]: one tracker (a batch of one): `new(config)`, `initialize(frame, corners)`,
//!   `update(frame) -> corners + status`.
//! * [`TrackerBatch`]: many trackers sharing struct-of-arrays buffers.
//! * [`image`]: loading, smoothing, gradients, pyramids; [`Frame`] is what trackers consume.
//! * [`io`]: sequence folders and the MTF ground-truth format; [`synth`]: synthetic sequences;
//!   [`metrics`]: alignment error, success-rate curves and their areas; [`spec`]: trackers as
//!   short strings (`esm/ncc/homography,lm`) or, with the `toml` feature, TOML.
//! * [`glam`] is re-exported: points are [`DVec2`], warps [`DMat3`].
//!
//! Its dependencies are the engine's own (the kernels, glam, rayon, image, thiserror,
//! rand_xoshiro, kiddo): the command line and the evaluation toolkit (reports, plots, progress
//! bars, JSON results) are the `regtrack` crate (`engine/cli`), which re-exports this one.
#![deny(missing_docs)]

pub mod am;
pub mod batch;
pub mod composite;
pub mod config;
pub mod diagnose;
pub mod draw;
pub mod error;
pub mod geometry;
pub mod grid;
pub mod image;
pub mod io;
pub mod metrics;
pub mod mosaic;
pub mod points;
pub mod pyramidal;
pub mod rng;
pub mod simd;
pub(crate) mod sm;
pub mod spec;
pub mod ssm;
pub mod stochastic;
pub mod synth;
mod tracker;

/// The vector and matrix types of the public API (`DVec2` points, `DMat3` warps) come from
/// glam; this re-export lets an embedder use them without pinning glam's version by hand.
pub use glam;
pub use glam::{DMat3, DVec2};

pub use batch::{Failure, TrackResult, TrackStatus, TrackerBatch, TrackerId};
pub use config::{AmKind, AmTermConfig, HessianKind, IlmKind, Par, SmKind, TrackerConfig};
pub use error::{Error, ErrorKind, Result};
pub use geometry::Quad;
pub use image::{Frame, Plane};
pub use spec::{Spec, TrackerSpec};
pub use ssm::SsmKind;
pub use tracker::Tracker;
