//! The batch engine: a batch of many trackers gives the same corners as the same trackers run
//! one by one; trackers can be added and removed between frames without growing the arena.
use regtrack::geometry::mat3_from_rows;
use regtrack::synth::warp_image;
use regtrack::{Error, Frame, Par, Plane, Quad, Tracker, TrackerBatch, TrackerConfig};
use regtrack_e2e::{fixture, frame};

/// Boxes of 30..70 px on a deterministic pseudo-random layout inside the central region.
fn boxes(n: usize, w: usize, h: usize) -> Vec<Quad> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n)
        .map(|_| {
            let (bw, bh) = (30.0 + 40.0 * next(), 30.0 + 40.0 * next());
            let x = 20.0 + (w as f64 - 40.0 - bw) * next();
            let y = 20.0 + (h as f64 - 40.0 - bh) * next();
            Quad::from_rect(x, y, bw, bh)
        })
        .collect()
}

fn moving_frames(src: &Plane) -> Vec<Frame> {
    let warps = [
        [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        [1.01, 0.005, -1.2, -0.004, 0.995, 0.8, 1e-5, -1e-5, 1.0],
        [0.99, -0.01, 1.5, 0.008, 1.012, -1.1, -2e-5, 1e-5, 1.0],
    ];
    warps.iter().map(|w| frame(&warp_image(src, &mat3_from_rows(*w)))).collect()
}

#[test]
fn a_batch_of_1000_equals_1000_single_trackers() {
    batch_equals_singles(TrackerConfig { res_x: 25, res_y: 25, ..Default::default() }, 1000);
}

/// Every search method, with Gauss-Newton and with Levenberg-Marquardt steps, and with the
/// photometric parameters of an illumination model (issue 5).
#[test]
fn a_batch_equals_single_trackers_for_every_search_method() {
    for sm in regtrack::SmKind::ALL {
        for lm in [false, true] {
            batch_equals_singles(TrackerConfig { sm, lm, res_x: 20, res_y: 20, ..Default::default() }, 200);
        }
        let ilm = Some(regtrack::IlmKind::Gb);
        batch_equals_singles(TrackerConfig { sm, ilm, res_x: 20, res_y: 20, ..Default::default() }, 100);
    }
}

fn batch_equals_singles(cfg: TrackerConfig, n: usize) {
    let src = fixture("gravel.png");
    let frames = moving_frames(&src);
    let quads = boxes(n, src.width(), src.height());

    let mut batch = TrackerBatch::new(cfg.clone()).unwrap();
    let ids: Vec<_> = quads.iter().map(|q| batch.add(&frames[0], q).unwrap()).collect();
    let mut singles: Vec<Tracker> = quads
        .iter()
        .map(|q| {
            let mut t = Tracker::new(TrackerConfig { par: Par::Seq, ..cfg.clone() }).unwrap();
            t.initialize(&frames[0], q).unwrap();
            t
        })
        .collect();
    let mut moved = 0;
    for f in &frames[1..] {
        batch.update(f).unwrap();
        for (t, (id, q)) in singles.iter_mut().zip(ids.iter().zip(&quads)) {
            let single = t.update(f).unwrap();
            let batched = batch.result(*id).unwrap();
            assert_eq!(single.status, batched.status);
            assert_eq!(single.iterations, batched.iterations);
            for (a, b) in single.corners.0.iter().zip(&batched.corners.0) {
                assert!(a.distance(*b) <= 1e-5, "tracker {id:?}: {a} vs {b}");
            }
            moved += usize::from(batched.corners.alignment_error(q) > 0.5);
        }
    }
    assert!(moved > n, "{} {}: the frames must actually move the trackers ({moved})", cfg.sm, cfg.lm);
}

#[test]
fn sequential_and_parallel_batches_agree_and_slots_are_recycled() {
    let src = fixture("brick.png");
    let frames = moving_frames(&src);
    let quads = boxes(64, src.width(), src.height());
    let cfg = TrackerConfig { res_x: 20, res_y: 20, ..Default::default() };
    let mut par = TrackerBatch::new(cfg.clone()).unwrap();
    let mut seq = TrackerBatch::new(TrackerConfig { par: Par::Seq, ..cfg }).unwrap();
    let ip: Vec<_> = quads.iter().map(|q| par.add(&frames[0], q).unwrap()).collect();
    let is: Vec<_> = quads.iter().map(|q| seq.add(&frames[0], q).unwrap()).collect();
    par.update(&frames[1]).unwrap();
    seq.update(&frames[1]).unwrap();
    for (a, b) in ip.iter().zip(&is) {
        assert_eq!(par.result(*a).unwrap(), seq.result(*b).unwrap());
    }
    // Remove every other tracker, then add as many new ones: the arena does not grow, the
    // survivors are unaffected, and stale ids are rejected.
    let cap = par.capacity();
    for id in ip.iter().step_by(2) {
        par.remove(*id).unwrap();
    }
    assert_eq!(par.len(), 32);
    assert!(matches!(par.result(ip[0]), Err(Error::UnknownTracker(_))));
    assert!(par.remove(ip[0]).is_err());
    let new_quads = boxes(32, src.width(), src.height());
    let fresh: Vec<_> = new_quads.iter().map(|q| par.add(&frames[1], q).unwrap()).collect();
    let mut reference = TrackerBatch::new(TrackerConfig { par: Par::Seq, ..par.config().clone() }).unwrap();
    let fresh_ref: Vec<_> = new_quads.iter().map(|q| reference.add(&frames[1], q).unwrap()).collect();
    assert_eq!(par.capacity(), cap);
    assert_eq!(par.len(), 64);
    par.update(&frames[2]).unwrap();
    seq.update(&frames[2]).unwrap();
    for (a, b) in ip.iter().zip(&is).skip(1).step_by(2) {
        assert_eq!(par.result(*a).unwrap(), seq.result(*b).unwrap());
    }
    reference.update(&frames[2]).unwrap();
    for (a, b) in fresh.iter().zip(&fresh_ref) {
        assert_eq!(par.result(*a).unwrap(), reference.result(*b).unwrap(), "a recycled slot behaves like a new one");
    }
    assert_eq!(par.ids().count(), 64);
}
