//! Property tests (proptest, seeded by proptest's own RNG, each case reported with its minimal
//! failing input): the SSMs' group laws over random parameters for every SSM, the estimators
//! exact on noise-free data and blind to the order of the points, the spec grammar's print /
//! parse round trip, and a batch's add / remove / update sequences against a model of its ids.
use glam::{DMat3, DVec2};
use proptest::prelude::*;
use regtrack::geometry::project;
use regtrack::ssm::estimate::fit;
use regtrack::ssm::{Ssm, SsmKind, MAX_DOF};
use regtrack::{Error, Frame, Plane, Quad, Spec, TrackerBatch, TrackerConfig, TrackerId};

/// Parameters of `kind` of moderate size (warps of tens of percent; CBH corner moves of
/// ±0.15 of the unit square).
fn params(kind: SsmKind) -> impl Strategy<Value = [f64; MAX_DOF]> {
    proptest::collection::vec(-0.15f64..0.15, kind.dof()).prop_map(|v| {
        let mut p = [0.0; MAX_DOF];
        p[..v.len()].copy_from_slice(&v);
        p
    })
}

fn kinds() -> impl Strategy<Value = SsmKind> {
    proptest::sample::select(SsmKind::ALL.to_vec())
}

/// The template frame's points every law is checked on: the unit square's corners and centre
/// and two points beyond it.
const POINTS: [DVec2; 7] = [
    DVec2::new(-0.5, -0.5),
    DVec2::new(0.5, -0.5),
    DVec2::new(0.5, 0.5),
    DVec2::new(-0.5, 0.5),
    DVec2::new(0.0, 0.0),
    DVec2::new(0.8, -0.3),
    DVec2::new(-0.7, 0.9),
];

