//! The regtrack side of `bench/compare_opencv` (point tracking with the `klt` preset against
//! OpenCV's `calcOpticalFlowPyrLK`).
//!
//! ```text
//! klt_compare prepare DIR [--image PATH]
//!                                  DIR/frame00001.png, frame00002.png (central crops of at most
//!                                  640×480 of PATH, default fixtures/images/hubble_deep_field.jpg,
//!                                  the second warped by a known homography) and
//!                                  DIR/homography.txt (row-major, 9 numbers)
//! klt_compare track DIR --threads N [--repeat R]
//!                                  tracks DIR/points.txt ("x y" per line) from frame 1 to 2 R times
//!                                  on N threads; writes DIR/regtrack_tN.txt ("x y ok residual
//!                                  min_eigen correlation status" per point)
//!                                  and prints one JSON line: median time per run (both pyramids
//!                                  built inside the timed region, as OpenCV does), points/s
//! ```
//! With `KLT_PROFILE=1`, `track` also prints the median time of building both pyramids (part of
//! each timed run) and the mean iterations per point to stderr.
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec2;
use regtrack::geometry::mat3_from_rows;
use regtrack::image::load_gray;
use regtrack::points::{KltConfig, PointPyramid, PointResult, PointTracker};
use regtrack::synth::{warp_image, write_sequence, SyntheticSequence};
use regtrack::{Plane, Quad};

/// The known motion between the two frames: a few pixels of translation, 1° of rotation, 1 % of
/// scale and a little perspective (pixels, about the image centre).
const HOMOGRAPHY: [f64; 9] = [1.0098, -0.0174, 2.9, 0.0171, 1.0102, -7.6, 1.5e-5, -1.0e-5, 1.0];

fn fail(msg: impl std::fmt::Display) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(1)
}

fn prepare(dir: &Path, image: Option<&str>) {
    let path = image.map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/images/hubble_deep_field.jpg"),
        PathBuf::from,
    );
    let src = load_gray(&path).unwrap_or_else(|e| fail(e));
    let (w, h) = (src.width().min(640), src.height().min(480));
    let (ox, oy) = ((src.width() - w) / 2, (src.height() - h) / 2);
    let f0 = Plane::from_fn(w, h, |x, y| src.at(x + ox, y + oy));
    let g = mat3_from_rows(HOMOGRAPHY);
    let f1 = warp_image(&f0, &g);
    let q = Quad::from_rect(0.0, 0.0, w as f64 - 1.0, h as f64 - 1.0);
    let seq =
        SyntheticSequence { frames: vec![f0, f1], ground_truth: vec![q, q], warps: vec![glam::DMat3::IDENTITY, g] };
    write_sequence(dir, &seq).unwrap_or_else(|e| fail(e));
    let text: Vec<String> = HOMOGRAPHY.iter().map(|v| format!("{v:e}")).collect();
    std::fs::write(dir.join("homography.txt"), text.join(" ") + "\n").unwrap_or_else(|e| fail(e));
}

fn read_points(path: &Path) -> Vec<DVec2> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| fail(format!("{}: {e}", path.display())));
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|(i, l)| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap_or(f64::NAN)).collect();
            match v.as_slice() {
                [x, y] if x.is_finite() && y.is_finite() => DVec2::new(*x, *y),
                _ => fail(format!("{}:{}: expected two numbers 'x y'", path.display(), i + 1)),
            }
        })
        .collect()
}

fn track(dir: &Path, threads: usize, repeat: usize) {
    let f0 = load_gray(dir.join("frame00001.png")).unwrap_or_else(|e| fail(e));
    let f1 = load_gray(dir.join("frame00002.png")).unwrap_or_else(|e| fail(e));
    let pts = read_points(&dir.join("points.txt"));
    // `KLT_MIN_CORRELATION=C` (or `none`) overrides the correlation check, for sweeps.
    let mut cfg = KltConfig::default();
    if let Ok(v) = std::env::var("KLT_MIN_CORRELATION") {
        cfg.min_correlation = v.parse().ok();
    }
    let mut tracker = PointTracker::new(cfg).unwrap_or_else(|e| fail(e));
    let mut out = vec![PointResult::BLANK; pts.len()];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap_or_else(|e| fail(e));
    let mut times = Vec::with_capacity(repeat);
    // Two pyramids, rebuilt every run (a video front end alternates two), timed with the tracking.
    let (mut p0, mut p1) = (PointPyramid::default(), PointPyramid::default());
    let mut pyramid_times = Vec::with_capacity(repeat);
    pool.install(|| {
        for _ in 0..repeat.max(1) {
            let t = Instant::now();
            rayon::join(|| p0.rebuild(&f0, &cfg), || p1.rebuild(&f1, &cfg));
            pyramid_times.push(t.elapsed().as_secs_f64());
            tracker.track_into(&p0, &p1, &pts, None, &mut out).unwrap_or_else(|e| fail(e));
            times.push(t.elapsed().as_secs_f64());
        }
    });
    if std::env::var("KLT_PROFILE").is_ok() {
        pyramid_times.sort_by(f64::total_cmp);
        eprintln!(
            "both pyramids (median, within the timed run): {:.3} ms",
            1e3 * pyramid_times[pyramid_times.len() / 2]
        );
        let iters: u32 = out.iter().map(|r| r.iterations).sum();
        eprintln!("iterations per point: {:.2}", iters as f64 / out.len() as f64);
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let lines: Vec<String> = out
        .iter()
        .map(|r| {
            let (x, y, ok) = (r.position.x, r.position.y, u8::from(r.status.is_ok()));
            format!("{x:.6} {y:.6} {ok} {:.6} {:.6} {:.6} {:?}", r.residual, r.min_eigen, r.correlation, r.status)
        })
        .collect();
    std::fs::write(dir.join(format!("regtrack_t{threads}.txt")), lines.join("\n") + "\n").unwrap_or_else(|e| fail(e));
    let ok = out.iter().filter(|r| r.status.is_ok()).count();
    println!(
        "{{\"threads\": {threads}, \"points\": {}, \"tracked\": {ok}, \"median_ms\": {:.4}, \"points_per_s\": {:.1}, \"runs\": {}, \"simd\": \"{}\"}}",
        pts.len(),
        1e3 * median,
        pts.len() as f64 / median,
        times.len(),
        regtrack::simd::active_name()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let opt = |name: &str, default: usize| -> usize {
        args.iter()
            .position(|a| a == name)
            .map(|i| {
                args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or_else(|| fail(format!("{name} needs a number")))
            })
            .unwrap_or(default)
    };
    match (args.first().map(String::as_str), args.get(1)) {
        (Some("prepare"), Some(dir)) => {
            let image = args
                .iter()
                .position(|a| a == "--image")
                .map(|i| args.get(i + 1).map(String::as_str).unwrap_or_else(|| fail("--image needs a path")));
            prepare(&PathBuf::from(dir), image)
        }
        (Some("track"), Some(dir)) => track(&PathBuf::from(dir), opt("--threads", 1), opt("--repeat", 20)),
        _ => fail("usage: klt_compare prepare DIR [--image PATH] | klt_compare track DIR --threads N [--repeat R]"),
    }
}
