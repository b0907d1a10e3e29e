//! Bilinear sampling at sub-pixel points, with an in-image mask (thesis §7.2.1, default
//! interpolation of §8.3).
//!
//! Pixel centres sit at integer coordinates. A point `(x, y)` is **valid** when
//! `0 <= x <= width-1` and `0 <= y <= height-1` (NaN is invalid); its value is
//!
//! ```text
//! x0 = min(floor(x), width-2),  fx = x - x0       (likewise y0, fy)
//! top = I[y0][x0]   + fx (I[y0][x0+1]   - I[y0][x0])
//! bot = I[y0+1][x0] + fx (I[y0+1][x0+1] - I[y0+1][x0])
//! v   = top + fy (bot - top)
//! ```
//!
//! Invalid points get value `0` and mask `0`; valid points get mask `1`. The SIMD version
//! computes indices, weights and masks a vector at a time, gathers the four taps, then blends
//! in SIMD. Every path loads each row's tap pair as one 8-byte word and deinterleaves the pairs
//! with shuffles (`Simd::gather_pair`): two loads per lane instead of four `vgatherdps`, which
//! measured slower on this project's CPUs (and is slow under the gather-data-sampling
//! microcode mitigation).
use crate::simd::{dispatch, Simd};
use crate::ImageView;

#[inline(always)]
fn taps_scalar(img: &ImageView, x: f32, y: f32) -> Option<(usize, f32, f32)> {
    let (w, h) = (img.width(), img.height());
    let valid = x >= 0.0 && x <= (w - 1) as f32 && y >= 0.0 && y <= (h - 1) as f32;
    if !valid {
        return None;
    }
    let x0 = x.floor().min((w - 2) as f32);
    let y0 = y.floor().min((h - 2) as f32);
    Some((y0 as usize * img.stride() + x0 as usize, x - x0, y - y0))
}

#[inline(always)]
fn blend_scalar(data: &[f32], idx: usize, stride: usize, fx: f32, fy: f32) -> f32 {
    let (a, b) = (data[idx], data[idx + 1]);
    let (c, d) = (data[idx + stride], data[idx + stride + 1]);
    let top = a + fx * (b - a);
    let bot = c + fx * (d - c);
    top + fy * (bot - top)
}

/// Bilinear sampling of `img` at the points `(xs[k], ys[k])`, scalar reference.
/// Writes the values to `out` and the in-image mask (`1.0`/`0.0`) to `mask`; returns the
/// number of valid points.
///
/// # Panics
/// If `out`, `mask`, `xs` and `ys` do not have the same length.
pub fn sample_bilinear_scalar(out: &mut [f32], mask: &mut [f32], img: &ImageView, xs: &[f32], ys: &[f32]) -> usize {
    let n = xs.len();
    assert!(ys.len() == n && out.len() == n && mask.len() == n, "sample_bilinear: slice lengths differ");
    let mut count = 0;
    for k in 0..n {
        match taps_scalar(img, xs[k], ys[k]) {
            Some((idx, fx, fy)) => {
                out[k] = blend_scalar(img.data(), idx, img.stride(), fx, fy);
                mask[k] = 1.0;
                count += 1;
            }
            None => {
                out[k] = 0.0;
                mask[k] = 0.0;
            }
        }
    }
    count
}

dispatch! {
    /// Bilinear sampling (SIMD); same contract as [`sample_bilinear_scalar`].
    pub fn sample_bilinear / sample_bilinear_on(out: &mut [f32], mask: &mut [f32], img: &ImageView, xs: &[f32], ys: &[f32]) -> usize
        = sample_bilinear_body, sample_bilinear_scalar;
}

#[inline(always)]
fn sample_bilinear_body<S: Simd>(
    s: S,
    out: &mut [f32],
    mask: &mut [f32],
    img: &ImageView,
    xs: &[f32],
    ys: &[f32],
) -> usize {
    // The SIMD path indexes the image with i32 lanes.
    if img.data().len() > i32::MAX as usize {
        return sample_bilinear_scalar(out, mask, img, xs, ys);
    }
    let n = xs.len();
    assert!(ys.len() == n && out.len() == n && mask.len() == n, "sample_bilinear: slice lengths differ");
    let body = n - n % S::LANES;
    let mut count = 0;
    for k in (0..body).step_by(S::LANES) {
        let t = Taps::new(s, img, &xs[k..], &ys[k..]);
        // SAFETY: the taps were computed from `img` itself.
        s.store(&mut out[k..], unsafe { t.blend(s, img.data()) });
        count += s.count(t.valid) as usize;
        s.store(&mut mask[k..], s.select(t.valid, s.splat(1.0), s.splat(0.0)));
    }
    count + sample_bilinear_scalar(&mut out[body..], &mut mask[body..], img, &xs[body..], &ys[body..])
}

