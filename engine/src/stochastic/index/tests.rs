use super::*;
use crate::rng::{gaussian, seeded};

/// `k` random smooth-ish features of width `w` (a random walk, so that the models with
/// histograms see a spread of values), in 0..255.
fn random_rows(k: usize, w: usize, seed: u64) -> Vec<f32> {
    let mut rng = seeded(seed);
    (0..k)
        .flat_map(|_| {
            let mut v = 128.0;
            (0..w)
                .map(|_| {
                    v = (v + 20.0 * gaussian(&mut rng)).clamp(0.0, 255.0);
                    v as f32
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

fn features(kind: AmKind, k: usize, w: usize, seed: u64) -> Features {
    let mut am = Am::new(kind);
    am.params.bins = 8;
    Features::new(&am, w, random_rows(k, w, seed)).unwrap()
}

/// The brute-force answer with the `f64` model: `Am::distance(stored, query)`, or the kernels'
/// L2/L1 where those are the metric.
fn brute(f: &Features, q: &[f32]) -> usize {
    let q64: Vec<f64> = q.iter().map(|&v| v as f64).collect();
    let d = |i: usize| {
        let r: Vec<f64> = f.row(i).iter().map(|&v| v as f64).collect();
        match f.metric {
            Metric::L2 => r.iter().zip(&q64).map(|(a, b)| (a - b).powi(2)).sum(),
            Metric::L1 => r.iter().zip(&q64).map(|(a, b)| (a - b).abs()).sum(),
            Metric::Model => f.am.distance(&r, &q64),
        }
    };
    (0..f.len()).min_by(|&a, &b| d(a).total_cmp(&d(b))).unwrap()
}

/// A query near stored feature `i`: its values moved by N(0, 4²).
fn near(f: &Features, i: usize, seed: u64) -> Vec<f32> {
    let mut rng = seeded(seed);
    f.row(i).iter().map(|&v| v + 4.0 * gaussian(&mut rng) as f32).collect()
}

/// The exact scan finds the brute-force nearest under each kind of metric (L2, L1, the
/// model's own distance, asymmetric ones included).
#[test]
fn the_exact_scan_is_the_brute_force_minimum() {
    for kind in [AmKind::Ssd, AmKind::Sad, AmKind::Ncc, AmKind::Mi, AmKind::Ccre, AmKind::Ssim, AmKind::Scv] {
        let f = features(kind, 60, 37, 1);
        let mut q = Query::default();
        for s in 0..10 {
            let v = near(&f, (7 * s) % f.len(), s as u64);
            f.set_query(&mut q, &v);
            let got = Index::Exact.search(&f, &mut q, 0).unwrap();
            assert_eq!(got.index, brute(&f, &v), "{kind} query {s}");
        }
    }
}

/// Asked to check every stored feature, the k-means tree and the kd-tree are exact; so is GNN
/// when each node links to every other (one step sees everything).
#[test]
fn approximate_indexes_searching_everything_are_exact() {
    for kind in [AmKind::Ssd, AmKind::Sad, AmKind::Mi] {
        let f = features(kind, 150, 45, 2);
        let mut rng = seeded(9);
        let all = f.len();
        let indexes = [
            NnIndex::KMeans { branching: 4, iterations: 5, checks: all },
            NnIndex::KdTree { checks: all },
            NnIndex::Gnn { degree: all, steps: 3 },
        ];
        for kind_index in indexes {
            let index = Index::build(kind_index, &f, &mut rng, false).unwrap();
            let mut q = Query::default();
            for s in 0..12 {
                let v = near(&f, (11 * s) % all, 100 + s as u64);
                f.set_query(&mut q, &v);
                let want = Index::Exact.search(&f, &mut q, 0).unwrap();
                let got = index.search(&f, &mut q, (s * 5) % all).unwrap();
                assert_eq!(got, want, "{kind} {kind_index} query {s}");
            }
        }
    }
}

/// With a bounded number of checks the k-means tree still finds the stored feature a query
/// was made from, when the features are far apart (well-separated clusters).
#[test]
fn the_k_means_tree_descends_to_the_right_cluster() {
    let (k, w) = (400, 16);
    let mut rows = random_rows(k, w, 3);
    // Far-apart features: each offset by 1000 × its index in one coordinate.
    for i in 0..k {
        rows[i * w] += 1000.0 * i as f32;
    }
    let f = Features::new(&Am::new(AmKind::Ssd), w, rows).unwrap();
    let index =
        Index::build(NnIndex::KMeans { branching: 8, iterations: 11, checks: 8 }, &f, &mut seeded(4), false).unwrap();
    let mut q = Query::default();
    for i in (0..k).step_by(13) {
        f.set_query(&mut q, &near(&f, i, i as u64));
        assert_eq!(index.search(&f, &mut q, 0).unwrap().index, i);
    }
}

/// The greedy walk stops where no neighbour is nearer, and goes no farther than `steps`.
#[test]
fn the_graph_walk_is_greedy_and_bounded() {
    // Features on a line, 0, 1, 2, ...: each node's 2 nearest are its neighbours on the line.
    let k = 50;
    let rows: Vec<f32> = (0..k).map(|i| i as f32).collect();
    let f = Features::new(&Am::new(AmKind::Ssd), 1, rows).unwrap();
    let mut q = Query::default();
    f.set_query(&mut q, &[40.2]);
    let g = |steps| Index::build(NnIndex::Gnn { degree: 2, steps }, &f, &mut seeded(0), true).unwrap();
    assert_eq!(g(100).search(&f, &mut q, 3).unwrap().index, 40, "walks the whole way");
    assert_eq!(g(5).search(&f, &mut q, 3).unwrap().index, 8, "5 steps from 3");
    assert_eq!(g(0).search(&f, &mut q, 3).unwrap().index, 3, "no step");
}

#[test]
fn index_names_parse_and_parameters_are_checked() {
    for i in [NnIndex::Exact, NnIndex::KD_TREE, NnIndex::K_MEANS, NnIndex::GNN] {
        assert_eq!(i.to_string().parse::<NnIndex>().unwrap(), i);
    }
    assert_eq!(NnIndex::default(), NnIndex::K_MEANS, "the thesis's default (A.2.1)");
    assert!("flann".parse::<NnIndex>().unwrap_err().contains("exact, kdt, hkmt or gnn"));
    let bad = [
        (NnIndex::KdTree { checks: 0 }, "checks"),
        (NnIndex::KMeans { branching: 1, iterations: 11, checks: 32 }, "branching"),
        (NnIndex::KMeans { branching: 32, iterations: 0, checks: 32 }, "iterations"),
        (NnIndex::Gnn { degree: 0, steps: 10 }, "degree"),
    ];
    for (i, what) in bad {
        assert!(i.validate().unwrap_err().to_string().contains(what), "{i:?}");
    }
    assert!(Features::new(&Am::new(AmKind::Ssd), 3, vec![0.0; 7]).is_err(), "ragged rows");
}
