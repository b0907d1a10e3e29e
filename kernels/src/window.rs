//! Sampling a whole translated window (the translation-only path of the point trackers,
//! thesis §6 translation SSM; OpenCV's pyramidal Lucas-Kanade uses the same idea).
//!
//! Under a pure translation every sample of a `w × h` window shares one fractional offset, so
//! bilinear interpolation uses one set of four weights and consecutive samples of a row are
//! consecutive pixels: the SIMD version loads a vector of pixels of two rows at a time instead
//! of gathering 4 taps per sample. The kernels walk column blocks of a vector, rows inner:
//! each image row of a block is loaded once and serves the two output rows it lies between,
//! and the region a window reads is checked once, so the row loops carry no bounds checks.
//!
//! The vectors are 8 lanes on every path, AVX-512 included (`avx512 runs avx2` below): a
//! 21-pixel row is 24 lanes, three 8-lane blocks or one 16-lane and one half-masked block,
//! and every unaligned 16-lane load splits a cache line. Measured with
//! `klt_compare track --threads 1` (2000 points, `bench/compare_opencv`'s data): 20.5 ms per run
//! with 16 lanes against 13.9-14.2 ms with 8 on the same AVX-512 CPU.
//!
//! ```text
//! out[j*w + i] = (1−fy) ((1−fx) I[y][x+i] + fx I[y][x+i+1]) + fy ((1−fx) I[y+1][x+i] + fx I[y+1][x+i+1])
//!                with y = ⌊y0⌋ + j, x = ⌊x0⌋, fx = x0 − ⌊x0⌋, fy = y0 − ⌊y0⌋
//! ```
//! Taps outside the image take the nearest border pixel (replicated border), so every window
//! can be sampled; callers decide when a window has left the image.
use crate::simd::{dispatch, Simd};
use crate::ImageView;

/// Window rows are padded to a multiple of this many lanes (`ws`), the vector width the
/// window kernels run at on every path (a body at another width takes the scalar reference
/// for rows that are not a multiple of its lanes).
pub const ROW_LANES: usize = 8;

fn setup(out: &[f32], img: &ImageView, x0: f32, y0: f32, w: usize, h: usize) -> Option<(isize, isize, f32, f32)> {
    assert_eq!(out.len(), w * h, "sample_window: out must hold w*h values");
    if !(x0.is_finite() && y0.is_finite()) || img.width() == 0 || img.height() == 0 {
        return None;
    }
    // Far outside, the result is the border anyway; keep the integer maths in range.
    let lim = 1e7f32;
    let (x0, y0) = (x0.clamp(-lim, lim), y0.clamp(-lim, lim));
    let (fxl, fyl) = (x0.floor(), y0.floor());
    Some((fxl as isize, fyl as isize, x0 - fxl, y0 - fyl))
}

fn tap(img: &ImageView, x: isize, y: isize) -> f32 {
    let xc = x.clamp(0, img.width() as isize - 1) as usize;
    let yc = y.clamp(0, img.height() as isize - 1) as usize;
    img.at(xc, yc)
}

/// The bilinear value at the tap `(x, y)` plus `(fx, fy)`, replicated border: the scalar
/// references' sample.
fn bilinear(img: &ImageView, x: isize, y: isize, fx: f32, fy: f32) -> f32 {
    let top = (1.0 - fx) * tap(img, x, y) + fx * tap(img, x + 1, y);
    let bottom = (1.0 - fx) * tap(img, x, y + 1) + fx * tap(img, x + 1, y + 1);
    (1.0 - fy) * top + fy * bottom
}

/// The first tap of a window's fast path (rows of whole vectors, rows read without bounds
/// checks): `Some` when `ws` is a multiple of the lanes and every row the window reads
/// (`yi..=yi + h`, columns `xi..=xi + ws`) is inside the image; `None` sends the window to the
/// scalar reference.
#[inline(always)]
fn fast_start<S: Simd>(img: &ImageView, xi: isize, yi: isize, ws: usize, h: usize) -> Option<*const f32> {
    let fast = ws.is_multiple_of(S::LANES)
        && xi >= 0
        && yi >= 0
        && (xi as usize) + ws < img.width()
        && (yi as usize) + h < img.height()
        && h > 0;
    fast.then(|| img.data()[yi as usize * img.stride() + xi as usize..].as_ptr())
}

/// Samples the `w × h` window whose first sample is at `(x0, y0)` into `out` (row-major,
/// stride `w`), scalar reference. Returns `false` (and leaves `out` untouched) when `x0` or
/// `y0` is not finite or the image is empty.
///
/// # Panics
/// If `out.len() != w * h`.
pub fn sample_window_scalar(out: &mut [f32], img: &ImageView, x0: f32, y0: f32, w: usize, h: usize) -> bool {
    let Some((xi, yi, fx, fy)) = setup(out, img, x0, y0, w, h) else {
        return false;
    };
    for j in 0..h {
        let y = yi + j as isize;
        for i in 0..w {
            let x = xi + i as isize;
            let top = (1.0 - fx) * tap(img, x, y) + fx * tap(img, x + 1, y);
            let bottom = (1.0 - fx) * tap(img, x, y + 1) + fx * tap(img, x + 1, y + 1);
            out[j * w + i] = (1.0 - fy) * top + fy * bottom;
        }
    }
    true
}

