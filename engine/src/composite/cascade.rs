//! Cascade trackers (thesis §4.3, Fig. 7.3; spec `search-methods.md` §6.1, §6.3): layers run in
//! order on every frame, each starting from the output of the layers before it; with feedback
//! (on by default) the cascade's output starts the first layer on the next frame.
//!
//! ```text
//! layer 0:        update                                 out = its result
//! layer j ≥ 1:    set_corners(out)
//!                 [spi] a template layer after a grid: pixel mask = the grid's inlier cells
//!                 update                                 out = its result, unless rejected:
//!                 [reject] failed, or ‖result − out‖₂ over the 8 corner coordinates > reject
//!                          → keep out (RKLT's rule, MTF's rkl_failure_thresh = 15)
//!                 [reinit] failed, non-finite, or E_AL(result, out) > threshold → flag
//! [reinit] flagged: every layer starts again on the oldest of the last n frames with the
//!          output it had there, the frames since are replayed, and the object continues from
//!          the replay's output (spec §6.2; MTF's casc_reinit_err_thresh = 1, frame gap 1)
//! [failed] out failed: its corners are the object's at the start of the frame
//! feedback:       layer 0 set_corners(out)
//! ```
//!
//! The replay runs in a cascade of this one object (the other objects of the batch do not move),
//! whose layers then take the object's place in the batch's layers: template trackers with the
//! template of the oldest frame, grids on the current frame, all at the replay's output. A
//! re-initialisation allocates (it is a recovery, not the steady state).
//!
//! A [`CascadeBatch`] holds N objects; every layer is one batch over the N (one
//! [`TrackerBatch`] of N template trackers, one [`GridBatch`] of N grids, ...), so each layer's
//! work is one batched call per frame. Layers nest: a layer may be a cascade itself, a parallel
//! tracker, a pyramidal tracker or a grid ([`LayerConfig`]).
//!
//! [`TrackerBatch`]: crate::batch::TrackerBatch
//! [`GridBatch`]: super::GridBatch
use super::layer::{
    add_to_all, insert, pass_inlier_mask, remove_from_all, reset_all, Layer, LayerConfig, LayerId, Start,
};
use super::{FrameSet, GridConfig};
use crate::batch::{TrackResult, TrackStatus};
use crate::config::{AmKind, SmKind, TrackerConfig};
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::ssm::estimate::{RobustMethod, RobustParams};
use crate::ssm::SsmKind;

/// Configuration of a cascade.
#[derive(Clone, Debug, PartialEq)]
pub struct CascadeConfig {
    /// The layers, first to last (at least two).
    pub layers: Vec<LayerConfig>,
    /// Start the first layer on each frame from the cascade's last output (default on).
    pub feedback: bool,
    /// Reject a later layer's output that failed or lies farther than this from the output
    /// so far (L2 norm over the 8 corner coordinates, pixels): the output so far stands
    /// (default off; 15 in the `lmes` and `rklt` presets).
    pub reject: Option<f64>,
    /// Failure detection with re-initialisation (spec §6.2; default off, as in the thesis).
    pub reinit: Option<Reinit>,
}

/// Failure detection with re-initialisation (thesis §4.3, App. A.2.2.6; spec §6.2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reinit {
    /// A later layer that fails, or ends farther than this from the output so far (alignment
    /// error: the mean distance of the four corners, px), flags a failure (default 1, MTF's
    /// `casc_reinit_err_thresh`).
    pub threshold: f64,
    /// Frames kept: the layers start again this many frames back (default 1, MTF's
    /// `casc_reinit_frame_gap`).
    pub frames: usize,
}

impl Default for Reinit {
    fn default() -> Self {
        Self { threshold: 1.0, frames: 1 }
    }
}

/// Whether layer result `r` flags a failure against the output so far `out` (spec §6.2): it
/// failed, its corners are not finite, or its alignment error to `out` exceeds `threshold`.
pub(crate) fn flags_failure(out: &TrackResult, r: &TrackResult, threshold: f64) -> bool {
    let within = r.corners.alignment_error(&out.corners) <= threshold;
    !(r.status.is_ok() && r.corners.is_finite() && within)
}

impl CascadeConfig {
    /// A cascade of `layers` with feedback and no rejection.
    pub fn new(layers: Vec<LayerConfig>) -> Self {
        Self { layers, feedback: true, reject: None, reinit: None }
    }

