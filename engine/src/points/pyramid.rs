//! The point trackers' Gaussian pyramid (thesis §7.1; spec `search-methods.md` §5.4 [R]: one
//! pyramid per frame, shared by every point), built whole or only where the points can read.
//!
//! ```text
//! level 0      the frame, with a replicated border of b px
//! level l + 1  Σ k_i k_j L_l(2x + i, 2y + j), i, j ∈ −2..=2, k the 5-tap Gaussian of σ = 1
//! region       for points P and a search radius R, level l holds this frame's values on
//!                bbox(P)/2^l ± (R/2^l + w/2 + 3)          (what the windows read there)
//!              ∪ the rows and columns level l + 1's region is made from (2x ± 2)
//! ```
//! A window that would read outside its level's region is out of range for the tracker, as a
//! point leaving the image is (`PointStatus::OutOfRange` at the finest level).
use glam::DVec2;
use regtrack_kernels::window::ROW_LANES as LANES;

use super::{window_stride, KltConfig};
use crate::image::Plane;

/// A rectangle of a padded level, half-open (columns `x0..x1`, rows `y0..y1`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Rect {
    pub x0: isize,
    pub y0: isize,
    pub x1: isize,
    pub y1: isize,
}

impl Rect {
    /// Whether the `w × h` block at `(x, y)` lies inside.
    pub(crate) fn holds(&self, x: isize, y: isize, w: isize, h: isize) -> bool {
        x >= self.x0 && y >= self.y0 && x + w <= self.x1 && y + h <= self.y1
    }

    fn union(self, o: Rect) -> Rect {
        Rect { x0: self.x0.min(o.x0), y0: self.y0.min(o.y0), x1: self.x1.max(o.x1), y1: self.y1.max(o.y1) }
    }

    fn clamp_to(self, w: usize, h: usize) -> Rect {
        let c = |v: isize, hi: usize| v.clamp(0, hi as isize);
        Rect { x0: c(self.x0, w), y0: c(self.y0, h), x1: c(self.x1, w), y1: c(self.y1, h) }
    }

    fn is_empty(&self) -> bool {
        self.x1 <= self.x0 || self.y1 <= self.y0
    }
}

/// A frame's Gaussian pyramid for point tracking: level 0 is the frame, each further level is
/// the previous one filtered with a 5-tap Gaussian of σ = 1 in both directions and subsampled
/// by 2 (like OpenCV's `pyrDown`, see `pyr_down_rows`). Every level is stored with a replicated
/// border wide enough for any window of the configuration, so the trackers' window reads never
/// need bounds checks (OpenCV's `buildOpticalFlowPyramid` does the same). Build it once per
/// frame; every point of every tracker shares it. [`Self::rebuild_around`] builds only what the
/// windows of given points can read within a search radius (module doc).
#[derive(Clone, Debug, Default)]
pub struct PointPyramid {
    /// Padded levels, row-major, `(w + 2 border) × (h + 2 border)` each.
    pub(super) levels: Vec<Vec<f32>>,
    pub(super) sizes: Vec<(usize, usize)>,
    pub(super) border: usize,
    /// Per level, the part (padded coordinates) that holds this frame's values.
    pub(super) built: Vec<Rect>,
    scratch: Vec<f32>,
}

impl PointPyramid {
    /// The pyramid of `frame` for `cfg` (its levels and window); fewer levels when the image gets
    /// smaller than 2×2.
    pub fn new(frame: &Plane, cfg: &KltConfig) -> Self {
        let mut p = Self::default();
        p.rebuild(frame, cfg);
        p
    }

    /// Rebuilds the whole pyramid for a new frame, reusing its buffers (a video front end keeps
    /// two pyramids and alternates them).
    pub fn rebuild(&mut self, frame: &Plane, cfg: &KltConfig) {
        self.layout(frame, cfg);
        for l in 0..self.sizes.len() {
            let (w, h) = self.padded(l);
            self.built[l] = Rect { x0: 0, y0: 0, x1: w as isize, y1: h as isize };
        }
        self.fill(frame);
    }

