//! The layers composites are made of: template, pyramidal, grid, cascade, parallel and stochastic
//! (particle-filter and nearest-neighbour) trackers,
//! each a batch over the composite's objects, behind one enum so that a composite dispatches
//! once per layer and frame, never per object (thesis §7.1: any composite nests in any other).
use super::{CascadeBatch, CascadeConfig, CascadeId, FrameSet, GridBatch, GridConfig, GridId};
use super::{ParallelBatch, ParallelConfig, ParallelId};
use crate::batch::{TrackResult, TrackerBatch, TrackerId};
use crate::config::{Par, TrackerConfig};
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::pyramidal::{PyramidalBatch, PyramidalId};
use crate::stochastic::{NearestBatch, NnConfig, ParticleBatch, PfConfig, StochasticId};

/// What one layer of a composite (a cascade's stage, a parallel tracker's member) is.
#[derive(Clone, Debug, PartialEq)]
pub enum LayerConfig {
    /// A template tracker (any SM × AM × SSM).
    Template(TrackerConfig),
    /// A coarse-to-fine template tracker of this many levels.
    Pyramidal(TrackerConfig, usize),
    /// A grid tracker.
    Grid(GridConfig),
    /// A cascade.
    Cascade(Box<CascadeConfig>),
    /// A parallel tracker.
    Parallel(Box<ParallelConfig>),
    /// A particle filter (`stochastic`).
    Particle(Box<PfConfig>),
    /// A nearest-neighbour tracker (`stochastic`).
    Nearest(Box<NnConfig>),
}

impl LayerConfig {
    /// Sets the threading of every batch in this layer and the layers it is made of.
    pub fn set_par(&mut self, par: Par) {
        match self {
            LayerConfig::Template(c) | LayerConfig::Pyramidal(c, _) => c.par = par,
            LayerConfig::Grid(g) => g.par = par,
            LayerConfig::Cascade(c) => c.layers.iter_mut().for_each(|l| l.set_par(par)),
            LayerConfig::Parallel(p) => p.members.iter_mut().for_each(|l| l.set_par(par)),
            LayerConfig::Particle(c) => c.par = par,
            LayerConfig::Nearest(c) => c.par = par,
        }
    }

    /// Whether `pred` holds for this layer or any layer it is made of.
    pub fn any_layer(&self, pred: &dyn Fn(&LayerConfig) -> bool) -> bool {
        pred(self)
            || match self {
                LayerConfig::Cascade(c) => c.layers.iter().any(|l| l.any_layer(pred)),
                LayerConfig::Parallel(p) => p.members.iter().any(|l| l.any_layer(pred)),
                _ => false,
            }
    }

    /// Calls `f` with every template tracker's configuration in this layer and the layers it
    /// is made of, in order, with its pyramid levels (`None`: single level); a grid's patch
    /// sub-trackers count, `klt` ones do not.
    pub fn visit_templates(&self, f: &mut dyn FnMut(&TrackerConfig, Option<usize>)) {
        match self {
            LayerConfig::Template(c) => f(c, None),
            LayerConfig::Pyramidal(c, l) => f(c, Some(*l)),
            LayerConfig::Grid(g) => {
                if let super::SubTracker::Patch(c) = &g.sub {
                    f(c, None)
                }
            }
            LayerConfig::Cascade(c) => c.layers.iter().for_each(|l| l.visit_templates(f)),
            LayerConfig::Parallel(p) => p.members.iter().for_each(|l| l.visit_templates(f)),
            LayerConfig::Particle(_) | LayerConfig::Nearest(_) => {}
        }
    }
}

/// A layer's batch (the large ones boxed).
#[derive(Debug)]
pub(super) enum Layer {
    Template(Box<TrackerBatch>),
    Pyramidal(PyramidalBatch),
    Grid(Box<GridBatch>),
    Cascade(Box<CascadeBatch>),
    Parallel(Box<ParallelBatch>),
    Particle(Box<ParticleBatch>),
    Nearest(Box<NearestBatch>),
}

/// An object's handle in one layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum LayerId {
    Template(TrackerId),
    Pyramidal(PyramidalId),
    Grid(GridId),
    Cascade(CascadeId),
    Parallel(ParallelId),
    Particle(StochasticId),
    Nearest(StochasticId),
}

impl Layer {
    pub(super) fn new(cfg: &LayerConfig) -> Result<Self> {
        if let LayerConfig::Template(c) | LayerConfig::Pyramidal(c, _) = cfg {
            if c.rgb {
                return Err(Error::Config("composites track gray frames; drop rgb from their template layers".into()));
            }
        }
        Ok(match cfg {
            LayerConfig::Template(c) => Layer::Template(Box::new(TrackerBatch::new(c.clone())?)),
            LayerConfig::Pyramidal(c, l) => Layer::Pyramidal(PyramidalBatch::new(c.clone(), *l)?),
            LayerConfig::Grid(c) => Layer::Grid(Box::new(GridBatch::new(c.clone())?)),
            LayerConfig::Cascade(c) => Layer::Cascade(Box::new(CascadeBatch::new((**c).clone())?)),
            LayerConfig::Parallel(c) => Layer::Parallel(Box::new(ParallelBatch::new((**c).clone())?)),
            LayerConfig::Particle(c) => Layer::Particle(Box::new(ParticleBatch::new((**c).clone())?)),
            LayerConfig::Nearest(c) => Layer::Nearest(Box::new(NearestBatch::new((**c).clone())?)),
        })
    }

