//! The forward methods' Gauss-Newton sums `Jᵀe` and `JᵀJ` of a projective warp straight from
//! the pixels, without the steepest-descent planes (thesis §4.1.1: FALK Eq. 4.4, FCLK
//! Eq. 4.5-4.6, IALK Eq. 4.8-4.9 with the current self Hessian of spec §3.4; ESM Eq. 4.10 with
//! the self Hessian of the mean Jacobian).
//!
//! Plane `j` of a projective warp is ([`crate::projective`]) a sum over the entries
//! `e = 3a + c` of its generator `C_j = ∂G/∂p_j` of products of two per-pixel factors,
//! `gt = Lᵀĝ` (the image gradient pulled back through the warp) and `yv = B h(n)` with
//! `h(n) = (u, v, 1)` the grid point:
//!
//! ```text
//! sd_j        = Σ_e C_j[e] gt_a yv_c
//! (JᵀJ)_jk    = Σ_{e,e'} C_j[e] C_k[e'] Z_ee',   Z_(a,c)(a',c') = Σ_{m,m'} B_cm B_c'm' H_aa'^mm'
//! (Jᵀe)_j     = Σ_e C_j[e] Σ_m B_cm G_a^m
//! H_aa'^mm'   = Σ_k gt_a gt_a' h_m h_m'          36 moments (6 pairs a ≤ a', 6 pairs m ≤ m')
//! G_a^m       = Σ_k e gt_a h_m                   9 moments
//! ```
//!
//! The moments are what this kernel sums ([`gn_moments`]); [`GnMoments::hessian`] and
//! [`GnMoments::gradient`] contract them with `B` and the generators, in `f64`, once per
//! call. On the engine's grid (row-major: `u` per column, `v` per row) a vector of `LANES`
//! points of one row sits in a column slot whose `u` is the same in every row, so down a slot
//! only `Σ gt_a gt_a' v^q` (`q ≤ 2`) and `Σ e gt_a v^q` (`q ≤ 1`) are needed: 24 sums a vector,
//! in three passes over chunks of rows so that each pass's sums stay in registers, against the
//! planes' 8 stores, their reloads and 36 + 8 products for `JᵀJ` and `Jᵀe`; the slot's `u`
//! enters once per slot.
//!
//! ESM's mean of the current and the template's pixel Jacobians has the same form with
//! `gt → ½ (gt + gt_0)`: the template's planes are those of the warp `T = B`, `L = I` on the
//! template gradient `∇_u I_0` (in template-frame units), so `gt_0` is that warp's factor,
//! computed once per template ([`crate::projective::plane_factor`]).
//!
//! Matrices are row-major `[m00, m01, m02, m10, …, m22]`. Pixels with `mask = 0` add nothing.
use crate::projective::plane_factor_at;
use crate::simd::{dispatch, Simd};
use crate::Accum;

/// The pairs `(a, a')`, `a ≤ a'`, of three indices in the order of [`GnMoments`]' rows and
/// columns.
pub const PAIRS: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// The index in [`PAIRS`] of the pair `{a, b}` (either order).
pub const fn pair(a: usize, b: usize) -> usize {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    match (a, b) {
        (0, _) => b,
        (1, _) => 2 + b,
        _ => 5,
    }
}

/// The axes of a regular row-major grid: point `i + j · us.len()` is `(us[i], vs[j])` (the
/// engine's sampling grid).
#[derive(Clone, Copy, Debug)]
pub struct GridAxes<'a> {
    /// `u` of each column.
    pub us: &'a [f32],
    /// `v` of each row.
    pub vs: &'a [f32],
}

impl GridAxes<'_> {
    /// The number of points, `us.len() · vs.len()`.
    pub fn len(&self) -> usize {
        self.us.len() * self.vs.len()
    }
    /// Whether the grid has no point.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The per-pixel `e` of `Jᵀe`.
#[derive(Clone, Copy, Debug)]
pub enum Residual<'a> {
    /// `e` itself (any model's `∂f/∂I_t`).
    Given(&'a [f32]),
    /// `e = a − b`: SSD's `∂f/∂I_t = I_0 − I_t` from the two patches, in the same pass.
    Difference(&'a [f32], &'a [f32]),
}

