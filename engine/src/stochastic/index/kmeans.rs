//! The hierarchical k-means tree (thesis §4.2.1.1, A.2.1; FLANN's KMeans index [161-163], the
//! thesis's default index): each node splits its features into `branching` clusters by Lloyd's
//! algorithm (random initial centres, `iterations` rounds, L2 on the features) until a node
//! holds at most `branching` features; a query descends to the nearest centre, queues the other
//! branches by their centres' distance, and goes on from the nearest queued branch until
//! `checks` stored features have been compared (best-bin-first).
//!
//! Centres are the clusters' mean features, which for every model here is a mean patch; the
//! search compares the query with them by the model's distance.
use regtrack_kernels::nearest::sq_dist_rows;

use super::{Candidate, Features, Neighbour, Query};
use crate::rng::{below, Rng};

/// A node: the centres of its children and the children, or a leaf's features.
#[derive(Clone, Debug)]
enum Node {
    Inner { centres: Vec<f32>, children: Vec<u32> },
    Leaf { items: Vec<u32> },
}

/// A hierarchical k-means tree over the stored features.
#[derive(Clone, Debug)]
pub(crate) struct KMeansTree {
    nodes: Vec<Node>,
    checks: usize,
}

impl KMeansTree {
    /// Builds the tree (node 0 is the root).
    pub fn build(features: &Features, branching: usize, iterations: usize, checks: usize, rng: &mut Rng) -> Self {
        let mut t = Self { nodes: Vec::new(), checks };
        let all: Vec<u32> = (0..features.len() as u32).collect();
        t.split(features, all, branching, iterations, rng);
        t
    }

    /// Adds the node of `items` (and its subtree); returns its index.
    fn split(
        &mut self,
        features: &Features,
        items: Vec<u32>,
        branching: usize,
        iterations: usize,
        rng: &mut Rng,
    ) -> u32 {
        let at = self.nodes.len() as u32;
        if items.len() <= branching {
            self.nodes.push(Node::Leaf { items });
            return at;
        }
        let (centres, clusters) = kmeans(features, &items, branching, iterations, rng);
        let (centres, clusters): (Vec<&[f32]>, Vec<Vec<u32>>) =
            centres.chunks_exact(features.width()).zip(clusters).filter(|(_, c)| !c.is_empty()).unzip();
        if clusters.len() < 2 {
            // Identical features: no split separates them.
            self.nodes.push(Node::Leaf { items });
            return at;
        }
        let centres = centres.concat();
        self.nodes.push(Node::Inner { centres, children: Vec::new() });
        let children: Vec<u32> =
            clusters.into_iter().map(|c| self.split(features, c, branching, iterations, rng)).collect();
        if let Node::Inner { children: ch, .. } = &mut self.nodes[at as usize] {
            *ch = children;
        }
        at
    }

    /// Best-bin-first search.
    pub fn search(&self, features: &Features, q: &mut Query) -> Option<Neighbour> {
        let mut heap = std::mem::take(&mut q.heap);
        let mut dist = std::mem::take(&mut q.dist);
        heap.clear();
        heap.push(Candidate { distance: f32::NEG_INFINITY, id: 0 });
        let (mut checked, mut best): (usize, Option<Candidate>) = (0, None);
        while let Some(Candidate { id, .. }) = heap.pop() {
            if checked >= self.checks && best.is_some() {
                break;
            }
            let mut node = id;
            loop {
                match &self.nodes[node as usize] {
                    Node::Leaf { items } => {
                        for &i in items {
                            let c = Candidate { distance: features.distance(q, i as usize), id: i };
                            if !c.distance.is_nan() && best.is_none_or(|b| c > b) {
                                best = Some(c);
                            }
                        }
                        checked += items.len();
                        break;
                    }
                    Node::Inner { centres, children } => {
                        dist.resize(children.len(), 0.0);
                        features.scan(q, centres, &mut dist);
                        let nearest = super::argmin(&dist).map_or(0, |(k, _)| k);
                        for (k, (&child, &d)) in children.iter().zip(dist.iter()).enumerate() {
                            if k != nearest && !d.is_nan() {
                                heap.push(Candidate { distance: d, id: child });
                            }
                        }
                        node = children[nearest];
                    }
                }
            }
        }
        q.heap = heap;
        q.dist = dist;
        best.map(|b| Neighbour { index: b.id as usize, distance: b.distance })
    }
}

/// Lloyd's algorithm on `items` with `k` centres drawn at random among them: the centres (`k`
/// rows) and each cluster's items (some may be empty).
fn kmeans(features: &Features, items: &[u32], k: usize, iterations: usize, rng: &mut Rng) -> (Vec<f32>, Vec<Vec<u32>>) {
    let w = features.width();
    // k distinct items (a partial Fisher-Yates shuffle).
    let mut order = items.to_vec();
    for i in 0..k {
        let j = i + below(rng, order.len() - i);
        order.swap(i, j);
    }
    let mut centres: Vec<f32> = order[..k].iter().flat_map(|&i| features.row(i as usize).iter().copied()).collect();
    let mut assignment = vec![0usize; items.len()];
    let mut dist = vec![0.0f32; k];
    let mut sums = vec![0.0f64; k * w];
    let mut counts = vec![0usize; k];
    for round in 0..=iterations {
        let mut changed = false;
        for (a, &i) in assignment.iter_mut().zip(items) {
            sq_dist_rows(features.row(i as usize), &centres, &mut dist);
            let c = super::argmin(&dist).map_or(0, |(c, _)| c);
            changed |= *a != c;
            *a = c;
        }
        if round == iterations || (round > 0 && !changed) {
            break;
        }
        sums.fill(0.0);
        counts.fill(0);
        for (&a, &i) in assignment.iter().zip(items) {
            counts[a] += 1;
            sums[a * w..(a + 1) * w].iter_mut().zip(features.row(i as usize)).for_each(|(s, &v)| *s += v as f64);
        }
        // An empty cluster keeps its centre.
        for c in (0..k).filter(|&c| counts[c] > 0) {
            let n = counts[c] as f64;
            centres[c * w..(c + 1) * w]
                .iter_mut()
                .zip(&sums[c * w..(c + 1) * w])
                .for_each(|(m, s)| *m = (s / n) as f32);
        }
    }
    let mut clusters = vec![Vec::new(); k];
    for (&a, &i) in assignment.iter().zip(items) {
        clusters[a].push(i);
    }
    (centres, clusters)
}
