//! The small per-tracker state of the batch arena (everything that is not per pixel).
use glam::{DMat3, DVec2};

use super::{TrackResult, TrackStatus};
use crate::geometry::{project, Quad};
use crate::ssm::{Params, Ssm, SsmKind, MAX_DOF};

/// Geometry and status of one tracker slot.
#[derive(Clone, Debug)]
pub(crate) struct SlotState {
    pub generation: u32,
    pub occupied: bool,
    /// Template frame → image: `x = N⁻¹ u` (a similarity).
    pub frame_to_image: DMat3,
    /// Normalised grid → template frame: `u = N B_0 n`, `B_0 = DLT(c_norm → c_0)`.
    pub grid_to_frame: DMat3,
    /// The initial corners in the template frame, `N c_0`.
    pub frame_corners: [DVec2; 4],
    /// The current warp `W = G(p)` of the template frame.
    pub warp: DMat3,
    /// `W` at the start of the current frame (restored when the tracker fails).
    pub frame_start_warp: DMat3,
    /// The SSM parameters `p` with `W = G(p)` (kept by the additive methods FALK and IALK).
    pub p: Params,
    /// `p` at the start of the current frame.
    pub frame_start_p: Params,
    /// `p` of the last accepted state (Levenberg-Marquardt).
    pub accepted_p: Params,
    /// The SSM bound to this tracker's template-frame corners.
    pub ssm: Ssm,
    /// Levenberg-Marquardt damping `δ` of the current frame.
    pub delta: f64,
    /// Similarity per pixel at the last accepted state of the frame (NaN before the first).
    pub f_accepted: f64,
    /// The warp of the last accepted state (Levenberg-Marquardt undoes a worse step to it).
    pub accepted_warp: DMat3,
    /// `p_a` of the last accepted state.
    pub accepted_photometric: [f64; 10],
    /// Corners of the last accepted state.
    pub accepted_corners: Quad,
    /// Photometric parameters `p_a` of the ILM (unused entries 0).
    pub photometric: [f64; 10],
    /// `p_a` at the start of the current frame.
    pub frame_start_photometric: [f64; 10],
    /// Template mean and centred norm (the correlation AMs).
    pub template_stats: crate::sm::iclk::TemplateStats,
    /// Still iterating in the current frame.
    pub running: bool,
    /// Output of the last update.
    pub result: TrackResult,
}

impl SlotState {
    pub fn vacant() -> Self {
        Self {
            generation: 0,
            occupied: false,
            frame_to_image: DMat3::IDENTITY,
            grid_to_frame: DMat3::IDENTITY,
            frame_corners: Quad::UNIT_SQUARE.0,
            warp: DMat3::IDENTITY,
            frame_start_warp: DMat3::IDENTITY,
            p: [0.0; MAX_DOF],
            frame_start_p: [0.0; MAX_DOF],
            accepted_p: [0.0; MAX_DOF],
            ssm: Ssm::unit(SsmKind::Translation),
            delta: 0.0,
            f_accepted: f64::NAN,
            accepted_warp: DMat3::IDENTITY,
            accepted_photometric: [0.0; 10],
            accepted_corners: Quad::UNIT_SQUARE,
            template_stats: Default::default(),
            photometric: [0.0; 10],
            frame_start_photometric: [0.0; 10],
            running: false,
            result: TrackResult { corners: Quad::UNIT_SQUARE, status: TrackStatus::Initialized, iterations: 0 },
        }
    }

    /// Grid → image for the warp `w`: `N⁻¹ W N B_0`.
    pub fn grid_to_image(&self, w: &DMat3) -> DMat3 {
        self.frame_to_image * *w * self.grid_to_frame
    }

    /// The image corners for the warp `w`.
    pub fn corners_for(&self, w: &DMat3) -> Quad {
        let m = self.frame_to_image * *w;
        Quad(self.frame_corners.map(|c| project(&m, c)))
    }
}