impl Residual<'_> {
    fn lens(&self) -> [usize; 2] {
        match self {
            Residual::Given(e) => [e.len(), e.len()],
            Residual::Difference(a, b) => [a.len(), b.len()],
        }
    }
    fn at(&self, k: usize) -> f32 {
        match self {
            Residual::Given(e) => e[k],
            Residual::Difference(a, b) => a[k] - b[k],
        }
    }
}

/// The moments of the module docs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GnMoments {
    /// `H_aa'^mm' = Σ gt_a gt_a' h_m h_m'`, at `[pair(a, a')][pair(m, m')]`.
    pub hess: [[f64; 6]; 6],
    /// `G_a^m = Σ e gt_a h_m`, at `[a][m]`.
    pub grad: [[f64; 3]; 3],
}

impl GnMoments {
    /// `Σ_k (gt_a yv_c)(gt_a' yv_c')` for the entries `e = 3a + c`, `e' = 3a' + c'`: the Gram
    /// matrix of the nine factor products, `9 × 9` row-major.
    pub fn gram(&self, b: &[f64; 9]) -> [f64; 81] {
        let mut z = [0.0; 81];
        for (p, h) in self.hess.iter().enumerate() {
            let (a, a2) = PAIRS[p];
            // P = B H Bᵀ with H[m][m'] = H_aa'^mm': P[c][c'] = Σ_{m,m'} B_cm B_c'm' H[m][m'].
            let hm: [[f64; 3]; 3] = core::array::from_fn(|m| core::array::from_fn(|m2| h[pair(m, m2)]));
            let mut bh = [[0.0; 3]; 3];
            for c in 0..3 {
                for m2 in 0..3 {
                    bh[c][m2] = (0..3).map(|m| b[3 * c + m] * hm[m][m2]).sum();
                }
            }
            for c in 0..3 {
                for c2 in 0..3 {
                    let v: f64 = (0..3).map(|m2| bh[c][m2] * b[3 * c2 + m2]).sum();
                    z[(3 * a + c) * 9 + 3 * a2 + c2] = v;
                    z[(3 * a2 + c2) * 9 + 3 * a + c] = v;
                }
            }
        }
        z
    }

    /// `−Ĥ = JᵀJ` (`gens.len()²`, row-major) for the generators `gens` (row-major `∂G/∂p_j`)
    /// and the right factor `b` of the planes.
    ///
    /// # Panics
    /// If `out` is not `gens.len()²` long, or there are more than 9 generators.
    pub fn hessian(&self, b: &[f64; 9], gens: &[[f64; 9]], out: &mut [f64]) {
        let dof = gens.len();
        assert_eq!(out.len(), dof * dof, "GnMoments::hessian: out must be dof x dof");
        assert!(dof <= 9, "GnMoments::hessian: at most 9 generators");
        let z = self.gram(b);
        // The generators' non-zero entries (one each for the homography), then
        // (C Z Cᵀ)_jk = Σ_{e,e'} C_j[e] C_k[e'] Z_ee' over them.
        let mut terms = [(0usize, 0.0f64); 81];
        let mut ends = [0usize; 10];
        let mut count = 0;
        for (j, g) in gens.iter().enumerate() {
            for (e, &c) in g.iter().enumerate() {
                if c != 0.0 && count < terms.len() {
                    terms[count] = (e, c);
                    count += 1;
                }
            }
            ends[j + 1] = count;
        }
        let of = |j: usize| &terms[ends[j]..ends[j + 1]];
        for j in 0..dof {
            for k in j..dof {
                let mut v = 0.0;
                for &(e, c) in of(j) {
                    for &(e2, c2) in of(k) {
                        v += c * c2 * z[9 * e + e2];
                    }
                }
                out[j * dof + k] = v;
                out[k * dof + j] = v;
            }
        }
    }

