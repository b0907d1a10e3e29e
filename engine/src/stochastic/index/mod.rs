//! Nearest-neighbour indexes over the stored distance features of the NN search method (thesis
//! §4.2.1.1, A.2.1; spec `search-methods.md` §4.2): the exact scan, the oracle the others are
//! measured against; a kd-tree over the features' principal subspace with exact re-ranking
//! ([`kdtree`]); a hierarchical k-means tree ([`kmeans`]); and a kNN-graph walk started at
//! the previous frame's neighbour (GNN, [`gnn`]).
//!
//! The distance is the appearance model's ([`Am::distance`]): squared L2 for SSD, ZNCC and NCC
//! (NCC's unit features rank by L2 exactly as by `−D(I*)·D(I_c)`), L1 for SAD, and the model
//! itself (`−f`) for the others, which only the exact scan, the k-means tree and GNN need to
//! be told apart by. The approximate indexes are **built** in the L2 space of the features
//! (a principal subspace, cluster means and kNN graphs are defined there, and the models'
//! features are their patches) and **searched** with the model's distance; their recall against
//! the exact scan under that distance is what `stochastic::nn`'s tests and `bench nn_fps`
//! report.
mod gnn;
mod kdtree;
mod kmeans;

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::fmt;
use std::str::FromStr;

use regtrack_kernels::nearest::{abs_dist_rows, sq_dist_rows};

use crate::am::{Am, AmKind};
use crate::error::{Error, Result};
use crate::rng::Rng;

/// Which index the NN search method looks its samples up in, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NnIndex {
    /// Every stored feature compared with the query (SIMD scan): exact.
    Exact,
    /// A kd-tree (kiddo) over the features projected on their 12 principal directions; its
    /// `checks` nearest there are re-ranked by the model's distance.
    KdTree {
        /// Candidates re-ranked exactly.
        checks: usize,
    },
    /// A hierarchical k-means tree: `branching` clusters per node, `iterations` of Lloyd's
    /// algorithm, searched best-bin-first until `checks` stored features have been compared.
    KMeans {
        /// Clusters per node (FLANN's default 32).
        branching: usize,
        /// k-means iterations per node (FLANN's default 11).
        iterations: usize,
        /// Stored features compared per query.
        checks: usize,
    },
    /// A graph of each sample's `degree` nearest samples, walked greedily from the previous
    /// frame's neighbour for at most `steps` moves (MTF's GNN: degree 250, 10 steps).
    Gnn {
        /// Neighbours per node.
        degree: usize,
        /// Greedy moves per query.
        steps: usize,
    },
}

impl NnIndex {
    /// The kd-tree with its default checks.
    pub const KD_TREE: NnIndex = NnIndex::KdTree { checks: 16 };
    /// The k-means tree with FLANN's construction defaults and this engine's default checks.
    pub const K_MEANS: NnIndex = NnIndex::KMeans { branching: 32, iterations: 11, checks: 64 };
    /// GNN with MTF's defaults.
    pub const GNN: NnIndex = NnIndex::Gnn { degree: 250, steps: 10 };

    /// The index's short name (`exact`, `kdt`, `hkmt`, `gnn`).
    pub fn name(&self) -> &'static str {
        match self {
            NnIndex::Exact => "exact",
            NnIndex::KdTree { .. } => "kdt",
            NnIndex::KMeans { .. } => "hkmt",
            NnIndex::Gnn { .. } => "gnn",
        }
    }

    /// Checks the parameters' ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str| Err(Error::Config(format!("nn index {}: {what}", self.name())));
        match *self {
            NnIndex::Exact => Ok(()),
            NnIndex::KdTree { checks: 0 } => bad("checks must be at least 1"),
            NnIndex::KMeans { branching: 0 | 1, .. } => bad("branching must be at least 2"),
            NnIndex::KMeans { iterations: 0, .. } => bad("iterations must be at least 1"),
            NnIndex::KMeans { checks: 0, .. } => bad("checks must be at least 1"),
            NnIndex::Gnn { degree: 0, .. } => bad("degree must be at least 1"),
            _ => Ok(()),
        }
    }
}

impl Default for NnIndex {
    /// The k-means tree, the thesis's default (A.2.1).
    fn default() -> Self {
        NnIndex::K_MEANS
    }
}

impl fmt::Display for NnIndex {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for NnIndex {
    type Err = String;
    /// `exact`, `kdt`, `hkmt` or `gnn`, with their default parameters.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "exact" => Ok(NnIndex::Exact),
            "kdt" | "kd-tree" => Ok(NnIndex::KD_TREE),
            "hkmt" | "k-means" => Ok(NnIndex::K_MEANS),
            "gnn" => Ok(NnIndex::GNN),
            other => Err(format!("unknown nn index '{other}' (expected exact, kdt, hkmt or gnn)")),
        }
    }
}

/// How two features are compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Metric {
    /// Squared Euclidean distance (SIMD).
    L2,
    /// Sum of absolute differences (SIMD).
    L1,
    /// The model's own `Am::distance`.
    Model,
}

/// The stored features: one row of `width` values per sample, and how they compare.
#[derive(Clone, Debug)]
pub(crate) struct Features {
    width: usize,
    rows: Vec<f32>,
    metric: Metric,
    am: Am,
}

impl Features {
    /// `rows` (each `width` long) compared as `am` compares its features.
    pub fn new(am: &Am, width: usize, rows: Vec<f32>) -> Result<Self> {
        if width == 0 || rows.is_empty() || !rows.len().is_multiple_of(width) {
            return Err(Error::Config(format!("{} stored values are not rows of {width}", rows.len())));
        }
        let metric = match am.kind {
            AmKind::Ssd | AmKind::Zncc | AmKind::Ncc => Metric::L2,
            AmKind::Sad => Metric::L1,
            _ => Metric::Model,
        };
        Ok(Self { width, rows, metric, am: *am })
    }

