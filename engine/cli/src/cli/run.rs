//! The tracking loop shared by `track` and `demo`, and its summary.
use std::time::Instant;

use regtrack::composite::{CompositeTracker, FrameSet};
use regtrack::io::CornerRow;
use regtrack::metrics::{alignment_error, mean_finite, scored_error, success_rate, FAILED_ERROR};
use regtrack::progress::Progress;
use regtrack::pyramidal::{FramePyramid, PyramidalBatch, PyramidalId};
use regtrack::{Frame, Quad, Result, TrackResult, Tracker};

/// What the tracking loop drives: a single tracker on frames, or a pyramidal one on frame
/// pyramids.
pub trait FrameTracker {
    /// The per-frame input.
    type Input;
    /// Back to the initial region.
    fn reset(&mut self) -> Result<()>;
    /// Track into the next frame.
    fn update(&mut self, input: &Self::Input) -> Result<TrackResult>;
}

impl FrameTracker for Tracker {
    type Input = Frame;
    fn reset(&mut self) -> Result<()> {
        Tracker::reset(self)
    }
    fn update(&mut self, input: &Frame) -> Result<TrackResult> {
        Tracker::update(self, input)
    }
}

/// One coarse-to-fine tracker.
pub struct Pyramidal {
    pub batch: PyramidalBatch,
    pub id: PyramidalId,
}

impl FrameTracker for Pyramidal {
    type Input = FramePyramid;
    fn reset(&mut self) -> Result<()> {
        self.batch.reset(self.id)
    }
    fn update(&mut self, input: &FramePyramid) -> Result<TrackResult> {
        self.batch.update(input)?;
        self.batch.result(self.id)
    }
}

impl FrameTracker for CompositeTracker {
    type Input = FrameSet;
    fn reset(&mut self) -> Result<()> {
        CompositeTracker::reset(self)
    }
    fn update(&mut self, input: &FrameSet) -> Result<TrackResult> {
        CompositeTracker::update(self, input)
    }
}

/// How frames are handed to the tracker.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// Frame to frame: each frame starts from the previous estimate.
    Continuous,
    /// Baker-Matthews convergence test (the thesis's synthetic protocol): every frame starts
    /// from the initial region.
    ResetToInit,
}

/// What a run measured.
///
/// Terms, as the README defines them: a *lost* frame is one where the tracker reported failure
/// (its row says `tracker_failed`); `eval`'s *failures* are something else (frames over 20 px,
/// or re-initialisations), so `track` does not use that word.
pub struct Summary {
    /// Frames in the sequence, the initial one included.
    pub frames: usize,
    /// Frames tracked after the initial one.
    pub tracked: usize,
    /// Frames the tracker reported lost (bad frames skipped with `--skip-bad-frames` included).
    pub lost: usize,
    /// Frames that could not be read and were skipped (`--skip-bad-frames`).
    pub bad_frames: usize,
    /// Seconds spent in updates.
    pub update_seconds: f64,
    /// Updates timed.
    pub updates: usize,
    /// Mean `E_AL` over all tracked frames by the evaluation's convention (a lost frame scores
    /// [`FAILED_ERROR`] px, larger errors are capped there).
    pub mean_error_all: Option<f64>,
    /// Mean `E_AL` over the frames not lost.
    pub mean_error_tracked: Option<f64>,
    /// Success rate at 2 px over all tracked frames (lost frames are misses).
    pub success_rate_2px: Option<f64>,
}

