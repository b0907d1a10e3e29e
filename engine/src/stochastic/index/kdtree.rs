//! The kd-tree index (thesis §4.2.1.1, A.2.1.2; FLANN's KDT): a k-d tree (kiddo) over the
//! features projected on their [`DIMS`] principal directions, whose `checks` nearest
//! projections are re-ranked by the model's distance.
//!
//! A kd-tree does not scale to 2,500 dimensions (FLANN's randomised forest stops after a fixed
//! number of leaves for that reason); patches of one template under small warps are close to
//! a low-dimensional family, so their leading principal components keep most of the
//! variance, and the exact re-ranking of a few dozen candidates recovers the true nearest
//! neighbour in most queries (the recall is measured). The principal subspace comes from
//! subspace iteration on the centred features (Halko et al.'s randomised range finder with
//! power iterations), about `2 · iterations · K · F · DIMS` multiply-adds.
use std::num::NonZeroUsize;

use kiddo::immutable::float::kdtree::ImmutableKdTree;
use kiddo::SquaredEuclidean;
use regtrack_kernels::reduce::dot;

use super::{Candidate, Features, Neighbour, Query};
use crate::error::{Error, Result};
use crate::rng::{gaussian, Rng};

/// Dimensions of the projection.
pub(crate) const DIMS: usize = 12;

/// Power iterations of the subspace iteration.
const POWER_ITERATIONS: usize = 4;

/// A kd-tree over the projected features.
#[derive(Clone)]
pub(crate) struct KdIndex {
    /// The principal directions, `DIMS` rows of the features' width (orthonormal).
    basis: Vec<f32>,
    /// `basis · mean`, subtracted from every projection.
    offset: [f32; DIMS],
    tree: ImmutableKdTree<f32, u64, DIMS, 32>,
    checks: NonZeroUsize,
}

impl std::fmt::Debug for KdIndex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KdIndex").field("dims", &DIMS).field("checks", &self.checks).finish()
    }
}

impl KdIndex {
    /// The principal subspace of `features`, the tree over their projections.
    pub fn build(features: &Features, checks: usize, rng: &mut Rng) -> Result<Self> {
        let checks = NonZeroUsize::new(checks).ok_or_else(|| Error::Config("kdt checks must be at least 1".into()))?;
        let (k, w) = (features.len(), features.width());
        let mut mean = vec![0.0f64; w];
        for r in features.rows().chunks_exact(w) {
            mean.iter_mut().zip(r).for_each(|(m, &v)| *m += v as f64);
        }
        let mean: Vec<f32> = mean.iter().map(|m| (m / k as f64) as f32).collect();
        let basis = principal_subspace(features, &mean, rng);
        let offset: [f32; DIMS] = std::array::from_fn(|j| dot(&basis[j * w..(j + 1) * w], &mean) as f32);
        let points: Vec<[f32; DIMS]> =
            features.rows().chunks_exact(w).map(|r| project(&basis, &offset, r, w)).collect();
        let tree = ImmutableKdTree::new_from_slice(&points);
        Ok(Self { basis, offset, tree, checks })
    }

    /// The candidates' nearest by the model's distance.
    pub fn search(&self, features: &Features, q: &mut Query) -> Option<Neighbour> {
        let w = features.width();
        let p = project(&self.basis, &self.offset, &q.q, w);
        let mut best: Option<Candidate> = None;
        for c in self.tree.nearest_n::<SquaredEuclidean>(&p, self.checks) {
            let id = c.item as u32;
            let d = features.distance(q, id as usize);
            let cand = Candidate { distance: d, id };
            // (`Candidate` orders nearest first: greater is nearer.)
            if !d.is_nan() && best.is_none_or(|b| cand > b) {
                best = Some(cand);
            }
        }
        best.map(|b| Neighbour { index: b.id as usize, distance: b.distance })
    }
}

/// `basis · (x − mean)`.
fn project(basis: &[f32], offset: &[f32; DIMS], x: &[f32], w: usize) -> [f32; DIMS] {
    std::array::from_fn(|j| dot(&basis[j * w..(j + 1) * w], x) as f32 - offset[j])
}

/// An orthonormal basis (`DIMS` rows of the width) of the dominant subspace of the centred
/// features: `Q ← orth(Xᵀ X Q)` from a Gaussian `Q`, [`POWER_ITERATIONS`] times.
fn principal_subspace(features: &Features, mean: &[f32], rng: &mut Rng) -> Vec<f32> {
    let w = features.width();
    let mut q: Vec<f32> = (0..DIMS * w).map(|_| gaussian(rng) as f32).collect();
    orthonormalize(&mut q, w);
    let mut centred = vec![0.0f32; w];
    let mut next = vec![0.0f32; DIMS * w];
    for _ in 0..POWER_ITERATIONS {
        next.fill(0.0);
        for r in features.rows().chunks_exact(w) {
            centred.iter_mut().zip(r.iter().zip(mean)).for_each(|(c, (&v, &m))| *c = v - m);
            for j in 0..DIMS {
                // z_j = (x − μ)·q_j, then next_j += z_j (x − μ).
                let z = dot(&centred, &q[j * w..(j + 1) * w]) as f32;
                next[j * w..(j + 1) * w].iter_mut().zip(&centred).for_each(|(n, &c)| *n += z * c);
            }
        }
        std::mem::swap(&mut q, &mut next);
        orthonormalize(&mut q, w);
    }
    q
}

/// Modified Gram-Schmidt on the rows of `q` (each `w` long); a row that vanishes (a subspace
/// smaller than `DIMS`: fewer distinct features) is left zero, which projects everything to 0.
fn orthonormalize(q: &mut [f32], w: usize) {
    for j in 0..DIMS {
        let (done, rest) = q.split_at_mut(j * w);
        let row = &mut rest[..w];
        for i in 0..j {
            let b = &done[i * w..(i + 1) * w];
            let c = dot(row, b) as f32;
            row.iter_mut().zip(b).for_each(|(r, &v)| *r -= c * v);
        }
        let norm = dot(row, row).sqrt() as f32;
        let s = if norm > 1e-20 { 1.0 / norm } else { 0.0 };
        row.iter_mut().for_each(|r| *r *= s);
    }
}
