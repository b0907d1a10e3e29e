//! One video frame as the composite trackers consume it: the gray image, and what each layer
//! derives from it, made once on first use and shared by every layer and every object (thesis
//! §7.1: composites share their input image; spec `search-methods.md` §5.4 [R]: one pyramid
//! per frame for all sub-trackers).
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;

use crate::image::{Frame, Plane, Smoothing};
use crate::pyramidal::FramePyramid;

/// Pyramids of up to this many levels are kept per frame set (`PyramidalBatch`'s limit).
const MAX_LEVELS: usize = 8;

/// Source of [`FrameSet::id`]: every frame set made in the process gets another number.
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// A gray frame with its tracking [`Frame`] (smoothed as single trackers expect it) made on
/// first use. A grid tracker's point pyramid is built by the grid itself, from [`gray`](Self::gray):
/// it keeps the previous frame's pyramid, and it builds only the part its sub-trackers read.
#[derive(Debug)]
pub struct FrameSet {
    id: u64,
    gray: Plane,
    smoothing: Smoothing,
    frame: OnceLock<Frame>,
    /// `pyramids[l − 1]`: the `l`-level pyramid of coarse-to-fine template trackers.
    pyramids: [OnceLock<FramePyramid>; MAX_LEVELS],
}

impl FrameSet {
    /// The frame `gray` (8-bit intensity units), to be smoothed with the default 5×5 Gaussian
    /// for the template trackers (thesis §8.3).
    pub fn new(gray: Plane) -> Self {
        Self::with_smoothing(gray, Smoothing::default())
    }

    /// As [`new`](Self::new) with another smoothing for the template trackers' frame.
    pub fn with_smoothing(gray: Plane, smoothing: Smoothing) -> Self {
        Self {
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            gray,
            smoothing,
            frame: OnceLock::new(),
            pyramids: Default::default(),
        }
    }

    /// A number no other frame set of this process has: composites use it to tell whether
    /// they have seen this frame already.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The gray image as given.
    pub fn gray(&self) -> &Plane {
        &self.gray
    }

    /// The smoothed tracking frame (made on the first call).
    pub fn frame(&self) -> &Frame {
        self.frame.get_or_init(|| Frame::new(&self.gray, Some(&self.smoothing)))
    }

    /// The `levels`-level pyramid of coarse-to-fine template trackers (made on the first call;
    /// `levels` is clamped to 1..=8, `PyramidalBatch`'s range).
    pub fn pyramid(&self, levels: usize) -> &FramePyramid {
        let l = levels.clamp(1, MAX_LEVELS);
        self.pyramids[l - 1].get_or_init(|| FramePyramid::new(&self.gray, l, &self.smoothing))
    }

    /// Width and height.
    pub fn size(&self) -> (usize, usize) {
        (self.gray.width(), self.gray.height())
    }
}