    /// `Ĵᵀ = Jᵀe` (`gens.len()` values) for the generators `gens` and the right factor `b`.
    ///
    /// # Panics
    /// If `out` is not `gens.len()` long.
    pub fn gradient(&self, b: &[f64; 9], gens: &[[f64; 9]], out: &mut [f64]) {
        assert_eq!(out.len(), gens.len(), "GnMoments::gradient: out must hold dof values");
        // w_e = Σ_k e gt_a yv_c = Σ_m B_cm G_a^m.
        let w: [f64; 9] = core::array::from_fn(|e| (0..3).map(|m| b[3 * (e % 3) + m] * self.grad[e / 3][m]).sum());
        for (o, cj) in out.iter_mut().zip(gens) {
            *o = cj.iter().zip(&w).map(|(c, v)| c * v).sum();
        }
    }

    fn accumulate(&mut self, other: &GnMoments, acc: Accum) {
        if acc == Accum::Replace {
            *self = GnMoments::default();
        }
        self.hess.iter_mut().flatten().zip(other.hess.iter().flatten()).for_each(|(a, b)| *a += b);
        self.grad.iter_mut().flatten().zip(other.grad.iter().flatten()).for_each(|(a, b)| *a += b);
    }
}

fn check(grid: &GridAxes<'_>, lens: &[usize]) -> usize {
    let n = grid.len();
    assert!(lens.iter().all(|&l| l >= n), "gn_moments: every pixel input must hold the grid's points");
    n
}

/// The moments of the module docs over the grid `grid`, scalar reference: `gx`, `gy` the
/// current image gradient at the warped points, `mask` their validity, `e = ∂f/∂I_t` (0 where
/// `mask = 0`), `t`, `l`, `b` the warp and the planes' factors as in
/// [`crate::projective::sd_planes_scalar`] (`b` is not needed here: the contraction takes it);
/// with `template = Some(gt_0)` (ESM: the template's factor, three planes) the factor is
/// `½ (gt + gt_0)`.
/// The pixel inputs may be longer than the grid (padding); only its points are read.
///
/// # Panics
/// If a pixel input is shorter than the grid.
#[allow(clippy::too_many_arguments)]
pub fn gn_moments_scalar(
    out: &mut GnMoments,
    grid: &GridAxes<'_>,
    gx: &[f32],
    gy: &[f32],
    mask: &[f32],
    e: Residual<'_>,
    t: &[f32; 9],
    l: &[f32; 9],
    template: Option<[&[f32]; 3]>,
    acc: Accum,
) {
    let [la, lb] = e.lens();
    let lens = [gx.len(), gy.len(), mask.len(), la, lb];
    let n = check(grid, &lens);
    if let Some(g0) = template {
        check(grid, &g0.map(<[f32]>::len));
    }
    let mut sum = GnMoments::default();
    for k in (0..n).filter(|&k| mask[k] > 0.0) {
        let cols = grid.us.len();
        let h = [grid.us[k % cols], grid.vs[k / cols], 1.0];
        let mut gt = plane_factor_at(t, l, (h[0], h[1]), gx[k], gy[k]);
        if let Some(g0) = template {
            gt = core::array::from_fn(|a| 0.5 * (gt[a] + g0[a][k]));
        }
        let (gt, h, ek) = (gt.map(f64::from), h.map(f64::from), e.at(k) as f64);
        for (p, &(a, a2)) in PAIRS.iter().enumerate() {
            for (q, &(m, m2)) in PAIRS.iter().enumerate() {
                sum.hess[p][q] += gt[a] * gt[a2] * h[m] * h[m2];
            }
        }
        for (g, &gta) in sum.grad.iter_mut().zip(&gt) {
            for (o, &hm) in g.iter_mut().zip(&h) {
                *o += ek * gta * hm;
            }
        }
    }
    out.accumulate(&sum, acc);
}

dispatch! {
    /// The moments of the module docs (SIMD); same contract as [`gn_moments_scalar`]. Rows of
    /// fewer points than a vector's lanes go to the reference.
    pub fn gn_moments / gn_moments_on(
        out: &mut GnMoments,
        grid: &GridAxes<'_>,
        gx: &[f32],
        gy: &[f32],
        mask: &[f32],
        e: Residual<'_>,
        t: &[f32; 9],
        l: &[f32; 9],
        template: Option<[&[f32]; 3]>,
        acc: Accum,
    ) = gn_moments_body, gn_moments_scalar;
}