impl Summary {
    pub fn mean_update_ms(&self) -> f64 {
        1e3 * self.update_seconds / self.updates.max(1) as f64
    }
    pub fn update_fps(&self) -> f64 {
        if self.update_seconds > 0.0 {
            self.updates as f64 / self.update_seconds
        } else {
            0.0
        }
    }
    pub fn print(&self) {
        println!("frames:               {} ({} tracked after the initial frame)", self.frames, self.tracked);
        println!("lost frames:          {} (the tracker reported failure)", self.lost);
        if self.bad_frames > 0 {
            println!("unreadable frames:    {} (skipped; counted as lost)", self.bad_frames);
        }
        println!("mean update time:     {:.3} ms/frame", self.mean_update_ms());
        println!("update-only speed:    {:.1} frames/s", self.update_fps());
        if let (Some(e), Some(sr)) = (self.mean_error_all, self.success_rate_2px) {
            println!(
                "mean alignment error: {} px over all {} frames (a lost frame counts {FAILED_ERROR} px, as in eval)",
                short(e),
                self.tracked
            );
            match self.mean_error_tracked {
                Some(t) => println!(
                    "                      {} px over the {} frames not lost",
                    short(t),
                    self.tracked - self.lost
                ),
                None => println!("                      no frame was tracked without loss"),
            }
            println!("success rate @ 2 px:  {:.2} % (lost frames are misses)", 100.0 * sr);
        }
    }
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "frames": self.frames,
            "tracked_frames": self.tracked,
            "lost_frames": self.lost,
            "unreadable_frames": self.bad_frames,
            "mean_update_ms": self.mean_update_ms(),
            "update_fps": self.update_fps(),
            "mean_alignment_error_px": self.mean_error_all,
            "mean_alignment_error_not_lost_px": self.mean_error_tracked,
            "success_rate_2px": self.success_rate_2px,
        })
    }
}

/// A number with 4 significant decimals at most, so that 1000.0 prints as `1000` and 0.0213 as
/// `0.0213`.
pub fn short(x: f64) -> String {
    if x.abs() >= 100.0 {
        format!("{x:.1}")
    } else {
        format!("{x:.4}")
    }
}

/// How the loop treats a frame that cannot be read (undecodable, truncated, another size).
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum BadFrames {
    /// An error naming the file (the default).
    Error,
    /// A lost frame: the tracker keeps its estimate and goes on with the next frame.
    Skip,
}

/// Tracks frames `1..n` (frame 0 initialised the tracker, with corners `init`). `frame(i)`
/// loads and preprocesses frame `i`; only `Tracker::update` is timed. Returns one row per
/// frame (frame 0 included) and the summary.
#[allow(clippy::too_many_arguments)]
pub fn track_frames<T: FrameTracker>(
    tracker: &mut T,
    n: usize,
    names: &dyn Fn(usize) -> String,
    frame: &mut dyn FnMut(usize) -> Result<T::Input>,
    init: &Quad,
    gt: Option<&[Quad]>,
    protocol: Protocol,
    bad: BadFrames,
    progress: &Progress,
) -> Result<(Vec<CornerRow>, Summary)> {
    let mut rows = vec![CornerRow { frame: names(0), corners: Some(*init) }];
    let mut errors = Vec::new();
    let (mut seconds, mut updates, mut lost, mut bad_frames) = (0.0, 0, 0, 0);
    for i in 1..n {
        let corners = match frame(i) {
            Ok(f) => {
                if protocol == Protocol::ResetToInit {
                    tracker.reset()?;
                }
                let t0 = Instant::now();
                let r = tracker.update(&f)?;
                seconds += t0.elapsed().as_secs_f64();
                updates += 1;
                r.status.is_ok().then_some(r.corners)
            }
            Err(e) if bad == BadFrames::Skip && e.is_bad_frame() => {
                progress.println(&format!("skipped: {e}"));
                bad_frames += 1;
                None
            }
            Err(e) => return Err(e),
        };
        lost += usize::from(corners.is_none());
        if let Some(gt) = gt {
            errors.push(alignment_error(corners.as_ref(), &gt[i]));
        }
        rows.push(CornerRow { frame: names(i), corners });
        progress.inc(1);
    }
    let has_gt = gt.is_some() && n > 1;
    let scored: Vec<f64> = errors.iter().map(|&e| scored_error(e)).collect();
    let summary = Summary {
        frames: n,
        tracked: n.saturating_sub(1),
        lost,
        bad_frames,
        update_seconds: seconds,
        updates,
        mean_error_all: (has_gt && !scored.is_empty()).then(|| scored.iter().sum::<f64>() / scored.len() as f64),
        mean_error_tracked: if has_gt { mean_finite(&errors) } else { None },
        success_rate_2px: has_gt.then(|| success_rate(&errors, 2.0)),
    };
    Ok((rows, summary))
}