    /// Rebuilds, for a new frame, only the part of each level that windows of `cfg` around
    /// `points` (non-finite ones are skipped) can read while they move at most `radius` px
    /// (module doc; the region spans the points' bounding box, so points inside it have more
    /// room). A tracker reading outside it reports the point out of range. No point: nothing is
    /// built.
    pub fn rebuild_around(&mut self, frame: &Plane, cfg: &KltConfig, points: &[DVec2], radius: f64) {
        self.layout(frame, cfg);
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for p in points.iter().filter(|p| p.is_finite()) {
            (lo, hi) = (lo.min(*p), hi.max(*p));
        }
        let b = self.border as f64;
        let nl = self.sizes.len();
        for l in (0..nl).rev() {
            let (pw, ph) = self.padded(l);
            let s = (1u64 << l) as f64;
            let reach = radius.max(0.0) / s + (cfg.window / 2) as f64 + 3.0;
            let own = if lo.x <= hi.x {
                Rect {
                    x0: (lo.x / s - reach + b).floor() as isize,
                    y0: (lo.y / s - reach + b).floor() as isize,
                    x1: (hi.x / s + reach + b).ceil() as isize + 1,
                    y1: (hi.y / s + reach + b).ceil() as isize + 1,
                }
                .clamp_to(pw, ph)
            } else {
                Rect::default()
            };
            // What level l + 1's region is made from: source columns 2x + b − 2 ..= 2x + b + 2 of
            // its interior x = X − b, clamped to the interior (its border replicates it).
            self.built[l] = match self.built.get(l + 1).filter(|_| l + 1 < nl).copied().filter(|r| !r.is_empty()) {
                Some(up) => {
                    let (nw, nh) = self.sizes[l + 1];
                    let src = |v: isize, n: usize| 2 * (v - b as isize).clamp(0, n as isize - 1) + b as isize;
                    let from = Rect {
                        x0: src(up.x0, nw) - 2,
                        y0: src(up.y0, nh) - 2,
                        x1: src(up.x1 - 1, nw) + 3,
                        y1: src(up.y1 - 1, nh) + 3,
                    }
                    .clamp_to(pw, ph);
                    if own.is_empty() {
                        from
                    } else {
                        own.union(from)
                    }
                }
                None => own,
            };
        }
        self.fill(frame);
    }

    /// Sizes, border and buffers for `frame` (the regions are set by the caller).
    fn layout(&mut self, frame: &Plane, cfg: &KltConfig) {
        self.border = window_stride(cfg.window) + LANES + 2;
        self.sizes.clear();
        self.sizes.push((frame.width(), frame.height()));
        let want = cfg.levels.max(1);
        while self.sizes.len() < want {
            let (w, h) = *self.sizes.last().expect("level 0");
            let (nw, nh) = (w.div_ceil(2), h.div_ceil(2));
            if nw < 2 || nh < 2 {
                break;
            }
            self.sizes.push((nw, nh));
        }
        let nl = self.sizes.len();
        self.levels.resize_with(nl, Vec::new);
        self.built.resize(nl, Rect::default());
        for l in 0..nl {
            let (w, h) = self.padded(l);
            // Grown, never cleared: values outside a region are a finite older frame's (or 0).
            self.levels[l].resize(w * h, 0.0);
        }
    }

    /// Writes every level's region.
    fn fill(&mut self, frame: &Plane) {
        pad_rows(&mut self.levels[0], frame.data(), frame.width(), frame.height(), self.border, self.built[0]);
        for l in 1..self.sizes.len() {
            let (spw, _) = self.padded(l - 1);
            let (nw, nh) = self.sizes[l];
            let (done, rest) = self.levels.split_at_mut(l);
            let r = self.built[l];
            pyr_down_rows(&done[l - 1], spw, self.border, nw, nh, &mut rest[0], &mut self.scratch, r);
        }
    }

    /// Padded width and height of level `l`.
    fn padded(&self, l: usize) -> (usize, usize) {
        let (w, h) = self.sizes[l];
        (w + 2 * self.border, h + 2 * self.border)
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Whether the pyramid has no level (only a default-constructed one).
    pub fn is_empty(&self) -> bool {
        self.levels.is_empty()
    }

    /// Width and height of level `l` (without the border).
    pub fn size(&self, l: usize) -> (usize, usize) {
        self.sizes[l]
    }

    /// Whether every window of `cfg` around `points` (non-finite ones skipped) lies in the part
    /// of level 0 that was built (always, after [`Self::rebuild`]).
    pub fn covers(&self, cfg: &KltConfig, points: &[DVec2]) -> bool {
        let Some(r) = self.built.first() else { return points.iter().all(|p| !p.is_finite()) };
        let (half, b) = ((cfg.window / 2) as f64, self.border as f64);
        let side = cfg.window as isize + 4;
        points
            .iter()
            .filter(|p| p.is_finite())
            .all(|p| r.holds((p.x - half + b).floor() as isize - 2, (p.y - half + b).floor() as isize - 2, side, side))
    }

    /// Level `l` with its border, as an image view.
    pub(super) fn view(&self, l: usize) -> regtrack_kernels::ImageView<'_> {
        let (w, h) = self.padded(l);
        regtrack_kernels::ImageView::new(&self.levels[l], w, h, w)
    }
}