/// What the vectors of one column slot read: the entries of `t` that multiply `v`, the parts
/// of `T h` that are constant down the slot (`t_i0 u + t_i2`), and `l`.
struct Slot<'a, F> {
    /// `t_i1`, splatted.
    tk: [F; 3],
    /// `t_i0 u + t_i2` at the slot's columns `u`.
    tc: [F; 3],
    /// `l`, splatted.
    l: &'a [F; 9],
}

impl<'a, F: Copy> Slot<'a, F> {
    #[inline(always)]
    fn new<S: Simd<F = F>>(s: S, t: &[F; 9], l: &'a [F; 9], u: F) -> Self {
        let tc = [s.mul_add(t[0], u, t[2]), s.mul_add(t[3], u, t[5]), s.mul_add(t[6], u, t[8])];
        Slot { tk: [t[1], t[4], t[7]], tc, l }
    }
}

/// `ĝ = (g_x, g_y, −(g_x x + g_y y)) / Z` with `(X, Y, Z) = k v + c` (a warp's rows down a
/// column slot, at the grid row `v`).
#[inline(always)]
fn ghat<S: Simd>(s: S, k: &[S::F; 3], c: &[S::F; 3], v: S::F, gx: S::F, gy: S::F) -> [S::F; 3] {
    let iz = s.recip(s.mul_add(k[2], v, c[2]));
    let x = s.mul_add(k[0], v, c[0]) * iz;
    let y = s.mul_add(k[1], v, c[1]) * iz;
    let (g0, g1) = (gx * iz, gy * iz);
    [g0, g1, s.splat(0.0) - s.mul_add(g0, x, g1 * y)]
}

/// The factor `gt` (or ESM's `½ (gt + gt_0)`) at the points `k..k + LANES` of a column slot,
/// grid row `v`, 0 where `keep` is false; `TEMPLATE`: whether ESM's template factor is read.
///
/// # Safety
/// The pixel pointers must hold `k + LANES` values.
#[inline(always)]
unsafe fn factor<S: Simd, const TEMPLATE: bool>(
    s: S,
    sl: &Slot<'_, S::F>,
    px: &Pixels,
    v: S::F,
    k: usize,
    keep: S::M,
) -> [S::F; 3] {
    // SAFETY: the caller's contract.
    let (gxv, gyv) = unsafe { (s.load_ptr(px.gx.add(k)), s.load_ptr(px.gy.add(k))) };
    let g = ghat(s, &sl.tk, &sl.tc, v, gxv, gyv);
    let l = sl.l;
    let mut gt = [s.splat(0.0); 3];
    for a in 0..3 {
        gt[a] = s.mul_add(l[a], g[0], s.mul_add(l[3 + a], g[1], l[6 + a] * g[2]));
    }
    if let (true, Some(g0)) = (TEMPLATE, px.template) {
        let half = s.splat(0.5);
        for a in 0..3 {
            // SAFETY: the caller's contract.
            gt[a] = (gt[a] + unsafe { s.load_ptr(g0[a].add(k)) }) * half;
        }
    }
    let zero = s.splat(0.0);
    [s.select(keep, gt[0], zero), s.select(keep, gt[1], zero), s.select(keep, gt[2], zero)]
}

/// The pixel inputs of [`gn_moments`], as pointers checked once per call.
struct Pixels {
    gx: *const f32,
    gy: *const f32,
    mask: *const f32,
    /// `e`, or `a` of `e = a − b` with `b` in `e_minus`.
    e: *const f32,
    e_minus: Option<*const f32>,
    template: Option<[*const f32; 3]>,
}

/// Rows taken per pass down a column slot.
const CHUNK: usize = 16;

