//! A single tracker: a [`TrackerBatch`] of one. The whole public surface of the thesis's
//! `TrackerBase` (§7.1): create from a config, initialise on a frame with 4 corners, update on
//! a frame → corners + status.
use crate::batch::{TrackResult, TrackerBatch, TrackerId};
use crate::config::TrackerConfig;
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::image::Frame;

/// One tracker.
///
/// ```
/// use regtrack_core::{Frame, Plane, Quad, Tracker, TrackerConfig};
/// let img = Plane::from_fn(120, 100, |x, y| ((x as f32 * 0.3).sin() + (y as f32 * 0.2).cos()) * 60.0 + 128.0);
/// let frame = Frame::new(&img, Some(&Default::default()));
/// let mut t = Tracker::new(TrackerConfig::default()).unwrap();
/// t.initialize(&frame, &Quad::from_rect(30.0, 25.0, 50.0, 40.0)).unwrap();
/// let r = t.update(&frame).unwrap();
/// assert!(r.status.is_ok());
/// ```
#[derive(Debug)]
pub struct Tracker {
    batch: TrackerBatch,
    id: Option<TrackerId>,
}

impl Tracker {
    /// A tracker with configuration `cfg` (checked here).
    pub fn new(cfg: TrackerConfig) -> Result<Self> {
        Ok(Self { batch: TrackerBatch::with_capacity(cfg, 1)?, id: None })
    }

    /// Takes the region `corners` of `frame` as the template (replacing any previous one).
    pub fn initialize(&mut self, frame: &Frame, corners: &Quad) -> Result<()> {
        if let Some(id) = self.id.take() {
            self.batch.remove(id)?;
        }
        self.id = Some(self.batch.add(frame, corners)?);
        Ok(())
    }

    /// Tracks the region into `frame`.
    pub fn update(&mut self, frame: &Frame) -> Result<TrackResult> {
        let id = self.id.ok_or(Error::NotInitialized)?;
        self.batch.update(frame)?;
        self.batch.result(id).copied()
    }

    /// Puts the tracker back on its initial region (keeps the template).
    pub fn reset(&mut self) -> Result<()> {
        self.batch.reset(self.id.ok_or(Error::NotInitialized)?)
    }

    /// Moves the current estimate to `corners` (keeps the template); see
    /// [`TrackerBatch::set_corners`].
    pub fn set_corners(&mut self, corners: &Quad) -> Result<()> {
        self.batch.set_corners(self.id.ok_or(Error::NotInitialized)?, corners)
    }

    /// The current estimate of the region.
    pub fn corners(&self) -> Result<Quad> {
        Ok(self.batch.result(self.id.ok_or(Error::NotInitialized)?)?.corners)
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        self.batch.config()
    }
}
