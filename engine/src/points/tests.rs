use super::*;
use crate::geometry::{mat3_from_rows, project};
use crate::image::load_gray;
use crate::image::Plane;
use crate::synth::warp_image;

fn fixture(name: &str) -> Plane {
    load_gray(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/images").join(name)).unwrap()
}

/// `warp_image(src, g)` shows at `x` what `src` has at `g⁻¹ x`?  The tests only need the flow
/// of a point, which this computes from the synthetic frame's own definition.
fn flow(g: &glam::DMat3, p: DVec2) -> DVec2 {
    project(g, p)
}

fn warped_pair(g: [f64; 9]) -> (Plane, Plane, glam::DMat3) {
    let src = fixture("gravel.png");
    let g = mat3_from_rows(g);
    let next = warp_image(&src, &g);
    (src, next, g)
}

#[test]
fn tracks_corners_through_a_known_warp_to_sub_pixel_accuracy() {
    // A homography with translations of 6-9 px: the coarse levels must carry it.
    let (a, b, g) = warped_pair([1.01, 0.01, 7.0, -0.008, 0.995, -6.0, 1e-5, -1e-5, 1.0]);
    let cfg = KltConfig { par: Par::Seq, ..Default::default() };
    let (pa, pb) = (PointPyramid::new(&a, &cfg), PointPyramid::new(&b, &cfg));
    let pts = shi_tomasi(&a, 300, 0.01, 7.0, 3).unwrap();
    assert!(pts.len() > 200, "{} corners", pts.len());
    let mut out = vec![PointResult::BLANK; pts.len()];
    track_points(&cfg, &pa, &pb, &pts, &mut out).unwrap();
    // Points whose window stays inside both frames (the warped frame is black outside the source).
    let inside = |q: DVec2, img: &Plane| {
        q.x >= 12.0 && q.y >= 12.0 && q.x <= (img.width() - 13) as f64 && q.y <= (img.height() - 13) as f64
    };
    let eligible: Vec<usize> = (0..pts.len()).filter(|&i| inside(pts[i], &a) && inside(flow(&g, pts[i]), &b)).collect();
    let mut hist = std::collections::BTreeMap::new();
    eligible.iter().for_each(|&i| *hist.entry(format!("{:?}", out[i].status)).or_insert(0) += 1);
    let mut errs: Vec<f64> = eligible
        .iter()
        .filter(|&&i| out[i].status.is_ok())
        .map(|&i| out[i].position.distance(flow(&g, pts[i])))
        .collect();
    errs.sort_by(f64::total_cmp);
    let ok = errs.len() as f64 / eligible.len() as f64;
    let (median, p95) = (errs[errs.len() / 2], errs[errs.len() * 95 / 100]);
    println!("{} eligible points, statuses {hist:?}, median {median:.4} px, p95 {p95:.4} px", eligible.len());
    // The correlation check flags the points the coarse levels sent astray (measured: 12 of
    // 264, each 15-113 px off, and one such point stays: 1 of 249 tracked, against 13 of 261
    // without the check).
    let flagged: Vec<f64> = eligible
        .iter()
        .filter(|&&i| out[i].status == PointStatus::LowCorrelation)
        .map(|&i| out[i].position.distance(flow(&g, pts[i])))
        .collect();
    println!("flagged by the correlation check: {} (errors {flagged:.1?} px)", flagged.len());
    assert!(flagged.iter().all(|&e| e > 2.0), "a point within 2 px was flagged: {flagged:?}");
    let off = errs.iter().filter(|&&e| e > 2.0).count();
    assert!(off * 100 < errs.len(), "{off} of {} tracked points are more than 2 px off", errs.len());
    assert!(ok > 0.93, "only {:.1}% tracked", 100.0 * ok);
    assert!(median < 0.05 && p95 < 0.2, "median {median:.4} px, 95th percentile {p95:.4} px");
}

#[test]
fn sequential_and_parallel_agree_and_fb_check_flags_bad_tracks() {
    let (a, b, _) = warped_pair([1.0, 0.0, 3.3, 0.0, 1.0, -2.1, 0.0, 0.0, 1.0]);
    let seq = KltConfig { par: Par::Seq, fb_threshold: Some(0.5), ..Default::default() };
    let par = KltConfig { par: Par::Rayon, ..seq };
    let (pa, pb) = (
        PointPyramid::new(&a, &KltConfig { levels: 4, ..Default::default() }),
        PointPyramid::new(&b, &KltConfig { levels: 4, ..Default::default() }),
    );
    let mut pts = shi_tomasi(&a, 500, 0.01, 5.0, 3).unwrap();
    // A point whose content does not exist in the next frame: the next frame is blank there.
    let mut b2 = b.clone();
    let centre = pts[0];
    let blank = Plane::from_fn(b.width(), b.height(), |x, y| {
        if (x as f64 - centre.x - 3.3).abs() < 25.0 && (y as f64 - centre.y + 2.1).abs() < 25.0 {
            128.0
        } else {
            b2.at(x, y)
        }
    });
    b2 = blank;
    let pb2 = PointPyramid::new(&b2, &KltConfig { levels: 4, ..Default::default() });
    pts.push(DVec2::new(-3.0, 10.0));
    let blank_result = PointResult::BLANK;
    let (mut o1, mut o2) = (vec![blank_result; pts.len()], vec![blank_result; pts.len()]);
    track_points(&seq, &pa, &pb, &pts, &mut o1).unwrap();
    track_points(&par, &pa, &pb, &pts, &mut o2).unwrap();
    assert_eq!(
        o1.iter().map(|r| (r.position, r.status)).collect::<Vec<_>>(),
        o2.iter().map(|r| (r.position, r.status)).collect::<Vec<_>>()
    );
    assert_eq!(o1.last().unwrap().status, PointStatus::LeftImage);
    // The work units follow the points' image order, not the caller's: reversing the input (and
    // reusing one tracker, whose buffers then hold the previous call's order) reverses the output.
    let mut tracker = PointTracker::new(par).unwrap();
    let rev: Vec<DVec2> = pts.iter().rev().copied().collect();
    let mut o4 = vec![blank_result; pts.len()];
    tracker.track_into(&pa, &pb, &pts, None, &mut o2).unwrap();
    tracker.track_into(&pa, &pb, &rev, None, &mut o4).unwrap();
    o4.reverse();
    assert_eq!(
        o1.iter().map(|r| (r.position, r.status, r.iterations)).collect::<Vec<_>>(),
        o4.iter().map(|r| (r.position, r.status, r.iterations)).collect::<Vec<_>>()
    );
    let inner =
        |q: DVec2| q.x >= 15.0 && q.y >= 15.0 && q.x <= (a.width() - 16) as f64 && q.y <= (a.height() - 16) as f64;
    let eligible: Vec<usize> = (0..pts.len()).filter(|&i| inner(pts[i])).collect();
    let good = eligible.iter().filter(|&&i| o1[i].status.is_ok()).count();
    let mut hist = std::collections::BTreeMap::new();
    eligible.iter().for_each(|&i| *hist.entry(format!("{:?}", o1[i].status)).or_insert(0) += 1);
    println!("statuses {hist:?}");
    assert!(good as f64 > 0.95 * eligible.len() as f64, "{good} of {}", eligible.len());
    assert!(o1.iter().filter(|r| r.status.is_ok()).all(|r| r.fb_error <= 0.5));
    // The blanked region: the forward-backward check (or the flat-window test) rejects it.
    let mut o3 = vec![blank_result; pts.len()];
    track_points(&seq, &pa, &pb2, &pts, &mut o3).unwrap();
    assert!(!o3[0].status.is_ok(), "blanked point: {:?}", o3[0]);
}

#[test]
fn bad_input_is_an_error_or_a_status() {
    let a = fixture("coins.png");
    let pa = PointPyramid::new(&a, &KltConfig { levels: 3, ..Default::default() });
    let pb = PointPyramid::new(&a, &KltConfig { levels: 4, ..Default::default() });
    let r0 = PointResult::BLANK;
    let mut out = vec![r0; 1];
    assert!(track_points(
        &KltConfig { levels: 3, ..Default::default() },
        &pa,
        &pb,
        &[DVec2::new(50.0, 50.0)],
        &mut out
    )
    .is_err());
    assert!(track_points(&KltConfig::default(), &pa, &pa, &[DVec2::ZERO; 2], &mut out).is_err());
    for bad in [
        KltConfig { window: 20, ..Default::default() },
        KltConfig { epsilon: f64::NAN, ..Default::default() },
        KltConfig { fb_threshold: Some(-1.0), ..Default::default() },
        KltConfig { levels: 3, shared_levels: 3, ..Default::default() },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
    }
    // A flat image: every point is Flat; NaN points are NonFinite.
    let flat = PointPyramid::new(&Plane::from_fn(100, 80, |_, _| 50.0), &KltConfig { levels: 3, ..Default::default() });
    let mut out = vec![r0; 2];
    track_points(
        &KltConfig { levels: 3, ..Default::default() },
        &flat,
        &flat,
        &[DVec2::new(50.0, 40.0), DVec2::new(f64::NAN, 1.0)],
        &mut out,
    )
    .unwrap();
    assert_eq!(out[0].status, PointStatus::Flat);
    assert_eq!(out[1].status, PointStatus::NonFinite);
    assert!(shi_tomasi(&a, 10, 2.0, 1.0, 3).is_err());
}

#[test]
fn pyramid_levels_are_the_separable_gaussian_of_the_finer_level() {
    let a = fixture("coins.png");
    let cfg = KltConfig::default();
    let p = PointPyramid::new(&a, &cfg);
    let k = [0.054_488_685f64, 0.244_201_34, 0.402_619_95, 0.244_201_34, 0.054_488_685];
    let at = |l: usize, x: isize, y: isize| {
        let (w, h) = p.size(l);
        let v = p.view(l);
        let b = p.border as isize;
        v.at((x.clamp(-b, w as isize - 1 + b) + b) as usize, (y.clamp(-b, h as isize - 1 + b) + b) as usize) as f64
    };
    for l in 1..p.len() {
        let (w, h) = p.size(l);
        for &(x, y) in &[(0, 0), (w / 2, h / 3), (w - 1, h - 1), (1, h - 2)] {
            let (x, y) = (x as isize, y as isize);
            let mut v = 0.0;
            for j in -2..=2isize {
                for i in -2..=2isize {
                    v += k[(i + 2) as usize] * k[(j + 2) as usize] * at(l - 1, 2 * x + i, 2 * y + j);
                }
            }
            assert!((v - at(l, x, y)).abs() < 1e-3, "level {l} ({x},{y}): {v} vs {}", at(l, x, y));
        }
    }
}

#[test]
fn redetection_keeps_away_from_the_live_tracks() {
    let (a, _, _) = warped_pair([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    let all = shi_tomasi(&a, 300, 0.01, 7.0, 3).unwrap();
    let (live, _) = all.split_at(150);
    let new = shi_tomasi_avoiding(&a, 100, 0.01, 7.0, 3, live).unwrap();
    assert!(new.len() > 50, "{} new corners", new.len());
    for p in &new {
        assert!(live.iter().all(|q| q.distance(*p) >= 7.0), "{p} is on a live track");
    }
    // With no live track it is plain detection.
    assert_eq!(shi_tomasi_avoiding(&a, 300, 0.01, 7.0, 3, &[]).unwrap(), all);
}

/// A pyramid built around points holds, inside each level's region, exactly the values of the
/// whole pyramid; points tracked on it end exactly where they end on whole pyramids while they
/// move less than the radius, and are out of range (not lost somewhere) when they move farther.
#[test]
fn a_pyramid_built_around_the_points_tracks_as_the_whole_one_within_its_radius() {
    // A 7-9 px motion; a cluster of points in the image's middle.
    let (a, b, g) = warped_pair([1.01, 0.01, 7.0, -0.008, 0.995, -6.0, 1e-5, -1e-5, 1.0]);
    let cfg = KltConfig { window: 25, par: Par::Seq, ..Default::default() };
    let pts: Vec<DVec2> =
        (0..60).map(|i| DVec2::new(180.0 + 7.3 * (i % 10) as f64, 200.0 + 9.1 * (i / 10) as f64)).collect();
    let (fa, fb) = (PointPyramid::new(&a, &cfg), PointPyramid::new(&b, &cfg));
    let mut ra = PointPyramid::default();
    let mut rb = PointPyramid::default();
    // Stale values first (another frame), as a reused pyramid has them outside its regions.
    ra.rebuild(&b, &cfg);
    ra.rebuild_around(&a, &cfg, &pts, 24.0);
    rb.rebuild_around(&b, &cfg, &pts, 24.0);
    for l in 0..fa.len() {
        let r = ra.built[l];
        let (w, h) = (fa.size(l).0 + 2 * fa.border, fa.size(l).1 + 2 * fa.border);
        assert!(r.x1 - r.x0 < w as isize || r.y1 - r.y0 < h as isize || l == fa.len() - 1, "level {l} is whole");
        for y in r.y0 as usize..r.y1 as usize {
            for x in r.x0 as usize..r.x1 as usize {
                assert_eq!(
                    ra.levels[l][y * w + x].to_bits(),
                    fa.levels[l][y * w + x].to_bits(),
                    "level {l} ({x}, {y})"
                );
            }
        }
    }
    let blank = PointResult::BLANK;
    let (mut whole, mut region) = (vec![blank; pts.len()], vec![blank; pts.len()]);
    track_points(&cfg, &fa, &fb, &pts, &mut whole).unwrap();
    track_points(&cfg, &ra, &rb, &pts, &mut region).unwrap();
    for (i, (w, r)) in whole.iter().zip(&region).enumerate() {
        assert!(w.status.is_ok() && w.position.distance(flow(&g, pts[i])) < 0.1, "point {i}: {w:?}");
        assert_eq!((w.status, w.iterations), (r.status, r.iterations), "point {i}");
        assert_eq!(w.position, r.position, "point {i}");
    }
    // Points whose windows are outside the built part (the pyramids built around the cluster,
    // the points 200 px away) are out of range: nothing outside is read.
    let far: Vec<DVec2> = pts.iter().map(|p| *p + DVec2::new(230.0, 180.0)).collect();
    track_points(&cfg, &ra, &rb, &far, &mut region).unwrap();
    assert!(region.iter().all(|r| r.status == PointStatus::OutOfRange), "{:?}", region[0]);
    // And on one level (where the region is the windows' own reach, ±(radius + 15) px), a
    // radius of 1 px below the 7-9 px motion: every point that moves that far is out of range.
    let one = KltConfig { levels: 1, ..cfg };
    let mut out = 0;
    for p in &pts {
        ra.rebuild_around(&a, &one, &[*p], 1.0);
        rb.rebuild_around(&b, &one, &[*p], 1.0);
        track_points(&one, &ra, &rb, &[*p], &mut region[..1]).unwrap();
        let moved = region[0].position.distance(*p);
        out += usize::from(region[0].status == PointStatus::OutOfRange);
        // (The region has 3 px of slack and rounds outwards.)
        assert!(region[0].status == PointStatus::OutOfRange || moved <= 6.0, "{:?}", region[0]);
    }
    assert!(out > 0, "no point left the 1 px region");
}

/// Shared coarse levels (`KltConfig::shared_levels`): a grid tracker's dense points through a
/// known 7-9 px warp end within 0.01 px of where each ends when it tracks every level
/// (measured: at most 0.002 px); points of different runs (`track_groups_into`, one object
/// each) never share a cell: two overlapping objects tracked in one call end exactly where
/// each ends tracked alone, forward-backward errors included, while the same points as one run
/// do not.
#[test]
fn shared_coarse_levels_track_dense_points_as_well_and_keep_objects_apart() {
    let (a, b, g) = warped_pair([1.01, 0.01, 7.0, -0.008, 0.995, -6.0, 1e-5, -1e-5, 1.0]);
    let cfg = KltConfig { window: 25, par: Par::Seq, ..Default::default() };
    let (pa, pb) = (PointPyramid::new(&a, &cfg), PointPyramid::new(&b, &cfg));
    let grid: Vec<DVec2> =
        (0..100).map(|i| DVec2::new(150.0 + 20.0 * (i % 10) as f64, 140.0 + 20.0 * (i / 10) as f64)).collect();
    let mut alone = vec![PointResult::BLANK; grid.len()];
    track_points(&cfg, &pa, &pb, &grid, &mut alone).unwrap();
    let err = |r: &PointResult, p: DVec2| r.position.distance(flow(&g, p));
    let median = |r: &[PointResult]| {
        let mut e: Vec<f64> = r.iter().zip(&grid).map(|(r, p)| err(r, *p)).collect();
        e.sort_by(f64::total_cmp);
        e[e.len() / 2]
    };
    assert!(alone.iter().all(|r| r.status.is_ok()) && median(&alone) < 0.05, "median {}", median(&alone));
    for shared in 1..cfg.levels {
        let sc = KltConfig { shared_levels: shared, ..cfg };
        let mut out = vec![PointResult::BLANK; grid.len()];
        track_points(&sc, &pa, &pb, &grid, &mut out).unwrap();
        let moved = out.iter().zip(&alone).map(|(o, a)| o.position.distance(a.position));
        let most = moved.fold(0.0, f64::max);
        assert!(out.iter().all(|r| r.status.is_ok()), "shared {shared}: {out:?}");
        assert!(most < 0.01 && most > 0.0, "shared {shared}: up to {most} px from tracking every level");
    }
    // Two objects: the grid and the grid moved by (5.5, 3.5) px, in runs of 100.
    let same = |a: &[PointResult], b: &[PointResult]| {
        let bits = |r: &PointResult| {
            (r.position.x.to_bits(), r.position.y.to_bits(), r.status, r.iterations, r.fb_error.to_bits())
        };
        a.iter().map(bits).eq(b.iter().map(bits))
    };
    let other: Vec<DVec2> = grid.iter().map(|p| *p + DVec2::new(5.5, 3.5)).collect();
    let both: Vec<DVec2> = grid.iter().chain(&other).copied().collect();
    for fb in [None, Some(0.5)] {
        let sc = KltConfig { shared_levels: 2, fb_threshold: fb, ..cfg };
        let mut tracker = PointTracker::new(sc).unwrap();
        let (mut first, mut second) = (vec![PointResult::BLANK; 100], vec![PointResult::BLANK; 100]);
        tracker.track_into(&pa, &pb, &grid, None, &mut first).unwrap();
        tracker.track_into(&pa, &pb, &other, None, &mut second).unwrap();
        let singles: Vec<PointResult> = first.iter().chain(&second).copied().collect();
        let (mut grouped, mut mixed) = (vec![PointResult::BLANK; 200], vec![PointResult::BLANK; 200]);
        tracker.track_groups_into(&pa, &pb, &both, None, 100, &mut grouped).unwrap();
        assert!(same(&grouped, &singles), "fb {fb:?}: the runs moved each other");
        tracker.track_into(&pa, &pb, &both, None, &mut mixed).unwrap();
        assert!(!same(&mixed, &singles), "fb {fb:?}: as one run the two objects share no cell");
        assert!(grouped.iter().filter(|r| r.status.is_ok()).count() > 190, "fb {fb:?}: {:?}", &grouped[..3]);
    }
}

/// The final-window correlation from the moment sums equals the ZNCC computed directly, and
/// is ±1 for affine intensity changes of the template.
#[test]
fn correlation_from_moments_is_the_zncc() {
    let n = 49usize;
    let t: Vec<f64> = (0..n).map(|k| 100.0 + 20.0 * ((k * 7919 % 31) as f64 / 31.0) + (k % 5) as f64).collect();
    let zncc = |i: &[f64]| {
        let (mt, mi) = (t.iter().sum::<f64>() / n as f64, i.iter().sum::<f64>() / n as f64);
        let c: f64 = t.iter().zip(i).map(|(a, b)| (a - mt) * (b - mi)).sum();
        let (vt, vi): (f64, f64) = (t.iter().map(|a| (a - mt).powi(2)).sum(), i.iter().map(|b| (b - mi).powi(2)).sum());
        c / (vt * vi).sqrt()
    };
    let moments = |i: &[f64]| {
        let mut m = [0.0f64; 6];
        for (a, b) in t.iter().zip(i) {
            let (r, u) = (b - a, a - t[0]);
            for (s, v) in m.iter_mut().zip([r.abs(), r, r * r, r * u, u, u * u]) {
                *s += v;
            }
        }
        m
    };
    let noisy: Vec<f64> =
        t.iter().enumerate().map(|(k, a)| a + 9.0 * (((k * 104729) % 17) as f64 / 17.0 - 0.5)).collect();
    let brighter: Vec<f64> = t.iter().map(|a| 1.7 * a + 12.0).collect();
    let inverted: Vec<f64> = t.iter().map(|a| 255.0 - a).collect();
    for (i, want) in [(&noisy, zncc(&noisy)), (&brighter, 1.0), (&inverted, -1.0)] {
        let got = correlation(&moments(i), n as f64);
        assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    }
    assert!(correlation(&moments(&vec![50.0; n]), n as f64).is_nan(), "a flat final window has no correlation");
}

/// Tracked into a frame whose content is not the template's (gravel against coins), the
/// correlation check flags nearly every point the tracker would otherwise report as tracked;
/// on a known warp of the same image it flags few (under 5 %), farther from the truth on
/// average than the points it keeps.
#[test]
fn correlation_check_flags_tracks_into_other_content() {
    let (a, b, g) = warped_pair([1.0, 0.0, 2.4, 0.0, 1.0, -1.7, 0.0, 0.0, 1.0]);
    let coins = fixture("coins.png");
    let other = Plane::from_fn(a.width(), a.height(), |x, y| coins.at(x % coins.width(), y % coins.height()));
    let on = KltConfig { par: Par::Seq, ..Default::default() };
    let off = KltConfig { min_correlation: None, ..on };
    assert_eq!(on.min_correlation, Some(DEFAULT_MIN_CORRELATION));
    let pts = shi_tomasi(&a, 400, 0.01, 5.0, 3).unwrap();
    let run = |cfg: &KltConfig, next: &Plane| {
        let mut out = vec![PointResult::BLANK; pts.len()];
        track_points(cfg, &PointPyramid::new(&a, cfg), &PointPyramid::new(next, cfg), &pts, &mut out).unwrap();
        out
    };
    let (wrong_on, wrong_off) = (run(&on, &other), run(&off, &other));
    let tracked = |o: &[PointResult]| o.iter().filter(|r| r.status.is_ok()).count();
    let low = wrong_on.iter().filter(|r| r.status == PointStatus::LowCorrelation).count();
    println!(
        "other content: {} tracked without the check, {} with, {low} flagged",
        tracked(&wrong_off),
        tracked(&wrong_on)
    );
    assert!(tracked(&wrong_off) > pts.len() / 2, "without the check most points look tracked");
    assert!(
        tracked(&wrong_on) * 10 < tracked(&wrong_off),
        "the check keeps {} of {}",
        tracked(&wrong_on),
        tracked(&wrong_off)
    );
    let (right_on, right_off) = (run(&on, &b), run(&off, &b));
    let flagged: Vec<usize> = (0..pts.len())
        .filter(|&i| right_on[i].status == PointStatus::LowCorrelation && right_off[i].status.is_ok())
        .collect();
    let err = |r: &PointResult, i: usize| r.position.distance(flow(&g, pts[i]));
    let flagged_err: Vec<f64> = flagged.iter().map(|&i| err(&right_off[i], i)).collect();
    let kept: Vec<f64> = (0..pts.len()).filter(|&i| right_on[i].status.is_ok()).map(|i| err(&right_on[i], i)).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "known warp: {} of {} flagged, mean error {:.3} px (kept: {:.3} px)",
        flagged.len(),
        tracked(&right_off),
        mean(&flagged_err),
        mean(&kept)
    );
    assert!(flagged.len() * 20 < tracked(&right_off), "{} flagged on a clean warp", flagged.len());
    assert!(mean(&flagged_err) > mean(&kept), "the flagged points are not the worse ones");
    for i in 0..pts.len() {
        if right_on[i].status.is_ok() {
            assert_eq!(right_on[i].position, right_off[i].position, "the check changes statuses, not positions");
            assert!(right_on[i].correlation >= DEFAULT_MIN_CORRELATION);
        }
    }
}