fn close(a: DVec2, b: DVec2, tol: f64) -> bool {
    (a - b).length() <= tol
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Identity, composition, inversion and normalisation (thesis Eq. 4.19-4.20) for every SSM.
    #[test]
    fn ssm_group_laws((kind, p1, p2) in kinds().prop_flat_map(|k| (Just(k), params(k), params(k)))) {
        let ssm = Ssm::unit(kind);
        let id = ssm.identity();
        let dof = kind.dof();
        // The identity warps nothing; composing with it changes nothing.
        prop_assert!(ssm.matrix(&id).unwrap().abs_diff_eq(DMat3::IDENTITY, 1e-12));
        for x in POINTS {
            prop_assert!(close(ssm.warp_point(&id, x).unwrap(), x, 1e-12));
        }
        let w = |p: &[f64], x: DVec2| ssm.warp_point(p, x).unwrap();
        for q in [ssm.compose(&p1, &id).unwrap(), ssm.compose(&id, &p1).unwrap()] {
            for x in POINTS {
                prop_assert!(close(w(&q, x), w(&p1, x), 1e-9), "{kind}: p o id at {x}");
            }
        }
        // w(x, p12) = w(w(x, p1), p2).
        let p12 = ssm.compose(&p1, &p2).unwrap();
        for x in POINTS {
            prop_assert!(close(w(&p12, x), w(&p2, w(&p1, x)), 1e-9), "{kind}: composition at {x}");
        }
        // w(w(x, p), p⁻¹) = x, and p o p⁻¹ is the identity.
        let inv = ssm.invert(&p1).unwrap();
        for x in POINTS {
            prop_assert!(close(w(&inv, w(&p1, x)), x, 1e-9), "{kind}: inverse at {x}");
        }
        let back = ssm.compose(&p1, &inv).unwrap();
        prop_assert!(back[..dof].iter().all(|v| v.abs() < 1e-9), "{kind}: p o p^-1 = {back:?}");
        // Parameters and matrices round-trip; normalising is idempotent and keeps the warp.
        let g = ssm.matrix(&p1).unwrap();
        let again = ssm.params(&g).unwrap();
        prop_assert!((0..dof).all(|j| (again[j] - p1[j]).abs() < 1e-9), "{kind}: {again:?} vs {p1:?}");
        let n = ssm.normalize(&(g * 3.7)).unwrap();
        prop_assert!(ssm.normalize(&n).unwrap().abs_diff_eq(n, 1e-12));
        for x in POINTS {
            prop_assert!(close(project(&n, x), project(&g, x), 1e-9), "{kind}: normalising moved {x}");
        }
    }

    /// Each SSM's estimator recovers a warp of its own group exactly from noise-free
    /// correspondences, whatever their order.
    #[test]
    fn estimators_are_exact_and_ignore_the_order(
        (kind, p) in kinds().prop_flat_map(|k| (Just(k), params(k))),
        rot in 0usize..20,
    ) {
        let ssm = Ssm::unit(kind);
        let g = ssm.matrix(&p).unwrap();
        let src: Vec<DVec2> = (0..20).map(|i| {
            let t = i as f64 * 0.7;
            DVec2::new(0.9 * (1.3 * t).sin(), 0.8 * (0.9 * t + 0.4).cos())
        }).collect();
        let dst: Vec<DVec2> = src.iter().map(|&x| project(&g, x)).collect();
        // CBH's estimator is the homography's (its parameters are the corners' moves).
        let est = if kind == SsmKind::Cbh { SsmKind::Homography } else { kind };
        let h = fit(est, &src, &dst).unwrap();
        for &x in &src {
            prop_assert!(close(project(&h, x), project(&g, x), 1e-8), "{kind}: fit off at {x}");
        }
        let (mut s2, mut d2) = (src.clone(), dst.clone());
        s2.rotate_left(rot);
        d2.rotate_left(rot);
        s2.swap(0, 7);
        d2.swap(0, 7);
        let h2 = fit(est, &s2, &d2).unwrap();
        for &x in &src {
            prop_assert!(close(project(&h2, x), project(&h, x), 1e-8), "{kind}: the order changed the fit");
        }
    }

    /// A template tracker's spec prints in its canonical form and parses back to itself.
    #[test]
    fn tracker_specs_round_trip(
        sm in proptest::sample::select(vec!["iclk", "fclk", "falk", "ialk", "esm"]),
        am in proptest::sample::select(vec!["ssd", "ncc", "zncc", "ssim", "mi", "ccre", "scv", "ssd+ncc", "ncc+mi"]),
        ssm in proptest::sample::select(SsmKind::ALL.to_vec()),
        lm in any::<bool>(),
        res in proptest::option::of(10usize..80),
        iters in proptest::option::of(1u32..60),
        epsilon in proptest::option::of(1e-6f64..1e-2),
        pyramid in proptest::option::of(2usize..4),
    ) {
        let mut s = format!("{sm}/{am}/{ssm}");
        if lm { s.push_str(",lm"); }
        if let Some(r) = res { s.push_str(&format!(",res={r}")); }
        if let Some(i) = iters { s.push_str(&format!(",max-iters={i}")); }
        if let Some(e) = epsilon { s.push_str(&format!(",epsilon={e}")); }
        if let Some(p) = pyramid { s.push_str(&format!(",pyramid={p}")); }
        round_trip(&s, true)?;
    }

    /// The same for composites: grids, cascades, parallel trackers and the presets.
    #[test]
    fn composite_specs_round_trip(
        est in proptest::sample::select(vec!["ransac", "lms", "lmeds", "ls"]),
        cells in 3usize..12,
        patch in (5usize..20).prop_map(|k| 2 * k + 1),
        second in proptest::sample::select(vec!["esm/ncc", "iclk/ssd", "fclk/zncc/affine"]),
        reject in proptest::option::of(5u32..30),
        preset in proptest::sample::select(vec!["lmes", "rklt", "lmes,spi"]),
    ) {
        let grid = format!("grid/affine,est={est},grid={cells}x{cells},patch={patch}");
        let cascade = match reject {
            Some(r) => format!("({grid} + {second}),reject={r}"),
            None => format!("{grid} + {second}"),
        };
        for s in [grid.as_str(), cascade.as_str(), preset, &format!("(iclk/ssd | {second}),combine=median")] {
            round_trip(s, false)?;
        }
    }
}

