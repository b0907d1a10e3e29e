//! Frames a camera really delivers, in the middle of a sequence: all black, saturated, noise,
//! a frame of another size, a dropped frame. A frame without the object gives every patch a
//! failure status with the corners it had (the trackers' own, or `PatchTracks`' appearance
//! check's), a frame of another size a clear error that changes nothing, a dropped frame a
//! larger motion that is tracked; never NaN corners or a panic, and every patch tracks the
//! next good frames. For the patch trackers (single, pyramidal, stochastic and composite specs,
//! through `PatchTracks`) and the point tracker (`PointTracks`).
use regtrack::composite::PatchTracks;
use regtrack::geometry::mat3_from_rows;
use regtrack::points::{KltConfig, PointTracks};
use regtrack::synth::{uniform_noise, warp_image};
use regtrack::{Plane, Quad, TrackStatus};
use regtrack_e2e::{fixture, KINDS_OF_TRACKER};

/// The sequence: good frames (small known shifts of gravel.png's 240 × 200 crop) with the
/// adversarial ones between them. `None` marks where the truth is unknown.
fn frames() -> Vec<(&'static str, Plane, Option<f64>)> {
    let src = fixture("gravel.png");
    let crop = |dx: f64| {
        let g = mat3_from_rows([1.0, 0.0, dx - 100.0, 0.0, 1.0, -100.0, 0.0, 0.0, 1.0]);
        let full = warp_image(&src, &g);
        Plane::from_fn(240, 200, |x, y| full.at(x, y))
    };
    vec![
        ("good", crop(0.0), Some(0.0)),
        ("good", crop(1.0), Some(1.0)),
        ("black", Plane::from_fn(240, 200, |_, _| 0.0), None),
        ("good", crop(2.0), Some(2.0)),
        ("saturated", Plane::from_fn(240, 200, |_, _| 255.0), None),
        ("good", crop(3.0), Some(3.0)),
        ("noise", uniform_noise(240, 200, &mut 0x2545_f491_4f6c_dd1du64), None),
        ("good", crop(4.0), Some(4.0)),
        ("another size", Plane::from_fn(320, 240, |x, y| ((x * 7 + y * 3) % 255) as f32), None),
        ("good", crop(5.0), Some(5.0)),
        // Frames 6 and 7 were dropped.
        ("good", crop(8.0), Some(8.0)),
        ("good", crop(9.0), Some(9.0)),
    ]
}

/// Whether a frame shows the object.
fn without_object(what: &str) -> bool {
    matches!(what, "black" | "saturated" | "noise")
}

#[test]
fn patch_trackers_report_failures_and_resume() {
    for spec in KINDS_OF_TRACKER {
        let mut t = PatchTracks::new(spec.parse().unwrap_or_else(|e| panic!("{spec}: {e}"))).unwrap();
        let seq = frames();
        let last = seq.len() - 1;
        let boxes = [Quad::from_rect(40.0, 40.0, 60.0, 50.0), Quad::from_rect(130.0, 90.0, 60.0, 60.0)];
        let mut ids = Vec::new();
        let mut before = Vec::new();
        for (k, (what, frame, shift)) in seq.into_iter().enumerate() {
            let r = t.next_frame(frame);
            if k == 0 {
                r.unwrap();
                ids = boxes.iter().map(|b| t.add(b).unwrap()).collect();
                before = boxes.to_vec();
                continue;
            }
            if what == "another size" {
                let e = r.expect_err("a frame of another size is an error");
                assert!(e.to_string().contains("240x200"), "{spec}: {e}");
                for (&id, b) in ids.iter().zip(&before) {
                    assert_eq!(t.result(id).unwrap().corners, *b, "{spec}: the error changed a patch");
                }
                continue;
            }
            r.unwrap_or_else(|e| panic!("{spec} on the {what} frame: {e}"));
            for (j, (&id, b)) in ids.iter().zip(&boxes).enumerate() {
                let res = t.result(id).unwrap();
                assert!(res.corners.is_finite(), "{spec}, {what} frame {k}: {:?} with {}", res.status, res.corners);
                if without_object(what) {
                    assert!(
                        matches!(res.status, TrackStatus::Failed(_)),
                        "{spec}, patch {j} on the {what} frame {k}: {:?} at {}",
                        res.status,
                        res.corners
                    );
                    // (To rounding: a pyramid maps them through its levels and back.)
                    let moved = res.corners.alignment_error(&before[j]);
                    assert!(
                        moved < 1e-9,
                        "{spec}: {what}: {:?}: a failure keeps the corners it had ({moved} px off)",
                        res.status
                    );
                }
                if let Some(dx) = shift {
                    let truth = Quad(b.0.map(|c| c + glam::DVec2::new(dx, 0.0)));
                    let error = res.corners.alignment_error(&truth);
                    if k == last {
                        // Every patch tracks the last good frames.
                        assert!(
                            res.status.is_ok() && error < 1.0,
                            "{spec}, patch {j} at the end: {:?}, {error} px",
                            res.status
                        );
                    }
                    if !res.status.is_ok() {
                        // A patch lost on a good frame is put back, as a front end would.
                        t.set_corners(id, &truth).unwrap();
                    }
                }
                before[j] = t.result(id).unwrap().corners;
            }
        }
    }
}

#[test]
fn point_tracks_drop_what_they_lose_and_refuse_another_size() {
    let mut t = PointTracks::new(KltConfig::default()).unwrap();
    let mut first = true;
    for (what, frame, shift) in frames() {
        let r = t.next_frame(frame);
        if first {
            r.unwrap();
            t.detect(200, 7.0).unwrap();
            first = false;
            continue;
        }
        if what == "another size" {
            assert!(r.unwrap_err().to_string().contains("240x200"));
            continue;
        }
        r.unwrap_or_else(|e| panic!("the {what} frame: {e}"));
        for (_, res) in t.last_update() {
            assert!(!res.status.is_ok() || res.position.is_finite(), "{what}: {:?} at {}", res.status, res.position);
        }
        assert!(t.positions().iter().all(|p| p.is_finite()));
        if shift.is_some() && t.len() < 100 {
            t.detect(200 - t.len(), 7.0).unwrap();
        }
    }
    // After the last bad frames the tracks are alive again.
    assert!(t.len() >= 100, "{} points", t.len());
}
