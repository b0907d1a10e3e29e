//! Parallel trackers (thesis §7.1 `ParallelTracker`; spec `search-methods.md` §6.5): several
//! trackers on the same object, each member one batch over the objects. The output combines the
//! corners of the members that did not fail (their mean, or the per-coordinate median), and the
//! members' spread, the largest alignment error between a member's corners and the output, is
//! reported as a failure cue (a failure above `max_spread`).
use super::layer::{add_to_all, insert, remove_from_all, reset_all, Layer, LayerConfig, LayerId, Start};
use super::FrameSet;
use crate::batch::{Failure, TrackResult, TrackStatus};
use crate::error::{Error, Result};
use crate::geometry::Quad;

/// How a parallel tracker combines its members' corners.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Combine {
    /// The mean of each corner.
    Mean,
    /// The median of each corner coordinate.
    Median,
}

/// Configuration of a parallel tracker.
#[derive(Clone, Debug, PartialEq)]
pub struct ParallelConfig {
    /// The members (at least two).
    pub members: Vec<LayerConfig>,
    /// How their corners are combined (default the mean).
    pub combine: Combine,
    /// A spread above this many pixels is a failure ([`Failure::NoConsensus`]; default off).
    pub max_spread: Option<f64>,
    /// Move every member to the output after each update (default off: each member continues
    /// from its own estimate).
    pub feedback: bool,
}

impl ParallelConfig {
    /// The mean of `members`, no spread limit, no feedback.
    pub fn new(members: Vec<LayerConfig>) -> Self {
        Self { members, combine: Combine::Mean, max_spread: None, feedback: false }
    }

    /// Checks the member count and the threshold.
    pub fn validate(&self) -> Result<()> {
        if self.members.len() < 2 {
            return Err(Error::Config(format!(
                "a parallel tracker needs at least two members, got {}",
                self.members.len()
            )));
        }
        if let Some(t) = self.max_spread {
            if !(t.is_finite() && t > 0.0) {
                return Err(Error::Config(format!("max_spread = {t}: must be a positive number of pixels")));
            }
        }
        Ok(())
    }
}

/// Handle of an object in a [`ParallelBatch`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ParallelId(usize);

#[derive(Clone, Debug)]
struct ParallelObject {
    ids: Vec<LayerId>,
    result: TrackResult,
    members: Vec<TrackResult>,
    spread: f64,
}

/// The combined corners of the members that did not fail, the spread and the status; `None`
/// when every member failed.
pub(crate) fn combine_members(
    members: &[TrackResult],
    how: Combine,
    max_spread: Option<f64>,
) -> Option<(Quad, f64, TrackStatus)> {
    let ok = || members.iter().filter(|r| r.status.is_ok());
    let n = ok().count();
    if n == 0 {
        return None;
    }
    let mut out = Quad([glam::DVec2::ZERO; 4]);
    for c in 0..4 {
        out.0[c] = match how {
            Combine::Mean => ok().map(|r| r.corners.0[c]).sum::<glam::DVec2>() / n as f64,
            Combine::Median => {
                let mut xs = [0.0f64; 16];
                let mut ys = [0.0f64; 16];
                let m = n.min(16);
                for (k, r) in ok().take(m).enumerate() {
                    (xs[k], ys[k]) = (r.corners.0[c].x, r.corners.0[c].y);
                }
                glam::DVec2::new(median(&mut xs[..m]), median(&mut ys[..m]))
            }
        };
    }
    let spread = ok().map(|r| r.corners.alignment_error(&out)).fold(0.0, f64::max);
    let too_wide = max_spread.is_some_and(|t| spread.is_nan() || spread > t);
    let status = if too_wide || out.degeneracy().is_some() {
        TrackStatus::Failed(Failure::NoConsensus)
    } else if ok().any(|r| r.status == TrackStatus::Converged) {
        TrackStatus::Converged
    } else {
        ok().next().expect("n > 0").status
    };
    Some((out, spread, status))
}

/// The median of `v` (the mean of the two middle values for an even count).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let k = v.len() / 2;
    if v.len() % 2 == 1 {
        v[k]
    } else {
        0.5 * (v[k - 1] + v[k])
    }
}

/// Many parallel trackers of one configuration.
#[derive(Debug)]
pub struct ParallelBatch {
    cfg: ParallelConfig,
    members: Vec<Layer>,
    objects: Vec<Option<ParallelObject>>,
}

