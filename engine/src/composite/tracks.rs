//! Patches tracked through a video by any tracker a spec names, the state an application keeps
//! between frames: the current frame, the objects with numeric ids, and their results. The
//! patch-side sibling of [`crate::points::PointTracks`]; the bindings (C ABI, Python) drive
//! this type, so they add no tracking logic of their own.
//!
//! After every update it checks each tracked patch's appearance ([`AppearanceCheck`]): a
//! result unlike the patch's last accepted one is a failure ([`Failure::Mismatch`](crate::batch::Failure::Mismatch), or
//! [`Failure::Flat`](crate::batch::Failure::Flat) without contrast), its corners those of the frame before, from where the
//! tracker then starts again.
use super::{AppearanceCheck, CompositeBatch, CompositeId, FrameSet, LayerConfig, DEFAULT_MIN_ZNCC};
use crate::batch::{Failure, TrackResult, TrackStatus};
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::image::Plane;

/// A patch's handle in a [`PatchTracks`]: numbered from 0 in the order patches are added,
/// never reused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PatchId(pub u64);

/// Patches (objects) tracked from frame to frame by one tracker configuration, any that
/// [`CompositeBatch`] takes (template trackers, pyramids, grids, cascades, parallel and
/// stochastic trackers).
///
/// ```
/// use regtrack_core::composite::PatchTracks;
/// use regtrack_core::{Plane, Quad};
/// let img = Plane::from_fn(160, 140, |x, y| ((x as f32 * 0.31).sin() * (y as f32 * 0.23).cos()) * 60.0 + 128.0);
/// let mut tracks = PatchTracks::new("esm/ssd/homography".parse().unwrap()).unwrap();
/// tracks.next_frame(img.clone()).unwrap();
/// let id = tracks.add(&Quad::from_rect(40.0, 35.0, 60.0, 50.0)).unwrap();
/// tracks.next_frame(img).unwrap();
/// let r = tracks.result(id).unwrap();
/// assert!(r.status.is_ok() && r.corners.alignment_error(&Quad::from_rect(40.0, 35.0, 60.0, 50.0)) < 1e-3);
/// ```
#[derive(Debug)]
pub struct PatchTracks {
    batch: CompositeBatch,
    /// The current frame; `None` before the first.
    frame: Option<FrameSet>,
    /// The live patches in the order they were added, with their batch handles and results
    /// (a patch's initial corners until its first update).
    patches: Vec<(PatchId, CompositeId, TrackResult)>,
    /// Their reference appearances (in the order of `patches`); `None` checks nothing.
    check: Option<AppearanceCheck>,
    /// The check's inputs and outputs per patch (kept, so that a frame allocates nothing):
    /// the results it judges (`None`: a failure already) and its verdicts.
    checked: Vec<Option<Quad>>,
    verdicts: Vec<std::result::Result<(), Failure>>,
    next_id: u64,
}

impl PatchTracks {
    /// No frame and no patch yet, tracked with `cfg` (checked here), with the appearance check
    /// at its default bar ([`DEFAULT_MIN_ZNCC`]).
    pub fn new(cfg: LayerConfig) -> Result<Self> {
        Self::with_min_zncc(cfg, Some(DEFAULT_MIN_ZNCC))
    }

    /// As [`Self::new`] with the appearance check's bar `min_zncc` (in `[-1, 1]`), or without
    /// the check (`None`: the trackers' own statuses only, as `regtrack eval` scores them).
    pub fn with_min_zncc(cfg: LayerConfig, min_zncc: Option<f64>) -> Result<Self> {
        let check = min_zncc.map(AppearanceCheck::new).transpose()?;
        Ok(Self {
            batch: CompositeBatch::new(cfg)?,
            frame: None,
            patches: Vec::new(),
            check,
            checked: Vec::new(),
            verdicts: Vec::new(),
            next_id: 0,
        })
    }

    /// Sets the appearance check's bar (`None`: no check). The references of the patches
    /// there are become their appearance at their current corners on the current frame.
    pub fn set_min_zncc(&mut self, min_zncc: Option<f64>) -> Result<()> {
        self.check = min_zncc.map(AppearanceCheck::new).transpose()?;
        if let (Some(c), Some(frame)) = (&mut self.check, &self.frame) {
            for (_, _, r) in &self.patches {
                c.push(frame.gray(), &r.corners);
            }
        }
        Ok(())
    }

    /// The appearance check's bar (`None`: no check).
    pub fn min_zncc(&self) -> Option<f64> {
        self.check.as_ref().map(AppearanceCheck::min_zncc)
    }

    /// The configuration.
    pub fn config(&self) -> &LayerConfig {
        self.batch.config()
    }

    /// The current frame's width and height (`None` before the first frame).
    pub fn frame_size(&self) -> Option<(usize, usize)> {
        self.frame.as_ref().map(FrameSet::size)
    }