    pub(super) fn add(&mut self, frame: &FrameSet, corners: &Quad) -> Result<LayerId> {
        self.add_start(&Start::on(frame, corners))
    }

    /// Adds an object as `start` says: template trackers take their template from
    /// `start.template` and then move to `start.corners`; a grid (no template) starts on
    /// `start.now`. On an error nothing keeps the object.
    pub(super) fn add_start(&mut self, start: &Start<'_>) -> Result<LayerId> {
        let moved = start.template_corners != start.corners;
        Ok(match self {
            Layer::Template(b) => {
                let id = b.add(start.template.frame(), &start.template_corners)?;
                LayerId::Template(moved_to(
                    &mut **b,
                    id,
                    moved.then_some(&start.corners),
                    TrackerBatch::set_corners,
                    TrackerBatch::remove,
                )?)
            }
            Layer::Pyramidal(b) => {
                let id = b.add(start.template.pyramid(b.levels()), &start.template_corners)?;
                LayerId::Pyramidal(moved_to(
                    b,
                    id,
                    moved.then_some(&start.corners),
                    PyramidalBatch::set_corners,
                    PyramidalBatch::remove,
                )?)
            }
            Layer::Grid(b) => LayerId::Grid(b.add(start.now, &start.corners)?),
            Layer::Particle(b) => {
                let id = b.add(start.template.frame(), &start.template_corners)?;
                LayerId::Particle(moved_to(
                    &mut **b,
                    id,
                    moved.then_some(&start.corners),
                    ParticleBatch::set_corners,
                    ParticleBatch::remove,
                )?)
            }
            Layer::Nearest(b) => {
                let id = b.add(start.template.frame(), &start.template_corners)?;
                LayerId::Nearest(moved_to(
                    &mut **b,
                    id,
                    moved.then_some(&start.corners),
                    NearestBatch::set_corners,
                    NearestBatch::remove,
                )?)
            }
            Layer::Cascade(b) => LayerId::Cascade(b.add_start(start)?),
            Layer::Parallel(b) => LayerId::Parallel(b.add_start(start)?),
        })
    }

    pub(super) fn remove(&mut self, id: LayerId) -> Result<()> {
        match (self, id) {
            (Layer::Template(b), LayerId::Template(i)) => b.remove(i),
            (Layer::Pyramidal(b), LayerId::Pyramidal(i)) => b.remove(i),
            (Layer::Grid(b), LayerId::Grid(i)) => b.remove(i),
            (Layer::Cascade(b), LayerId::Cascade(i)) => b.remove(i),
            (Layer::Parallel(b), LayerId::Parallel(i)) => b.remove(i),
            (Layer::Particle(b), LayerId::Particle(i)) => b.remove(i),
            (Layer::Nearest(b), LayerId::Nearest(i)) => b.remove(i),
            _ => unreachable!("an id of this layer's kind"),
        }
    }

    pub(super) fn reset(&mut self, id: LayerId) -> Result<()> {
        match (self, id) {
            (Layer::Template(b), LayerId::Template(i)) => b.reset(i),
            (Layer::Pyramidal(b), LayerId::Pyramidal(i)) => b.reset(i),
            (Layer::Grid(b), LayerId::Grid(i)) => b.reset(i),
            (Layer::Cascade(b), LayerId::Cascade(i)) => b.reset(i),
            (Layer::Parallel(b), LayerId::Parallel(i)) => b.reset(i),
            (Layer::Particle(b), LayerId::Particle(i)) => b.reset(i),
            (Layer::Nearest(b), LayerId::Nearest(i)) => b.reset(i),
            _ => unreachable!("an id of this layer's kind"),
        }
    }

    pub(super) fn set_corners(&mut self, id: LayerId, corners: &Quad) -> Result<()> {
        match (self, id) {
            (Layer::Template(b), LayerId::Template(i)) => b.set_corners(i, corners),
            (Layer::Pyramidal(b), LayerId::Pyramidal(i)) => b.set_corners(i, corners),
            (Layer::Grid(b), LayerId::Grid(i)) => b.set_corners(i, corners),
            (Layer::Cascade(b), LayerId::Cascade(i)) => b.set_corners(i, corners),
            (Layer::Parallel(b), LayerId::Parallel(i)) => b.set_corners(i, corners),
            (Layer::Particle(b), LayerId::Particle(i)) => b.set_corners(i, corners),
            (Layer::Nearest(b), LayerId::Nearest(i)) => b.set_corners(i, corners),
            _ => unreachable!("an id of this layer's kind"),
        }
    }

