//! Coarse-to-fine tracking over a Gaussian pyramid, for any search method, appearance model and
//! state-space model (thesis §7.1 `PyramidalTracker`, App. A.1.4; spec `search-methods.md` §6.4).
//!
//! One [`TrackerBatch`] per level, all of the same configuration; level `l` sees the frame
//! scaled by `2^-l` and the corners scaled likewise. Each update:
//!
//! ```text
//! coarsest level:  start from the previous output · 2^-(L-1), update
//! finer level l:   set_region(result of level l+1 · 2), update
//! output:          level 0
//! ```
//! The frame pyramid ([`FramePyramid`]) is built once per frame and shared by every tracker.
use crate::batch::{TrackResult, TrackerBatch, TrackerId};
use crate::config::TrackerConfig;
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::image::{gaussian_pyramid, Frame, Plane, Smoothing};

/// A frame prepared for pyramidal tracking: one tracking [`Frame`] per level, level 0 the
/// full resolution, each further level half the size of the previous one.
#[derive(Debug)]
pub struct FramePyramid {
    levels: Vec<Frame>,
}

impl FramePyramid {
    /// `levels` levels of the gray image `img`: each level is subsampled from the previous one
    /// smoothed by `smoothing`, and each is then preprocessed like a single tracker's frame
    /// (smoothed by `smoothing`). Stops early when a level would be smaller than 2×2.
    pub fn new(img: &Plane, levels: usize, smoothing: &Smoothing) -> Self {
        let planes = gaussian_pyramid(img, levels.max(1), smoothing);
        Self { levels: planes.iter().map(|p| Frame::new(p, Some(smoothing))).collect() }
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Always false: a pyramid has at least its full-resolution level.
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }

    /// Level `l`.
    pub fn level(&self, l: usize) -> &Frame {
        &self.levels[l]
    }
}

fn scaled(q: &Quad, s: f64) -> Quad {
    Quad(q.0.map(|c| c * s))
}

/// Many coarse-to-fine trackers of one configuration.
#[derive(Debug)]
pub struct PyramidalBatch {
    levels: Vec<TrackerBatch>,
    /// Per tracker, its id in every level (level 0 first); `None` for removed trackers.
    ids: Vec<Option<Vec<TrackerId>>>,
}

/// Handle of a tracker in a [`PyramidalBatch`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PyramidalId(usize);

impl PyramidalBatch {
    /// An empty batch of `levels`-level trackers with configuration `cfg` at every level.
    pub fn new(cfg: TrackerConfig, levels: usize) -> Result<Self> {
        if !(1..=8).contains(&levels) {
            return Err(Error::Config(format!("pyramid levels = {levels}: must be 1..=8")));
        }
        let levels = (0..levels).map(|_| TrackerBatch::new(cfg.clone())).collect::<Result<Vec<_>>>()?;
        Ok(Self { levels, ids: Vec::new() })
    }

    /// Levels per tracker.
    pub fn levels(&self) -> usize {
        self.levels.len()
    }

    fn check(&self, pyr: &FramePyramid) -> Result<()> {
        if pyr.len() != self.levels.len() {
            return Err(Error::Config(format!(
                "a frame pyramid of {} levels for trackers of {} (the image is too small for that many levels?)",
                pyr.len(),
                self.levels.len()
            )));
        }
        Ok(())
    }

    /// Adds a tracker whose template is the region `corners` of level 0 (and its scaled copies
    /// at the coarser levels). Errors as [`TrackerBatch::add`], at any level.
    pub fn add(&mut self, pyr: &FramePyramid, corners: &Quad) -> Result<PyramidalId> {
        self.check(pyr)?;
        let mut ids = Vec::with_capacity(self.levels.len());
        for (l, b) in self.levels.iter_mut().enumerate() {
            match b.add(pyr.level(l), &scaled(corners, 0.5f64.powi(l as i32))) {
                Ok(id) => ids.push(id),
                Err(e) => {
                    // Undo the levels already added.
                    for (b, id) in self.levels.iter_mut().zip(&ids) {
                        b.remove(*id)?;
                    }
                    return Err(e);
                }
            }
        }
        self.ids.push(Some(ids));
        Ok(PyramidalId(self.ids.len() - 1))
    }

    /// Removes a tracker.
    pub fn remove(&mut self, id: PyramidalId) -> Result<()> {
        let ids = self
            .ids
            .get_mut(id.0)
            .and_then(Option::take)
            .ok_or_else(|| Error::Config(format!("no tracker #{} in this pyramidal batch", id.0)))?;
        for (b, i) in self.levels.iter_mut().zip(ids) {
            b.remove(i)?;
        }
        Ok(())
    }

    fn ids(&self, id: PyramidalId) -> Result<&[TrackerId]> {
        self.ids
            .get(id.0)
            .and_then(Option::as_deref)
            .ok_or_else(|| Error::Config(format!("no tracker #{} in this pyramidal batch", id.0)))
    }

