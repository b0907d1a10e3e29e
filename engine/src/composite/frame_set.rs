//! One video frame as the composite trackers consume it: the gray image, and what each layer
//! derives from it, made once on first use and shared by every layer and every object (thesis
//! §7.1: composites share their input image; spec `search-methods.md` §5.4 [R]: one pyramid
//! per frame for all sub-trackers).
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};

use crate::image::{Frame, Plane, Smoothing};
use crate::pyramidal::FramePyramid;

/// Pyramids of up to this many levels are kept per frame set (`PyramidalBatch`'s limit).
const MAX_LEVELS: usize = 8;

/// Source of [`FrameSet::id`]: every frame set made in the process gets another number.
static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// A gray frame with its tracking [`Frame`] (smoothed as single trackers expect it) made on
/// first use. A grid tracker's point pyramid is built by the grid itself, from [`gray`](Self::gray):
/// it keeps the previous frame's pyramid, and it builds only the part its sub-trackers read.
///
/// Cloning is cheap and shares everything (the image and what has been made from it, and the
/// id): a cascade's re-initialisation keeps its last frames so.
#[derive(Clone, Debug)]
pub struct FrameSet {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    id: u64,
    /// Shared on its own: a grid keeps the previous frame's image, not what was made from it.
    gray: Arc<Plane>,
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
        let inner = Inner {
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            gray: Arc::new(gray),
            smoothing,
            frame: OnceLock::new(),
            pyramids: Default::default(),
        };
        Self { inner: Arc::new(inner) }
    }

    /// A number no other frame set of this process has: composites use it to tell whether
    /// they have seen this frame already.
    pub fn id(&self) -> u64 {
        self.inner.id
    }

    /// The gray image as given.
    pub fn gray(&self) -> &Plane {
        &self.inner.gray
    }

    /// The gray image, shared (what a grid keeps of the frame it was last on).
    pub(crate) fn gray_shared(&self) -> Arc<Plane> {
        self.inner.gray.clone()
    }

    /// The smoothed tracking frame (made on the first call).
    pub fn frame(&self) -> &Frame {
        let i = &*self.inner;
        i.frame.get_or_init(|| Frame::new(&i.gray, Some(&i.smoothing)))
    }

    /// The `levels`-level pyramid of coarse-to-fine template trackers (made on the first call;
    /// `levels` is clamped to 1..=8, `PyramidalBatch`'s range).
    pub fn pyramid(&self, levels: usize) -> &FramePyramid {
        let l = levels.clamp(1, MAX_LEVELS);
        let i = &*self.inner;
        i.pyramids[l - 1].get_or_init(|| FramePyramid::new(&i.gray, l, &i.smoothing))
    }

    /// Width and height.
    pub fn size(&self) -> (usize, usize) {
        (self.inner.gray.width(), self.inner.gray.height())
    }
}