    /// LMES, the thesis's best tracker (§4.3, §9.1.3): an LMS grid of `klt` sub-trackers (SSD-CV:
    /// 10 × 10, 25 × 25 px, 4 levels) refined by ESM + NCC on the homography, the refinement
    /// rejected when it strays more than 15 px from the grid (spec §6.3).
    pub fn lmes() -> Self {
        let grid = GridConfig {
            estimator: RobustParams { method: RobustMethod::Lms, ..Default::default() },
            ..Default::default()
        };
        let esm = TrackerConfig { sm: SmKind::Esm, am: AmKind::Ncc, ssm: SsmKind::Homography, ..Default::default() };
        Self {
            layers: vec![LayerConfig::Grid(grid), LayerConfig::Template(esm)],
            feedback: true,
            reject: Some(15.0),
            reinit: None,
        }
    }

    /// RKLT (the RKLT paper behind thesis §4.3: coarse RANSAC features, accurate template
    /// registration): a RANSAC grid of `klt` sub-trackers refined by ICLK + SSD on the
    /// homography, rejected beyond 15 px from the grid.
    pub fn rklt() -> Self {
        let iclk = TrackerConfig { sm: SmKind::Iclk, am: AmKind::Ssd, ssm: SsmKind::Homography, ..Default::default() };
        Self {
            layers: vec![LayerConfig::Grid(GridConfig::default()), LayerConfig::Template(iclk)],
            feedback: true,
            reject: Some(15.0),
            reinit: None,
        }
    }

    /// Checks the layer count and the threshold (each layer's own configuration is checked when
    /// its batch is made).
    pub fn validate(&self) -> Result<()> {
        if self.layers.len() < 2 {
            return Err(Error::Config(format!("a cascade needs at least two layers, got {}", self.layers.len())));
        }
        if let Some(t) = self.reject {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::Config(format!("reject = {t}: must be a positive number of pixels")));
            }
        }
        if let Some(r) = self.reinit {
            if !(r.threshold.is_finite() && r.threshold > 0.0 && (1..=100).contains(&r.frames)) {
                return Err(Error::Config(format!(
                    "reinit: threshold {} must be a positive number of pixels and frames {} in 1..=100",
                    r.threshold, r.frames
                )));
            }
        }
        for (j, l) in self.layers.iter().enumerate() {
            let spi = matches!(l, LayerConfig::Template(c) if c.spi);
            if spi && !(j > 0 && matches!(self.layers[j - 1], LayerConfig::Grid(_))) {
                return Err(Error::Config(format!(
                    "spi: layer {} takes its pixel mask from a grid layer right before it, and there is none",
                    j + 1
                )));
            }
        }
        Ok(())
    }
}

/// Handle of an object in a [`CascadeBatch`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct CascadeId(usize);

/// One object: its id in every layer and its last output.
#[derive(Clone, Debug)]
struct CascadeObject {
    ids: Vec<LayerId>,
    result: TrackResult,
    /// The corners the object had when the current update started (a failed update's).
    start: Quad,
    /// Each layer's result in the last update (before feedback).
    layers: Vec<TrackResult>,
    /// Layers whose output the last update rejected.
    rejected: u32,
    /// With re-initialisation: the last `frames` frames the object was on (the one of its last
    /// update the newest) and its outputs there, oldest first: the ring buffer of spec §6.2.
    history: std::collections::VecDeque<(FrameSet, Quad)>,
    /// Re-initialisations so far.
    reinits: u32,
    /// Whether the last update flagged a failure.
    flagged: bool,
}

/// The cascade's output after layer `j`, from the output so far `out` and the layer's result
/// `r`: `r` unless `reject` is set and `r` failed or lies more than `reject` from `out`; the
/// iterations add up. Returns whether `r` was rejected.
pub(crate) fn combine(out: &mut TrackResult, r: &TrackResult, reject: Option<f64>) -> bool {
    let iterations = out.iterations + r.iterations;
    let rejected = reject.is_some_and(|t| !r.status.is_ok() || r.corners.l2_change(&out.corners) > t);
    if !rejected {
        *out = *r;
    }
    out.iterations = iterations;
    rejected
}

/// Many cascade trackers of one configuration.
#[derive(Debug)]
pub struct CascadeBatch {
    cfg: CascadeConfig,
    layers: Vec<Layer>,
    objects: Vec<Option<CascadeObject>>,
}

