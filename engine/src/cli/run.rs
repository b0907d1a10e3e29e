//! The tracking loop shared by `track` and `demo`, and its summary.
use std::time::Instant;

use regtrack::io::CornerRow;
use regtrack::metrics::{alignment_error, mean_finite, success_rate};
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
pub struct Summary {
    pub frames: usize,
    pub tracked: usize,
    pub failures: usize,
    pub update_seconds: f64,
    pub mean_error: Option<f64>,
    pub success_rate_2px: Option<f64>,
}

impl Summary {
    pub fn mean_update_ms(&self) -> f64 {
        1e3 * self.update_seconds / self.tracked.max(1) as f64
    }
    pub fn update_fps(&self) -> f64 {
        if self.update_seconds > 0.0 {
            self.tracked as f64 / self.update_seconds
        } else {
            0.0
        }
    }
    pub fn print(&self) {
        println!("frames:               {} ({} tracked after the initial frame)", self.frames, self.tracked);
        println!("failures:             {}", self.failures);
        println!("mean update time:     {:.3} ms/frame", self.mean_update_ms());
        println!("update-only speed:    {:.1} frames/s", self.update_fps());
        if let (Some(e), Some(sr)) = (self.mean_error, self.success_rate_2px) {
            println!("mean alignment error: {e:.4} px");
            println!("success rate @ 2 px:  {:.2} %", 100.0 * sr);
        }
    }
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "frames": self.frames,
            "tracked_frames": self.tracked,
            "failures": self.failures,
            "mean_update_ms": self.mean_update_ms(),
            "update_fps": self.update_fps(),
            "mean_alignment_error_px": self.mean_error,
            "success_rate_2px": self.success_rate_2px,
        })
    }
}

/// Tracks frames `1..n` (frame 0 initialised the tracker, with corners `init`). `frame(i)`
/// loads and preprocesses frame `i`; only `Tracker::update` is timed. Returns one row per
/// frame (frame 0 included) and the summary.
pub fn track_frames<T: FrameTracker>(
    tracker: &mut T,
    n: usize,
    names: &dyn Fn(usize) -> String,
    frame: &mut dyn FnMut(usize) -> Result<T::Input>,
    init: &Quad,
    gt: Option<&[Quad]>,
    protocol: Protocol,
) -> Result<(Vec<CornerRow>, Summary)> {
    let mut rows = vec![CornerRow { frame: names(0), corners: Some(*init) }];
    let mut errors = Vec::new();
    let (mut seconds, mut failures) = (0.0, 0);
    for i in 1..n {
        let f = frame(i)?;
        if protocol == Protocol::ResetToInit {
            tracker.reset()?;
        }
        let t0 = Instant::now();
        let r = tracker.update(&f)?;
        seconds += t0.elapsed().as_secs_f64();
        let corners = r.status.is_ok().then_some(r.corners);
        failures += usize::from(corners.is_none());
        if let Some(gt) = gt {
            errors.push(alignment_error(corners.as_ref(), &gt[i]));
        }
        rows.push(CornerRow { frame: names(i), corners });
    }
    let has_gt = gt.is_some() && n > 1;
    let summary = Summary {
        frames: n,
        tracked: n.saturating_sub(1),
        failures,
        update_seconds: seconds,
        mean_error: if has_gt { mean_finite(&errors) } else { None },
        success_rate_2px: has_gt.then(|| success_rate(&errors, 2.0)),
    };
    Ok((rows, summary))
}