/// Bilinear sampling followed by the SSD residual, scalar reference: `out`, `mask` and the
/// count as [`sample_bilinear_scalar`], and `r = mask ⊙ (out − i0)` as
/// [`residual_scalar`](crate::residual::residual_scalar).
///
/// # Panics
/// If the slices do not have the same length.
pub fn sample_residual_scalar(
    out: &mut [f32],
    mask: &mut [f32],
    r: &mut [f32],
    img: &ImageView,
    xs: &[f32],
    ys: &[f32],
    i0: &[f32],
) -> usize {
    let count = sample_bilinear_scalar(out, mask, img, xs, ys);
    crate::residual::residual_scalar(r, out, i0, mask);
    count
}

dispatch! {
    /// Bilinear sampling followed by the SSD residual (SIMD), in one pass so the residual is
    /// formed while the sample is still in a register; same contract as
    /// [`sample_residual_scalar`].
    pub fn sample_residual / sample_residual_on(
        out: &mut [f32],
        mask: &mut [f32],
        r: &mut [f32],
        img: &ImageView,
        xs: &[f32],
        ys: &[f32],
        i0: &[f32],
    ) -> usize = sample_residual_body, sample_residual_scalar;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sample_residual_body<S: Simd>(
    s: S,
    out: &mut [f32],
    mask: &mut [f32],
    r: &mut [f32],
    img: &ImageView,
    xs: &[f32],
    ys: &[f32],
    i0: &[f32],
) -> usize {
    if img.data().len() > i32::MAX as usize {
        return sample_residual_scalar(out, mask, r, img, xs, ys, i0);
    }
    let n = xs.len();
    assert!(
        ys.len() == n && out.len() == n && mask.len() == n && r.len() == n && i0.len() == n,
        "sample_residual: slice lengths differ"
    );
    let body = n - n % S::LANES;
    let mut count = 0;
    for k in (0..body).step_by(S::LANES) {
        let t = Taps::new(s, img, &xs[k..], &ys[k..]);
        // SAFETY: the taps were computed from `img` itself.
        let v = unsafe { t.blend(s, img.data()) };
        let m = s.select(t.valid, s.splat(1.0), s.splat(0.0));
        count += s.count(t.valid) as usize;
        s.store(&mut out[k..], v);
        s.store(&mut mask[k..], m);
        s.store(&mut r[k..], m * (v - s.load(&i0[k..])));
    }
    count
        + sample_residual_scalar(
            &mut out[body..],
            &mut mask[body..],
            &mut r[body..],
            img,
            &xs[body..],
            &ys[body..],
            &i0[body..],
        )
}

/// Bilinear sampling of two planes of the same size (the image gradients `∂I/∂x`, `∂I/∂y`)
/// at the same points, scalar reference. Invalid points get `0` in both outputs.
///
/// # Panics
/// If the slices do not have the same length or the two planes differ in size or stride.
pub fn sample_gradient_scalar(
    out_gx: &mut [f32],
    out_gy: &mut [f32],
    gx: &ImageView,
    gy: &ImageView,
    xs: &[f32],
    ys: &[f32],
) {
    let n = check_gradient_args(out_gx, out_gy, gx, gy, xs, ys);
    for k in 0..n {
        match taps_scalar(gx, xs[k], ys[k]) {
            Some((idx, fx, fy)) => {
                out_gx[k] = blend_scalar(gx.data(), idx, gx.stride(), fx, fy);
                out_gy[k] = blend_scalar(gy.data(), idx, gy.stride(), fx, fy);
            }
            None => {
                out_gx[k] = 0.0;
                out_gy[k] = 0.0;
            }
        }
    }
}

dispatch! {
    /// Bilinear sampling of two gradient planes (SIMD); same contract as
    /// [`sample_gradient_scalar`].
    pub fn sample_gradient / sample_gradient_on(
        out_gx: &mut [f32],
        out_gy: &mut [f32],
        gx: &ImageView,
        gy: &ImageView,
        xs: &[f32],
        ys: &[f32],
    ) = sample_gradient_body, sample_gradient_scalar;
}

#[inline(always)]
fn sample_gradient_body<S: Simd>(
    s: S,
    out_gx: &mut [f32],
    out_gy: &mut [f32],
    gx: &ImageView,
    gy: &ImageView,
    xs: &[f32],
    ys: &[f32],
) {
    if gx.data().len().max(gy.data().len()) > i32::MAX as usize {
        return sample_gradient_scalar(out_gx, out_gy, gx, gy, xs, ys);
    }
    let n = check_gradient_args(out_gx, out_gy, gx, gy, xs, ys);
    let body = n - n % S::LANES;
    for k in (0..body).step_by(S::LANES) {
        let t = Taps::new(s, gx, &xs[k..], &ys[k..]);
        // SAFETY: `check_gradient_args` asserted that gx and gy have the same size and stride.
        let (vx, vy) = unsafe { (t.blend(s, gx.data()), t.blend(s, gy.data())) };
        s.store(&mut out_gx[k..], vx);
        s.store(&mut out_gy[k..], vy);
    }
    sample_gradient_scalar(&mut out_gx[body..], &mut out_gy[body..], gx, gy, &xs[body..], &ys[body..]);
}

/// Bilinear sampling of an image and its two gradient planes at the same points, scalar
/// reference: [`sample_bilinear_scalar`] into `out`, `mask` (the count is returned) and
/// [`sample_gradient_scalar`] into `out_gx`, `out_gy`.
///
/// # Panics
/// If the slices differ in length or the three planes differ in size or stride.
#[allow(clippy::too_many_arguments)]
pub fn sample_with_gradient_scalar(
    out: &mut [f32],
    mask: &mut [f32],
    out_gx: &mut [f32],
    out_gy: &mut [f32],
    img: &ImageView,
    gx: &ImageView,
    gy: &ImageView,
    xs: &[f32],
    ys: &[f32],
) -> usize {
    check_same_size(img, gx);
    let count = sample_bilinear_scalar(out, mask, img, xs, ys);
    sample_gradient_scalar(out_gx, out_gy, gx, gy, xs, ys);
    count
}

dispatch! {
    /// An image and its gradient sampled in one pass (SIMD), sharing the tap indices and
    /// weights (the forward search methods' per-iteration sampling); same contract as
    /// [`sample_with_gradient_scalar`].
    pub fn sample_with_gradient / sample_with_gradient_on(
        out: &mut [f32],
        mask: &mut [f32],
        out_gx: &mut [f32],
        out_gy: &mut [f32],
        img: &ImageView,
        gx: &ImageView,
        gy: &ImageView,
        xs: &[f32],
        ys: &[f32],
    ) -> usize = sample_with_gradient_body, sample_with_gradient_scalar;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sample_with_gradient_body<S: Simd>(
    s: S,
    out: &mut [f32],
    mask: &mut [f32],
    out_gx: &mut [f32],
    out_gy: &mut [f32],
    img: &ImageView,
    gx: &ImageView,
    gy: &ImageView,
    xs: &[f32],
    ys: &[f32],
) -> usize {
    check_same_size(img, gx);
    if img.data().len().max(gx.data().len()).max(gy.data().len()) > i32::MAX as usize {
        return sample_with_gradient_scalar(out, mask, out_gx, out_gy, img, gx, gy, xs, ys);
    }
    let n = check_gradient_args(out_gx, out_gy, gx, gy, xs, ys);
    assert!(out.len() == n && mask.len() == n, "sample_with_gradient: slice lengths differ");
    let body = n - n % S::LANES;
    let mut count = 0;
    for k in (0..body).step_by(S::LANES) {
        let t = Taps::new(s, img, &xs[k..], &ys[k..]);
        // SAFETY: the taps were computed from `img`, and the gradient planes have its size and
        // stride (checked above).
        let (v, vx, vy) = unsafe { (t.blend(s, img.data()), t.blend(s, gx.data()), t.blend(s, gy.data())) };
        count += s.count(t.valid) as usize;
        s.store(&mut out[k..], v);
        s.store(&mut mask[k..], s.select(t.valid, s.splat(1.0), s.splat(0.0)));
        s.store(&mut out_gx[k..], vx);
        s.store(&mut out_gy[k..], vy);
    }
    count
        + sample_with_gradient_scalar(
            &mut out[body..],
            &mut mask[body..],
            &mut out_gx[body..],
            &mut out_gy[body..],
            img,
            gx,
            gy,
            &xs[body..],
            &ys[body..],
        )
}

fn check_same_size(a: &ImageView, b: &ImageView) {
    assert!(
        a.width() == b.width() && a.height() == b.height() && a.stride() == b.stride(),
        "sample_with_gradient: the image and its gradient planes differ in size"
    );
}

fn check_gradient_args(
    out_gx: &[f32],
    out_gy: &[f32],
    gx: &ImageView,
    gy: &ImageView,
    xs: &[f32],
    ys: &[f32],
) -> usize {
    let n = xs.len();
    assert!(ys.len() == n && out_gx.len() == n && out_gy.len() == n, "sample_gradient: slice lengths differ");
    assert!(
        gx.width() == gy.width() && gx.height() == gy.height() && gx.stride() == gy.stride(),
        "sample_gradient: planes differ in size"
    );
    n
}

/// Indices and weights of one vector of bilinear samples.
struct Taps<S: Simd> {
    /// Index of the top-left tap, per lane (0 for invalid lanes).
    vidx: S::I,
    stride: usize,
    fx: S::F,
    fy: S::F,
    /// The lanes whose point is inside the image.
    valid: S::M,
}

impl<S: Simd> Taps<S> {
    #[inline(always)]
    fn new(s: S, img: &ImageView, xs: &[f32], ys: &[f32]) -> Self {
        let zero = s.splat(0.0);
        let (x, y) = (s.load(xs), s.load(ys));
        let wm1 = s.splat((img.width() - 1) as f32);
        let hm1 = s.splat((img.height() - 1) as f32);
        let valid = s.ge(x, zero) & s.le(x, wm1) & s.ge(y, zero) & s.le(y, hm1);
        // Invalid (and NaN) lanes become 0, so every lane is in [0, size-1] and truncation is
        // floor (which SSE2 has no instruction for; truncation it has: cvttps2dq).
        let xc = s.select(valid, x, zero);
        let yc = s.select(valid, y, zero);
        let xi = s.min_i(s.trunc(xc), s.splat_i(img.width() as i32 - 2));
        let yi = s.min_i(s.trunc(yc), s.splat_i(img.height() as i32 - 2));
        let stride = img.stride();
        // ImageView guarantees stride * height fits the data; the gather needs it in i32.
        let vidx = s.mul_add_i(yi, s.splat_i(stride as i32), xi);
        Self { vidx, stride, fx: xc - s.to_float(xi), fy: yc - s.to_float(yi), valid }
    }

    /// The interpolated values from `data` (0 in invalid lanes).
    ///
    /// # Safety
    /// `data` must be the data of an [`ImageView`] with the width, height and stride of the
    /// view given to [`Taps::new`]. The taps are then in bounds by construction, so they are
    /// not checked per vector: `new` clamps every lane to 0 <= x0 <= width-2 and
    /// 0 <= y0 <= height-2, hence idx + stride + 1 <= (height-1)*stride + width-1, which
    /// `ImageView::new` guarantees is inside `data` (it also guarantees width, height >= 2,
    /// so the clamps are not negative).
    #[inline(always)]
    unsafe fn blend(&self, s: S, data: &[f32]) -> S::F {
        let p = data.as_ptr();
        // SAFETY: every tap index + 1, in both rows, is inside `data` (above).
        let ((a, b), (c, d)) = unsafe { (s.gather_pair(p, self.vidx), s.gather_pair(p.add(self.stride), self.vidx)) };
        let top = s.mul_add(self.fx, b - a, a);
        let bot = s.mul_add(self.fx, d - c, c);
        let v = s.mul_add(self.fy, bot - top, top);
        s.select(self.valid, v, s.splat(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    fn image(rng: &mut Rng, h: usize, stride: usize) -> Vec<f32> {
        uniform_vec(rng, stride * h, 0.0, 255.0)
    }

    /// Points spread over the image and a margin around it, plus exact borders and NaN.
    fn points(rng: &mut Rng, n: usize, w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
        let special = [0.0, (w - 1) as f32, -1e-3, (w - 1) as f32 + 1e-3, f32::NAN, 1e30, -1e30, 0.5];
        let mut xs = uniform_vec(rng, n, -3.0, w as f32 + 2.0);
        let mut ys = uniform_vec(rng, n, -3.0, h as f32 + 2.0);
        for k in 0..n {
            if k % 5 == 0 {
                xs[k] = special[k % special.len()];
            }
            if k % 7 == 0 {
                ys[k] = [0.0, (h - 1) as f32, f32::NAN, (h - 1) as f32 + 1e-3][k % 4];
            }
        }
        (xs, ys)
    }

    #[test]
    fn bilinear_matches_scalar_reference() {
        let mut rng = rng(10);
        for &(w, h, stride) in &[(2, 2, 2), (17, 9, 17), (31, 12, 40), (64, 48, 64)] {
            let data = image(&mut rng, h, stride);
            let img = ImageView::new(&data, w, h, stride);
            for (isa, &n) in paths_and_lengths() {
                let (xs, ys) = points(&mut rng, n, w, h);
                let (mut a, mut am, mut b, mut bm) = (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                let ca = sample_bilinear_on(isa, &mut a, &mut am, &img, &xs, &ys);
                let cb = sample_bilinear_scalar(&mut b, &mut bm, &img, &xs, &ys);
                assert_eq!(ca, cb, "valid counts differ");
                assert_eq!(am, bm, "masks differ");
                assert_close_slices(&a, &b, 1e-5, &format!("sample_bilinear ({isa})"));
            }
        }
    }

    #[test]
    fn sample_residual_matches_scalar_reference_and_the_two_kernels() {
        let mut rng = rng(12);
        for &(w, h, stride) in &[(2, 2, 2), (31, 12, 40)] {
            let data = image(&mut rng, h, stride);
            let img = ImageView::new(&data, w, h, stride);
            for (isa, &n) in paths_and_lengths() {
                let (xs, ys) = points(&mut rng, n, w, h);
                let i0 = uniform_vec(&mut rng, n, 0.0, 255.0);
                let (mut a, mut am, mut ar) = (vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                let (mut b, mut bm, mut br) = (vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                let ca = sample_residual_on(isa, &mut a, &mut am, &mut ar, &img, &xs, &ys, &i0);
                let cb = sample_residual_scalar(&mut b, &mut bm, &mut br, &img, &xs, &ys, &i0);
                assert_eq!(ca, cb, "valid counts differ");
                assert_eq!(am, bm, "masks differ");
                assert_close_slices(&a, &b, 1e-5, "sample_residual values");
                assert_close_slices(&ar, &br, 1e-3, "sample_residual residuals");
                // The same as the two kernels in turn.
                let (mut c, mut cm, mut cr) = (vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                assert_eq!(sample_bilinear_on(isa, &mut c, &mut cm, &img, &xs, &ys), ca);
                crate::residual::residual_on(isa, &mut cr, &c, &i0, &cm);
                assert_eq!((a.clone(), am.clone(), ar.clone()), (c, cm, cr), "fused and unfused SIMD differ");
            }
        }
    }

    #[test]
    fn gradient_matches_scalar_reference() {
        let mut rng = rng(11);
        let (w, h) = (23, 19);
        let gx = image(&mut rng, h, w);
        let gy = image(&mut rng, h, w);
        let (vx, vy) = (ImageView::new(&gx, w, h, w), ImageView::new(&gy, w, h, w));
        for (isa, &n) in paths_and_lengths() {
            let (xs, ys) = points(&mut rng, n, w, h);
            let (mut a, mut b, mut c, mut d) = (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0; n]);
            sample_gradient_on(isa, &mut a, &mut b, &vx, &vy, &xs, &ys);
            sample_gradient_scalar(&mut c, &mut d, &vx, &vy, &xs, &ys);
            assert_close_slices(&a, &c, 1e-5, "sample_gradient x");
            assert_close_slices(&b, &d, 1e-5, "sample_gradient y");
        }
    }

    #[test]
    fn reference_interpolates_a_plane_exactly_and_masks_outside() {
        // I(x, y) = 2x + 3y + 1 is reproduced exactly by bilinear interpolation.
        let (w, h) = (6, 5);
        let data: Vec<f32> = (0..w * h).map(|i| 2.0 * (i % w) as f32 + 3.0 * (i / w) as f32 + 1.0).collect();
        let img = ImageView::new(&data, w, h, w);
        let xs = [0.0, 5.0, 2.25, 4.999, 5.001, -0.001];
        let ys = [0.0, 4.0, 3.5, 0.0, 1.0, 1.0];
        let (mut v, mut m) = ([0.0; 6], [0.0; 6]);
        let count = sample_bilinear_scalar(&mut v, &mut m, &img, &xs, &ys);
        assert_eq!(count, 4);
        assert_eq!(m, [1.0, 1.0, 1.0, 1.0, 0.0, 0.0]);
        for k in 0..4 {
            assert!((v[k] - (2.0 * xs[k] + 3.0 * ys[k] + 1.0)).abs() < 1e-4, "point {k}: {}", v[k]);
        }
        assert_eq!(&v[4..], &[0.0, 0.0]);
    }

    #[test]
    fn sample_with_gradient_is_the_two_kernels() {
        let mut rng = rng(13);
        let (w, h) = (29, 17);
        let planes: Vec<Vec<f32>> = (0..3).map(|_| image(&mut rng, h, w)).collect();
        let v: Vec<ImageView> = planes.iter().map(|p| ImageView::new(p, w, h, w)).collect();
        for (isa, &n) in paths_and_lengths() {
            let (xs, ys) = points(&mut rng, n, w, h);
            let mut a: Vec<Vec<f32>> = (0..4).map(|_| vec![9.0; n]).collect();
            let mut b: Vec<Vec<f32>> = (0..4).map(|_| vec![7.0; n]).collect();
            let [a0, a1, a2, a3] = &mut a[..] else { unreachable!() };
            let ca = sample_with_gradient_on(isa, a0, a1, a2, a3, &v[0], &v[1], &v[2], &xs, &ys);
            let [b0, b1, b2, b3] = &mut b[..] else { unreachable!() };
            let cb = sample_bilinear_on(isa, b0, b1, &v[0], &xs, &ys);
            sample_gradient_on(isa, b2, b3, &v[1], &v[2], &xs, &ys);
            assert_eq!(ca, cb);
            assert_eq!(a, b, "{isa}: fused and separate sampling differ");
            let mut c: Vec<Vec<f32>> = (0..4).map(|_| vec![5.0; n]).collect();
            let [c0, c1, c2, c3] = &mut c[..] else { unreachable!() };
            assert_eq!(sample_with_gradient_scalar(c0, c1, c2, c3, &v[0], &v[1], &v[2], &xs, &ys), ca);
            for q in 0..4 {
                assert_close_slices(&a[q], &c[q], 1e-5, &format!("sample_with_gradient ({isa}) output {q}"));
            }
        }
    }

    /// [`points`] on a 1/1024 lattice, so that shifting them by whole pixels (to a sub-view's
    /// or an inset's origin) is exact.
    fn lattice_points(rng: &mut Rng, n: usize, w: usize, h: usize) -> (Vec<f32>, Vec<f32>) {
        let (mut xs, mut ys) = points(rng, n, w, h);
        for v in xs.iter_mut().chain(ys.iter_mut()) {
            *v = (*v * 1024.0).round() / 1024.0;
        }
        (xs, ys)
    }

    #[test]
    fn a_sub_view_samples_the_same_pixels_at_shifted_points() {
        let mut rng = rng(14);
        let (w, h, stride) = (37, 21, 40);
        let planes: Vec<Vec<f32>> = (0..3).map(|_| image(&mut rng, h, stride)).collect();
        let v: Vec<ImageView> = planes.iter().map(|p| ImageView::new(p, w, h, stride)).collect();
        for &(ox, oy) in &[(0, 0), (18, 10), (35, 19), (1, 0)] {
            let sub: Vec<ImageView> = v.iter().map(|p| p.sub_view(ox, oy)).collect();
            assert_eq!((sub[0].width(), sub[0].height(), sub[0].at(0, 0)), (w - ox, h - oy, v[0].at(ox, oy)));
            for isa in std::iter::once(Isa::Scalar).chain(simd_paths()) {
                for &n in TEST_LENGTHS {
                    let (xs, ys) = lattice_points(&mut rng, n, w, h);
                    let shift = |v: &[f32], o: usize| v.iter().map(|&a| a - o as f32).collect::<Vec<_>>();
                    let (rx, ry) = (shift(&xs, ox), shift(&ys, oy));
                    let mut a: Vec<Vec<f32>> = (0..4).map(|_| vec![9.0; n]).collect();
                    let mut b: Vec<Vec<f32>> = (0..4).map(|_| vec![7.0; n]).collect();
                    let [a0, a1, a2, a3] = &mut a[..] else { unreachable!() };
                    let ca = sample_with_gradient_on(isa, a0, a1, a2, a3, &sub[0], &sub[1], &sub[2], &rx, &ry);
                    let [b0, b1, b2, b3] = &mut b[..] else { unreachable!() };
                    let cb = sample_with_gradient_on(isa, b0, b1, b2, b3, &v[0], &v[1], &v[2], &xs, &ys);
                    assert!(cb >= ca, "{isa}: the sub-view has more valid points than the image");
                    // The points above and left of the sub-view are outside it.
                    let inside = |k: usize| xs[k] >= ox as f32 && ys[k] >= oy as f32;
                    assert_eq!(ca, (0..n).filter(|&k| inside(k) && b[1][k] > 0.0).count(), "{isa}: valid counts");
                    for k in 0..n {
                        let want = if inside(k) { [b[0][k], b[1][k], b[2][k], b[3][k]] } else { [0.0, 0.0, 0.0, 0.0] };
                        assert_eq!([a[0][k], a[1][k], a[2][k], a[3][k]], want, "{isa}, ({ox}, {oy}), point {k}");
                    }
                }
            }
        }
    }

    #[test]
    fn an_inset_view_drops_the_band_along_every_edge() {
        let mut rng = rng(15);
        let (w, h, stride) = (37, 21, 40);
        let planes: Vec<Vec<f32>> = (0..3).map(|_| image(&mut rng, h, stride)).collect();
        let v: Vec<ImageView> = planes.iter().map(|p| ImageView::new(p, w, h, stride)).collect();
        for k in [0, 1, 3, 9] {
            let inner: Vec<ImageView> = v.iter().map(|p| p.inset(k)).collect();
            assert_eq!((inner[0].width(), inner[0].height(), inner[0].at(0, 0)), (w - 2 * k, h - 2 * k, v[0].at(k, k)));
            for isa in std::iter::once(Isa::Scalar).chain(simd_paths()) {
                for &n in TEST_LENGTHS {
                    let (xs, ys) = lattice_points(&mut rng, n, w, h);
                    let shift = |v: &[f32]| v.iter().map(|&a| a - k as f32).collect::<Vec<_>>();
                    let (rx, ry) = (shift(&xs), shift(&ys));
                    let mut a: Vec<Vec<f32>> = (0..4).map(|_| vec![9.0; n]).collect();
                    let mut b: Vec<Vec<f32>> = (0..4).map(|_| vec![7.0; n]).collect();
                    let [a0, a1, a2, a3] = &mut a[..] else { unreachable!() };
                    let ca = sample_with_gradient_on(isa, a0, a1, a2, a3, &inner[0], &inner[1], &inner[2], &rx, &ry);
                    let [b0, b1, b2, b3] = &mut b[..] else { unreachable!() };
                    sample_with_gradient_on(isa, b0, b1, b2, b3, &v[0], &v[1], &v[2], &xs, &ys);
                    let (lo, hx, hy) = (k as f32, (w - 1 - k) as f32, (h - 1 - k) as f32);
                    let inside = |i: usize| xs[i] >= lo && xs[i] <= hx && ys[i] >= lo && ys[i] <= hy;
                    assert_eq!(ca, (0..n).filter(|&i| inside(i)).count(), "{isa}, inset {k}: valid counts");
                    for i in 0..n {
                        let want = if inside(i) { [b[0][i], b[1][i], b[2][i], b[3][i]] } else { [0.0; 4] };
                        assert_eq!([a[0][i], a[1][i], a[2][i], a[3][i]], want, "{isa}, inset {k}, point {i}");
                    }
                }
            }
        }
    }
}