    /// Number of stored features.
    pub fn len(&self) -> usize {
        self.rows.len() / self.width
    }

    /// Values per feature.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Feature `i`.
    pub fn row(&self, i: usize) -> &[f32] {
        &self.rows[i * self.width..(i + 1) * self.width]
    }

    /// Every feature, one after the other.
    pub fn rows(&self) -> &[f32] {
        &self.rows
    }

    /// Takes `v` as `q`'s feature (and its `f64` copy where the model's distance needs one).
    pub fn set_query(&self, q: &mut Query, v: &[f32]) {
        q.q.clear();
        q.q.extend_from_slice(v);
        q.q64.clear();
        if self.metric == Metric::Model {
            q.q64.extend(v.iter().map(|&x| x as f64));
        }
    }

    /// The distances of the query to the consecutive features in `rows` (stored features or
    /// cluster centres: the reference side of an asymmetric model), into `out`.
    fn scan(&self, q: &mut Query, rows: &[f32], out: &mut [f32]) {
        match self.metric {
            Metric::L2 => sq_dist_rows(&q.q, rows, out),
            Metric::L1 => abs_dist_rows(&q.q, rows, out),
            Metric::Model => {
                for (o, r) in out.iter_mut().zip(rows.chunks_exact(self.width)) {
                    q.row64.clear();
                    q.row64.extend(r.iter().map(|&v| v as f64));
                    let d = self.am.distance(&q.row64, &q.q64);
                    *o = if d.is_nan() { f32::INFINITY } else { d as f32 };
                }
            }
        }
    }

    /// The distance of the query to stored feature `i`.
    fn distance(&self, q: &mut Query, i: usize) -> f32 {
        let mut d = [0.0];
        let (a, b) = (i * self.width, (i + 1) * self.width);
        // (The row is borrowed from `self`, the scratch from `q`: no copy.)
        self.scan(q, &self.rows[a..b], &mut d);
        d[0]
    }
}

/// A query and the scratch of its search (grown once, then reused).
#[derive(Clone, Debug, Default)]
pub(crate) struct Query {
    /// The query's feature.
    pub q: Vec<f32>,
    q64: Vec<f64>,
    row64: Vec<f64>,
    dist: Vec<f32>,
    heap: BinaryHeap<Candidate>,
}

/// A stored feature (or a tree node) and its distance to the query, ordered nearest first in
/// a [`BinaryHeap`].
#[derive(Clone, Copy, Debug)]
struct Candidate {
    distance: f32,
    id: u32,
}

impl PartialEq for Candidate {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Candidate {
    /// Reversed, so that the max-heap pops the nearest; ties by id.
    fn cmp(&self, o: &Self) -> Ordering {
        o.distance.total_cmp(&self.distance).then(o.id.cmp(&self.id))
    }
}

/// A search's answer: the nearest stored feature found and its distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// The sample's index.
    pub index: usize,
    /// Its distance to the query (the model's).
    pub distance: f32,
}

/// A built index over [`Features`] (the kd-tree boxed: kiddo's tree is large).
#[derive(Clone, Debug)]
pub(crate) enum Index {
    Exact,
    KdTree(Box<kdtree::KdIndex>),
    KMeans(kmeans::KMeansTree),
    Gnn(gnn::Graph),
}

impl Index {
    /// Builds `kind` over `features` (`rng` for the random choices of the k-means and the
    /// principal subspace, `parallel` to spread the construction over rayon's threads).
    pub fn build(kind: NnIndex, features: &Features, rng: &mut Rng, parallel: bool) -> Result<Self> {
        kind.validate()?;
        Ok(match kind {
            NnIndex::Exact => Index::Exact,
            NnIndex::KdTree { checks } => Index::KdTree(Box::new(kdtree::KdIndex::build(features, checks, rng)?)),
            NnIndex::KMeans { branching, iterations, checks } => {
                Index::KMeans(kmeans::KMeansTree::build(features, branching, iterations, checks, rng))
            }
            NnIndex::Gnn { degree, steps } => Index::Gnn(gnn::Graph::build(features, degree, steps, parallel)),
        })
    }

    /// The nearest stored feature to `q`'s found by the index; GNN starts at `start` (the
    /// previous frame's neighbour). `None` when no distance is finite.
    pub fn search(&self, features: &Features, q: &mut Query, start: usize) -> Option<Neighbour> {
        let best = match self {
            Index::Exact => exact(features, q),
            Index::KdTree(t) => t.search(features, q),
            Index::KMeans(t) => t.search(features, q),
            Index::Gnn(g) => g.search(features, q, start),
        };
        best.filter(|n| n.distance.is_finite())
    }
}

/// The exact scan: every stored feature's distance, the smallest (the first of equals).
fn exact(features: &Features, q: &mut Query) -> Option<Neighbour> {
    let mut dist = std::mem::take(&mut q.dist);
    dist.resize(features.len(), 0.0);
    features.scan(q, &features.rows, &mut dist);
    let best = argmin(&dist).map(|(index, distance)| Neighbour { index, distance });
    q.dist = dist;
    best
}

/// The smallest value's index and value (NaN never wins; the first of equals).
fn argmin(d: &[f32]) -> Option<(usize, f32)> {
    d.iter().copied().enumerate().filter(|(_, v)| !v.is_nan()).min_by(|a, b| a.1.total_cmp(&b.1))
}

#[cfg(test)]
mod tests;
