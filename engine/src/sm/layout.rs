//! The per-tracker block of the batch arena (the data every SM step works on, so it sits below
//! both the steps and the batch): struct-of-arrays lanes of `n_pad` values each.
//!
//! ```text
//! block of one tracker (n_pad = N rounded up to 16; padding lanes are masked out):
//!   xs | ys | it | valid | i0 | gx | gy | r | sd_0 | ... | sd_{S+A-1} | ω_0 | ... | ω_{R-1}
//!   xs, ys   warped sampling points in the current image     w(x_0, p)
//!   it       current pixel values                            I_t(w(x_0, p))
//!   valid    1 where the point is inside the image, else 0
//!   i0       template pixel values                           I_0(x_0)
//!   gx, gy   template-frame image gradient (scratch after init)
//!   r        masked residual                                 valid ⊙ (I_t − I_0)
//!   sd_j     steepest-descent image                          ∂I_0/∂p_j at p = 0
//!            (S geometric planes, then A photometric planes −∂g/∂p_a at I_0 with an ILM)
//!   ω_j      gain basis of the ILM (R planes; none without an ILM)
//!   then, for the search methods that differentiate the current patch (FALK, IALK, FCLK, ESM):
//!   sdt_j    steepest-descent image of the current patch     ∂I_t(w)/∂p_j (S planes; with an
//!            ILM S + A planes of ∂g(I_t, p_a)/∂p)
//!   aux      7 lanes: the gradient the current pixel Jacobian is built from (x, y), ∂f/∂I_t,
//!            the current self-Hessian weights, the template gradient (x, y; IALK), 1/(I_0 + C);
//!            then, with `template_factor`, 3 more: the template's plane factor gt_0 (ESM's
//!            direct sums, `kernels::moments`)
//! ```
//! With `C` colour channels every lane but `xs, ys` holds the channels one after the other
//! (`C · n_pad` values: the thesis's concatenated multi-channel patch, §A.3.3).
//!
//! Blocks of all trackers sit back to back in one `Vec<f32>`, so a chunk of trackers is one
//! contiguous slice that rayon can hand to a thread.

/// Entries of the packed upper triangle of a `p × p` symmetric matrix (`i ≤ j`, row by row).
pub(crate) const fn packed(p: usize) -> usize {
    p * (p + 1) / 2
}

/// Sizes of a tracker block.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Layout {
    /// Real sampling points `N`.
    pub n: usize,
    /// `N` padded to the lane width.
    pub n_pad: usize,
    /// SSM degrees of freedom `S`.
    pub dof: usize,
    /// Photometric parameters `A` (0 without an ILM).
    pub photometric: usize,
    /// Gain basis planes `R` of the ILM (0 without one).
    pub basis: usize,
    /// Colour channels `C` (1 or 3).
    pub channels: usize,
    /// Whether the block has the current-patch lanes (`sdt`, `aux`).
    pub forward: bool,
    /// Whether the matrix arena holds the template's pixel Hessians (ICLK with the
    /// second-order term: `S(S+1)/2` packed planes of one lane, `f64`).
    pub pixel_hessians: bool,
    /// Whether it holds the template's image second derivatives at the template points (IALK
    /// with the second-order term: 3 planes of one lane, `f64`, template-frame units).
    pub image_hessians: bool,
    /// Whether `aux` carries the template's plane factor (3 more lanes: ESM with the direct
    /// Gauss-Newton sums, `sm::forward::direct_sums`).
    pub template_factor: bool,
    /// Whether the block ends with the selective-pixel-integration mask lane.
    pub spi: bool,
    /// Whether the mask is made from the residual each frame (then the caller's mask has a
    /// lane of its own before it).
    pub spi_residual: bool,
}

/// Mutable views of the lanes of one tracker block.
pub(crate) struct Lanes<'a> {
    pub xs: &'a mut [f32],
    pub ys: &'a mut [f32],
    pub it: &'a mut [f32],
    pub valid: &'a mut [f32],
    pub i0: &'a mut [f32],
    pub gx: &'a mut [f32],
    pub gy: &'a mut [f32],
    pub r: &'a mut [f32],
    pub sd: &'a mut [f32],
    pub basis: &'a mut [f32],
    pub sdt: &'a mut [f32],
    pub aux: &'a mut [f32],
    /// The pixel mask the iterations apply (empty without [`Layout::spi`]).
    pub mask: &'a mut [f32],
    /// The caller's mask when the iterations' is made from the residual (else empty).
    pub user_mask: &'a mut [f32],
}

