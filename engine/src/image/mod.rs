//! Images: `f32` planes, loading, smoothing, gradients, pyramids and the preprocessed
//! [`Frame`] the trackers consume (thesis §8.3: grayscale input smoothed by a 5×5 Gaussian).
mod filter;
mod frame;
mod gradient;
mod load;
mod plane;
mod pyramid;

pub use filter::{gaussian_kernel, smooth, smooth_in_place, BorderPolicy, Smoothing};
pub use frame::Frame;
pub use gradient::{gradients, hessians};
pub use load::{decode_gray, decode_rgb, load_gray, load_gray_from_memory, load_rgb, luma};
pub use plane::Plane;
pub use pyramid::gaussian_pyramid;
