//! Point tracks through a video, the state a SLAM / VIO front end keeps between frames: the
//! previous frame's pyramid, the live points with their ids, and the results of the last
//! update. `regtrack track-points` and the bindings (C ABI, Python) drive this one type, so
//! their tracks are the same by construction.
//!
//! Each frame's pyramid is built once ([`PointPyramid::rebuild`] into the buffers of the frame
//! before last) and serves as the next update's "previous" pyramid; a point that an update
//! loses ([`PointStatus::is_ok`] false) leaves the live set, its last result stays readable
//! until the next update.
use std::fmt;
use std::ops::Range;

use glam::DVec2;

use super::{shi_tomasi_avoiding, KltConfig, PointPyramid, PointResult, PointTracker};
use crate::error::{Error, Result};
use crate::image::Plane;

/// Shi-Tomasi quality level of [`PointTracks::detect`]: corners at least this fraction of the
/// strongest one's response (OpenCV's `qualityLevel` of `goodFeaturesToTrack`).
pub const DETECT_QUALITY: f64 = 0.01;
/// Side of the block over which [`PointTracks::detect`] sums the structure tensor.
pub const DETECT_BLOCK: usize = 3;

/// A point's handle in a [`PointTracks`]: numbered from 0 in the order points are added, never
/// reused.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PointId(pub u64);

impl fmt::Display for PointId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Points tracked from frame to frame with the `klt` tracker ([`PointTracker`]).
///
/// ```
/// use regtrack_core::points::{KltConfig, PointTracks};
/// use regtrack_core::{DVec2, Plane};
/// let texture = |dx: f32| Plane::from_fn(120, 100, move |x, y| {
///     let (x, y) = (x as f32 - dx, y as f32);
///     128.0 + 60.0 * ((x * 0.21).sin() * (y * 0.17).cos() + (0.13 * (x + y)).sin())
/// });
/// let mut tracks = PointTracks::new("klt".parse::<KltConfig>().unwrap()).unwrap();
/// tracks.next_frame(texture(0.0)).unwrap();
/// let ids = tracks.add(&[DVec2::new(60.0, 50.0)]).unwrap();
/// tracks.next_frame(texture(1.5)).unwrap();
/// let (id, r) = tracks.last_update().next().unwrap();
/// assert_eq!(id.0, ids.start);
/// assert!(r.status.is_ok() && (r.position - DVec2::new(61.5, 50.0)).length() < 0.05);
/// ```
#[derive(Debug)]
pub struct PointTracks {
    tracker: PointTracker,
    /// The current frame (what [`Self::detect`] reads); `None` before the first.
    frame: Option<Plane>,
    /// The current frame's pyramid, and the buffers the next one is built in.
    prev: PointPyramid,
    next: PointPyramid,
    /// The live points: ids and positions in the current frame.
    ids: Vec<PointId>,
    points: Vec<DVec2>,
    /// The last update: the ids it tracked and their results (lost points included).
    last_ids: Vec<PointId>,
    last: Vec<PointResult>,
    next_id: u64,
}