    pub(super) fn update(&mut self, frame: &FrameSet) -> Result<()> {
        match self {
            Layer::Template(b) => b.update(frame.frame()),
            Layer::Pyramidal(b) => b.update(frame.pyramid(b.levels())),
            Layer::Grid(b) => b.update(frame),
            Layer::Cascade(b) => b.update(frame),
            Layer::Parallel(b) => b.update(frame),
            Layer::Particle(b) => b.update(frame.frame()),
            Layer::Nearest(b) => b.update(frame.frame()),
        }
    }

    pub(super) fn result(&self, id: LayerId) -> Result<TrackResult> {
        match (self, id) {
            (Layer::Particle(b), LayerId::Particle(i)) => b.result(i),
            (Layer::Nearest(b), LayerId::Nearest(i)) => b.result(i),
            (Layer::Template(b), LayerId::Template(i)) => b.result(i).copied(),
            (Layer::Pyramidal(b), LayerId::Pyramidal(i)) => b.result(i),
            (Layer::Grid(b), LayerId::Grid(i)) => b.result(i).copied(),
            (Layer::Cascade(b), LayerId::Cascade(i)) => b.result(i).copied(),
            (Layer::Parallel(b), LayerId::Parallel(i)) => b.result(i).copied(),
            _ => unreachable!("an id of this layer's kind"),
        }
    }
}

/// An object just added to `batch` as `id`, moved to `corners` when given (`set`); on an error
/// it is removed again (`remove`), so nothing keeps it.
fn moved_to<B, I: Copy>(
    batch: &mut B,
    id: I,
    corners: Option<&Quad>,
    set: fn(&mut B, I, &Quad) -> Result<()>,
    remove: fn(&mut B, I) -> Result<()>,
) -> Result<I> {
    if let Some(c) = corners {
        set(batch, id, c).inspect_err(|_| {
            let _ = remove(batch, id);
        })?;
    }
    Ok(id)
}

/// Selective pixel integration across layers (spec §6.3 step 3): when `next` is a template
/// layer configured with `spi` and `prev` a grid, the object's pixel mask in `next` becomes
/// the grid's inlier mask ([`GridBatch::inlier_mask`]); after a failed grid update the mask is
/// cleared, so the template tracker uses every pixel. Any other pair of layers: nothing.
pub(super) fn pass_inlier_mask(prev: &Layer, prev_id: LayerId, next: &mut Layer, next_id: LayerId) -> Result<()> {
    match (prev, prev_id, next, next_id) {
        (Layer::Grid(g), LayerId::Grid(gi), Layer::Template(t), LayerId::Template(ti)) if t.config().spi => {
            if g.result(gi)?.status.is_ok() {
                t.set_pixel_mask(ti, g.inlier_mask(gi)?)
            } else {
                t.clear_pixel_mask(ti)
            }
        }
        _ => Ok(()),
    }
}

/// How an object enters a layer: its template from `template_corners` of `template`, its
/// estimate at `corners` on `now`, the frame the batches are on (the same frame and corners
/// for a new object; a cascade's re-initialisation takes the template from an older frame).
pub(crate) struct Start<'a> {
    pub template: &'a FrameSet,
    pub template_corners: Quad,
    pub now: &'a FrameSet,
    pub corners: Quad,
}

impl<'a> Start<'a> {
    /// A new object on `corners` of `frame`.
    pub(crate) fn on(frame: &'a FrameSet, corners: &Quad) -> Self {
        Self { template: frame, template_corners: *corners, now: frame, corners: *corners }
    }
}

/// Adds an object to every layer as `start` says; on an error the layers that took it give it
/// back, and the error is returned.
pub(super) fn add_to_all(layers: &mut [Layer], start: &Start<'_>) -> Result<Vec<LayerId>> {
    let mut ids = Vec::with_capacity(layers.len());
    for layer in layers.iter_mut() {
        match layer.add_start(start) {
            Ok(id) => ids.push(id),
            Err(e) => {
                remove_from_all(layers, &ids)?;
                return Err(e);
            }
        }
    }
    Ok(ids)
}

/// Removes an object (its id in each layer) from the layers.
pub(super) fn remove_from_all(layers: &mut [Layer], ids: &[LayerId]) -> Result<()> {
    layers.iter_mut().zip(ids).try_for_each(|(l, i)| l.remove(*i))
}

/// Puts an object back on its initial region in every layer.
pub(super) fn reset_all(layers: &mut [Layer], ids: &[LayerId]) -> Result<()> {
    layers.iter_mut().zip(ids).try_for_each(|(l, i)| l.reset(*i))
}

/// Stores `o` in the first free entry of `objects` (or a new one) and returns its index.
pub(super) fn insert<T>(objects: &mut Vec<Option<T>>, o: T) -> usize {
    match objects.iter().position(Option::is_none) {
        Some(i) => {
            objects[i] = Some(o);
            i
        }
        None => {
            objects.push(Some(o));
            objects.len() - 1
        }
    }
}