/// The rows and columns of `rect` (padded coordinates) of the `w × h` values `data` with a
/// replicated border of `b` pixels, into the padded level `out`.
fn pad_rows(out: &mut [f32], data: &[f32], w: usize, h: usize, b: usize, rect: Rect) {
    if rect.is_empty() {
        return;
    }
    let pw = w + 2 * b;
    let (x0, x1) = (rect.x0 as usize, rect.x1 as usize);
    for y in rect.y0 as usize..rect.y1 as usize {
        let row = &data[y.saturating_sub(b).min(h - 1) * w..][..w];
        let dst = &mut out[y * pw..(y + 1) * pw];
        let (ia, ib) = (x0.clamp(b, b + w), x1.clamp(b, b + w));
        dst[x0..ia.max(x0)].fill(row[0]);
        if ib > ia {
            dst[ia..ib].copy_from_slice(&row[ia - b..ib - b]);
        }
        dst[ib.max(x0)..x1].fill(row[w - 1]);
    }
}

/// Smoothing and subsampling of a padded level (row stride `stride`, border `b ≥ 2`) into the
/// region `rect` of the next level `out` (padded, `(nw + 2b) × (nh + 2b)`): the values
/// `Σ k_i k_j L(2x + i, 2y + j)`, `i, j ∈ −2..=2`, `k` the normalised 5-tap Gaussian of σ = 1,
/// at the interior pixel nearest each one (the replicated border). `row` is the scratch of one
/// output row's vertical pass, which stays in L1.
/// (OpenCV's `pyrDown` kernel `[1 4 6 4 1]/16` smooths slightly less; on the gravel fixture
/// it let 5 % of the corners near a black image border run away at the coarsest level,
/// measured in `points::tests`, and σ = 1 did not.)
#[allow(clippy::too_many_arguments)]
fn pyr_down_rows(
    src: &[f32],
    stride: usize,
    b: usize,
    nw: usize,
    nh: usize,
    out: &mut [f32],
    row: &mut Vec<f32>,
    rect: Rect,
) {
    const K: [f32; 5] = [0.054_488_685, 0.244_201_34, 0.402_619_95, 0.244_201_34, 0.054_488_685];
    if rect.is_empty() {
        return;
    }
    let pw = nw + 2 * b;
    let interior = |v: isize, n: usize| (v - b as isize).clamp(0, n as isize - 1) as usize;
    // The interior columns the region's pixels take their values from.
    let (xa, xb) = (interior(rect.x0, nw), interior(rect.x1 - 1, nw));
    let ncols = 2 * (xb - xa) + 5;
    row.resize(ncols, 0.0);
    let (x0, x1) = (rect.x0 as usize, rect.x1 as usize);
    let mut last: Option<(usize, usize)> = None;
    for yp in rect.y0 as usize..rect.y1 as usize {
        let y = interior(yp as isize, nh);
        if let Some((ly, lrow)) = last.filter(|(ly, _)| *ly == y) {
            // A border row: the same interior row again.
            out.copy_within(lrow * pw + x0..lrow * pw + x1, yp * pw + x0);
            last = Some((ly, lrow));
            continue;
        }
        // The vertical pass over the source columns of interior columns xa..=xb (contiguous:
        // SIMD), then the horizontal pass at their even columns.
        let c0 = 2 * xa + b - 2;
        let rows: [&[f32]; 5] = std::array::from_fn(|j| &src[(2 * y + j + b - 2) * stride + c0..][..ncols]);
        regtrack_kernels::convolve::correlate_rows(&mut row[..ncols], &rows, &K);
        let dst = &mut out[yp * pw..(yp + 1) * pw];
        let taps = [K[0], K[1], K[2]];
        // The value of interior column x (for the replicated border), as the kernel sums it.
        let value = |x: usize| {
            let mut v = [0.0];
            regtrack_kernels::convolve::pyr_down_row_scalar(&mut v, &row[2 * (x - xa)..], taps);
            v[0]
        };
        let (ia, ib) = (x0.clamp(b, b + nw), x1.clamp(b, b + nw));
        if ib > ia {
            // The interior pixels: taps at the even columns (SIMD, bit for bit the same sums).
            regtrack_kernels::convolve::pyr_down_row(&mut dst[ia..ib], &row[2 * (ia - b - xa)..], taps);
        }
        if x0 < ia {
            let v = value(xa);
            dst[x0..ia].fill(v);
        }
        if ib < x1 {
            let v = value(xb);
            dst[ib.max(x0)..x1].fill(v);
        }
        last = Some((y, yp));
    }
}
