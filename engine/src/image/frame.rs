//! A preprocessed frame: the smoothed grayscale image and, computed on first use, its gradients.
use std::sync::OnceLock;

use super::{gradients, smooth, BorderPolicy, Plane, Smoothing};

/// What trackers consume: a smoothed grayscale image (thesis §8.3) plus lazily computed
/// central-difference gradients (needed only where a method samples `∇I`, e.g. ICLK at
/// template time).
#[derive(Debug)]
pub struct Frame {
    image: Plane,
    border: BorderPolicy,
    grad: OnceLock<(Plane, Plane)>,
}

impl Frame {
    /// Smooths `gray` with `smoothing` (pass `None` to use it as is).
    pub fn new(gray: &Plane, smoothing: Option<&Smoothing>) -> Self {
        match smoothing {
            Some(s) => Self::from_smoothed(smooth(gray, s), s.border),
            None => Self::from_smoothed(gray.clone(), BorderPolicy::default()),
        }
    }

    /// Wraps an already preprocessed image.
    pub fn from_smoothed(image: Plane, border: BorderPolicy) -> Self {
        Self { image, border, grad: OnceLock::new() }
    }

    /// The smoothed image.
    pub fn image(&self) -> &Plane {
        &self.image
    }

    /// `(∂I/∂x, ∂I/∂y)` of the smoothed image, computed on the first call.
    pub fn gradients(&self) -> (&Plane, &Plane) {
        let (gx, gy) = self.grad.get_or_init(|| gradients(&self.image, self.border));
        (gx, gy)
    }
}