    /// Puts a tracker back on its initial region at every level.
    pub fn reset(&mut self, id: PyramidalId) -> Result<()> {
        let ids = self.ids(id)?.to_vec();
        for (b, i) in self.levels.iter_mut().zip(ids) {
            b.reset(i)?;
        }
        Ok(())
    }

    /// Moves a tracker's estimate to `corners` (the templates are kept): the next update starts
    /// its coarsest level there (see [`TrackerBatch::set_corners`]).
    pub fn set_corners(&mut self, id: PyramidalId, corners: &Quad) -> Result<()> {
        let first = self.ids(id)?[0];
        self.levels[0].set_corners(first, corners)
    }

    /// Tracks every tracker into the frame whose pyramid is `pyr`, coarse to fine.
    pub fn update(&mut self, pyr: &FramePyramid) -> Result<()> {
        self.check(pyr)?;
        let Self { levels, ids } = self;
        let nl = levels.len();
        // The coarsest level starts from the previous output.
        for ids in ids.iter().flatten() {
            let out = levels[0].result(ids[0])?.corners;
            let _ = levels[nl - 1].set_corners(ids[nl - 1], &scaled(&out, 0.5f64.powi(nl as i32 - 1)));
        }
        for l in (0..nl).rev() {
            if l + 1 < nl {
                for ids in ids.iter().flatten() {
                    let coarse = *levels[l + 1].result(ids[l + 1])?;
                    let start = if coarse.status.is_ok() {
                        scaled(&coarse.corners, 2.0)
                    } else {
                        levels[l].result(ids[l])?.corners
                    };
                    // A degenerate coarse estimate leaves this level where it was.
                    let _ = levels[l].set_corners(ids[l], &start);
                }
            }
            levels[l].update(pyr.level(l))?;
        }
        Ok(())
    }

    /// The result of a tracker's last update: level 0's (its iterations summed over levels).
    pub fn result(&self, id: PyramidalId) -> Result<TrackResult> {
        let ids = self.ids(id)?;
        let mut r = *self.levels[0].result(ids[0])?;
        for (b, i) in self.levels.iter().zip(ids).skip(1) {
            r.iterations += b.result(*i)?.iterations;
        }
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mat3_from_rows;
    use crate::image::load_gray;
    use crate::ssm::SsmKind;
    use crate::synth::warp_image;

    /// A 12 px translation defeats a single-level ICLK on a fine texture and a 3-level pyramid
    /// recovers it, for ICLK and FCLK.
    #[test]
    fn a_pyramid_recovers_motion_a_single_level_cannot() {
        let src =
            load_gray(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/images/gravel.png")).unwrap();
        let g = mat3_from_rows([1.0, 0.0, 12.0, 0.0, 1.0, -9.0, 0.0, 0.0, 1.0]);
        let moved = warp_image(&src, &g);
        let q = Quad::from_rect(180.0, 160.0, 120.0, 110.0);
        let truth = Quad(q.0.map(|c| crate::geometry::project(&g, c)));
        let sm = Smoothing::default();
        for smk in [crate::SmKind::Iclk, crate::SmKind::Fclk] {
            let cfg = TrackerConfig { sm: smk, ssm: SsmKind::Homography, par: crate::Par::Seq, ..Default::default() };
            let errors: Vec<f64> = [1usize, 3]
                .iter()
                .map(|&levels| {
                    let (p0, p1) = (FramePyramid::new(&src, levels, &sm), FramePyramid::new(&moved, levels, &sm));
                    let mut b = PyramidalBatch::new(cfg.clone(), levels).unwrap();
                    let id = b.add(&p0, &q).unwrap();
                    b.update(&p1).unwrap();
                    let r = b.result(id).unwrap();
                    if r.status.is_ok() {
                        r.corners.alignment_error(&truth)
                    } else {
                        f64::INFINITY
                    }
                })
                .collect();
            assert!(errors[0] > 2.0, "{smk}: one level should fail here, error {}", errors[0]);
            assert!(errors[1] < 0.1, "{smk}: three levels: error {}", errors[1]);
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let src = Plane::from_fn(64, 48, |x, y| ((x * 7 + y * 3) % 50) as f32 * 4.0);
        let sm = Smoothing::default();
        assert!(PyramidalBatch::new(TrackerConfig::default(), 0).is_err());
        let mut b = PyramidalBatch::new(TrackerConfig::default(), 3).unwrap();
        let p2 = FramePyramid::new(&src, 2, &sm);
        assert!(b.add(&p2, &Quad::from_rect(10.0, 10.0, 30.0, 20.0)).is_err(), "level count mismatch");
        let p3 = FramePyramid::new(&src, 3, &sm);
        assert!(b.add(&p3, &Quad::from_rect(50.0, 10.0, 30.0, 20.0)).is_err(), "outside the image");
        assert!(b.result(PyramidalId(0)).is_err());
    }
}
