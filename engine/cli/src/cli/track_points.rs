//! `regtrack track-points SEQ_DIR (--points FILE | --detect N) --out TRACKS.txt`: the `klt`
//! preset through a sequence. Each frame's pyramid is built once and serves as the next
//! frame's "previous" pyramid; lost points stay lost.
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use glam::DVec2;
use regtrack::io::{check_output_file, read_points, write_atomic, Input, Sequence};
use regtrack::points::{KltConfig, PointTracks};
use regtrack::progress::Progress;
use regtrack::{Error, Result};

use super::annotate::{add_annotated, print_annotated, Annotation, PointMark};
use super::sequence_inputs;

#[derive(Args, Debug)]
pub struct TrackPointsArgs {
    /// Folder of frames (natural order).
    pub seq_dir: PathBuf,
    /// Points to track in the first frame: one "x y" per line ('#' starts a comment).
    #[arg(long, conflicts_with = "detect")]
    pub points: Option<PathBuf>,
    /// Detect this many Shi-Tomasi corners in the first frame instead (at least 1).
    #[arg(long, allow_negative_numbers = true)]
    pub detect: Option<i64>,
    /// Keep this many points alive: after each frame, detect new corners (at least
    /// --min-distance from the live tracks) to replace the lost ones. They get new point ids
    /// and the status 'detected'.
    #[arg(long, allow_negative_numbers = true)]
    pub redetect: Option<i64>,
    /// Minimum distance between detected corners, pixels.
    #[arg(long, default_value_t = 7.0, allow_negative_numbers = true)]
    pub min_distance: f64,
    /// Window side (odd).
    #[arg(long, default_value_t = 21, allow_negative_numbers = true)]
    pub window: i64,
    /// Pyramid levels (the full image included).
    #[arg(long, default_value_t = 4, allow_negative_numbers = true)]
    pub levels: i64,
    /// Iterations per level.
    #[arg(long, default_value_t = 30, allow_negative_numbers = true)]
    pub max_iters: i64,
    /// Convergence threshold per level, pixels.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub epsilon: f64,
    /// Flag points whose forward-backward round trip misses by more than this (pixels).
    #[arg(long, allow_negative_numbers = true)]
    pub fb_threshold: Option<f64>,
    /// Flag points whose final window correlates with the template (ZNCC) below this
    /// [default: 0.5].
    #[arg(long, allow_negative_numbers = true, conflicts_with = "no_correlation_check")]
    pub min_correlation: Option<f64>,
    /// Keep every tracked point whatever its correlation (no low_correlation status).
    #[arg(long)]
    pub no_correlation_check: bool,
    /// Coarsest pyramid levels tracked once per cell of nearby points (half a window of that
    /// level on a side) instead of once per point: faster for dense points, close to tracking
    /// each (less than --levels).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub shared_levels: i64,
    /// Output: one line per live point and frame, "frame point x y status", written atomically
    /// (checked before any frame is read). Status words: initial (first frame), detected (a
    /// point added by --redetect), converged, max_iterations (tracked); and the point is lost
    /// with left_image, flat (untextured window), non_finite, diverged, forward_backward
    /// (--fb-threshold), low_correlation (--min-correlation), after which it has no more lines.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write every frame with its points (tracked red, new (initial, detected) blue, lost
    /// yellow at their last position): as PNGs into this folder (made if missing; never the
    /// sequence folder), or as one video when the name ends in .mp4, .mov, .m4v (H.264) or
    /// .mkv, .nut (lossless FFV1), written by ffmpeg.
    #[arg(long)]
    pub annotate: Option<PathBuf>,
    /// Frames per second of an --annotate video.
    #[arg(long, default_value_t = 25.0, requires = "annotate")]
    pub annotate_fps: f64,
    /// No progress output on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// A count option that must be at least 1.
fn positive(flag: &str, n: i64) -> Result<usize> {
    if n < 1 {
        return Err(Error::Config(format!("{flag} {n}: must be at least 1")));
    }
    Ok(n as usize)
}

pub fn run(a: TrackPointsArgs) -> Result<()> {
    let detect = a.detect.map(|n| positive("--detect", n)).transpose()?;
    let redetect = a.redetect.map(|n| positive("--redetect", n)).transpose()?;
    let cfg = KltConfig {
        window: positive("--window", a.window)?,
        levels: positive("--levels", a.levels)?,
        max_iters: u32::try_from(positive("--max-iters", a.max_iters)?)
            .map_err(|_| Error::Config(format!("--max-iters {}: too large", a.max_iters)))?,
        epsilon: a.epsilon,
        fb_threshold: a.fb_threshold,
        min_correlation: if a.no_correlation_check {
            None
        } else {
            Some(a.min_correlation.unwrap_or(regtrack::points::DEFAULT_MIN_CORRELATION))
        },
        shared_levels: usize::try_from(a.shared_levels)
            .map_err(|_| Error::Config(format!("--shared-levels {}: must be 0 or more", a.shared_levels)))?,
        ..Default::default()
    };
    let mut tracks = PointTracks::new(cfg)?;
    let seq = Sequence::open(&a.seq_dir)?;
    let mut inputs = sequence_inputs(&seq);
    if let Some(p) = &a.points {
        inputs.push(Input { what: "the points file", path: p });
    }
    check_output_file(&a.out, &inputs)?;
    let annotation = a.annotate.as_deref().map(|d| Annotation::new(d, a.annotate_fps, &seq, &inputs)).transpose()?;
    // Per frame, the points to draw (only with --annotate).
    let mut marks: Vec<Vec<(DVec2, PointMark)>> = Vec::new();
    tracks.next_frame(seq.load(0)?)?;
    let initial = match (&a.points, detect) {
        (Some(p), _) => {
            tracks.add(&read_points(p)?).map_err(|e| Error::Sequence { path: p.clone(), msg: e.to_string() })?
        }
        (None, Some(n)) => tracks.detect(n, a.min_distance)?,
        (None, None) => return Err(Error::Config("give --points FILE or --detect N".into())),
    };
    let mut lines = vec!["frame point x y status".to_string()];
    let line = |frame: &str, id: u64, p: DVec2, status: &str| format!("{frame} {id} {:.4} {:.4} {status}", p.x, p.y);
    for (id, p) in tracks.ids().iter().zip(tracks.positions()) {
        lines.push(line(&seq.name(0), id.0, *p, "initial"));
    }
    if annotation.is_some() {
        marks.push(tracks.positions().iter().map(|p| (*p, PointMark::New)).collect());
    }
    let (mut busy, mut tracked_sum, mut lost_total, mut detected_total, mut point_updates) = (0.0f64, 0, 0, 0, 0);
    let progress = Progress::new("track-points", "frames", seq.len().saturating_sub(1) as u64, a.quiet || a.json);
    for f in 1..seq.len() {
        let frame = seq.load(f)?;
        let t = Instant::now();
        tracks.next_frame(frame)?;
        busy += t.elapsed().as_secs_f64();
        point_updates += tracks.last_update().len();
        for (id, r) in tracks.last_update() {
            if r.status.is_ok() {
                tracked_sum += 1;
            } else {
                lost_total += 1;
            }
            lines.push(line(&seq.name(f), id.0, r.position, r.status.name()));
        }
        if annotation.is_some() {
            let mark = |ok: bool| if ok { PointMark::Tracked } else { PointMark::Lost };
            marks.push(tracks.last_update().map(|(_, r)| (r.position, mark(r.status.is_ok()))).collect());
        }
        if let Some(want) = redetect.filter(|&w| tracks.len() < w) {
            let new = tracks.detect(want - tracks.len(), a.min_distance)?;
            detected_total += new.clone().count();
            for (id, p) in tracks.since(new.start) {
                lines.push(line(&seq.name(f), id.0, p, "detected"));
                if let Some(m) = marks.last_mut() {
                    m.push((p, PointMark::New));
                }
            }
        }
        progress.inc(1);
    }
    progress.finish();
    write_atomic(&a.out, (lines.join("\n") + "\n").as_bytes())?;
    let annotated = annotation.as_ref().map(|an| an.points(&seq, &marks)).transpose()?;
    let updates = seq.len().saturating_sub(1);
    let alive_now = tracks.len();
    let rate = if busy > 0.0 { point_updates as f64 / busy } else { 0.0 };
    let n = initial.count();
    if a.json {
        let mut j = serde_json::json!({
            "frames": seq.len(), "points": n, "alive_at_end": alive_now, "lost": lost_total, "detected": detected_total,
            "tracked_point_updates": tracked_sum, "mean_update_ms": if updates > 0 { 1e3 * busy / updates as f64 } else { 0.0 },
            "points_per_s": rate, "simd": regtrack::simd::active_name(), "output": a.out,
            "config": {"window": cfg.window, "levels": cfg.levels, "max_iters": cfg.max_iters, "epsilon": cfg.epsilon, "fb_threshold": cfg.fb_threshold, "min_correlation": cfg.min_correlation, "shared_levels": cfg.shared_levels, "redetect": redetect},
        });
        add_annotated(&mut j, annotated.as_ref());
        println!("{j}");
    } else {
        println!("frames:               {}", seq.len());
        println!("points:               {n} at the start, {detected_total} detected later, {lost_total} lost, {alive_now} alive at the end");
        println!(
            "mean update time:     {:.3} ms/frame (pyramid + tracking)",
            if updates > 0 { 1e3 * busy / updates as f64 } else { 0.0 }
        );
        println!("throughput:           {rate:.0} points/s");
        println!("tracks:               {}", a.out.display());
        print_annotated(annotated.as_ref());
    }
    Ok(())
}
