//! Geometry: quadrilaterals (the tracked region), homographies by DLT, small dense linear
//! algebra for the normal equations.
mod dlt;
pub mod expm;
mod linalg;
mod quad;

pub use dlt::{
    homography_from_4, homography_from_points, homography_from_quads, isotropic_normalization,
    try_homography_from_quads,
};
pub(crate) use dlt::{lstsq, point_normalizer};
pub use linalg::{
    cholesky_in_place, cholesky_solve, mat3_from_rows, mat3_to_rows_f32, mat3_to_rows_f32_unscaled, project,
    solve_in_place, Cholesky, MAX_PARAMS,
};
pub use quad::Quad;
