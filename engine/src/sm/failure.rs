//! Why a tracker gave up on a frame: the failures the SM steps and the batch's guards report.

/// Why a tracker gave up on a frame. Its corners are then those at the start of the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failure {
    /// Too few sampling points inside the image (see `min_valid_fraction`); with selective
    /// pixel integration, too few inside and not masked out.
    LeftImage,
    /// A step or the corners became NaN or infinite.
    NonFinite,
    /// The current patch has no contrast, so the normalised models are undefined.
    Flat,
    /// The quad became degenerate (collinear, self-intersecting or concave corners).
    Degenerate,
    /// Within one frame the corners moved farther than the image diagonal, or an edge of the
    /// quad shrank or grew by more than [`MAX_EDGE_RATIO`](crate::batch::MAX_EDGE_RATIO).
    Diverged,
    /// The (damped) Hessian is not positive definite, so there is no step: a patch that lost
    /// its texture inside the image, or the std Hessian with the second-order term far from
    /// the optimum, where Newton's Hessian is indefinite.
    Singular,
    /// A composite found no consensus: too few of a grid's sub-trackers tracked or agree on one
    /// motion (`composite::GridBatch`), or a parallel tracker's members all failed or spread
    /// wider than its limit (`composite::ParallelBatch`).
    NoConsensus,
    /// A stochastic search method found no state with a positive likelihood: every particle
    /// left the image, or matched nothing (`stochastic::ParticleFilter`).
    Lost,
    /// The result does not look like the patch did on its last accepted frame: its ZNCC with
    /// it is below the bar of the appearance check (`composite::AppearanceCheck`, which
    /// `composite::PatchTracks` runs after every update).
    Mismatch,
}

impl Failure {
    /// The failure as one word (`left_image`, `non_finite`, `flat`, `degenerate`, `diverged`,
    /// `singular`, `no_consensus`, `lost`, `mismatch`), as the Python bindings return it.
    pub fn name(self) -> &'static str {
        match self {
            Failure::LeftImage => "left_image",
            Failure::NonFinite => "non_finite",
            Failure::Flat => "flat",
            Failure::Degenerate => "degenerate",
            Failure::Diverged => "diverged",
            Failure::Singular => "singular",
            Failure::NoConsensus => "no_consensus",
            Failure::Lost => "lost",
            Failure::Mismatch => "mismatch",
        }
    }
}
