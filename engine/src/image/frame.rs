//! A preprocessed frame: the smoothed image (one gray channel, or three colour channels) and,
//! computed on first use, the gradients (and second derivatives) of each channel.
use std::sync::OnceLock;

use super::Smoothing;
use super::{gradients, hessians, smooth, BorderPolicy, Plane};
use crate::error::{Error, Result};

/// What trackers consume: smoothed channels (thesis §8.3) of equal size, plus lazily computed
/// central-difference gradients (needed only where a method samples `∇I`, e.g. ICLK at
/// template time). Multi-channel patches concatenate the channels (thesis §A.3.3).
#[derive(Clone, Debug)]
pub struct Frame {
    channels: Vec<Plane>,
    border: BorderPolicy,
    grad: OnceLock<Vec<(Plane, Plane)>>,
    hess: OnceLock<Vec<[Plane; 3]>>,
    /// The radius of the smoothing kernel the channels went through (0: none).
    smoothing_radius: usize,
}

impl Frame {
    /// [`Frame::new`] taking the plane by value and smoothing it in place: no second copy of
    /// the image is made (a 10000 × 10000 frame is 400 MB as `f32`).
    pub fn from_plane(mut gray: Plane, smoothing: Option<&Smoothing>) -> Self {
        match smoothing {
            Some(s) => {
                super::smooth_in_place(&mut gray, s);
                Self { smoothing_radius: s.size / 2, ..Self::from_smoothed(gray, s.border) }
            }
            None => Self::from_smoothed(gray, BorderPolicy::default()),
        }
    }

    /// A gray frame: `gray` smoothed with `smoothing` (`None`: used as is).
    pub fn new(gray: &Plane, smoothing: Option<&Smoothing>) -> Self {
        match smoothing {
            Some(s) => Self { smoothing_radius: s.size / 2, ..Self::from_smoothed(smooth(gray, s), s.border) },
            None => Self::from_smoothed(gray.clone(), BorderPolicy::default()),
        }
    }

    /// A colour frame from three planes of one size, each smoothed with `smoothing`.
    pub fn new_rgb(rgb: &[Plane; 3], smoothing: Option<&Smoothing>) -> Result<Self> {
        let (w, h) = (rgb[0].width(), rgb[0].height());
        if rgb.iter().any(|p| p.width() != w || p.height() != h) {
            return Err(Error::InvalidImage("the three colour planes differ in size".into()));
        }
        let (channels, border) = match smoothing {
            Some(s) => (rgb.iter().map(|p| smooth(p, s)).collect(), s.border),
            None => (rgb.to_vec(), BorderPolicy::default()),
        };
        let smoothing_radius = smoothing.map_or(0, |s| s.size / 2);
        Ok(Self { channels, border, grad: OnceLock::new(), hess: OnceLock::new(), smoothing_radius })
    }

    /// Wraps an already preprocessed gray image (its pixels are taken as the scene's, up to
    /// the border: [`Frame::exact_margin`] is 1).
    pub fn from_smoothed(image: Plane, border: BorderPolicy) -> Self {
        Self { channels: vec![image], border, grad: OnceLock::new(), hess: OnceLock::new(), smoothing_radius: 0 }
    }

    /// How far from the image's edges its gradients (and second derivatives) are those of the
    /// scene: the smoothing kernel's radius, within which the smoothed pixels read the border
    /// policy's made-up pixels instead (reflect-101 makes the gradient across the edge zero),
    /// plus the 1 px of the central differences. 3 px for the thesis's 5×5 kernel; the gradient
    /// search methods sample the current frame only inside it (`TrackerBatch::update`).
    pub fn exact_margin(&self) -> usize {
        self.smoothing_radius + 1
    }

    /// The inset the gradient search methods (the batch) sample the frame with:
    /// [`Frame::exact_margin`], or 0 for an image too small to keep 2×2 pixels inside it.
    /// Points are taken to the inset views' coordinates by [`Frame::to_sampled`].
    pub(crate) fn sampling_inset(&self) -> usize {
        let (m, img) = (self.exact_margin(), self.image());
        if 2 * m + 2 <= img.width().min(img.height()) {
            m
        } else {
            0
        }
    }

    /// Image coordinates → those of the views inset by [`Frame::sampling_inset`].
    pub(crate) fn to_sampled(&self) -> glam::DMat3 {
        glam::DMat3::from_translation(glam::DVec2::splat(-(self.sampling_inset() as f64)))
    }

    /// Number of channels (1 or 3).
    pub fn channels(&self) -> usize {
        self.channels.len()
    }

    /// The first channel (the gray image of a gray frame); every channel has its size.
    pub fn image(&self) -> &Plane {
        &self.channels[0]
    }

    /// Channel `c`.
    ///
    /// # Panics
    /// If `c >= channels()`.
    pub fn channel(&self, c: usize) -> &Plane {
        &self.channels[c]
    }

    /// `(∂I/∂x, ∂I/∂y)` of the first channel, computed on the first call.
    pub fn gradients(&self) -> (&Plane, &Plane) {
        self.gradients_of(0)
    }

    /// `(∂I/∂x, ∂I/∂y)` of channel `c` (all channels are computed on the first call).
    ///
    /// # Panics
    /// If `c >= channels()`.
    pub fn gradients_of(&self, c: usize) -> (&Plane, &Plane) {
        let g = self.grad.get_or_init(|| self.channels.iter().map(|p| gradients(p, self.border)).collect());
        (&g[c].0, &g[c].1)
    }

    /// `(∂²I/∂x², ∂²I/∂x∂y, ∂²I/∂y²)` of channel `c`, by central differences with a 1 px
    /// offset (all channels are computed on the first call; only the second-order Hessians
    /// need them).
    ///
    /// # Panics
    /// If `c >= channels()`.
    pub fn hessians_of(&self, c: usize) -> &[Plane; 3] {
        let h = self.hess.get_or_init(|| self.channels.iter().map(|p| hessians(p, self.border)).collect());
        &h[c]
    }
}