impl CascadeBatch {
    /// An empty batch with configuration `cfg` (checked here, every layer's too).
    pub fn new(cfg: CascadeConfig) -> Result<Self> {
        cfg.validate()?;
        let layers = cfg.layers.iter().map(Layer::new).collect::<Result<Vec<_>>>()?;
        Ok(Self { cfg, layers, objects: Vec::new() })
    }

    /// The configuration.
    pub fn config(&self) -> &CascadeConfig {
        &self.cfg
    }

    fn object(&self, id: CascadeId) -> Result<&CascadeObject> {
        self.objects
            .get(id.0)
            .and_then(Option::as_ref)
            .ok_or_else(|| Error::Config(format!("no object #{} in this cascade batch", id.0)))
    }

    /// Adds an object on the region `corners` of `frame`, in every layer. Errors as the
    /// layers' `add`; then no layer keeps it.
    pub fn add(&mut self, frame: &FrameSet, corners: &Quad) -> Result<CascadeId> {
        self.add_start(&Start::on(frame, corners))
    }

    /// Adds an object as `start` says (see [`Start`]).
    pub(super) fn add_start(&mut self, start: &Start<'_>) -> Result<CascadeId> {
        let ids = add_to_all(&mut self.layers, start)?;
        let result = TrackResult { corners: start.corners, status: TrackStatus::Initialized, iterations: 0 };
        let mut history = std::collections::VecDeque::new();
        if self.cfg.reinit.is_some() {
            history.push_back((start.now.clone(), start.corners));
        }
        let object = CascadeObject {
            layers: vec![result; ids.len()],
            ids,
            start: result.corners,
            result,
            rejected: 0,
            history,
            reinits: 0,
            flagged: false,
        };
        Ok(CascadeId(insert(&mut self.objects, object)))
    }

    /// Removes an object from every layer.
    pub fn remove(&mut self, id: CascadeId) -> Result<()> {
        let ids = self.object(id)?.ids.clone();
        remove_from_all(&mut self.layers, &ids)?;
        self.objects[id.0] = None;
        Ok(())
    }

    /// Puts an object back on its initial region in every layer.
    pub fn reset(&mut self, id: CascadeId) -> Result<()> {
        let ids = self.object(id)?.ids.clone();
        reset_all(&mut self.layers, &ids)?;
        let first = self.layers[0].result(ids[0])?.corners;
        let o = self.objects[id.0].as_mut().expect("checked");
        o.result = TrackResult { corners: first, status: TrackStatus::Initialized, iterations: 0 };
        // The replay can go back no further than the frame the object is on now.
        while o.history.len() > 1 {
            o.history.pop_front();
        }
        if let Some(last) = o.history.back_mut() {
            last.1 = first;
        }
        Ok(())
    }

    /// Moves an object's estimate to `corners` (the first layer starts there on the next frame).
    pub fn set_corners(&mut self, id: CascadeId, corners: &Quad) -> Result<()> {
        let first = self.object(id)?.ids[0];
        self.layers[0].set_corners(first, corners)?;
        let o = self.objects[id.0].as_mut().expect("checked");
        o.result.corners = *corners;
        if let Some(last) = o.history.back_mut() {
            last.1 = *corners;
        }
        Ok(())
    }

