//! Any composite behind one type: a batch of objects tracked by one [`LayerConfig`] (a grid,
//! cascade or parallel tracker, or a template tracker), so that a program that takes a tracker
//! spec at run time (`regtrack track`, `regtrack eval`, the bindings) drives every kind alike.
use super::layer::{Layer, LayerConfig, LayerId};
use super::FrameSet;
use crate::batch::TrackResult;
use crate::error::Result;
use crate::geometry::Quad;

/// Many objects tracked by one composite configuration; each update is one batched call per
/// layer, as in the composite's own batch type.
///
/// ```
/// use regtrack_core::composite::{CompositeBatch, FrameSet};
/// use regtrack_core::{Plane, Quad};
/// let img = Plane::from_fn(160, 140, |x, y| ((x as f32 * 0.31).sin() * (y as f32 * 0.23).cos()) * 60.0 + 128.0);
/// let frame = FrameSet::new(img);
/// let mut b = CompositeBatch::new("grid,grid=5x5,patch=15 + iclk/ssd".parse().unwrap()).unwrap();
/// let id = b.add(&frame, &Quad::from_rect(40.0, 35.0, 80.0, 70.0)).unwrap();
/// b.update(&frame).unwrap();
/// assert!(b.result(id).unwrap().status.is_ok());
/// ```
#[derive(Debug)]
pub struct CompositeBatch {
    cfg: LayerConfig,
    layer: Layer,
}

/// Handle of an object in a [`CompositeBatch`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CompositeId(LayerId);

impl CompositeBatch {
    /// An empty batch of `cfg` (checked here).
    pub fn new(cfg: LayerConfig) -> Result<Self> {
        Ok(Self { layer: Layer::new(&cfg)?, cfg })
    }

    /// The configuration.
    pub fn config(&self) -> &LayerConfig {
        &self.cfg
    }

    /// Adds an object on the region `corners` of `frame` (errors as the layers' `add`).
    pub fn add(&mut self, frame: &FrameSet, corners: &Quad) -> Result<CompositeId> {
        self.layer.add(frame, corners).map(CompositeId)
    }

    /// Removes an object.
    pub fn remove(&mut self, id: CompositeId) -> Result<()> {
        self.layer.remove(id.0)
    }

    /// Puts an object back on its initial region.
    pub fn reset(&mut self, id: CompositeId) -> Result<()> {
        self.layer.reset(id.0)
    }

    /// Moves an object's estimate to `corners`.
    pub fn set_corners(&mut self, id: CompositeId, corners: &Quad) -> Result<()> {
        self.layer.set_corners(id.0, corners)
    }

    /// Tracks every object into `frame`.
    pub fn update(&mut self, frame: &FrameSet) -> Result<()> {
        self.layer.update(frame)
    }

    /// An object's result of the last update.
    pub fn result(&self, id: CompositeId) -> Result<TrackResult> {
        self.layer.result(id.0)
    }
}

/// One object tracked by a composite that can start again where it started: its reset adds
/// it again on the frame and region it started on (a grid tracks from the frame it is on, so
/// putting its region back alone would track from the last frame). What `regtrack track` and
/// the evaluation's reset-to-init protocol drive.
#[derive(Debug)]
pub struct CompositeTracker {
    batch: CompositeBatch,
    id: Option<CompositeId>,
    start: Option<(FrameSet, Quad)>,
}

impl CompositeTracker {
    /// A composite of `cfg` (checked here) with no object yet.
    pub fn new(cfg: LayerConfig) -> Result<Self> {
        Ok(Self { batch: CompositeBatch::new(cfg)?, id: None, start: None })
    }

    /// The configuration.
    pub fn config(&self) -> &LayerConfig {
        self.batch.config()
    }

    /// Starts on the region `corners` of `frame` (replacing any earlier object).
    pub fn start(&mut self, frame: &FrameSet, corners: &Quad) -> Result<()> {
        if let Some(old) = self.id.take() {
            self.batch.remove(old)?;
        }
        self.id = Some(self.batch.add(frame, corners)?);
        self.start = Some((frame.clone(), *corners));
        Ok(())
    }

    /// Starts again on the frame and region of the last [`Self::start`]. A composite with a
    /// nearest-neighbour layer and no grid is put back on its region in place instead
    /// ([`CompositeBatch::reset`], what MTF's `setRegion` does): the NN index is built once
    /// from the template (thesis §4.2.1.1: it is too slow to build online), and a restart
    /// would build it again from another draw of samples (the batch seeds each addition anew).
    pub fn reset(&mut self) -> Result<()> {
        let (frame, corners) = self.start.clone().ok_or(crate::error::Error::NotInitialized)?;
        let cfg = self.batch.config();
        let nn = cfg.any_layer(&|l| matches!(l, LayerConfig::Nearest(_)));
        let grid = cfg.any_layer(&|l| matches!(l, LayerConfig::Grid(_)));
        match self.id {
            Some(id) if nn && !grid => self.batch.reset(id),
            _ => self.start(&frame, &corners),
        }
    }

    /// Tracks into `frame`.
    pub fn update(&mut self, frame: &FrameSet) -> Result<TrackResult> {
        let id = self.id.ok_or(crate::error::Error::NotInitialized)?;
        self.batch.update(frame)?;
        self.batch.result(id)
    }
}
