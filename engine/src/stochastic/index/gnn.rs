//! Graph nearest-neighbour search (thesis §4.2.1.1, A.2.1 [164]; MTF's GNN): every sample is
//! linked to its `degree` nearest samples (exact, by brute force in L2 on the features), and a
//! query walks the graph greedily, moving to the neighbour nearest to it while one is nearer
//! than where it stands, for at most `steps` moves. The thesis's tracking adaptation starts
//! the walk at the previous frame's nearest neighbour, not at a random node.
use rayon::prelude::*;
use regtrack_kernels::nearest::sq_dist_rows;

use super::{Candidate, Features, Neighbour, Query};

/// The kNN graph and the walk's length.
#[derive(Clone, Debug)]
pub(crate) struct Graph {
    /// `degree` neighbours per sample, nearest first.
    neighbours: Vec<u32>,
    degree: usize,
    steps: usize,
}

impl Graph {
    /// The exact kNN graph of `features` (`degree` capped at the samples less one), its rows
    /// computed in parallel when `parallel`.
    pub fn build(features: &Features, degree: usize, steps: usize, parallel: bool) -> Self {
        let k = features.len();
        let degree = degree.min(k.saturating_sub(1)).max(1);
        let row = |i: usize, dist: &mut Vec<f32>, out: &mut [u32]| {
            dist.resize(k, 0.0);
            sq_dist_rows(features.row(i), features.rows(), dist);
            dist[i] = f32::INFINITY;
            let mut order: Vec<u32> = (0..k as u32).collect();
            let by = |a: &u32, b: &u32| dist[*a as usize].total_cmp(&dist[*b as usize]).then(a.cmp(b));
            if degree < k {
                order.select_nth_unstable_by(degree - 1, by);
                order.truncate(degree);
            }
            order.sort_unstable_by(by);
            out.copy_from_slice(&order[..degree]);
        };
        let mut neighbours = vec![0u32; k * degree];
        if parallel {
            neighbours.par_chunks_mut(degree).enumerate().for_each_init(Vec::new, |d, (i, out)| row(i, d, out));
        } else {
            let mut d = Vec::new();
            neighbours.chunks_mut(degree).enumerate().for_each(|(i, out)| row(i, &mut d, out));
        }
        Self { neighbours, degree, steps }
    }

    /// The greedy walk from `start`.
    pub fn search(&self, features: &Features, q: &mut Query, start: usize) -> Option<Neighbour> {
        let start = if start < features.len() { start } else { 0 };
        let mut at = Candidate { distance: features.distance(q, start), id: start as u32 };
        for _ in 0..self.steps {
            let mut next = at;
            let row = &self.neighbours[at.id as usize * self.degree..(at.id as usize + 1) * self.degree];
            for &j in row {
                let c = Candidate { distance: features.distance(q, j as usize), id: j };
                // (`Candidate` orders nearest first: greater is nearer.)
                if !c.distance.is_nan() && c > next {
                    next = c;
                }
            }
            if next.id == at.id {
                break;
            }
            at = next;
        }
        Some(Neighbour { index: at.id as usize, distance: at.distance })
    }
}