    /// Tracks every object into `frame`, layer by layer, each layer as one batch.
    pub fn update(&mut self, frame: &FrameSet) -> Result<()> {
        let reject = self.cfg.reject;
        for o in self.objects.iter_mut().flatten() {
            o.start = o.result.corners;
        }
        for j in 0..self.layers.len() {
            if j > 0 {
                let (before, after) = self.layers.split_at_mut(j);
                let (prev, layer) = (&before[j - 1], &mut after[0]);
                for o in self.objects.iter().flatten() {
                    // A failed output so far leaves the layer where it was.
                    if o.result.status.is_ok() {
                        let _ = layer.set_corners(o.ids[j], &o.result.corners);
                    }
                    pass_inlier_mask(prev, o.ids[j - 1], layer, o.ids[j])?;
                }
            }
            self.layers[j].update(frame)?;
            for o in self.objects.iter_mut().flatten() {
                let r = self.layers[j].result(o.ids[j])?;
                o.layers[j] = r;
                if j == 0 {
                    (o.result, o.rejected, o.flagged) = (r, 0, false);
                    continue;
                }
                if let Some(re) = self.cfg.reinit {
                    o.flagged |= flags_failure(&o.result, &r, re.threshold);
                }
                if combine(&mut o.result, &r, reject) {
                    o.rejected += 1;
                }
            }
        }
        for o in self.objects.iter_mut().flatten() {
            if !o.result.status.is_ok() {
                // A failed update leaves the object where the frame found it (the failing
                // layer's own corners are where the layers before it put the object).
                o.result.corners = o.start;
            }
        }
        if let Some(re) = self.cfg.reinit {
            for k in 0..self.objects.len() {
                if self.objects[k].as_ref().is_some_and(|o| o.flagged) {
                    self.reinitialize(k, frame)?;
                }
                if let Some(o) = self.objects[k].as_mut() {
                    o.history.push_back((frame.clone(), o.result.corners));
                    while o.history.len() > re.frames {
                        o.history.pop_front();
                    }
                }
            }
        }
        if self.cfg.feedback {
            // (After a failure, back to where the frame found the object.)
            for o in self.objects.iter().flatten() {
                let _ = self.layers[0].set_corners(o.ids[0], &o.result.corners);
            }
        }
        Ok(())
    }

    /// Re-initialises object `k`, flagged on `frame` (see the module doc): a cascade of this
    /// object alone starts on its oldest kept frame and output and replays the frames since;
    /// its outputs replace the kept ones and the object's result, and the object's layers
    /// start again as the replay's (templates of the oldest frame, at the replay's output).
    /// When the replay cannot start (its template is textureless there) the flagged result
    /// stands.
    fn reinitialize(&mut self, k: usize, frame: &FrameSet) -> Result<()> {
        let cfg = CascadeConfig { reinit: None, ..self.cfg.clone() };
        let o = self.objects[k].as_mut().expect("a live object");
        let Some((oldest, oldest_corners)) = o.history.front().cloned() else { return Ok(()) };
        let mut replay = CascadeBatch::new(cfg)?;
        let Ok(id) = replay.add(&oldest, &oldest_corners) else { return Ok(()) };
        for entry in o.history.iter_mut().skip(1) {
            replay.update(&entry.0)?;
            entry.1 = replay.result(id)?.corners;
        }
        replay.update(frame)?;
        let r = *replay.result(id)?;
        let layers: Vec<TrackResult> =
            (0..o.layers.len()).map(|j| replay.layer_result(id, j)).collect::<Result<_>>()?;
        let start = Start { template: &oldest, template_corners: oldest_corners, now: frame, corners: r.corners };
        // The object's place in the shared layers: the replay's state, the others untouched.
        let old_ids = o.ids.clone();
        let ids = match add_to_all(&mut self.layers, &start) {
            Ok(ids) => ids,
            // (Adding fails only where the replay's own add succeeded: not expected; the
            // flagged result then stands.)
            Err(_) => return Ok(()),
        };
        remove_from_all(&mut self.layers, &old_ids)?;
        let o = self.objects[k].as_mut().expect("a live object");
        (o.ids, o.result, o.layers, o.rejected) = (ids, r, layers, replay.rejected(id)?);
        o.reinits += 1;
        Ok(())
    }

    /// How many times an object has been re-initialised ([`CascadeConfig::reinit`]).
    pub fn reinits(&self, id: CascadeId) -> Result<u32> {
        Ok(self.object(id)?.reinits)
    }

    /// Whether the last update flagged a failure for the object (before its
    /// re-initialisation).
    pub fn flagged(&self, id: CascadeId) -> Result<bool> {
        Ok(self.object(id)?.flagged)
    }

    /// The result of an object's last update; `iterations` sums the layers'.
    pub fn result(&self, id: CascadeId) -> Result<&TrackResult> {
        Ok(&self.object(id)?.result)
    }

    /// Layer `j`'s result for an object in the last update, as the layer returned it (before
    /// the cascade's rejection rule and feedback).
    pub fn layer_result(&self, id: CascadeId, j: usize) -> Result<TrackResult> {
        let o = self.object(id)?;
        o.layers.get(j).copied().ok_or_else(|| Error::Config(format!("the cascade has no layer {j}")))
    }

    /// How many layers' outputs the last update rejected for this object.
    pub fn rejected(&self, id: CascadeId) -> Result<u32> {
        Ok(self.object(id)?.rejected)
    }
}
