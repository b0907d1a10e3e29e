//! `regtrack track-points SEQ_DIR (--points FILE | --detect N) --out TRACKS.txt`: the `klt`
//! preset through a sequence. Each frame's pyramid is built once and serves as the next
//! frame's "previous" pyramid; lost points stay lost.
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use glam::DVec2;
use regtrack::io::{write_atomic, Sequence};
use regtrack::points::{shi_tomasi, KltConfig, PointPyramid, PointResult, PointStatus, PointTracker};
use regtrack::{Error, Result};

#[derive(Args, Debug)]
pub struct TrackPointsArgs {
    /// Folder of frames (natural order).
    pub seq_dir: PathBuf,
    /// Points to track in the first frame: one "x y" per line ('#' starts a comment).
    #[arg(long, conflicts_with = "detect")]
    pub points: Option<PathBuf>,
    /// Detect this many Shi-Tomasi corners in the first frame instead.
    #[arg(long)]
    pub detect: Option<usize>,
    /// Minimum distance between detected corners, pixels.
    #[arg(long, default_value_t = 7.0)]
    pub min_distance: f64,
    /// Window side (odd).
    #[arg(long, default_value_t = 21)]
    pub window: usize,
    /// Pyramid levels (the full image included).
    #[arg(long, default_value_t = 4)]
    pub levels: usize,
    /// Iterations per level.
    #[arg(long, default_value_t = 30)]
    pub max_iters: u32,
    /// Convergence threshold per level, pixels.
    #[arg(long, default_value_t = 0.01)]
    pub epsilon: f64,
    /// Flag points whose forward-backward round trip misses by more than this (pixels).
    #[arg(long)]
    pub fb_threshold: Option<f64>,
    /// Output: one line per point and frame, "frame point x y status", written atomically.
    #[arg(long)]
    pub out: PathBuf,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Parses a points file: one "x y" pair of finite numbers per line.
pub(crate) fn read_points(path: &Path) -> Result<Vec<DVec2>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let v: Vec<&str> = line.split_whitespace().collect();
        let bad = |msg: String| Error::Sequence { path: path.to_path_buf(), msg: format!("line {}: {msg}", i + 1) };
        if v.len() != 2 {
            return Err(bad(format!("expected 2 numbers 'x y', found {}", v.len())));
        }
        let num = |t: &str| t.parse::<f64>().ok().filter(|x| x.is_finite());
        match (num(v[0]), num(v[1])) {
            (Some(x), Some(y)) => out.push(DVec2::new(x, y)),
            _ => return Err(bad(format!("'{line}' is not two finite numbers"))),
        }
    }
    if out.is_empty() {
        return Err(Error::Sequence { path: path.to_path_buf(), msg: "no points in the file".into() });
    }
    Ok(out)
}

fn status_name(s: PointStatus) -> &'static str {
    match s {
        PointStatus::Converged => "converged",
        PointStatus::MaxIterations => "max_iterations",
        PointStatus::LeftImage => "left_image",
        PointStatus::Flat => "flat",
        PointStatus::NonFinite => "non_finite",
        PointStatus::Diverged => "diverged",
        PointStatus::ForwardBackward => "forward_backward",
    }
}

pub fn run(a: TrackPointsArgs) -> Result<()> {
    let cfg = KltConfig {
        window: a.window,
        levels: a.levels,
        max_iters: a.max_iters,
        epsilon: a.epsilon,
        fb_threshold: a.fb_threshold,
        ..Default::default()
    };
    let mut tracker = PointTracker::new(cfg)?;
    let seq = Sequence::open(&a.seq_dir)?;
    let first = seq.load(0)?;
    let mut points = match (&a.points, a.detect) {
        (Some(p), _) => read_points(p)?,
        (None, Some(n)) => shi_tomasi(&first, n, 0.01, a.min_distance, 3)?,
        (None, None) => return Err(Error::Config("give --points FILE or --detect N".into())),
    };
    let n = points.len();
    let mut alive = vec![true; n];
    let mut lines = vec!["frame point x y status".to_string()];
    for (i, p) in points.iter().enumerate() {
        lines.push(format!("{} {i} {:.4} {:.4} initial", seq.name(0), p.x, p.y));
    }
    let mut prev = PointPyramid::new(&first, &cfg);
    let mut next = PointPyramid::default();
    let blank =
        PointResult { position: DVec2::ZERO, status: PointStatus::Flat, iterations: 0, residual: 0.0, fb_error: 0.0 };
    let mut results = vec![blank; n];
    let (mut busy, mut tracked_sum, mut lost_total) = (0.0f64, 0usize, 0usize);
    for f in 1..seq.len() {
        let frame = seq.load(f)?;
        let t = Instant::now();
        next.rebuild(&frame, &cfg);
        tracker.track_into(&prev, &next, &points, None, &mut results)?;
        busy += t.elapsed().as_secs_f64();
        for (i, r) in results.iter().enumerate() {
            if !alive[i] {
                continue;
            }
            if r.status.is_ok() {
                points[i] = r.position;
                tracked_sum += 1;
            } else {
                alive[i] = false;
                lost_total += 1;
            }
            lines.push(format!(
                "{} {i} {:.4} {:.4} {}",
                seq.name(f),
                r.position.x,
                r.position.y,
                status_name(r.status)
            ));
        }
        std::mem::swap(&mut prev, &mut next);
    }
    write_atomic(&a.out, (lines.join("\n") + "\n").as_bytes())?;
    let updates = seq.len().saturating_sub(1);
    let alive_now = alive.iter().filter(|&&x| x).count();
    let rate = if busy > 0.0 { (updates * n) as f64 / busy } else { 0.0 };
    if a.json {
        let j = serde_json::json!({
            "frames": seq.len(), "points": n, "alive_at_end": alive_now, "lost": lost_total,
            "tracked_point_updates": tracked_sum, "mean_update_ms": if updates > 0 { 1e3 * busy / updates as f64 } else { 0.0 },
            "points_per_s": rate, "simd": regtrack_kernels::simd_backend(), "output": a.out,
            "config": {"window": cfg.window, "levels": cfg.levels, "max_iters": cfg.max_iters, "epsilon": cfg.epsilon, "fb_threshold": cfg.fb_threshold},
        });
        println!("{j}");
    } else {
        println!("frames:               {}", seq.len());
        println!("points:               {n} ({alive_now} still tracked at the end, {lost_total} lost)");
        println!(
            "mean update time:     {:.3} ms/frame (pyramid + tracking)",
            if updates > 0 { 1e3 * busy / updates as f64 } else { 0.0 }
        );
        println!("throughput:           {rate:.0} points/s");
        println!("tracks:               {}", a.out.display());
    }
    Ok(())
}