impl PointTracks {
    /// No frame and no point yet, tracked with `cfg` (checked here).
    pub fn new(cfg: KltConfig) -> Result<Self> {
        Ok(Self {
            tracker: PointTracker::new(cfg)?,
            frame: None,
            prev: PointPyramid::default(),
            next: PointPyramid::default(),
            ids: Vec::new(),
            points: Vec::new(),
            last_ids: Vec::new(),
            last: Vec::new(),
            next_id: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &KltConfig {
        self.tracker.config()
    }

    /// The current frame's width and height (`None` before the first frame).
    pub fn frame_size(&self) -> Option<(usize, usize)> {
        self.frame.as_ref().map(|f| (f.width(), f.height()))
    }

    /// Moves on to `frame`: the first frame only becomes the current one; every later frame
    /// tracks each live point into it ([`Self::last_update`] has the results) and drops the
    /// points it loses. A frame of another size than the current one is an error that changes
    /// nothing (the next frame of the right size is tracked from the current one).
    pub fn next_frame(&mut self, frame: Plane) -> Result<()> {
        let cfg = *self.tracker.config();
        let Some(cur) = &self.frame else {
            self.prev.rebuild(&frame, &cfg);
            self.frame = Some(frame);
            return Ok(());
        };
        if (cur.width(), cur.height()) != (frame.width(), frame.height()) {
            return Err(Error::InvalidImage(format!(
                "the frame is {}x{}, the point tracker's current frame is {}x{}",
                frame.width(),
                frame.height(),
                cur.width(),
                cur.height()
            )));
        }
        self.next.rebuild(&frame, &cfg);
        self.last.clear();
        self.last.resize(self.points.len(), PointResult::BLANK);
        self.tracker.track_into(&self.prev, &self.next, &self.points, None, &mut self.last)?;
        self.last_ids.clone_from(&self.ids);
        let mut live = 0;
        for (i, r) in self.last.iter().enumerate() {
            if r.status.is_ok() {
                self.ids[live] = self.ids[i];
                self.points[live] = r.position;
                live += 1;
            }
        }
        self.ids.truncate(live);
        self.points.truncate(live);
        std::mem::swap(&mut self.prev, &mut self.next);
        self.frame = Some(frame);
        Ok(())
    }

    /// Adds `points` of the current frame (each finite and on the image) and returns their ids,
    /// consecutive. An invalid point is an error that adds none.
    pub fn add(&mut self, points: &[DVec2]) -> Result<Range<u64>> {
        let (w, h) = self.frame_size().ok_or(Error::NotInitialized)?;
        let on_image =
            |p: &DVec2| p.is_finite() && p.x >= 0.0 && p.y >= 0.0 && p.x <= (w - 1) as f64 && p.y <= (h - 1) as f64;
        if let Some((i, p)) = points.iter().enumerate().find(|(_, p)| !on_image(p)) {
            return Err(Error::InvalidArgument(format!(
                "point {i} ({}, {}) is not on the {w}x{h} frame (x in [0, {}], y in [0, {}])",
                p.x,
                p.y,
                w - 1,
                h - 1
            )));
        }
        let first = self.next_id;
        for p in points {
            self.ids.push(PointId(self.next_id));
            self.points.push(*p);
            self.next_id += 1;
        }
        Ok(first..self.next_id)
    }

    /// Detects up to `max` Shi-Tomasi corners of the current frame ([`DETECT_QUALITY`],
    /// [`DETECT_BLOCK`]), at least `min_distance` px from each other and from every live point,
    /// and adds them (strongest first); returns their ids.
    pub fn detect(&mut self, max: usize, min_distance: f64) -> Result<Range<u64>> {
        let frame = self.frame.as_ref().ok_or(Error::NotInitialized)?;
        if !(min_distance >= 0.0 && min_distance.is_finite()) {
            return Err(Error::InvalidArgument(format!("min_distance {min_distance}: must be finite and 0 or more")));
        }
        let new = shi_tomasi_avoiding(frame, max, DETECT_QUALITY, min_distance, DETECT_BLOCK, &self.points)?;
        self.add(&new)
    }

    /// Stops tracking the live point `id`.
    pub fn remove(&mut self, id: PointId) -> Result<()> {
        let i = self.ids.iter().position(|&x| x == id).ok_or(Error::UnknownPoint(id.0))?;
        self.ids.remove(i);
        self.points.remove(i);
        Ok(())
    }

    /// Number of live points.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether no point is live.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The live points' ids, in the order of [`Self::positions`] (added order, lost ones left
    /// out).
    pub fn ids(&self) -> &[PointId] {
        &self.ids
    }

    /// The live points' positions in the current frame.
    pub fn positions(&self) -> &[DVec2] {
        &self.points
    }

    /// The live points whose id is `first` or later, in id order: the points the last
    /// [`Self::add`] or [`Self::detect`] returned `first..` for, still live (ids grow in the order
    /// points are added and the live list keeps that order).
    pub fn since(&self, first: u64) -> impl ExactSizeIterator<Item = (PointId, DVec2)> + '_ {
        let k = self.ids.partition_point(|id| id.0 < first);
        self.ids[k..].iter().copied().zip(self.points[k..].iter().copied())
    }

    /// Every point the last [`Self::next_frame`] tracked, lost ones included, with its result
    /// (nothing before the second frame). Points added since are not in it.
    pub fn last_update(&self) -> impl ExactSizeIterator<Item = (PointId, &PointResult)> + '_ {
        self.last_ids.iter().copied().zip(&self.last)
    }

    /// The last update's ids and results as two slices of one length.
    pub fn last_results(&self) -> (&[PointId], &[PointResult]) {
        (&self.last_ids, &self.last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::warp_image;
    use glam::DMat3;

    fn gravel() -> Plane {
        crate::image::load_gray(concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/images/gravel.png")).unwrap()
    }

    #[test]
    fn tracks_a_translation_drops_lost_points_and_keeps_ids() {
        let src = gravel();
        let shift = DVec2::new(1.75, -1.25);
        let moved = warp_image(&src, &DMat3::from_translation(shift));
        let mut t = PointTracks::new(KltConfig::default()).unwrap();
        assert!(matches!(t.add(&[DVec2::ONE]), Err(Error::NotInitialized)));
        t.next_frame(src.clone()).unwrap();
        assert_eq!(t.last_update().len(), 0);
        let ids = t.detect(50, 7.0).unwrap();
        assert_eq!(ids, 0..50);
        // One point on the border leaves the image when the frame moves left and up.
        let edge = t.add(&[DVec2::new(0.0, (src.height() - 1) as f64)]).unwrap();
        t.remove(PointId(3)).unwrap();
        assert!(matches!(t.remove(PointId(3)), Err(Error::UnknownPoint(3))));
        let before: Vec<(PointId, DVec2)> = t.ids().iter().copied().zip(t.positions().iter().copied()).collect();
        t.next_frame(moved).unwrap();
        assert_eq!(t.last_update().len(), 50);
        let mut lost = 0;
        for ((id, r), (id0, p0)) in t.last_update().zip(&before) {
            assert_eq!(id, *id0);
            if r.status.is_ok() {
                // Windows that reach the strip warp_image fills in at the border are not exact.
                let inner = p0.x >= 15.0
                    && p0.y >= 15.0
                    && p0.x <= (src.width() - 16) as f64
                    && p0.y <= (src.height() - 16) as f64;
                let e = (r.position - (*p0 + shift)).length();
                assert!(e < if inner { 0.05 } else { 0.2 }, "{id}: {:?} from {p0}", r.position);
            } else {
                lost += 1;
                assert!(!t.ids().contains(&id));
            }
        }
        assert!(lost >= 1 && !t.ids().contains(&PointId(edge.start)), "the border point is lost");
        assert_eq!(t.len(), 50 - lost);
        // New corners keep away from the live points and get new ids.
        let more = t.detect(20, 7.0).unwrap();
        assert_eq!(more.start, 51);
        let new: Vec<_> = t.since(more.start).collect();
        assert_eq!(new.len(), more.clone().count());
        assert!(new.iter().zip(more).all(|((id, _), want)| id.0 == want));
        let live = &t.positions()[..t.len() - new.len()];
        assert!(new.iter().all(|(_, n)| live.iter().all(|p| (*n - *p).length() >= 7.0)));
        assert_eq!(t.since(0).len(), t.len());
        assert_eq!(t.since(u64::MAX).len(), 0);
    }

    #[test]
    fn bad_input_is_an_error_that_changes_nothing() {
        let src = gravel();
        let mut t = PointTracks::new(KltConfig::default()).unwrap();
        t.next_frame(src.clone()).unwrap();
        t.add(&[DVec2::new(100.0, 100.0)]).unwrap();
        for bad in [DVec2::new(f64::NAN, 3.0), DVec2::new(-0.5, 3.0), DVec2::new(3.0, src.height() as f64)] {
            let e = t.add(&[DVec2::new(50.0, 50.0), bad]).unwrap_err();
            assert!(e.to_string().contains("point 1"), "{e}");
        }
        assert_eq!(t.len(), 1);
        let small = Plane::from_fn(40, 30, |x, y| (x * y) as f32);
        let e = t.next_frame(small).unwrap_err();
        assert!(e.to_string().contains("40x30"), "{e}");
        assert_eq!(t.frame_size(), Some((src.width(), src.height())));
        t.next_frame(src).unwrap();
        assert!(t.last_update().next().unwrap().1.status.is_ok(), "tracking resumes on a frame of the right size");
    }
}