/// Lanes of `aux` (see the module docs), without the template factor's.
pub(crate) const AUX_LANES: usize = 7;

/// Lanes of the template's plane factor in `aux` ([`Layout::template_factor`]).
pub(crate) const TEMPLATE_FACTOR_LANES: usize = 3;

const FIXED_LANES: usize = 8;

impl Layout {
    /// A layout without an illumination model.
    pub fn new(n: usize, n_pad: usize, dof: usize) -> Self {
        Self {
            n,
            n_pad,
            dof,
            photometric: 0,
            basis: 0,
            channels: 1,
            forward: false,
            pixel_hessians: false,
            image_hessians: false,
            template_factor: false,
            spi: false,
            spi_residual: false,
        }
    }

    /// Values per pixel lane: `C · n_pad`.
    pub fn lane(&self) -> usize {
        self.channels * self.n_pad
    }

    /// Real pixels of a patch: `C · N`.
    pub fn pixels(&self) -> usize {
        self.channels * self.n
    }

    /// Parameters optimised jointly: `S + A`.
    pub fn params(&self) -> usize {
        self.dof + self.photometric
    }

    /// `f32` values per tracker block.
    pub fn block_len(&self) -> usize {
        2 * self.n_pad
            + (FIXED_LANES - 2 + self.params() + self.basis + self.forward_lanes()) * self.lane()
            + self.mask_len()
    }

    /// Length of the pixel mask lanes (0 without [`Self::spi`]; two lanes with
    /// [`Self::spi_residual`]).
    pub fn mask_len(&self) -> usize {
        self.n_pad * (usize::from(self.spi) + usize::from(self.spi && self.spi_residual))
    }

    fn forward_lanes(&self) -> usize {
        if self.forward {
            self.params() + AUX_LANES + if self.template_factor { TEMPLATE_FACTOR_LANES } else { 0 }
        } else {
            0
        }
    }

    /// `f64` values per tracker in the batch's matrix arena: the template's `P × P` Hessian
    /// and its Cholesky factor, the last accepted state's Hessian and its `P` gradient, then
    /// the template's pixel Hessians when [`Self::pixel_hessians`].
    pub fn mats_len(&self) -> usize {
        let p = self.params();
        3 * p * p + p + self.pixel_hessians_len()
    }

    /// Length of the template's pixel Hessians in the matrix arena (0 without them).
    pub fn pixel_hessians_len(&self) -> usize {
        if self.pixel_hessians {
            packed(self.params()) * self.lane()
        } else if self.image_hessians {
            3 * self.lane()
        } else {
            0
        }
    }

    /// Splits one tracker block into its lanes.
    pub fn split<'a>(&self, block: &'a mut [f32]) -> Lanes<'a> {
        debug_assert_eq!(block.len(), self.block_len());
        let (np, lane) = (self.n_pad, self.lane());
        let (xs, rest) = block.split_at_mut(np);
        let (ys, rest) = rest.split_at_mut(np);
        let np = lane;
        let (it, rest) = rest.split_at_mut(np);
        let (valid, rest) = rest.split_at_mut(np);
        let (i0, rest) = rest.split_at_mut(np);
        let (gx, rest) = rest.split_at_mut(np);
        let (gy, rest) = rest.split_at_mut(np);
        let (r, rest) = rest.split_at_mut(np);
        let (sd, rest) = rest.split_at_mut(self.params() * np);
        let (basis, rest) = rest.split_at_mut(self.basis * np);
        let (sdt, rest) = rest.split_at_mut(if self.forward { self.params() * np } else { 0 });
        let (aux, masks) = rest.split_at_mut(rest.len() - self.mask_len());
        let (user_mask, mask) = masks.split_at_mut(if self.spi_residual { self.mask_len() / 2 } else { 0 });
        Lanes { xs, ys, it, valid, i0, gx, gy, r, sd, basis, sdt, aux, mask, user_mask }
    }
}