/// The first pass down the rows `j0..j1` of the column slot that starts at column `start`: the
/// factors into `gts`, and their `Σ gt_a² v^q` at `[a][q]`. `extra` masks the lanes of the
/// last, overlapping slot that the one before counted.
///
/// # Safety
/// Rows `j0..j1` of `cols` points, from `start` to `start + LANES ≤ cols`, must be inside every
/// pixel input.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn factors_and_squares<S: Simd, const TEMPLATE: bool>(
    s: S,
    sl: &Slot<'_, S::F>,
    px: &Pixels,
    vs: &[f32],
    (cols, start): (usize, usize),
    (j0, j1): (usize, usize),
    extra: S::M,
    gts: &mut [[S::F; 3]; CHUNK],
) -> [[S::F; 3]; 3] {
    let zero = s.splat(0.0);
    let mut sum = [[zero; 3]; 3];
    for j in j0..j1 {
        let k = j * cols + start;
        let (v, v2) = (s.splat(vs[j]), s.splat(vs[j] * vs[j]));
        // SAFETY: k + LANES ≤ j · cols + cols (the caller's contract).
        let gt = unsafe {
            let keep = s.gt(s.load_ptr(px.mask.add(k)), zero) & extra;
            factor::<S, TEMPLATE>(s, sl, px, v, k, keep)
        };
        for a in 0..3 {
            let g = gt[a] * gt[a];
            sum[a][0] += g;
            sum[a][1] = s.mul_add(g, v, sum[a][1]);
            sum[a][2] = s.mul_add(g, v2, sum[a][2]);
        }
        gts[j - j0] = gt;
    }
    sum
}

/// The second pass: `Σ gt_a gt_a' v^q` for the pairs `(0, 1)`, `(0, 2)`, `(1, 2)`, at `[pair][q]`.
#[inline(always)]
fn cross_products<S: Simd>(s: S, vs: &[f32], gts: &[[S::F; 3]; CHUNK]) -> [[S::F; 3]; 3] {
    let zero = s.splat(0.0);
    let mut sum = [[zero; 3]; 3];
    for (gt, &vj) in gts.iter().zip(vs) {
        let (v, v2) = (s.splat(vj), s.splat(vj * vj));
        for (q, (a, a2)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
            let g = gt[a] * gt[a2];
            sum[q][0] += g;
            sum[q][1] = s.mul_add(g, v, sum[q][1]);
            sum[q][2] = s.mul_add(g, v2, sum[q][2]);
        }
    }
    sum
}

