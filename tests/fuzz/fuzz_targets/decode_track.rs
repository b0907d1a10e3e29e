//! Image bytes decoded into a frame, then a tracker initialised on a fuzzed quad and updated on
//! a second frame (the first shifted by a fuzzed amount): a malformed image is an error, a bad
//! quad is an error, and an update reports corners that are finite, or a failure; never a panic
//! or NaN corners.
#![no_main]
use libfuzzer_sys::fuzz_target;
use regtrack::image::load_gray_from_memory;
use regtrack::{Frame, Plane, Quad, TrackStatus, TrackerBatch, TrackerConfig};

fuzz_target!(|data: &[u8]| {
    // 8 corner bytes and a shift byte, then the image.
    if data.len() < 10 {
        return;
    }
    let (head, bytes) = data.split_at(9);
    let Ok(plane) = load_gray_from_memory(bytes) else { return };
    let (w, h) = (plane.width(), plane.height());
    if w * h > 1 << 20 {
        return;
    }
    let q = Quad::from_flat(std::array::from_fn(|i| {
        let extent = if i % 2 == 0 { w } else { h } as f64;
        head[i] as f64 / 255.0 * (extent + 8.0) - 4.0
    }));
    let shift = head[8] as f32 / 32.0 - 4.0;
    let moved = Plane::from_fn(w, h, |x, y| plane.at(((x as f32 + shift).max(0.0) as usize).min(w - 1), y));
    let cfg = TrackerConfig { res_x: 10, res_y: 10, max_iters: 10, ..TrackerConfig::default() };
    let mut batch = TrackerBatch::new(cfg).expect("a valid configuration");
    let first = Frame::new(&plane, None);
    let Ok(id) = batch.add(&first, &q) else { return };
    if batch.update(&Frame::new(&moved, None)).is_err() {
        return;
    }
    let r = batch.result(id).expect("a live tracker");
    match r.status {
        TrackStatus::Failed(_) => {}
        _ => assert!(r.corners.is_finite(), "{:?} with corners {}", r.status, r.corners),
    }
});