dispatch! {
    /// Window sampling with row loads (SIMD); same contract as [`sample_window_scalar`].
    /// Windows whose taps all lie inside the image take the fast path; the others the reference.
    pub fn sample_window / sample_window_on(out: &mut [f32], img: &ImageView, x0: f32, y0: f32, w: usize, h: usize) -> bool
        = sample_window_body, sample_window_scalar; avx512 runs avx2;
}

#[inline(always)]
fn sample_window_body<S: Simd>(s: S, out: &mut [f32], img: &ImageView, x0: f32, y0: f32, w: usize, h: usize) -> bool {
    let Some((xi, yi, fx, fy)) = setup(out, img, x0, y0, w, h) else {
        return false;
    };
    let inside =
        xi >= 0 && yi >= 0 && xi as usize + w < img.width() && yi as usize + h < img.height() && w > 0 && h > 0;
    if !inside {
        return sample_window_scalar(out, img, x0, y0, w, h);
    }
    let (xi, yi) = (xi as usize, yi as usize);
    let (data, stride) = (img.data(), img.stride());
    if fx == 0.0 && fy == 0.0 {
        // An integer position (detected corners at level 0): the window is a copy.
        for j in 0..h {
            out[j * w..(j + 1) * w].copy_from_slice(&data[(yi + j) * stride + xi..(yi + j) * stride + xi + w]);
        }
        return true;
    }
    let (w00, w01, w10, w11) = ((1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy);
    let body = w - w % S::LANES;
    // Column blocks of a vector, rows inner: each image row is interpolated horizontally once
    // and shared by the two output rows it contributes to.
    let (cx, cy) = (s.splat(1.0 - fx), s.splat(fx));
    let (ry0, ry1) = (s.splat(1.0 - fy), s.splat(fy));
    let first = data[yi * stride + xi..].as_ptr();
    for i in (0..body).step_by(S::LANES) {
        // SAFETY: the taps of rows yi..=yi + h, columns xi..=xi + w are inside the image
        // (`inside`; the view's data holds (height − 1) · stride + width values), and the
        // block reads columns xi + i..=xi + i + LANES ≤ xi + w; `out` holds w · h values.
        unsafe {
            let row = |p: *const f32| s.mul_add(cx, s.load_ptr(p), cy * s.load_ptr(p.add(1)));
            let (mut p, mut o) = (first.add(i), out.as_mut_ptr().add(i));
            let mut above = row(p);
            for _ in 0..h {
                p = p.add(stride);
                let below = row(p);
                s.store_ptr(o, s.mul_add(ry0, above, ry1 * below));
                above = below;
                o = o.add(w);
            }
        }
    }
    for j in 0..h {
        let r0 = &data[(yi + j) * stride + xi..(yi + j) * stride + xi + w + 1];
        let r1 = &data[(yi + j + 1) * stride + xi..(yi + j + 1) * stride + xi + w + 1];
        for i in body..w {
            out[j * w + i] = w00 * r0[i] + w01 * r0[i + 1] + w10 * r1[i] + w11 * r1[i + 1];
        }
    }
    true
}

/// The Gauss-Newton right-hand side of a translated window against a template (scalar
/// reference): with `r = I(x0 + i, y0 + j) − t[j*ws + i]` over the `w × h` window (bilinear,
/// replicated border), returns `[Σ r gx, Σ r gy, Σ |r|]`. `t`, `gx`, `gy` have row stride `ws`
/// (`ws ≥ w`; lanes `w..ws` of each row are ignored). `None` when `x0` or `y0` is not finite.
///
/// # Panics
/// If `ws < w` or a slice is shorter than `ws * h`.
#[allow(clippy::too_many_arguments)]
pub fn window_jtr_scalar(
    img: &ImageView,
    x0: f32,
    y0: f32,
    w: usize,
    h: usize,
    ws: usize,
    t: &[f32],
    gx: &[f32],
    gy: &[f32],
) -> Option<[f64; 3]> {
    assert!(ws >= w && t.len() >= ws * h && gx.len() >= ws * h && gy.len() >= ws * h, "window_jtr: sizes");
    let (xi, yi, fx, fy) = setup(&t[..0], img, x0, y0, 0, 0)?;
    let mut acc = [0.0f64; 3];
    for j in 0..h {
        let y = yi + j as isize;
        for i in 0..w {
            let k = j * ws + i;
            let r = bilinear(img, xi + i as isize, y, fx, fy) - t[k];
            acc[0] += (r * gx[k]) as f64;
            acc[1] += (r * gy[k]) as f64;
            acc[2] += r.abs() as f64;
        }
    }
    Some(acc)
}

dispatch! {
    /// [`window_jtr_scalar`] with row loads (SIMD), the inner loop of the point trackers:
    /// sampling, residual and both reductions in one pass. Lanes `w..ws` must hold
    /// `gx = gy = 0` (they are masked out of `Σ |r|`); `ws` must be a multiple of
    /// [`ROW_LANES`] for the fast path, which also needs the rows' reads inside the image; other
    /// windows take the reference.
    pub fn window_jtr / window_jtr_on(
        img: &ImageView,
        x0: f32,
        y0: f32,
        w: usize,
        h: usize,
        ws: usize,
        t: &[f32],
        gx: &[f32],
        gy: &[f32],
    ) -> Option<[f64; 3]> = window_jtr_body, window_jtr_scalar; avx512 runs avx2;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn window_jtr_body<S: Simd>(
    s: S,
    img: &ImageView,
    x0: f32,
    y0: f32,
    w: usize,
    h: usize,
    ws: usize,
    t: &[f32],
    gx: &[f32],
    gy: &[f32],
) -> Option<[f64; 3]> {
    assert!(ws >= w && t.len() >= ws * h && gx.len() >= ws * h && gy.len() >= ws * h, "window_jtr: sizes");
    let (xi, yi, fx, fy) = setup(&t[..0], img, x0, y0, 0, 0)?;
    let Some(first) = fast_start::<S>(img, xi, yi, ws, h) else {
        return window_jtr_scalar(img, x0, y0, w, h, ws, t, gx, gy);
    };
    let mut acc = [s.splat(0.0); 3];
    for i in (0..ws).step_by(S::LANES) {
        // SAFETY: the block reads image rows yi..=yi + h at columns xi + i..=xi + i + LANES ≤
        // xi + ws (inside the image: `fast`) and `t`, `gx`, `gy` at j · ws + i..+ LANES ≤ ws · h
        // (asserted; ws is a multiple of the lanes).
        unsafe {
            let planes = (t.as_ptr().add(i), gx.as_ptr().add(i), gy.as_ptr().add(i));
            jtr_block(s, first.add(i), img.stride(), planes, ws, h, i, w, fx, fy, &mut acc);
        }
    }
    Some(acc.map(|v| s.reduce_add(v) as f64))
}

/// The column block `i..i + LANES` of [`window_jtr_body`]: image rows from `img` (stride
/// `stride`), the template planes `(t, gx, gy)` from the block's start (stride `ws`); adds
/// `Σ r gx`, `Σ r gy` and `Σ |r|` (the lanes inside the window) to `acc`.
///
/// # Safety
/// Rows `0..=h` of `img` from `img` to `img + LANES` and rows `0..h` of the planes from the
/// block's start to `+ LANES` must be readable.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn jtr_block<S: Simd>(
    s: S,
    img: *const f32,
    stride: usize,
    (t, gx, gy): (*const f32, *const f32, *const f32),
    ws: usize,
    h: usize,
    i: usize,
    w: usize,
    fx: f32,
    fy: f32,
    acc: &mut [S::F; 3],
) {
    let (cx, cy) = (s.splat(1.0 - fx), s.splat(fx));
    let (ry0, ry1) = (s.splat(1.0 - fy), s.splat(fy));
    // |r| of the lanes inside the window only (the padding lanes of gx, gy are 0).
    let crosses = i + S::LANES > w;
    let inside = s.lt(s.iota() + s.splat(i as f32), s.splat(w as f32));
    let zero = s.splat(0.0);
    let [mut ax, mut ay, mut aa] = *acc;
    // SAFETY: the caller's contract.
    unsafe {
        let row = |p: *const f32| s.mul_add(cx, s.load_ptr(p), cy * s.load_ptr(p.add(1)));
        let mut p = img;
        let mut above = row(p);
        for j in 0..h {
            p = p.add(stride);
            let below = row(p);
            let k = j * ws;
            let r = s.mul_add(ry0, above, ry1 * below) - s.load_ptr(t.add(k));
            ax = s.mul_add(r, s.load_ptr(gx.add(k)), ax);
            ay = s.mul_add(r, s.load_ptr(gy.add(k)), ay);
            aa += if crosses { s.select(inside, s.abs(r), zero) } else { s.abs(r) };
            above = below;
        }
    }
    *acc = [ax, ay, aa];
}

/// The sums a translated window's residual and its template need for their mean absolute
/// difference and their correlation (scalar reference): with `r = I(x0 + i, y0 + j) −
/// t[j*ws + i]` over the `w × h` window (bilinear, replicated border) and the template shifted
/// by its first value, `u = t − t[0]` (the sums of squares then keep their precision on bright,
/// flat windows), returns `[Σ |r|, Σ r, Σ r², Σ r u, Σ u, Σ u²]`. `t` has row stride `ws`
/// (`ws ≥ w`; lanes `w..ws` are ignored). `None` when `x0` or `y0` is not finite.
///
/// # Panics
/// If `ws < w` or `t` is shorter than `ws * h`.
#[allow(clippy::too_many_arguments)]
pub fn window_moments_scalar(
    img: &ImageView,
    x0: f32,
    y0: f32,
    w: usize,
    h: usize,
    ws: usize,
    t: &[f32],
) -> Option<[f64; 6]> {
    assert!(ws >= w && t.len() >= ws * h, "window_moments: sizes");
    let (xi, yi, fx, fy) = setup(&t[..0], img, x0, y0, 0, 0)?;
    let t0 = t.first().copied().unwrap_or(0.0);
    let mut acc = [0.0f64; 6];
    for j in 0..h {
        let y = yi + j as isize;
        for i in 0..w {
            let k = j * ws + i;
            let (r, u) = (bilinear(img, xi + i as isize, y, fx, fy) - t[k], t[k] - t0);
            for (a, v) in acc.iter_mut().zip([r.abs(), r, r * r, r * u, u, u * u]) {
                *a += v as f64;
            }
        }
    }
    Some(acc)
}

dispatch! {
    /// [`window_moments_scalar`] with row loads (SIMD): the point trackers' final check of a
    /// window, in one pass; `ws` must be a multiple of [`ROW_LANES`] for the fast path, which
    /// also needs the rows' reads inside the image; other windows take the reference.
    pub fn window_moments / window_moments_on(
        img: &ImageView,
        x0: f32,
        y0: f32,
        w: usize,
        h: usize,
        ws: usize,
        t: &[f32],
    ) -> Option<[f64; 6]> = window_moments_body, window_moments_scalar; avx512 runs avx2;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn window_moments_body<S: Simd>(
    s: S,
    img: &ImageView,
    x0: f32,
    y0: f32,
    w: usize,
    h: usize,
    ws: usize,
    t: &[f32],
) -> Option<[f64; 6]> {
    assert!(ws >= w && t.len() >= ws * h, "window_moments: sizes");
    let (xi, yi, fx, fy) = setup(&t[..0], img, x0, y0, 0, 0)?;
    let Some(first) = fast_start::<S>(img, xi, yi, ws, h) else {
        return window_moments_scalar(img, x0, y0, w, h, ws, t);
    };
    let stride = img.stride();
    let t0 = s.splat(t[0]);
    let (cx, cy) = (s.splat(1.0 - fx), s.splat(fx));
    let (ry0, ry1) = (s.splat(1.0 - fy), s.splat(fy));
    let zero = s.splat(0.0);
    let mut acc = [zero; 6];
    for i in (0..ws).step_by(S::LANES) {
        // Only the lanes inside the window count (`t`'s padding lanes hold anything).
        let inside = s.lt(s.iota() + s.splat(i as f32), s.splat(w as f32));
        // SAFETY: the block reads image rows yi..=yi + h at columns xi + i..=xi + i + LANES ≤
        // xi + ws (inside the image: `fast`) and `t` at j · ws + i..+ LANES ≤ ws · h (asserted;
        // ws is a multiple of the lanes).
        unsafe {
            let row = |p: *const f32| s.mul_add(cx, s.load_ptr(p), cy * s.load_ptr(p.add(1)));
            let mut p = first.add(i);
            let mut above = row(p);
            for j in 0..h {
                p = p.add(stride);
                let below = row(p);
                let tk = s.load_ptr(t.as_ptr().add(j * ws + i));
                let r = s.select(inside, s.mul_add(ry0, above, ry1 * below) - tk, zero);
                let u = s.select(inside, tk - t0, zero);
                acc[0] += s.abs(r);
                acc[1] += r;
                acc[2] = s.mul_add(r, r, acc[2]);
                acc[3] = s.mul_add(r, u, acc[3]);
                acc[4] += u;
                acc[5] = s.mul_add(u, u, acc[5]);
                above = below;
            }
        }
    }
    Some(acc.map(|v| s.reduce_add(v) as f64))
}

/// The correlations of a window's four integer-shifted taps with the template gradients
/// (scalar reference): for the window whose top-left tap is the integer pixel `(xi, yi)`,
/// returns `[C00x, C10x, C01x, C11x, C00y, C10y, C01y, C11y]` with
/// `Cabx = Σ_{j,i} I[yi + j + b][xi + i + a] gx[j*ws + i]` (`Caby` likewise with `gy`), taps
/// outside the image replicated. Bilinear interpolation at `(xi + fx, yi + fy)` is linear in
/// the taps, so `Σ I(x + d) gx = (1−fx)(1−fy) C00x + fx(1−fy) C10x + (1−fx) fy C01x + fx fy C11x`:
/// while the integer part of a point's offset does not change, its iterations reuse them.
///
/// # Panics
/// If `ws < w` or `gx`, `gy` are shorter than `ws * h`.
#[allow(clippy::too_many_arguments)]
pub fn window_correlations_scalar(
    img: &ImageView,
    xi: isize,
    yi: isize,
    w: usize,
    h: usize,
    ws: usize,
    gx: &[f32],
    gy: &[f32],
) -> [f64; 8] {
    assert!(ws >= w && gx.len() >= ws * h && gy.len() >= ws * h, "window_correlations: sizes");
    let mut c = [0.0f64; 8];
    if img.width() == 0 || img.height() == 0 {
        return c;
    }
    for j in 0..h {
        for i in 0..w {
            let (x, y) = (xi + i as isize, yi + j as isize);
            let k = j * ws + i;
            let taps = [tap(img, x, y), tap(img, x + 1, y), tap(img, x, y + 1), tap(img, x + 1, y + 1)];
            for (n, t) in taps.iter().enumerate() {
                c[n] += (t * gx[k]) as f64;
                c[4 + n] += (t * gy[k]) as f64;
            }
        }
    }
    c
}

dispatch! {
    /// [`window_correlations_scalar`] with row loads (SIMD): `ws` a multiple of [`ROW_LANES`],
    /// padding lanes of `gx`, `gy` zero, and the rows' reads inside the image; other windows
    /// take the reference.
    pub fn window_correlations / window_correlations_on(
        img: &ImageView,
        xi: isize,
        yi: isize,
        w: usize,
        h: usize,
        ws: usize,
        gx: &[f32],
        gy: &[f32],
    ) -> [f64; 8] = window_correlations_body, window_correlations_scalar; avx512 runs avx2;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn window_correlations_body<S: Simd>(
    s: S,
    img: &ImageView,
    xi: isize,
    yi: isize,
    w: usize,
    h: usize,
    ws: usize,
    gx: &[f32],
    gy: &[f32],
) -> [f64; 8] {
    assert!(ws >= w && gx.len() >= ws * h && gy.len() >= ws * h, "window_correlations: sizes");
    let fast = ws.is_multiple_of(S::LANES)
        && xi >= 0
        && yi >= 0
        && (xi as usize) + ws < img.width()
        && (yi as usize) + h < img.height();
    if !fast {
        return window_correlations_scalar(img, xi, yi, w, h, ws, gx, gy);
    }
    let (xi, yi) = (xi as usize, yi as usize);
    let first = img.data()[yi * img.stride() + xi..].as_ptr();
    let mut acc = [s.splat(0.0); 8];
    for i in (0..ws).step_by(S::LANES) {
        // SAFETY: the block reads image rows yi..=yi + h at columns xi + i..=xi + i + LANES ≤
        // xi + ws (inside the image: `fast`) and `gx`, `gy` at j · ws + i..+ LANES ≤ ws · h
        // (asserted; ws is a multiple of the lanes).
        unsafe {
            correlation_block(s, first.add(i), img.stride(), (gx.as_ptr().add(i), gy.as_ptr().add(i)), ws, h, &mut acc)
        };
    }
    acc.map(|v| s.reduce_add(v) as f64)
}

/// The column block of [`window_correlations_body`] that starts at `img` (image stride
/// `stride`) and at `gx`, `gy` (stride `ws`), one vector wide; adds its eight correlations to
/// `acc`. Each image row is loaded once, as the lower taps of one output row and the upper
/// taps of the next.
///
/// # Safety
/// Rows `0..=h` of `img` from `img` to `img + LANES` and rows `0..h` of `gx`, `gy` to
/// `+ LANES` must be readable.
#[inline(always)]
unsafe fn correlation_block<S: Simd>(
    s: S,
    img: *const f32,
    stride: usize,
    (gx, gy): (*const f32, *const f32),
    ws: usize,
    h: usize,
    acc: &mut [S::F; 8],
) {
    let mut a = *acc;
    // SAFETY: the caller's contract.
    unsafe {
        let mut p = img;
        let (mut t0, mut t1) = (s.load_ptr(p), s.load_ptr(p.add(1)));
        for j in 0..h {
            p = p.add(stride);
            let (b0, b1) = (s.load_ptr(p), s.load_ptr(p.add(1)));
            let (gxv, gyv) = (s.load_ptr(gx.add(j * ws)), s.load_ptr(gy.add(j * ws)));
            a[0] = s.mul_add(t0, gxv, a[0]);
            a[1] = s.mul_add(t1, gxv, a[1]);
            a[2] = s.mul_add(b0, gxv, a[2]);
            a[3] = s.mul_add(b1, gxv, a[3]);
            a[4] = s.mul_add(t0, gyv, a[4]);
            a[5] = s.mul_add(t1, gyv, a[5]);
            a[6] = s.mul_add(b0, gyv, a[6]);
            a[7] = s.mul_add(b1, gyv, a[7]);
            (t0, t1) = (b0, b1);
        }
    }
    *acc = a;
}

/// The template side of a point tracker's level (scalar reference): from `ext`, a window one
/// pixel larger on every side with row stride `e ≥ ws + 2`, writes the `w × w` template `t` and
/// its central differences `gx`, `gy` (row stride `ws`, padding lanes set to 0) and returns the
/// structure tensor and the template's correlations with the gradient,
/// `[Σ gx², Σ gx gy, Σ gy², Σ t gx, Σ t gy]`.
///
/// # Panics
/// If `ws < w`, `e < ws + 2`, `ext.len() < e * (w + 2)` or an output is shorter than `ws * w`.
pub fn window_template_scalar(
    ext: &[f32],
    e: usize,
    w: usize,
    ws: usize,
    t: &mut [f32],
    gx: &mut [f32],
    gy: &mut [f32],
) -> [f64; 5] {
    assert!(
        ws >= w
            && e >= ws + 2
            && ext.len() >= e * (w + 2)
            && t.len() >= ws * w
            && gx.len() >= ws * w
            && gy.len() >= ws * w,
        "window_template: sizes"
    );
    let mut acc = [0.0f64; 5];
    for j in 0..w {
        for i in 0..ws {
            let k = j * ws + i;
            if i >= w {
                (t[k], gx[k], gy[k]) = (0.0, 0.0, 0.0);
                continue;
            }
            t[k] = ext[(j + 1) * e + i + 1];
            gx[k] = 0.5 * (ext[(j + 1) * e + i + 2] - ext[(j + 1) * e + i]);
            gy[k] = 0.5 * (ext[(j + 2) * e + i + 1] - ext[j * e + i + 1]);
            acc[0] += (gx[k] * gx[k]) as f64;
            acc[1] += (gx[k] * gy[k]) as f64;
            acc[2] += (gy[k] * gy[k]) as f64;
            acc[3] += (t[k] * gx[k]) as f64;
            acc[4] += (t[k] * gy[k]) as f64;
        }
    }
    acc
}

dispatch! {
    /// [`window_template_scalar`] in SIMD (`ws` a multiple of 8; otherwise the reference).
    pub fn window_template / window_template_on(
        ext: &[f32],
        e: usize,
        w: usize,
        ws: usize,
        t: &mut [f32],
        gx: &mut [f32],
        gy: &mut [f32],
    ) -> [f64; 5] = window_template_body, window_template_scalar; avx512 runs avx2;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn window_template_body<S: Simd>(
    s: S,
    ext: &[f32],
    e: usize,
    w: usize,
    ws: usize,
    t: &mut [f32],
    gx: &mut [f32],
    gy: &mut [f32],
) -> [f64; 5] {
    if !ws.is_multiple_of(S::LANES) {
        return window_template_scalar(ext, e, w, ws, t, gx, gy);
    }
    assert!(
        ws >= w
            && e >= ws + 2
            && ext.len() >= e * (w + 2)
            && t.len() >= ws * w
            && gx.len() >= ws * w
            && gy.len() >= ws * w,
        "window_template: sizes"
    );
    let mut acc = [s.splat(0.0); 5];
    for i in (0..ws).step_by(S::LANES) {
        // SAFETY: the block reads `ext` rows 0..w + 2 at columns i..i + LANES + 2 ≤ ws + 2 ≤ e
        // and writes rows 0..w of the outputs at columns i..i + LANES ≤ ws (sizes asserted
        // above; ws is a multiple of the lanes).
        unsafe {
            let outs = (t.as_mut_ptr().add(i), gx.as_mut_ptr().add(i), gy.as_mut_ptr().add(i));
            template_block(s, ext.as_ptr().add(i), e, outs, ws, w, i, &mut acc);
        }
    }
    acc.map(|v| s.reduce_add(v) as f64)
}

/// The column block `i..i + LANES` of [`window_template_body`]: `ext` from the block's start
/// (stride `e`), the outputs `(t, gx, gy)` from theirs (stride `ws`); adds the block's five
/// sums to `acc`. Lanes at or past the window side `w` are written as 0.
///
/// # Safety
/// Rows `0..w + 2` of `ext` to `+ LANES + 2` must be readable and rows `0..w` of the outputs
/// to `+ LANES` writable.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn template_block<S: Simd>(
    s: S,
    ext: *const f32,
    e: usize,
    (t, gx, gy): (*mut f32, *mut f32, *mut f32),
    ws: usize,
    w: usize,
    i: usize,
    acc: &mut [S::F; 5],
) {
    let (half, zero) = (s.splat(0.5), s.splat(0.0));
    let crosses = i + S::LANES > w;
    let inside = s.lt(s.iota() + s.splat(i as f32), s.splat(w as f32));
    let [mut xx, mut xy, mut yy, mut tx, mut ty] = *acc;
    // SAFETY: the caller's contract.
    unsafe {
        let l = |p: *const f32| s.load_ptr(p);
        // The centre column of the rows above and at the output row.
        let (mut above, mut mid) = (l(ext.add(1)), l(ext.add(e + 1)));
        for j in 0..w {
            let row = ext.add((j + 1) * e);
            let below = l(row.add(e + 1));
            let (mut tv, mut dx, mut dy) = (mid, half * (l(row.add(2)) - l(row)), half * (below - above));
            if crosses {
                (tv, dx, dy) = (s.select(inside, tv, zero), s.select(inside, dx, zero), s.select(inside, dy, zero));
            }
            let k = j * ws;
            s.store_ptr(t.add(k), tv);
            s.store_ptr(gx.add(k), dx);
            s.store_ptr(gy.add(k), dy);
            xx = s.mul_add(dx, dx, xx);
            xy = s.mul_add(dx, dy, xy);
            yy = s.mul_add(dy, dy, yy);
            tx = s.mul_add(tv, dx, tx);
            ty = s.mul_add(tv, dy, ty);
            (above, mid) = (mid, below);
        }
    }
    *acc = [xx, xy, yy, tx, ty];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn sample_window_matches_scalar_reference_inside_and_across_borders() {
        let mut rng = rng(100);
        let (iw, ih) = (37, 29);
        let data = uniform_vec(&mut rng, iw * ih, 0.0, 255.0);
        let img = ImageView::new(&data, iw, ih, iw);
        for &(w, h) in &[(1, 1), (7, 3), (8, 8), (9, 5), (21, 21), (17, 2)] {
            for isa in (0..40).flat_map(|_| simd_paths()) {
                let (mut x0, mut y0) =
                    (uniform(&mut rng, -6.0, iw as f32 + 2.0), uniform(&mut rng, -6.0, ih as f32 + 2.0));
                if uniform(&mut rng, 0.0, 1.0) < 0.25 {
                    // Integer positions take the copy path.
                    (x0, y0) = (x0.floor(), y0.floor());
                }
                let (mut a, mut b) = (vec![9.0; w * h], vec![9.0; w * h]);
                assert!(sample_window_on(isa, &mut a, &img, x0, y0, w, h));
                assert!(sample_window_scalar(&mut b, &img, x0, y0, w, h));
                assert_close_slices(&a, &b, 1e-5, "sample_window");
                // Inside, the reference equals per-sample bilinear interpolation.
                let (xi, yi) = (x0.floor(), y0.floor());
                if xi >= 0.0 && yi >= 0.0 && xi as usize + w < iw && yi as usize + h < ih {
                    let (fx, fy) = (x0 - xi, y0 - yi);
                    for j in 0..h {
                        for i in 0..w {
                            let (x, y) = (xi as usize + i, yi as usize + j);
                            let at = |x: usize, y: usize| data[y * iw + x];
                            let v = (1.0 - fy) * ((1.0 - fx) * at(x, y) + fx * at(x + 1, y))
                                + fy * ((1.0 - fx) * at(x, y + 1) + fx * at(x + 1, y + 1));
                            assert!((v - b[j * w + i]).abs() < 1e-3, "bilinear ({i},{j}): {v} vs {}", b[j * w + i]);
                        }
                    }
                }
            }
        }
        let mut o = vec![0.0; 4];
        assert!(!sample_window_on(Isa::detect(), &mut o, &img, f32::NAN, 1.0, 2, 2));
        assert!(!sample_window_scalar(&mut o, &img, 1.0, f32::INFINITY, 2, 2));
    }

    #[test]
    fn window_moments_match_scalar_reference_inside_and_across_borders() {
        let mut rng = rng(103);
        let (iw, ih) = (61, 47);
        let data = uniform_vec(&mut rng, iw * ih, 0.0, 255.0);
        let img = ImageView::new(&data, iw, ih, iw);
        for &(w, h, ws) in &[(21, 21, 24), (7, 5, 8), (8, 3, 8), (21, 9, 21), (3, 3, 8), (16, 4, 16), (33, 5, 40)] {
            // Padding lanes hold garbage: they must not count.
            let t = uniform_vec(&mut rng, ws * h, 0.0, 255.0);
            for isa in (0..40).flat_map(|_| simd_paths()) {
                let x0 = uniform(&mut rng, -8.0, iw as f32 + 2.0);
                let y0 = uniform(&mut rng, -8.0, ih as f32 + 2.0);
                let a = window_moments_on(isa, &img, x0, y0, w, h, ws, &t).unwrap();
                let b = window_moments_scalar(&img, x0, y0, w, h, ws, &t).unwrap();
                let scale = (w * h) as f64 * 255.0 * 255.0;
                for k in 0..6 {
                    assert!(
                        (a[k] - b[k]).abs() < 1e-5 * scale,
                        "window_moments[{k}] ({w}x{h} at {x0},{y0}) ({isa}): {} vs {}",
                        a[k],
                        b[k]
                    );
                }
                // The reference equals sampling the window, then reducing.
                let mut win = vec![0.0; w * h];
                sample_window_scalar(&mut win, &img, x0, y0, w, h);
                let (mut sr, mut sru) = (0.0f64, 0.0f64);
                for j in 0..h {
                    for i in 0..w {
                        let (r, u) = ((win[j * w + i] - t[j * ws + i]) as f64, (t[j * ws + i] - t[0]) as f64);
                        (sr, sru) = (sr + r, sru + r * u);
                    }
                }
                assert!((sr - b[1]).abs() < 1e-5 * scale && (sru - b[3]).abs() < 1e-5 * scale, "{sr} {sru} vs {b:?}");
            }
        }
        assert!(window_moments_on(Isa::detect(), &img, f32::NAN, 0.0, 3, 3, 8, &[0.0; 24]).is_none());
    }

    #[test]
    fn window_jtr_matches_scalar_reference_inside_and_across_borders() {
        let mut rng = rng(101);
        let (iw, ih) = (61, 47);
        let data = uniform_vec(&mut rng, iw * ih, 0.0, 255.0);
        let img = ImageView::new(&data, iw, ih, iw);
        for &(w, h, ws) in &[(21, 21, 24), (7, 5, 8), (8, 3, 8), (21, 9, 21), (3, 3, 8), (16, 4, 16), (33, 5, 40)] {
            let t = uniform_vec(&mut rng, ws * h, 0.0, 255.0);
            let mut gx = uniform_vec(&mut rng, ws * h, -30.0, 30.0);
            let mut gy = uniform_vec(&mut rng, ws * h, -30.0, 30.0);
            for j in 0..h {
                for i in w..ws {
                    gx[j * ws + i] = 0.0;
                    gy[j * ws + i] = 0.0;
                }
            }
            for isa in (0..40).flat_map(|_| simd_paths()) {
                let x0 = uniform(&mut rng, -8.0, iw as f32 + 2.0);
                let y0 = uniform(&mut rng, -8.0, ih as f32 + 2.0);
                let a = window_jtr_on(isa, &img, x0, y0, w, h, ws, &t, &gx, &gy).unwrap();
                let b = window_jtr_scalar(&img, x0, y0, w, h, ws, &t, &gx, &gy).unwrap();
                let scale = (w * h) as f64 * 255.0 * 30.0;
                for k in 0..3 {
                    assert!(
                        (a[k] - b[k]).abs() < 1e-5 * scale,
                        "window_jtr[{k}] ({w}x{h} at {x0},{y0}): {} vs {}",
                        a[k],
                        b[k]
                    );
                }
                // The reference equals sampling the window, then reducing.
                let mut win = vec![0.0; w * h];
                sample_window_scalar(&mut win, &img, x0, y0, w, h);
                let sx: f64 = (0..h)
                    .flat_map(|j| (0..w).map(move |i| (j, i)))
                    .map(|(j, i)| ((win[j * w + i] - t[j * ws + i]) * gx[j * ws + i]) as f64)
                    .sum();
                assert!((sx - b[0]).abs() < 1e-5 * scale);
            }
        }
        assert!(
            window_jtr_on(Isa::detect(), &img, f32::NAN, 0.0, 3, 3, 8, &[0.0; 24], &[0.0; 24], &[0.0; 24]).is_none()
        );
    }

    #[test]
    fn window_template_matches_scalar_reference() {
        let mut rng = rng(102);
        for (isa, &(w, ws)) in simd_paths()
            .into_iter()
            .flat_map(|i| [(21, 24), (7, 8), (8, 8), (3, 8), (5, 5), (16, 16), (33, 40)].iter().map(move |c| (i, c)))
        {
            let e = ws + 2 + (w % 3);
            let ext = uniform_vec(&mut rng, e * (w + 2), 0.0, 255.0);
            let (mut t1, mut x1, mut y1) = (vec![9.0; ws * w], vec![9.0; ws * w], vec![9.0; ws * w]);
            let (mut t2, mut x2, mut y2) = (vec![7.0; ws * w], vec![7.0; ws * w], vec![7.0; ws * w]);
            let a = window_template_on(isa, &ext, e, w, ws, &mut t1, &mut x1, &mut y1);
            let b = window_template_scalar(&ext, e, w, ws, &mut t2, &mut x2, &mut y2);
            assert_close_slices(&t1, &t2, 1e-6, "t");
            assert_close_slices(&x1, &x2, 1e-6, "gx");
            assert_close_slices(&y1, &y2, 1e-6, "gy");
            for k in 0..5 {
                let scale = if k < 3 { b[0] + b[2] + 1.0 } else { 255.0 * (b[0] + b[2]).sqrt() * w as f64 + 1.0 };
                assert!((a[k] - b[k]).abs() < 1e-5 * scale, "tensor[{k}]: {} vs {}", a[k], b[k]);
            }
            assert!((0..w).all(|j| (w..ws).all(|i| x2[j * ws + i] == 0.0 && y2[j * ws + i] == 0.0)));
        }
    }

    #[test]
    fn window_correlations_match_scalar_reference_and_bilinear_sampling() {
        let mut rng = rng(103);
        let (iw, ih) = (61, 47);
        let data = uniform_vec(&mut rng, iw * ih, 0.0, 255.0);
        let img = ImageView::new(&data, iw, ih, iw);
        for &(w, h, ws) in &[(21, 21, 24), (7, 5, 8), (3, 3, 8), (5, 4, 5)] {
            let t = vec![0.0f32; ws * h];
            let mut gx = uniform_vec(&mut rng, ws * h, -30.0, 30.0);
            let mut gy = uniform_vec(&mut rng, ws * h, -30.0, 30.0);
            for j in 0..h {
                for i in w..ws {
                    gx[j * ws + i] = 0.0;
                    gy[j * ws + i] = 0.0;
                }
            }
            for isa in (0..40).flat_map(|_| simd_paths()) {
                let (x0, y0) = (uniform(&mut rng, -8.0, iw as f32 + 2.0), uniform(&mut rng, -8.0, ih as f32 + 2.0));
                let (xi, yi) = (x0.floor() as isize, y0.floor() as isize);
                let a = window_correlations_on(isa, &img, xi, yi, w, h, ws, &gx, &gy);
                let b = window_correlations_scalar(&img, xi, yi, w, h, ws, &gx, &gy);
                let scale = (w * h) as f64 * 255.0 * 30.0;
                for k in 0..8 {
                    assert!((a[k] - b[k]).abs() < 1e-5 * scale, "C[{k}]: {} vs {}", a[k], b[k]);
                }
                // Combined with the bilinear weights they give the sampled window's correlation.
                let (fx, fy) = ((x0 - xi as f32) as f64, (y0 - yi as f32) as f64);
                let wts = [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy];
                let sx: f64 = (0..4).map(|n| wts[n] * b[n]).sum();
                let r = window_jtr_scalar(&img, x0, y0, w, h, ws, &t, &gx, &gy).unwrap();
                assert!((sx - r[0]).abs() < 1e-4 * scale, "bilinear: {sx} vs {}", r[0]);
            }
        }
    }
}