/// `s` prints canonically, and the canonical string parses to the same tracker and prints the
/// same; a spec the grammar refuses is an error unless `may_refuse` (some option combinations
/// do not work: the case is then discarded, and proptest fails a test that discards too many).
fn round_trip(s: &str, may_refuse: bool) -> Result<(), TestCaseError> {
    let spec = match s.parse::<Spec>() {
        Ok(spec) => spec,
        Err(_) if may_refuse => return Err(TestCaseError::reject(format!("{s} is refused"))),
        Err(e) => return Err(TestCaseError::fail(format!("{s}: {e}"))),
    };
    let printed = spec.to_string();
    let again: Spec = printed.parse().map_err(|e| TestCaseError::fail(format!("{s} -> {printed}: {e}")))?;
    prop_assert_eq!(&again, &spec, "{} -> {}", s, printed);
    prop_assert_eq!(again.to_string(), printed);
    Ok(())
}

/// What a batch is asked to do.
#[derive(Clone, Debug)]
enum Op {
    /// Add a tracker on box `0..4` of the current frame.
    Add(usize),
    /// Remove the `k`-th live tracker (modulo their number).
    Remove(usize),
    /// Remove a tracker that was already removed (if any).
    RemoveStale,
    /// Track into the next frame.
    Update,
}

fn ops() -> impl Strategy<Value = Vec<Op>> {
    proptest::collection::vec(
        prop_oneof![
            3 => (0usize..4).prop_map(Op::Add),
            2 => (0usize..8).prop_map(Op::Remove),
            1 => Just(Op::RemoveStale),
            2 => Just(Op::Update),
        ],
        1..24,
    )
}

/// A smooth texture moved by `dx` pixels.
fn texture(dx: f32) -> Frame {
    let p = Plane::from_fn(160, 120, move |x, y| {
        let (x, y) = (x as f32 - dx, y as f32);
        128.0 + 50.0 * ((x * 0.19).sin() * (y * 0.23).cos() + (0.11 * (x + 2.0 * y)).sin())
    });
    Frame::new(&p, None)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Any sequence of adds, removes and updates leaves the batch holding exactly the model's
    /// trackers, refusing stale ids, and tracking each live tracker to where its box moved.
    #[test]
    fn batch_operations_match_a_model(ops in ops()) {
        let cfg = TrackerConfig { res_x: 12, res_y: 12, ..TrackerConfig::default() };
        let mut batch = TrackerBatch::new(cfg).unwrap();
        let boxes = [(20.0, 20.0), (70.0, 25.0), (30.0, 60.0), (90.0, 70.0)];
        let mut shift = 0.0f32;
        let mut frame = texture(shift);
        // The model: live ids with the box each started on and the shift it started at.
        let mut live: Vec<(TrackerId, usize, f32)> = Vec::new();
        let mut removed: Vec<TrackerId> = Vec::new();
        for op in ops {
            match op {
                Op::Add(b) => {
                    let (x, y) = boxes[b];
                    let id = batch.add(&frame, &Quad::from_rect(x, y, 36.0, 30.0)).unwrap();
                    prop_assert!(!live.iter().any(|l| l.0 == id) && !removed.contains(&id), "ids are never reused");
                    live.push((id, b, shift));
                }
                Op::Remove(k) if !live.is_empty() => {
                    let (id, _, _) = live.remove(k % live.len());
                    batch.remove(id).unwrap();
                    removed.push(id);
                }
                Op::Remove(_) => {}
                Op::RemoveStale => {
                    if let Some(&id) = removed.last() {
                        prop_assert!(matches!(batch.remove(id), Err(Error::UnknownTracker(_))));
                        prop_assert!(matches!(batch.result(id), Err(Error::UnknownTracker(_))));
                    }
                }
                Op::Update => {
                    shift += 1.5;
                    frame = texture(shift);
                    batch.update(&frame).unwrap();
                }
            }
            let mut want: Vec<TrackerId> = live.iter().map(|l| l.0).collect();
            let mut got: Vec<TrackerId> = batch.ids().collect();
            want.sort_by_key(|i| i.to_string());
            got.sort_by_key(|i| i.to_string());
            prop_assert_eq!(&got, &want);
            prop_assert_eq!(batch.len(), live.len());
            for &(id, b, start) in &live {
                let r = batch.result(id).unwrap();
                let (x, y) = boxes[b];
                let truth = Quad::from_rect(x + (shift - start) as f64, y, 36.0, 30.0);
                prop_assert!(r.status.is_ok(), "{id}: {:?}", r.status);
                prop_assert!(r.corners.alignment_error(&truth) < 0.05, "{id}: {} off", r.corners.alignment_error(&truth));
            }
        }
    }
}
