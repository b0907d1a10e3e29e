//! The SIMD path the kernels run on (`regtrack_kernels::isa`): chosen at run time, once per
//! process, as the fastest the CPU supports or the one `REGTRACK_SIMD` names.
//!
//! The engine's constructors ([`TrackerBatch`](crate::TrackerBatch),
//! [`PointTracker`](crate::points::PointTracker)) call [`init`], so an invalid or unsupported
//! `REGTRACK_SIMD` is an [`Error::Config`] there rather than a panic in a kernel.
pub use regtrack_kernels::isa::{set_active, Cpu, Isa, IsaError, ENV_VAR};

use crate::error::{Error, Result};

/// Chooses the path (from `REGTRACK_SIMD`, or the fastest supported) if not chosen yet, and
/// returns it.
pub fn init() -> Result<Isa> {
    regtrack_kernels::isa::init().map_err(|e| Error::Config(e.to_string()))
}

/// The name of the path the kernels run on (`scalar`, `sse2`, `avx2`, `avx512`).
pub use regtrack_kernels::simd_backend as active_name;