/// The third pass: `Σ e gt_a v^q` at `[a][q]`.
///
/// # Safety
/// As [`factors_and_squares`].
#[inline(always)]
unsafe fn gradient_sums<S: Simd>(
    s: S,
    px: &Pixels,
    vs: &[f32],
    (cols, start): (usize, usize),
    (j0, j1): (usize, usize),
    gts: &[[S::F; 3]; CHUNK],
) -> [[S::F; 2]; 3] {
    let zero = s.splat(0.0);
    let mut sum = [[zero; 2]; 3];
    for j in j0..j1 {
        let gt = gts[j - j0];
        let v = s.splat(vs[j]);
        // SAFETY: as in the first pass.
        let ev = unsafe {
            let k = j * cols + start;
            let a = s.load_ptr(px.e.add(k));
            match px.e_minus {
                None => a,
                Some(b) => a - s.load_ptr(b.add(k)),
            }
        };
        for a in 0..3 {
            let g = ev * gt[a];
            sum[a][0] += g;
            sum[a][1] = s.mul_add(g, v, sum[a][1]);
        }
    }
    sum
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gn_moments_body<S: Simd>(
    s: S,
    out: &mut GnMoments,
    grid: &GridAxes<'_>,
    gx: &[f32],
    gy: &[f32],
    mask: &[f32],
    e: Residual<'_>,
    t: &[f32; 9],
    l: &[f32; 9],
    template: Option<[&[f32]; 3]>,
    acc: Accum,
) {
    let (cols, rows) = (grid.us.len(), grid.vs.len());
    if cols < S::LANES {
        return gn_moments_scalar(out, grid, gx, gy, mask, e, t, l, template, acc);
    }
    let [la, lb] = e.lens();
    check(grid, &[gx.len(), gy.len(), mask.len(), la, lb]);
    if let Some(g0) = template {
        check(grid, &g0.map(<[f32]>::len));
    }
    let zero = s.splat(0.0);
    let (tm, lm) = (t.map(|v| s.splat(v)), l.map(|v| s.splat(v)));
    // The row in column slots of LANES points; the last one overlaps the one before when the
    // row is not a multiple of the lanes, and its first `LANES − cols % LANES` lanes were
    // counted already.
    let rem = cols % S::LANES;
    let fresh = s.ge(s.iota(), s.splat((S::LANES - rem) as f32));
    let all = s.ge(zero, zero);
    let px = Pixels {
        gx: gx.as_ptr(),
        gy: gy.as_ptr(),
        mask: mask.as_ptr(),
        e: match e {
            Residual::Given(e) => e.as_ptr(),
            Residual::Difference(a, _) => a.as_ptr(),
        },
        e_minus: match e {
            Residual::Given(_) => None,
            Residual::Difference(_, b) => Some(b.as_ptr()),
        },
        template: template.map(|g| g.map(<[f32]>::as_ptr)),
    };
    // The moments in vectors: [pair(a, a')][pair(m, m')] and [a][m], h = (u, v, 1).
    let mut mh = [[zero; 6]; 6];
    let mut mg = [[zero; 3]; 3];
    const UU: usize = pair(0, 0);
    const UV: usize = pair(0, 1);
    const U1: usize = pair(0, 2);
    const VV: usize = pair(1, 1);
    const V1: usize = pair(1, 2);
    const ONE: usize = pair(2, 2);
    let mut gts = [[zero; 3]; CHUNK];
    let mut vi = 0;
    while vi * S::LANES < cols {
        let start = (vi * S::LANES).min(cols - S::LANES);
        let extra = if start == vi * S::LANES { all } else { fresh };
        // SAFETY: start + LANES ≤ cols = us.len().
        let u = unsafe { s.load_ptr(grid.us.as_ptr().add(start)) };
        let sl = Slot::new(s, &tm, &lm, u);
        // Down the slot: Σ gt_a gt_a' v^q at [pair][q] and Σ e gt_a v^q at [a][q], in chunks
        // of rows, three passes over each so that each pass's sums stay in registers.
        let mut sh = [[zero; 3]; 6];
        let mut sg = [[zero; 2]; 3];
        let mut j0 = 0;
        while j0 < rows {
            let j1 = (j0 + CHUNK).min(rows);
            // SAFETY: rows j0..j1 < rows have cols points from start to start + LANES ≤ cols
            // inside every input (checked above).
            let (span, chunk) = ((cols, start), (j0, j1));
            // (The template's factor or not, decided once per call, not per vector.)
            let sq = unsafe {
                if px.template.is_some() {
                    factors_and_squares::<S, true>(s, &sl, &px, grid.vs, span, chunk, extra, &mut gts)
                } else {
                    factors_and_squares::<S, false>(s, &sl, &px, grid.vs, span, chunk, extra, &mut gts)
                }
            };
            let cross = cross_products(s, &grid.vs[j0..j1], &gts);
            // SAFETY: as above.
            let grad = unsafe { gradient_sums(s, &px, grid.vs, (cols, start), (j0, j1), &gts) };
            for a in 0..3 {
                for q in 0..3 {
                    sh[pair(a, a)][q] += sq[a][q];
                }
                sg[a][0] += grad[a][0];
                sg[a][1] += grad[a][1];
            }
            for (p, (a, a2)) in [(0, 1), (0, 2), (1, 2)].into_iter().enumerate() {
                for q in 0..3 {
                    sh[pair(a, a2)][q] += cross[p][q];
                }
            }
            j0 = j1;
        }
        // h_m h_m' down the slot: u², u v, u, v², v, 1 with this slot's u.
        let uu = u * u;
        for p in 0..6 {
            let (m, r) = (&mut mh[p], &sh[p]);
            m[UU] = s.mul_add(r[0], uu, m[UU]);
            m[UV] = s.mul_add(r[1], u, m[UV]);
            m[U1] = s.mul_add(r[0], u, m[U1]);
            m[VV] += r[2];
            m[V1] += r[1];
            m[ONE] += r[0];
        }
        for a in 0..3 {
            let (m, r) = (&mut mg[a], &sg[a]);
            m[0] = s.mul_add(r[0], u, m[0]);
            m[1] += r[1];
            m[2] += r[0];
        }
        vi += 1;
    }
    // (Once per call: iterators are fine here, unlike in the loops above, where each index is a
    // constant so that the sums stay in registers.)
    let mut sum = GnMoments::default();
    for (o, m) in sum.hess.iter_mut().flatten().zip(mh.iter().flatten()) {
        *o = s.reduce_add(*m) as f64;
    }
    for (o, m) in sum.grad.iter_mut().flatten().zip(mg.iter().flatten()) {
        *o = s.reduce_add(*m) as f64;
    }
    out.accumulate(&sum, acc);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::projective::{plane_factor_scalar, sd_planes_scalar, IDENTITY};
    use crate::testutil::*;

    fn linspace(n: usize) -> Vec<f32> {
        (0..n).map(|i| -0.5 + i as f32 / (n.max(2) - 1) as f32).collect()
    }

    /// A grid's pixel inputs: gradients, a mask with zeros, `e` masked; `pad` extra values.
    fn pixels(rng: &mut Rng, n: usize, pad: usize) -> [Vec<f32>; 6] {
        let len = n + pad;
        let mask: Vec<f32> = (0..len).map(|k| (k % 7 != 4 && k < n) as u8 as f32).collect();
        let e: Vec<f32> = uniform_vec(rng, len, -20.0, 20.0).iter().zip(&mask).map(|(e, m)| e * m).collect();
        let g = |rng: &mut Rng| uniform_vec(rng, len, -50.0, 50.0);
        [g(rng), g(rng), mask, e, g(rng), g(rng)]
    }

    fn to_f64(m: &[f32; 9]) -> [f64; 9] {
        m.map(f64::from)
    }

    /// The contracted moments are the Gram matrix and `Jᵀe` of the planes `sd_planes_scalar`
    /// writes, for the homography's single-entry generators and a dense one, with and without
    /// ESM's mean with the template's planes.
    #[test]
    fn contracted_moments_are_the_gauss_newton_sums_of_the_planes() {
        let mut rng = rng(301);
        let (cols, rows) = (13, 9);
        let (us, vs) = (linspace(cols), linspace(rows));
        let grid = GridAxes { us: &us, vs: &vs };
        let n = grid.len();
        let nx: Vec<f32> = (0..n).map(|k| us[k % cols]).collect();
        let ny: Vec<f32> = (0..n).map(|k| vs[k / cols]).collect();
        let [gx, gy, mask, e, tx, ty] = pixels(&mut rng, n, 0);
        let (l, bm) = (near_identity(&mut rng, 0.2), near_identity(&mut rng, 0.2));
        let t = near_identity(&mut rng, 0.1);
        let mut gens: Vec<[f32; 9]> =
            (0..8).map(|j| core::array::from_fn(|e| if e == j { 0.5 + j as f32 } else { 0.0 })).collect();
        gens[7] = near_identity(&mut rng, 0.5);
        let dof = gens.len();
        let gens64: Vec<[f64; 9]> = gens.iter().map(to_f64).collect();
        for with_template in [false, true] {
            let mut planes = vec![0.0; dof * n];
            let template_planes = with_template.then(|| {
                let mut p = vec![0.0; dof * n];
                let all = vec![1.0; n];
                sd_planes_scalar(&mut p, n, &tx, &ty, &nx, &ny, &bm, &IDENTITY, &bm, &gens, &all, None);
                p
            });
            sd_planes_scalar(&mut planes, n, &gx, &gy, &nx, &ny, &t, &l, &bm, &gens, &mask, template_planes.as_deref());
            // The planes of masked pixels drop out (ESM's mean planes hold ½ sd there).
            let plane = |j: usize, k: usize| mask[k] as f64 * planes[j * n + k] as f64;
            let mut m = GnMoments::default();
            // The template's factor: that of the warp T = B, L = I on its gradient.
            let (mut f0, mut f1, mut f2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            plane_factor_scalar([&mut f0, &mut f1, &mut f2], &tx, &ty, &nx, &ny, &bm, &IDENTITY, &vec![1.0; n]);
            let tpl = with_template.then_some([&f0[..], &f1[..], &f2[..]]);
            gn_moments_scalar(&mut m, &grid, &gx, &gy, &mask, Residual::Given(&e), &t, &l, tpl, Accum::Replace);
            let (mut h, mut jac) = (vec![0.0; dof * dof], vec![0.0; dof]);
            m.hessian(&to_f64(&bm), &gens64, &mut h);
            m.gradient(&to_f64(&bm), &gens64, &mut jac);
            let gram: Vec<f64> =
                (0..dof * dof).map(|q| (0..n).map(|k| plane(q / dof, k) * plane(q % dof, k)).sum()).collect();
            let jtr: Vec<f64> = (0..dof).map(|j| (0..n).map(|k| plane(j, k) * e[k] as f64).sum()).collect();
            let scale = gram.iter().fold(0.0f64, |s, v| s.max(v.abs()));
            for q in 0..dof * dof {
                assert!(
                    (h[q] - gram[q]).abs() <= 1e-5 * scale,
                    "template {with_template} h[{q}]: {} vs {}",
                    h[q],
                    gram[q]
                );
            }
            let jscale = (0..dof).map(|j| gram[j * dof + j]).fold(0.0f64, f64::max).sqrt()
                * e.iter().map(|&v| (v * v) as f64).sum::<f64>().sqrt();
            for j in 0..dof {
                assert!(
                    (jac[j] - jtr[j]).abs() <= 1e-5 * jscale,
                    "template {with_template} jac[{j}]: {} vs {}",
                    jac[j],
                    jtr[j]
                );
            }
        }
    }

    /// Every path against the reference, on grids with rows shorter than, equal to and longer
    /// than a vector (and not a multiple of it) and columns longer than a pass, padded pixel
    /// inputs, masked pixels, with and without the template, the residual given and as a
    /// difference, replacing and adding. Each moment is compared relative to its
    /// Cauchy-Schwarz bound `√(H_aa^mm H_a'a'^m'm')`, which bounds the sum of its terms'
    /// magnitudes.
    #[test]
    fn gn_moments_match_the_scalar_reference() {
        let mut rng = rng(302);
        for isa in simd_paths() {
            for (cols, rows) in [(2, 3), (7, 5), (8, 4), (9, 3), (15, 2), (16, 3), (17, 5), (31, 1), (50, 50)] {
                let (us, vs) = (linspace(cols), linspace(rows));
                let grid = GridAxes { us: &us, vs: &vs };
                let n = grid.len();
                let [gx, gy, mask, e, tx, ty] = pixels(&mut rng, n, 12);
                let (t, l) = (near_identity(&mut rng, 0.1), near_identity(&mut rng, 0.2));
                for (with_template, acc) in [(false, Accum::Replace), (true, Accum::Add)] {
                    let g0 = uniform_vec(&mut rng, n + 12, -5.0, 5.0);
                    let tpl = with_template.then_some([&tx[..], &ty[..], &g0[..]]);
                    let start = GnMoments { grad: [[1.0; 3]; 3], hess: [[2.0; 6]; 6] };
                    let (mut got, mut want) = (start, start);
                    // The residual given, or as a difference of two patches (SSD's).
                    let shifted: Vec<f32> = e.iter().zip(&tx).map(|(e, t)| e + t).collect();
                    let res = if with_template { Residual::Difference(&shifted, &tx) } else { Residual::Given(&e) };
                    gn_moments_on(isa, &mut got, &grid, &gx, &gy, &mask, res, &t, &l, tpl, acc);
                    gn_moments_scalar(&mut want, &grid, &gx, &gy, &mask, res, &t, &l, tpl, acc);
                    let added = if acc == Accum::Add { 2.0 } else { 0.0 };
                    let diag = |a: usize, m: usize| want.hess[pair(a, a)][pair(m, m)] - added;
                    let e2: f64 = (0..n).map(|k| (res.at(k) as f64).powi(2)).sum();
                    let what = format!("{isa} {cols}x{rows} template {with_template}");
                    for (p, &(a, a2)) in PAIRS.iter().enumerate() {
                        for (q, &(m, m2)) in PAIRS.iter().enumerate() {
                            let bound = (diag(a, m) * diag(a2, m2)).sqrt();
                            let (x, y) = (got.hess[p][q], want.hess[p][q]);
                            assert_close_reduction(x, y, bound, 1e-5, &format!("{what} hess[{p}][{q}]"));
                        }
                    }
                    for a in 0..3 {
                        for m in 0..3 {
                            let bound = (e2 * diag(a, m)).sqrt();
                            let (x, y) = (got.grad[a][m], want.grad[a][m]);
                            assert_close_reduction(x, y, bound, 1e-5, &format!("{what} grad[{a}][{m}]"));
                        }
                    }
                }
            }
        }
    }
}