impl ParallelBatch {
    /// An empty batch with configuration `cfg` (checked here, every member's too).
    pub fn new(cfg: ParallelConfig) -> Result<Self> {
        cfg.validate()?;
        if cfg.members.len() > 16 && cfg.combine == Combine::Median {
            return Err(Error::Config("the median combines at most 16 members".into()));
        }
        let members = cfg.members.iter().map(Layer::new).collect::<Result<Vec<_>>>()?;
        Ok(Self { cfg, members, objects: Vec::new() })
    }

    /// The configuration.
    pub fn config(&self) -> &ParallelConfig {
        &self.cfg
    }

    fn object(&self, id: ParallelId) -> Result<&ParallelObject> {
        self.objects
            .get(id.0)
            .and_then(Option::as_ref)
            .ok_or_else(|| Error::Config(format!("no object #{} in this parallel batch", id.0)))
    }

    /// Adds an object on the region `corners` of `frame`, in every member. Errors as the
    /// members' `add`; then no member keeps it.
    pub fn add(&mut self, frame: &FrameSet, corners: &Quad) -> Result<ParallelId> {
        self.add_start(&Start::on(frame, corners))
    }

    /// Adds an object as `start` says (see [`Start`]).
    pub(super) fn add_start(&mut self, start: &Start<'_>) -> Result<ParallelId> {
        let ids = add_to_all(&mut self.members, start)?;
        let result = TrackResult { corners: start.corners, status: TrackStatus::Initialized, iterations: 0 };
        let o = ParallelObject { members: vec![result; ids.len()], ids, result, spread: 0.0 };
        Ok(ParallelId(insert(&mut self.objects, o)))
    }

    /// Removes an object from every member.
    pub fn remove(&mut self, id: ParallelId) -> Result<()> {
        let ids = self.object(id)?.ids.clone();
        remove_from_all(&mut self.members, &ids)?;
        self.objects[id.0] = None;
        Ok(())
    }

    /// Puts an object back on its initial region in every member.
    pub fn reset(&mut self, id: ParallelId) -> Result<()> {
        let ids = self.object(id)?.ids.clone();
        reset_all(&mut self.members, &ids)?;
        let first = self.members[0].result(ids[0])?.corners;
        let o = self.objects[id.0].as_mut().expect("checked");
        (o.result, o.spread) = (TrackResult { corners: first, status: TrackStatus::Initialized, iterations: 0 }, 0.0);
        Ok(())
    }

    /// Moves an object's estimate to `corners` in every member.
    pub fn set_corners(&mut self, id: ParallelId, corners: &Quad) -> Result<()> {
        let ids = self.object(id)?.ids.clone();
        for (l, i) in self.members.iter_mut().zip(&ids) {
            l.set_corners(*i, corners)?;
        }
        self.objects[id.0].as_mut().expect("checked").result.corners = *corners;
        Ok(())
    }

    /// Tracks every object into `frame` with every member (each one batch), then combines.
    pub fn update(&mut self, frame: &FrameSet) -> Result<()> {
        for m in self.members.iter_mut() {
            m.update(frame)?;
        }
        for o in self.objects.iter_mut().flatten() {
            for (j, m) in self.members.iter().enumerate() {
                o.members[j] = m.result(o.ids[j])?;
            }
            let iterations = o.members.iter().map(|r| r.iterations).sum();
            match combine_members(&o.members, self.cfg.combine, self.cfg.max_spread) {
                Some((corners, spread, status)) => {
                    (o.result, o.spread) = (TrackResult { corners, status, iterations }, spread);
                }
                None => {
                    let failed = TrackStatus::Failed(Failure::NoConsensus);
                    (o.result, o.spread) =
                        (TrackResult { corners: o.result.corners, status: failed, iterations }, f64::NAN);
                }
            }
        }
        if self.cfg.feedback {
            for o in self.objects.iter().flatten() {
                if o.result.status.is_ok() {
                    for (l, i) in self.members.iter_mut().zip(&o.ids) {
                        let _ = l.set_corners(*i, &o.result.corners);
                    }
                }
            }
        }
        Ok(())
    }

    /// The combined result of an object's last update; `iterations` sums the members'.
    pub fn result(&self, id: ParallelId) -> Result<&TrackResult> {
        Ok(&self.object(id)?.result)
    }

    /// The largest alignment error between a (not failed) member's corners and the output in
    /// the last update, pixels (NaN when every member failed).
    pub fn spread(&self, id: ParallelId) -> Result<f64> {
        Ok(self.object(id)?.spread)
    }

    /// Member `j`'s result for an object in the last update.
    pub fn member_result(&self, id: ParallelId, j: usize) -> Result<TrackResult> {
        let o = self.object(id)?;
        o.members.get(j).copied().ok_or_else(|| Error::Config(format!("the parallel tracker has no member {j}")))
    }
}
