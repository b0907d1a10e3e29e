//! Search methods (thesis Ch. 4). Each is a thin dispatcher over the batched kernels of
//! `regtrack-kernels`: one function prepares a tracker's template, one runs a single
//! iteration on one tracker's block. The batch calls them for every still-running tracker.
pub(crate) mod iclk;
