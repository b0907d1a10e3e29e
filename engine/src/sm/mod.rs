//! Search methods (thesis Ch. 4). Each is a thin dispatcher over the batched kernels of
//! `regtrack-kernels`: one function prepares a tracker's template, one evaluates a single
//! iteration on one tracker's block (gradient and Hessian); the batch damps, solves and
//! applies the step for every still-running tracker.
pub(crate) mod conditional;
pub(crate) mod failure;
pub(crate) mod forward;
pub(crate) mod gradient;
pub(crate) mod iclk;
pub(crate) mod layout;
pub(crate) mod mutual;
pub(crate) mod newton;
pub(crate) mod spi;
pub(crate) mod sum;