    /// Moves on to `frame`: the first frame only becomes the current one; every later frame
    /// tracks each patch into it ([`Self::result`]). A patch that fails stays in the set with
    /// its failure status (remove it, or move it with [`Self::set_corners`]). A frame of another
    /// size than the current one is an error that changes nothing.
    pub fn next_frame(&mut self, frame: Plane) -> Result<()> {
        let set = FrameSet::new(frame);
        if let Some((w, h)) = self.frame_size() {
            if set.size() != (w, h) {
                let (fw, fh) = set.size();
                return Err(Error::InvalidImage(format!(
                    "the frame is {fw}x{fh}, the patch tracker's current frame is {w}x{h}"
                )));
            }
            self.batch.update(&set)?;
            if let Some(c) = &mut self.check {
                // Every result the tracker calls tracked, judged at once (on rayon's threads
                // from `appearance::PARALLEL_FROM` patches on).
                self.checked.clear();
                for (_, id, _) in &self.patches {
                    let new = self.batch.result(*id)?;
                    self.checked.push(new.status.is_ok().then_some(new.corners));
                }
                self.verdicts.resize(self.patches.len(), Ok(()));
                c.check_all(set.gray(), &self.checked, &mut self.verdicts);
            }
            for (i, (_, id, r)) in self.patches.iter_mut().enumerate() {
                let new = self.batch.result(*id)?;
                let verdict = if self.check.is_some() { self.verdicts[i] } else { Ok(()) };
                *r = match verdict {
                    Ok(()) => new,
                    Err(f) => {
                        // Back to where the frame started, and the tracker with it.
                        self.batch.set_corners(*id, &r.corners)?;
                        TrackResult { corners: r.corners, status: TrackStatus::Failed(f), iterations: new.iterations }
                    }
                };
            }
        }
        self.frame = Some(set);
        Ok(())
    }

    /// Adds a patch on the region `corners` (UL, UR, LR, LL) of the current frame and returns
    /// its id (errors as the tracker's: a degenerate quad, one outside the image, a textureless
    /// patch).
    pub fn add(&mut self, corners: &Quad) -> Result<PatchId> {
        let frame = self.frame.as_ref().ok_or(Error::NotInitialized)?;
        let bid = self.batch.add(frame, corners)?;
        let id = PatchId(self.next_id);
        self.next_id += 1;
        let r = self.batch.result(bid)?;
        if let Some(c) = &mut self.check {
            c.push(frame.gray(), corners);
        }
        self.patches.push((id, bid, r));
        Ok(id)
    }

    /// Stops tracking patch `id`.
    pub fn remove(&mut self, id: PatchId) -> Result<()> {
        let i = self.index(id)?;
        self.batch.remove(self.patches[i].1)?;
        self.patches.remove(i);
        if let Some(c) = &mut self.check {
            c.remove(i);
        }
        Ok(())
    }

    /// Moves patch `id`'s estimate to `corners` (e.g. a re-detection), from where the next
    /// frame is tracked; its result is then those corners with the status `Initialized`.
    pub fn set_corners(&mut self, id: PatchId, corners: &Quad) -> Result<()> {
        let i = self.index(id)?;
        let bid = self.patches[i].1;
        self.batch.set_corners(bid, corners)?;
        if let (Some(c), Some(frame)) = (&mut self.check, &self.frame) {
            c.set(i, frame.gray(), corners);
        }
        self.patches[i].2 = TrackResult { corners: *corners, status: TrackStatus::Initialized, iterations: 0 };
        Ok(())
    }

    /// Patch `id`'s result of the last update (its corners as added, or as set, before one).
    pub fn result(&self, id: PatchId) -> Result<TrackResult> {
        Ok(self.patches[self.index(id)?].2)
    }

    /// Every patch with its result, in the order they were added.
    pub fn results(&self) -> impl ExactSizeIterator<Item = (PatchId, &TrackResult)> + '_ {
        self.patches.iter().map(|(id, _, r)| (*id, r))
    }

    /// Number of patches.
    pub fn len(&self) -> usize {
        self.patches.len()
    }

    /// Whether there is no patch.
    pub fn is_empty(&self) -> bool {
        self.patches.is_empty()
    }

    fn index(&self, id: PatchId) -> Result<usize> {
        // (Ids grow in the order patches are added, and removal keeps the order.)
        self.patches.binary_search_by_key(&id, |p| p.0).map_err(|_| Error::UnknownPatch(id.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::warp_image;
    use glam::{DMat3, DVec2};

    #[test]
    fn tracks_a_translation_and_keeps_ids() {
        let src =
            crate::image::load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/gravel.png")).unwrap();
        let shift = DVec2::new(2.5, -1.5);
        let moved = warp_image(&src, &DMat3::from_translation(shift));
        for spec in ["iclk/ssd/translation", "esm/ncc/homography", "grid,grid=5x5,patch=15 + iclk/ssd"] {
            let mut t = PatchTracks::new(spec.parse().unwrap()).unwrap();
            assert!(matches!(t.add(&Quad::from_rect(10.0, 10.0, 50.0, 50.0)), Err(Error::NotInitialized)));
            t.next_frame(src.clone()).unwrap();
            let quads: Vec<Quad> = (0..4).map(|i| Quad::from_rect(60.0 + 90.0 * i as f64, 80.0, 60.0, 50.0)).collect();
            let ids: Vec<PatchId> = quads.iter().map(|q| t.add(q).unwrap()).collect();
            assert_eq!(ids, (0..4).map(PatchId).collect::<Vec<_>>());
            assert_eq!(t.result(ids[0]).unwrap().status, TrackStatus::Initialized);
            t.remove(ids[1]).unwrap();
            assert!(matches!(t.result(ids[1]), Err(Error::UnknownPatch(1))));
            t.next_frame(moved.clone()).unwrap();
            assert_eq!(t.len(), 3);
            for (id, r) in t.results() {
                let want = Quad(quads[id.0 as usize].0.map(|c| c + shift));
                assert!(r.status.is_ok() && r.corners.alignment_error(&want) < 0.1, "{spec} {id:?}: {r:?}");
            }
            let e = t.next_frame(Plane::from_fn(30, 20, |x, _| x as f32)).unwrap_err();
            assert!(e.to_string().contains("30x20"), "{e}");
            assert!(t.add(&Quad::from_rect(-5.0, 0.0, 20.0, 20.0)).is_err());
            assert_eq!(t.len(), 3);
        }
    }
}
