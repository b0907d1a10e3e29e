//! The geometry a stochastic tracker's states live in, and the sampling of a state's patch.
//!
//! As in the batch, a state `p` is a template-frame warp `G(p)` of the tracker's normalised
//! frame (`geometry::isotropic_normalization` of the initial corners), so one σ of a sampler
//! (thesis Tables 8.2, 8.3) is the same motion whatever the size or place of the box (spec
//! `search-methods.md` §4.1). A state's patch is the frame sampled on the grid mapped by
//! `N⁻¹ G(p) N B_0`, with the batch's warp and bilinear-sampling kernels.
use glam::DMat3;

use crate::am::Am;
use crate::batch::Failure;
use crate::error::{Error, Result};
use crate::geometry::{homography_from_quads, isotropic_normalization, Quad};
use crate::grid::SamplingGrid;
use crate::image::Frame;
use crate::sm::iclk::sample_current;
use crate::sm::layout::Layout;
use crate::ssm::{Params, Ssm, SsmKind};

/// A tracker's template frame: its SSM and the maps between grid, frame and image.
#[derive(Clone, Debug)]
pub(crate) struct Region {
    /// The SSM on the normalised initial corners.
    pub ssm: Ssm,
    /// Template frame → image, `N⁻¹`.
    pub frame_to_image: DMat3,
    /// Normalised grid → template frame, `N B_0`.
    pub grid_to_frame: DMat3,
}

impl Region {
    /// The region of `corners` (checked: a valid quad inside `frame`, which must be gray;
    /// `who` names the tracker in the error).
    pub fn new(kind: SsmKind, frame: &Frame, corners: &Quad, who: &str) -> Result<Self> {
        check_gray(frame, who)?;
        corners.validate()?;
        let img = frame.image();
        if !corners.is_inside(img.width(), img.height()) {
            return Err(outside(corners, frame));
        }
        let b0 = homography_from_quads(&Quad::UNIT_SQUARE, corners)?;
        let norm = isotropic_normalization(corners);
        let frame_corners = corners.warped(&norm);
        Ok(Self { ssm: Ssm::new(kind, &frame_corners)?, frame_to_image: norm.inverse(), grid_to_frame: norm * b0 })
    }

    /// Template-frame units per image pixel (the normalisation's scale).
    pub fn scale(&self) -> f64 {
        1.0 / self.frame_to_image.x_axis.x
    }

    /// Grid → image for the template-frame warp `g`; `None` when not finite.
    pub fn grid_to_image(&self, g: &DMat3) -> Option<DMat3> {
        let m = self.frame_to_image * *g * self.grid_to_frame;
        m.is_finite().then_some(m)
    }

    /// Grid → image for the state `p`; `None` when its warp is undefined or not finite.
    pub fn state_to_image(&self, p: &Params) -> Option<DMat3> {
        self.ssm.matrix(p).ok().and_then(|g| self.grid_to_image(&g))
    }

    /// The image corners of state `p` (an error when they are not a valid quad).
    pub fn corners(&self, p: &Params) -> Result<Quad> {
        let q = self.ssm.corners(p)?.warped(&self.frame_to_image);
        q.validate()?;
        Ok(q)
    }

    /// The state whose corners are `corners` (image coordinates).
    pub fn state(&self, corners: &Quad) -> Result<Params> {
        let n = self.frame_to_image.inverse();
        self.ssm.params_from_corners(&corners.warped(&n))
    }

    /// Samples the template of `corners` in `frame` (this region's) for `am`: an error when a
    /// point falls outside the image, or when the model is undefined on the template (a flat
    /// patch for NCC: `Textureless`, as the batch refuses it).
    pub fn sample_template(
        &self,
        am: &Am,
        layout: &Layout,
        grid: &SamplingGrid,
        frame: &Frame,
        corners: &Quad,
    ) -> Result<TemplateSample> {
        let m = self.grid_to_image(&DMat3::IDENTITY).ok_or_else(|| outside(corners, frame))?;
        let mut patch = Patch::default();
        patch.sample(layout, grid, frame, &m, layout.n).map_err(|_| outside(corners, frame))?;
        let x0: Vec<f64> = patch.it[..layout.n].iter().map(|&v| v as f64).collect();
        let am = am.for_template(&x0)?;
        let f_star = am.similarity(&x0, &x0).map_err(|e| Error::Textureless(e.to_string()))?;
        Ok(TemplateSample { patch, am, f_star })
    }
}

/// A stochastic tracker's template: the frame sampled on the grid at the region (every point
/// inside the image), the model prepared for it and `f* = f(I_0, I_0)`.
pub(crate) struct TemplateSample {
    /// The sampled patch (values and mask in lanes).
    pub patch: Patch,
    /// The model after [`Am::for_template`].
    pub am: Am,
    /// `f(I_0, I_0)`.
    pub f_star: f64,
}

/// The sampling grid of `res_x × res_y` points, its lane layout for `ssm`, and `am` told the
/// grid's shape (the models with windows on the grid read it).
pub(crate) fn grid_for(am: &mut Am, ssm: SsmKind, res_x: usize, res_y: usize) -> Result<(SamplingGrid, Layout)> {
    let grid = SamplingGrid::new(res_x, res_y)?;
    let layout = Layout::new(grid.len(), grid.padded_len(), ssm.dof());
    am.set_grid((res_x, res_y));
    Ok((grid, layout))
}

/// A patch sampled on the warped grid: the points, the values (a lane, zero padding) and the
/// in-image mask. Grown once, then reused.
#[derive(Clone, Debug, Default)]
pub(crate) struct Patch {
    pub xs: Vec<f32>,
    pub ys: Vec<f32>,
    pub it: Vec<f32>,
    pub valid: Vec<f32>,
}

impl Patch {
    /// Samples `frame` on the grid mapped by `m` (grid → image); the number of points inside
    /// the image, or `LeftImage` below `min_valid`.
    pub fn sample(
        &mut self,
        layout: &Layout,
        grid: &SamplingGrid,
        frame: &Frame,
        m: &DMat3,
        min_valid: usize,
    ) -> std::result::Result<usize, Failure> {
        let (np, lane) = (layout.n_pad, layout.lane());
        self.xs.resize(np, 0.0);
        self.ys.resize(np, 0.0);
        self.it.resize(lane, 0.0);
        self.valid.resize(lane, 0.0);
        let imgs = [frame.image().view()];
        sample_current(
            &mut self.xs,
            &mut self.ys,
            &mut self.it,
            &mut self.valid,
            &[],
            layout,
            grid,
            &imgs,
            m,
            min_valid,
        )
    }
}

/// Refuses colour frames (`who` tracks gray ones).
pub(crate) fn check_gray(frame: &Frame, who: &str) -> Result<()> {
    if frame.channels() == 1 {
        Ok(())
    } else {
        Err(Error::Config(format!("the {who} tracks gray frames")))
    }
}

/// The error of a template region that is not inside its frame.
pub(crate) fn outside(corners: &Quad, frame: &Frame) -> Error {
    let img = frame.image();
    Error::QuadOutsideImage { quad: corners.to_string(), width: img.width(), height: img.height() }
}
