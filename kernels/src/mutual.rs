//! The information-theoretic models on the arena's lanes: mutual information (MI, thesis
//! §5.2.2; spec `appearance-models.md` §3.2, §6) and the cross cumulative residual entropy
//! (CCRE, §5.2.3; spec §7), both on cubic B-spline Parzen joint histograms of two patches with
//! partition of unity and pre-seeding: `f`, `∂f/∂x` for either patch and the exact p-space
//! Hessian along `x`, in `O(16 P + L²)` and `O(16 P S + L² S²)`.
//!
//! ```text
//! v = m x + 1, m = (L − 3)/255 (clamped to [1, L − 2]),   P(i, j) = (s + Σ_k φ(i − v_k) ψ(j − u_k)) / Z
//! Z = W + s L²,  P_x(i) = Σ_j P(i, j),  P_u(j) = (L s + Σ_k ψ(j − u_k)) / Z
//! f = Σ_ij P log(P / (P_x P_u))
//! ∂f/∂x_k = Σ_ab ∂φ_a(v_k) ψ_b(u_k) / Z · T_ij                               (4 × 4 cells)
//! H = Σ_ij G_ij G_ijᵀ / P_ij − Σ_i G_x(i) G_x(i)ᵀ / P_x(i) + Σ_k c_k J_k J_kᵀ
//! ```
//! MI: `φ = ψ` and `T = 1 + log(P / P_x)` (the model is symmetric: `x` is the patch
//! differentiated, `I_t` for the forward methods and `I_0` for ICLK). CCRE: `φ = ψ*`, the
//! cumulative B-spline, 1 on every bin below the support (summed with per-bin counters and a
//! suffix sum, not per bin), `x = I_t`, `u = I_0` always, and `T = log(P / (P_x P_u))`; its
//! template gradient, `∂f/∂u_k`, reads the prefix sums of `T` over the bins below `x`'s support
//! ([`JointScratch::template_gradient`]). `W` counts the valid pixels;
//! `G_ij = Σ_k ∂P_ij/∂x_k J_k`, `c_k = Σ_ab ∂²φ_a(v_k) ψ_b(u_k)/Z T_ij`. KLD (spec §15) uses the
//! margins only. The engine's `am::mi`, `am::ccre` and `am::kld` are the f64 references and the
//! tests compare the two.
//!
//! The histogram pass is two kernels: [`bspline_supports`] (SIMD over the values: first bin,
//! position, slope and the four weights of each, the spline as one polynomial per bin) and a
//! scalar scatter of four 4-lane rows a pixel into an f32 block, added into the f64 histogram every
//! 256 pixels. The weights' derivatives are evaluated from the positions where they are
//! needed; MI's and CCRE's gradient is [`joint_gradient`] (SIMD, gathers of the table).
use wide::f32x4;

use crate::simd::{dispatch, Simd};

/// Which model the joint histogram is built for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Model {
    /// Mutual information: both patches through the B-spline `ψ`.
    #[default]
    Mi,
    /// Cross cumulative residual entropy: `x` through the cumulative `ψ*`, `u` through `ψ`.
    Ccre,
    /// The negated Kullback-Leibler divergence of the margins, `f = −Σ_i P_x log(P_x/P_u)`:
    /// both through `ψ`, the margins of the pre-seeded joint histogram accumulated directly
    /// (`L s` counts a bin; `T = −log(P_x/P_u)` per bin; the Hessian has no cell term).
    Kld,
}

/// Per-pixel positions and weights and the histogram of one evaluation; allocated once (for
/// the largest patch and bin count seen), reused without allocation.
///
/// A pixel keeps its first bin, its position `t = v − ⌊v⌋` in the bin, its bin units per raw
/// unit (0 where the value is clamped, or the pixel masked) and its four weights; the weights'
/// derivatives follow from `t` and the slope where they are needed (the gradient, the Hessian),
/// so the histogram pass computes only what the histogram needs.
#[derive(Debug, Default)]
pub struct JointScratch {
    model: Model,
    l: usize,
    z: f64,
    /// Each pixel's support in `x` and in `u` (`kernels::mutual::bspline_supports`).
    sx: Supports,
    su: Supports,
    /// `P(i, j)` (`i` the bin of `x`; MI and CCRE), `P_x`, `P_u`, and the table `T` (`L²` cells;
    /// KLD's `L` bins). The pixels accumulate in `block` (f32, flushed into `P` every
    /// [`BLOCK`] pixels).
    p: Vec<f64>,
    px: Vec<f64>,
    pu: Vec<f64>,
    table: Vec<f32>,
    block: Vec<f32>,
    /// CCRE: the pixels' counts on the bins below their support (`[first][j]`), the column
    /// sums `Q` of `P` and the prefix sums `S` of `T` for the template's derivatives.
    below: Vec<f64>,
    q: Vec<f64>,
    prefix: Vec<f32>,
    /// CCRE's template Hessian: `Σ_k ∂ψ_j(u_k) J_k` over the pixels whose support starts at
    /// each bin (`[first][j]`, suffix-summed into `G`) and in all (`G_0`, `L` rows).
    e: Vec<[f64; 8]>,
    g0: Vec<[f64; 8]>,
    /// `G` (`L²` rows of 8, `S` used) and `G_x` (`L` rows) of the Hessian, and the pixels'
    /// weights `c_k`.
    g: Vec<[f64; 8]>,
    gx: Vec<[f64; 8]>,
    c: Vec<f32>,
    /// `G`'s f32 block (the pixels accumulate into it, flushed into `G` every [`BLOCK`]).
    gblock: Vec<[f32; 8]>,
}

/// The supports of a lane of values: first bins (as f32), positions in the bin and slopes (0
/// where clamped or masked), one plane each, and the four weights of each value
/// ([`bspline_supports`]).
#[derive(Debug, Default)]
pub(crate) struct Supports {
    pub first: Vec<f32>,
    pub t: Vec<f32>,
    pub slope: Vec<f32>,
    pub w: Vec<[f32; 4]>,
}

impl Supports {
    /// Planes for `n` values, then the supports of `x` (`cumulative`: `ψ*`'s weights).
    pub fn fill(&mut self, x: &[f32], valid: &[f32], bins: usize, cumulative: bool) {
        let n = x.len();
        for v in [&mut self.first, &mut self.t, &mut self.slope] {
            v.resize(n, 0.0);
        }
        self.w.resize(n, [0.0; 4]);
        let out = SupportPlanes { first: &mut self.first, t: &mut self.t, slope: &mut self.slope, w: &mut self.w };
        bspline_supports(x, valid, bins, cumulative, out);
    }

    /// Value `k`'s first bin.
    #[inline(always)]
    pub fn first(&self, k: usize) -> usize {
        bin_index(self.first[k])
    }

    /// Value `k`'s four weights.
    #[inline(always)]
    pub fn w(&self, k: usize) -> [f32; 4] {
        self.w[k]
    }

    /// `∂ψ/∂v` of value `k`'s four bins (per bin unit: times the slope, per raw unit).
    #[inline(always)]
    pub fn bin_derivative(&self, k: usize) -> [f32; 4] {
        dweights4(self.t[k]).to_array()
    }

    /// `∂ψ/∂x` of value `k`'s four bins (raw units; 0 where clamped or masked).
    #[inline(always)]
    pub fn derivative(&self, k: usize) -> [f32; 4] {
        let s = self.slope[k];
        self.bin_derivative(k).map(|w| w * s)
    }

    /// `∂²ψ/∂x²` of value `k`'s four bins among `bins` (raw units²).
    #[inline(always)]
    pub fn second_derivative(&self, k: usize, bins: usize) -> [f32; 4] {
        let (s, m) = (self.slope[k], (bins - 3) as f32 / 255.0);
        d2weights4(self.t[k]).to_array().map(|w| w * s * m)
    }
}

/// A first bin, an integer in `0..=252` held as f32, as an index: added to 2²³ its bits end in
/// the integer (cheaper than a saturating float conversion).
#[inline(always)]
fn bin_index(f: f32) -> usize {
    ((f + 8_388_608.0).to_bits() & 0xff) as usize
}

/// Pixels an f32 block of the joint histogram holds before it is added into the f64 one (its
/// cells stay below 256, so their rounding stays near 1e-5 counts).
const BLOCK: usize = 256;

/// The first of raw value `x`'s four bins among `bins`, its position `t = v − ⌊v⌋` and its
/// slope, bin units per raw unit (0 where `v` is clamped to `[1, L − 2]`: NaN goes to 1).
#[inline(always)]
fn position(x: f32, bins: usize) -> (u8, f32, f32) {
    let m = (bins - 3) as f32 / 255.0;
    let v = m * x + 1.0;
    let top = (bins - 2) as f32;
    let slope = if (1.0..=top).contains(&v) { m } else { 0.0 };
    let v = if v.is_nan() { 1.0 } else { v.clamp(1.0, top) };
    // At v = L − 2 the support would reach bin L with weight 0: take the one below instead,
    // with t = 1 (the same weights on bins L − 4 ..= L − 1).
    // (v ≥ 1, so truncation is the floor, without a libm call on the baseline x86-64.)
    let f = ((v as i32) as f32).min(top - 1.0);
    ((f as usize - 1) as u8, v - f, slope)
}

/// The cubic B-spline `ψ(b − v)` on the four support bins at position `t`, as one polynomial
/// in `t` per bin, `Σ_d C_d t^d` (`C_3 = [−1, 3, −3, 1]/6`, `C_2 = [1, −2, 1, 0]/2`,
/// `C_1 = [−1, 0, 1, 0]/2`, `C_0 = [1, 4, 1, 0]/6`), evaluated 4 lanes at a time.
const PSI: [[f32; 4]; 4] = [
    [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0, 0.0],
    [-0.5, 0.0, 0.5, 0.0],
    [0.5, -1.0, 0.5, 0.0],
    [-1.0 / 6.0, 0.5, -0.5, 1.0 / 6.0],
];

/// `ψ*(b − v)` the same way (spec §3.1; the antiderivative of [`PSI`]'s polynomials, 1 at
/// `t = 0` below: `C_0 = [23/24, 1/2, 1/24, 0]`).
const PSI_STAR: [[f32; 4]; 5] = [
    [23.0 / 24.0, 0.5, 1.0 / 24.0, 0.0],
    [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0, 0.0],
    [-0.25, 0.0, 0.25, 0.0],
    [1.0 / 6.0, -1.0 / 3.0, 1.0 / 6.0, 0.0],
    [-1.0 / 24.0, 0.125, -0.125, 1.0 / 24.0],
];

/// `Σ_d C_d t^d` on 4 lanes (Horner).
#[inline(always)]
fn horner<const D: usize>(c: &[[f32; 4]; D], t: f32) -> f32x4 {
    let t = f32x4::splat(t);
    let mut acc = f32x4::from(c[D - 1]);
    for d in (0..D - 1).rev() {
        acc = acc * t + f32x4::from(c[d]);
    }
    acc
}

/// `∂ψ(b − v)/∂v` (per bin unit): the derivative of [`PSI`]'s polynomials.
const DPSI: [[f32; 4]; 3] = [[-0.5, 0.0, 0.5, 0.0], [1.0, -2.0, 1.0, 0.0], [-0.5, 1.5, -1.5, 0.5]];

/// `∂²ψ(b − v)/∂v²` (per bin unit²).
const D2PSI: [[f32; 4]; 2] = [[1.0, -2.0, 1.0, 0.0], [-1.0, 3.0, -3.0, 1.0]];

/// The polynomial of bin `b` of `c` at `t` on the SIMD path's lanes (the lanes' Horner;
/// `c` splat once by the caller).
#[inline(always)]
fn horner_lanes<S: Simd, const D: usize>(s: S, c: &[[S::F; 4]; D], b: usize, t: S::F) -> S::F {
    let mut acc = c[D - 1][b];
    for d in (0..D - 1).rev() {
        acc = s.mul_add(acc, t, c[d][b]);
    }
    acc
}

/// `ψ(b − v)` on the four bins at position `t`.
#[inline(always)]
fn weights4(t: f32) -> f32x4 {
    horner(&PSI, t)
}

/// `∂ψ(b − v)/∂v` on the four bins (per bin unit).
#[inline(always)]
fn dweights4(t: f32) -> f32x4 {
    horner(&DPSI, t)
}

/// `∂²ψ(b − v)/∂v²` on the four bins (per bin unit²).
#[inline(always)]
fn d2weights4(t: f32) -> f32x4 {
    horner(&D2PSI, t)
}

/// `ψ*(b − v)` on the four support bins `⌊v⌋ − 1 ..= ⌊v⌋ + 2` with `t = v − ⌊v⌋` (spec §3.1;
/// 1 on every bin below, 0 above): `1 − (1 − t)⁴/24`, `ψ*(−t)`, `ψ*(1 − t)`, `t⁴/24`.
#[inline(always)]
fn cumulative4(t: f32) -> f32x4 {
    horner(&PSI_STAR, t)
}

/// Pixel `k`'s row of the Jacobian `planes` (`dof` planes of `lane` values) in f64, padded with
/// zeros to 8.
#[inline(always)]
pub(crate) fn pixel_jacobian(planes: &[f32], lane: usize, dof: usize, k: usize) -> [f64; 8] {
    let mut jk = [0f64; 8];
    for (s, j) in jk.iter_mut().enumerate().take(dof) {
        *j = planes[s * lane + k] as f64;
    }
    jk
}

/// The supports of the values `x` among `bins` bins (spec §3.2, partition of unity), scalar
/// reference: for each `k` with `valid[k] > 0`, the first of its four bins (as f32), its
/// position `t = v − ⌊v⌋` in the bin, its slope (bin units per raw unit; 0 where `v = m x + 1`
/// is clamped to `[1, L − 2]`, NaN included) and its weights `ψ(b − v)` (`cumulative`:
/// `ψ*(b − v)`) on the four bins, `w[k]`; zeros where `valid[k] ≤ 0`.
///
/// # Panics
/// If the slices differ in length or `bins` is not in `4..=256`.
pub fn bspline_supports_scalar(x: &[f32], valid: &[f32], bins: usize, cumulative: bool, out: SupportPlanes<'_>) {
    let n = check_supports(x, valid, bins, &out);
    let SupportPlanes { first, t, slope, w } = out;
    for k in 0..n {
        if valid[k] <= 0.0 {
            (first[k], t[k], slope[k], w[k]) = (0.0, 0.0, 0.0, [0.0; 4]);
            continue;
        }
        let (f, tk, sk) = position(x[k], bins);
        (first[k], t[k], slope[k]) = (f as f32, tk, sk);
        w[k] = if cumulative { cumulative4(tk) } else { weights4(tk) }.into();
    }
}

/// The output planes of [`bspline_supports`], one value each per input value.
#[derive(Debug)]
pub struct SupportPlanes<'a> {
    /// The first of the value's four bins (an integer, as f32).
    pub first: &'a mut [f32],
    /// The position `t = v − ⌊v⌋` in the bin.
    pub t: &'a mut [f32],
    /// Bin units per raw unit (0 where clamped or masked).
    pub slope: &'a mut [f32],
    /// The weights on the four bins.
    pub w: &'a mut [[f32; 4]],
}

impl SupportPlanes<'_> {
    /// The planes from value `from` on.
    fn tail(&mut self, from: usize) -> SupportPlanes<'_> {
        SupportPlanes {
            first: &mut self.first[from..],
            t: &mut self.t[from..],
            slope: &mut self.slope[from..],
            w: &mut self.w[from..],
        }
    }
}

fn check_supports(x: &[f32], valid: &[f32], bins: usize, out: &SupportPlanes<'_>) -> usize {
    let n = x.len();
    assert!((4..=256).contains(&bins), "bspline_supports: {bins} bins");
    assert!(
        [valid.len(), out.first.len(), out.t.len(), out.slope.len(), out.w.len()].into_iter().all(|l| l == n),
        "bspline_supports: slice lengths differ"
    );
    n
}

dispatch! {
    /// The supports of the values `x` (SIMD); same contract as [`bspline_supports_scalar`].
    pub fn bspline_supports / bspline_supports_on(
        x: &[f32], valid: &[f32], bins: usize, cumulative: bool, out: SupportPlanes<'_>
    ) = bspline_supports_body, bspline_supports_scalar;
}

#[inline(always)]
fn bspline_supports_body<S: Simd>(
    s: S,
    x: &[f32],
    valid: &[f32],
    bins: usize,
    cumulative: bool,
    mut out: SupportPlanes<'_>,
) {
    let n = check_supports(x, valid, bins, &out);
    let SupportPlanes { first, t, slope, w } = &mut out;
    let body = n - n % S::LANES;
    let mf = (bins - 3) as f32 / 255.0;
    let (m, one, zero, top) = (s.splat(mf), s.splat(1.0), s.splat(0.0), s.splat((bins - 2) as f32));
    let last = s.splat_i(bins as i32 - 3);
    // (The polynomials' coefficients, splat once.)
    let psi = PSI.map(|c| c.map(|v| s.splat(v)));
    let star = PSI_STAR.map(|c| c.map(|v| s.splat(v)));
    for k in (0..body).step_by(S::LANES) {
        let on = s.lt(zero, s.load(&valid[k..]));
        let v = s.mul_add(m, s.load(&x[k..]), one);
        let inside = s.le(one, v) & s.le(v, top);
        // (NaN fails both comparisons and goes to 1, as in the reference.)
        let vc = s.select(s.le(one, v), v, one);
        let vc = s.select(s.le(vc, top), vc, top);
        let f = s.to_float(s.min_i(s.trunc(vc), last));
        let tk = vc - f;
        s.store(&mut first[k..], s.select(on, f - one, zero));
        s.store(&mut t[k..], s.select(on, tk, zero));
        s.store(&mut slope[k..], s.select(on & inside, m, zero));
        let mut out = [zero; 4];
        for (b, o) in out.iter_mut().enumerate() {
            *o = if cumulative { horner_lanes(s, &star, b, tk) } else { horner_lanes(s, &psi, b, tk) };
        }
        // (Interleaved per value: the histogram pass reads a value's four weights at once.)
        let mut planes = [[0.0f32; 16]; 4];
        for (plane, o) in planes.iter_mut().zip(out) {
            s.store(&mut plane[..S::LANES], s.select(on, o, zero));
        }
        for (i, wk) in w[k..k + S::LANES].iter_mut().enumerate() {
            *wk = [planes[0][i], planes[1][i], planes[2][i], planes[3][i]];
        }
    }
    bspline_supports_scalar(&x[body..], &valid[body..], bins, cumulative, out.tail(body));
}

/// The lanes of a joint histogram's table that [`joint_gradient`] reads: the table `T` (`L²`
/// cells, row `i` the bin of `x`), and the supports of `x` and `u` as
/// [`bspline_supports`] writes them (first bins, positions and slopes of `x`; first bins and
/// positions of `u`, whose weights the kernel evaluates again: cheaper than reading them).
#[derive(Clone, Copy, Debug)]
pub struct JointLanes<'a> {
    /// `T(i, j)`, row-major.
    pub table: &'a [f32],
    /// Bins `L`.
    pub bins: usize,
    /// `x`'s first bins, positions and slopes.
    pub fx: &'a [f32],
    /// Positions of `x` in their bins.
    pub tx: &'a [f32],
    /// Slopes of `x` (bin units per raw unit).
    pub sx: &'a [f32],
    /// `u`'s first bins.
    pub fu: &'a [f32],
    /// Positions of `u` in their bins.
    pub tu: &'a [f32],
}

fn check_joint(out: &[f32], j: &JointLanes<'_>) -> usize {
    let n = out.len();
    assert!(
        [j.fx.len(), j.tx.len(), j.sx.len(), j.fu.len(), j.tu.len()].into_iter().all(|l| l == n),
        "joint_gradient: lane lengths"
    );
    assert!((4..=256).contains(&j.bins) && j.table.len() == j.bins * j.bins, "joint_gradient: table size");
    // Every first bin is at most L − 4, so a pixel's 4 × 4 cells are inside the table.
    // (A fold without short circuit, which vectorises; NaN fails both comparisons.)
    let top = (j.bins - 4) as f32;
    let inside = |v: &[f32]| v.iter().fold(true, |ok, &f| ok & (f >= 0.0) & (f <= top));
    assert!(inside(j.fx) && inside(j.fu), "joint_gradient: first bins");
    n
}

/// `∂f/∂x_k = scale · m_k Σ_ab φ'_a(t_k) ψ_b(t_uk) T(f_k + a, g_k + b)` of a joint histogram's
/// table, scalar reference (MI: `φ' = ψ'`; `cumulative`, CCRE: `φ' = ψ`; `m_k` the slope of
/// `x_k`, 0 where clamped or masked).
///
/// # Panics
/// If the lanes differ in length, the table is not `L × L`, or a first bin exceeds `L − 4`.
pub fn joint_gradient_scalar(out: &mut [f32], j: JointLanes<'_>, cumulative: bool, scale: f32) {
    check_joint(out, &j);
    let l = j.bins;
    for (k, o) in out.iter_mut().enumerate() {
        let t = j.tx[k];
        let d: [f32; 4] = if cumulative { weights4(t) } else { dweights4(t) }.into();
        let row = bin_index(j.fx[k]) * l + bin_index(j.fu[k]);
        let cells = |a: usize| -> f32x4 {
            let c: [f32; 4] = j.table[row + a * l..row + a * l + 4].try_into().expect("four cells");
            f32x4::from(c)
        };
        let acc = cells(0) * f32x4::splat(d[0])
            + cells(1) * f32x4::splat(d[1])
            + cells(2) * f32x4::splat(d[2])
            + cells(3) * f32x4::splat(d[3]);
        *o = (acc * weights4(j.tu[k])).reduce_add() * j.sx[k] * scale;
    }
}

dispatch! {
    /// The joint histogram's `∂f/∂x` (SIMD, 16 gathers a pixel); same contract as
    /// [`joint_gradient_scalar`].
    pub fn joint_gradient / joint_gradient_on(out: &mut [f32], j: JointLanes<'_>, cumulative: bool, scale: f32)
        = joint_gradient_body, joint_gradient_scalar;
}

#[inline(always)]
fn joint_gradient_body<S: Simd>(s: S, out: &mut [f32], j: JointLanes<'_>, cumulative: bool, scale: f32) {
    let n = check_joint(out, &j);
    let l = j.bins;
    let body = n - n % S::LANES;
    let lf = s.splat(l as f32);
    let sc = s.splat(scale);
    let psi = PSI.map(|c| c.map(|v| s.splat(v)));
    let dpsi = DPSI.map(|c| c.map(|v| s.splat(v)));
    let offsets: [[Simdi<S>; 4]; 4] = core::array::from_fn(|a| core::array::from_fn(|b| s.splat_i((a * l + b) as i32)));
    for k in (0..body).step_by(S::LANES) {
        let t = s.load(&j.tx[k..]);
        // Rows as exact float sums (below 2¹⁶), then integers.
        let row = s.trunc(s.mul_add(s.load(&j.fx[k..]), lf, s.load(&j.fu[k..])));
        let tu = s.load(&j.tu[k..]);
        let wu: [S::F; 4] = core::array::from_fn(|b| horner_lanes(s, &psi, b, tu));
        let mut acc = s.splat(0.0);
        for (a, off) in offsets.iter().enumerate() {
            let d = if cumulative { horner_lanes(s, &psi, a, t) } else { horner_lanes(s, &dpsi, a, t) };
            let mut r = s.splat(0.0);
            for (b, o) in off.iter().enumerate() {
                // SAFETY: row + a L + b ≤ (L − 4) L + (L − 4) + 3 L + 3 < L² (checked first
                // bins), inside the table.
                let cell = unsafe { s.gather(j.table.as_ptr(), s.mul_add_i(s.splat_i(1), row, *o)) };
                r = s.mul_add(wu[b], cell, r);
            }
            acc = s.mul_add(d, r, acc);
        }
        s.store(&mut out[k..], acc * s.load(&j.sx[k..]) * sc);
    }
    let tail = JointLanes {
        fx: &j.fx[body..],
        tx: &j.tx[body..],
        sx: &j.sx[body..],
        fu: &j.fu[body..],
        tu: &j.tu[body..],
        ..j
    };
    joint_gradient_scalar(&mut out[body..], tail, cumulative, scale);
}

/// The integer vector type of a SIMD path.
type Simdi<S> = <S as Simd>::I;

/// The pixel pass of [`JointScratch::histogram`] for one model (`M`: 0 MI, 1 CCRE, 2 KLD), so
/// the per-pixel loop has no model switch, over the supports `sx` of `x` and `su` of `u`: MI's
/// and CCRE's joint counts into `p` (through the f32 `block`), CCRE's bins below the support
/// into `below` and its column weights into `pu`, KLD's margins into `px` and `pu`. Returns
/// the valid count.
#[allow(clippy::too_many_arguments)]
fn accumulate<const M: u8>(
    (sx, su): (&Supports, &Supports),
    valid: &[f32],
    l: usize,
    (p, block): (&mut [f64], &mut [f32]),
    below: &mut [f64],
    (px, pu): (&mut [f64], &mut [f64]),
) -> usize {
    let mut count = 0usize;
    let mut since = 0usize;
    let flush = |p: &mut [f64], block: &mut [f32]| {
        for (a, b) in p.iter_mut().zip(block.iter_mut()) {
            *a += *b as f64;
            *b = 0.0;
        }
    };
    assert!((M == 2 || block.len() == l * l) && sx.w.len() == valid.len() && su.w.len() == valid.len());
    let top = l - 4;
    let pixels = valid.iter().zip(sx.first.iter().zip(&sx.w)).zip(su.first.iter().zip(&su.w));
    for ((&on, (&fx, &w)), (&fu, &v)) in pixels {
        if on <= 0.0 {
            continue;
        }
        count += 1;
        // (First bins are at most L − 4 by construction; the clamp makes it plain.)
        let (f, g) = (bin_index(fx).min(top), bin_index(fu).min(top));
        if M == 2 {
            for a in 0..4 {
                px[f + a] += w[a] as f64;
                pu[g + a] += v[a] as f64;
            }
            continue;
        }
        let vv = f32x4::from(v);
        let base = f * l + g;
        for (a, &wa) in w.iter().enumerate() {
            let row = base + a * l;
            // SAFETY: row + 4 ≤ (L − 4 + 3) L + (L − 4) + 4 = L², the block's length (asserted).
            let cells = unsafe { &mut *(block.as_mut_ptr().add(row) as *mut [f32; 4]) };
            *cells = (f32x4::from(*cells) + f32x4::splat(wa) * vv).into();
        }
        if M == 1 {
            // (CCRE's column sums are not the template's histogram; MI's are, under partition
            // of unity, and are summed once from P.)
            for b in 0..4 {
                below[f * l + g + b] += v[b] as f64;
                pu[g + b] += v[b] as f64;
            }
        }
        since += 1;
        if since == BLOCK {
            flush(p, block);
            since = 0;
        }
    }
    if M != 2 {
        flush(p, block);
    }
    count
}

impl JointScratch {
    /// The joint histogram of `x` against `u` for `model` over the pixels whose `valid` is
    /// positive, with `bins` bins and pre-seed `seed`; returns `f`. Needs `bins` in `4..=256`
    /// and every cell positive (a positive pre-seed), else returns `None`.
    pub fn histogram(
        &mut self,
        model: Model,
        x: &[f32],
        u: &[f32],
        valid: &[f32],
        bins: usize,
        seed: f64,
    ) -> Option<f64> {
        let n = x.len();
        assert!(u.len() == n && valid.len() == n, "joint histogram: lane lengths");
        if !(4..=256).contains(&bins) {
            return None;
        }
        let l = bins;
        (self.model, self.l) = (model, l);
        self.sx.fill(x, valid, l, model == Model::Ccre);
        self.su.fill(u, valid, l, false);
        let joint = model != Model::Kld;
        self.p.clear();
        self.p.resize(if joint { l * l } else { 0 }, seed);
        self.block.clear();
        self.block.resize(if joint { l * l } else { 0 }, 0.0);
        self.pu.clear();
        self.pu.resize(l, seed * l as f64);
        self.px.clear();
        self.px.resize(l, seed * l as f64);
        self.below.clear();
        if model == Model::Ccre {
            self.below.resize(l * l, 0.0);
        }
        let joint_lanes = (&mut self.p[..], &mut self.block[..]);
        let margins = (&mut self.px[..], &mut self.pu[..]);
        let sides = (&self.sx, &self.su);
        let count = match model {
            Model::Mi => accumulate::<0>(sides, valid, l, joint_lanes, &mut self.below, margins),
            Model::Ccre => accumulate::<1>(sides, valid, l, joint_lanes, &mut self.below, margins),
            Model::Kld => accumulate::<2>(sides, valid, l, joint_lanes, &mut self.below, margins),
        };
        self.z = count as f64 + seed * (l * l) as f64;
        let z = self.z;
        if model == Model::Kld {
            self.px.iter_mut().chain(self.pu.iter_mut()).for_each(|v| *v /= z);
            if !self.px.iter().chain(&self.pu).all(|v| *v > 0.0) {
                return None;
            }
            let (px, pu) = (&self.px, &self.pu);
            self.table.clear();
            self.table.extend((0..l).map(|i| -(px[i] / pu[i]).ln() as f32));
            return Some(-(0..l).map(|i| px[i] * (px[i] / pu[i]).ln()).sum::<f64>());
        }
        let p = &mut self.p;
        if model == Model::Ccre {
            // Row i gets the pixels whose support starts above it: Σ_{f > i} below[f].
            let mut run = [0.0f64; 256];
            for i in (0..l).rev() {
                for j in 0..l {
                    p[i * l + j] += run[j];
                    run[j] += self.below[i * l + j];
                }
            }
            self.pu.iter_mut().for_each(|v| *v /= z);
        }
        p.iter_mut().for_each(|v| *v /= z);
        if !p.iter().all(|v| *v > 0.0) {
            return None;
        }
        self.px.clear();
        self.px.extend((0..l).map(|i| p[i * l..(i + 1) * l].iter().sum::<f64>()));
        if model == Model::Mi {
            self.pu.clear();
            self.pu.extend((0..l).map(|j| (0..l).map(|i| p[i * l + j]).sum::<f64>()));
        }
        self.table.clear();
        let (p, px, pu) = (&self.p, &self.px, &self.pu);
        match model {
            Model::Mi => self.table.extend((0..l * l).map(|c| (1.0 + (p[c] / px[c / l]).ln()) as f32)),
            _ => self.table.extend((0..l * l).map(|c| (p[c] / (px[c / l] * pu[c % l])).ln() as f32)),
        }
        Some((0..l * l).map(|c| p[c] * (p[c] / (px[c / l] * pu[c % l])).ln()).sum())
    }

    /// `∂φ/∂x` and `∂²φ/∂x²` of pixel `k`'s four bins ([`x_derivatives`]).
    #[inline(always)]
    fn x_derivatives(&self, k: usize) -> ([f32; 4], [f32; 4]) {
        x_derivatives(&self.sx, self.model == Model::Ccre, self.l, k)
    }

    /// `∂f/∂x` of the last [`histogram`](Self::histogram) into `out` (0 on masked pixels).
    pub fn gradient(&self, out: &mut [f32]) {
        let (l, inv_z) = (self.l, 1.0 / self.z as f32);
        let n = self.sx.first.len();
        let out = &mut out[..n];
        match self.model {
            Model::Kld => {
                // T is the same on every cell of a row and Σ_b ψ_b = 1: one bin a row.
                for (k, o) in out.iter_mut().enumerate() {
                    let f = self.sx.first(k);
                    let t: [f32; 4] = self.table[f..f + 4].try_into().expect("four bins");
                    *o = self.sx.slope[k] * (dweights4(self.sx.t[k]) * f32x4::from(t)).reduce_add() * inv_z;
                }
            }
            Model::Mi | Model::Ccre => {
                let (sx, su) = (&self.sx, &self.su);
                let lanes = JointLanes {
                    table: &self.table,
                    bins: l,
                    fx: &sx.first,
                    tx: &sx.t,
                    sx: &sx.slope,
                    fu: &su.first,
                    tu: &su.t,
                };
                joint_gradient(out, lanes, self.model == Model::Ccre, inv_z);
            }
        }
    }

    /// CCRE's `∂f/∂u` (the template's) of the last [`histogram`](Self::histogram) into `out`
    /// (0 on masked pixels; spec §7, Eq. 5.47 with the `+1` and marginal terms summed out):
    /// ```text
    /// ∂f/∂u_k = Σ_b ∂ψ_b(u_k)/Z · (S(f_k, j) + Σ_a ψ*_a(v_k) T(f_k + a, j)),   j = g_k + b
    /// S(i, j) = Σ_{i' < i} T(i', j) − Q(j)/P_u(j),   Q(j) = Σ_i P(i, j)
    /// ```
    /// (`f_k`, `g_k` the first bins of `x`'s and `u`'s supports: `ψ* = 1` below `f_k`.)
    ///
    /// KLD's: `∂f/∂u_k = Σ_b ∂ψ_b(u_k)/Z · P_x(j)/P_u(j)`.
    pub fn template_gradient(&mut self, out: &mut [f32]) {
        let n = self.sx.first.len();
        if self.model == Model::Kld {
            let inv_z = 1.0 / self.z;
            for (k, o) in out.iter_mut().enumerate().take(n) {
                let (j, du) = (self.su.first(k), self.su.derivative(k));
                // (P_x/P_u − 1: the weights' derivatives sum to 0, and near alignment the
                // ratio is 1 to many digits, which the f32 weights would otherwise cancel.)
                *o = ((0..4).map(|b| du[b] as f64 * (self.px[j + b] / self.pu[j + b] - 1.0)).sum::<f64>() * inv_z)
                    as f32;
            }
            return;
        }
        self.fill_prefix();
        let l = self.l;
        let inv_z = 1.0 / self.z as f32;
        for (k, o) in out.iter_mut().enumerate().take(n) {
            let (wx, du) = (self.sx.w(k), self.su.derivative(k));
            let row = self.sx.first(k) * l + self.su.first(k);
            let mut r: [f32; 4] = self.prefix[row..row + 4].try_into().expect("four cells");
            for (a, wa) in wx.iter().enumerate() {
                let t: &[f32; 4] = self.table[row + a * l..row + a * l + 4].try_into().expect("four cells");
                for b in 0..4 {
                    r[b] += wa * t[b];
                }
            }
            *o = (du[0] * r[0] + du[1] * r[1] + du[2] * r[2] + du[3] * r[3]) * inv_z;
        }
    }

    /// CCRE's `Q(j) = Σ_i P(i, j)` and `S(i, j) = Σ_{i' < i} T(i', j) − Q(j)/P_u(j)`.
    fn fill_prefix(&mut self) {
        assert_eq!(self.model, Model::Ccre, "the template derivatives of MI are the transposed pair's");
        let l = self.l;
        self.prefix.clear();
        self.prefix.resize(l * l, 0.0);
        self.q.clear();
        self.q.extend((0..l).map(|j| (0..l).map(|i| self.p[i * l + j]).sum::<f64>()));
        for j in 0..l {
            let mut run = -self.q[j] / self.pu[j];
            for i in 0..l {
                self.prefix[i * l + j] = run as f32;
                run += self.table[i * l + j] as f64;
            }
        }
    }

    /// CCRE's exact p-space Hessian along `u(p)` (the template's) with the pixel Jacobian
    /// `planes` (as [`hessian`](Self::hessian) takes them), of the last
    /// [`histogram`](Self::histogram), into `h` (spec §7, Eq. 5.48 derived again; `am::ccre`):
    /// ```text
    /// H = Σ_ij G_ij G_ijᵀ / P − Σ_j (G_Q(j) G_0(j)ᵀ + G_0(j) G_Q(j)ᵀ) / P_u(j)
    ///     + Σ_j Q(j) G_0(j) G_0(j)ᵀ / P_u(j)² + Σ_k d_k J_k J_kᵀ
    /// G_ij = Σ_k ψ*_i(v_k) ∂ψ_j(u_k)/Z J_k,  G_Q(j) = Σ_i G_ij,  G_0(j) = Σ_k ∂ψ_j(u_k)/Z J_k
    /// d_k = Σ_b ∂²ψ_b(u_k)/Z (S(f_k, j) + Σ_a ψ*_a(v_k) T(f_k + a, j))
    /// ```
    /// The bins below a pixel's support (`ψ* = 1`) reach `G` through per-bin sums and a
    /// suffix sum, as in the histogram.
    ///
    /// KLD's: `H = −Σ_j P_x(j)/P_u(j)² G_0(j) G_0(j)ᵀ + Σ_k (Σ_b ∂²ψ_b(u_k)/Z P_x(j)/P_u(j)) J_k J_kᵀ`.
    pub fn template_hessian(&mut self, planes: &[f32], lane: usize, dof: usize, h: &mut [f64]) {
        if self.model == Model::Kld {
            self.kld_template_hessian(planes, lane, dof, h);
            return;
        }
        self.fill_prefix();
        let (l, z) = (self.l, self.z);
        let n = self.sx.first.len();
        assert!(dof <= 8 && planes.len() >= dof * lane && h.len() >= dof * dof && lane >= n);
        for v in [&mut self.g, &mut self.e] {
            v.clear();
            v.resize(l * l, [0.0; 8]);
        }
        for v in [&mut self.g0, &mut self.gx] {
            v.clear();
            v.resize(l, [0.0; 8]);
        }
        self.c.clear();
        self.c.resize(lane, 0.0);
        let inv_z = 1.0 / z;
        for k in 0..n {
            if self.su.w(k) == [0.0; 4] {
                continue;
            }
            let (fx, fu) = (self.sx.first(k), self.su.first(k));
            let jk = pixel_jacobian(planes, lane, dof, k);
            let wx = self.sx.w(k);
            let (du, d2u) = (self.su.derivative(k), self.su.second_derivative(k, l));
            let mut d_k = 0.0f64;
            for b in 0..4 {
                let j = fu + b;
                let d = du[b] as f64 * inv_z;
                let mut r = self.prefix[fx * l + j] as f64;
                for (s, v) in jk.iter().enumerate() {
                    self.g0[j][s] += d * v;
                    self.e[fx * l + j][s] += d * v;
                }
                for (a, &wa) in wx.iter().enumerate() {
                    let cell = (fx + a) * l + j;
                    r += wa as f64 * self.table[cell] as f64;
                    let dw = d * wa as f64;
                    for (s, v) in jk.iter().enumerate() {
                        self.g[cell][s] += dw * v;
                    }
                }
                d_k += d2u[b] as f64 * inv_z * r;
            }
            self.c[k] = d_k as f32;
        }
        crate::reduce::jtj(&mut h[..dof * dof], dof, &planes[..dof * lane], &self.c, crate::Accum::Replace);
        // Row i of G gets the pixels whose support starts above it (`gx` keeps the running
        // sums per column j); G_Q(j) = Σ_i G_ij.
        let mut gq = [[0.0f64; 8]; 256];
        for i in (0..l).rev() {
            for (j, q) in gq.iter_mut().enumerate().take(l) {
                let cell = i * l + j;
                let (gc, run, e) = (&mut self.g[cell], &mut self.gx[j], &self.e[cell]);
                for s in 0..8 {
                    gc[s] += run[s];
                    run[s] += e[s];
                    q[s] += gc[s];
                }
                let (gc, inv) = (self.g[cell], 1.0 / self.p[cell]);
                for r in 0..dof {
                    for s in r..dof {
                        h[r * dof + s] += gc[r] * gc[s] * inv;
                    }
                }
            }
        }
        for (j, a) in gq.iter().enumerate().take(l) {
            let (b, inv) = (self.g0[j], 1.0 / self.pu[j]);
            let w = self.q[j] * inv * inv;
            for r in 0..dof {
                for s in r..dof {
                    h[r * dof + s] += -(a[r] * b[s] + b[r] * a[s]) * inv + w * b[r] * b[s];
                }
            }
        }
        symmetrise(h, dof);
    }

    /// KLD's template Hessian ([`template_hessian`](Self::template_hessian)).
    fn kld_template_hessian(&mut self, planes: &[f32], lane: usize, dof: usize, h: &mut [f64]) {
        let (l, n, inv_z) = (self.l, self.sx.first.len(), 1.0 / self.z);
        assert!(dof <= 8 && planes.len() >= dof * lane && h.len() >= dof * dof && lane >= n);
        self.g0.clear();
        self.g0.resize(l, [0.0; 8]);
        // (The diagonal term is summed in f64 here, not through `reduce::jtj`: it nearly cancels
        // the G_0 term along the warps that keep the histogram, KLD's flat directions.)
        h[..dof * dof].fill(0.0);
        for k in 0..n {
            if self.su.w(k) == [0.0; 4] {
                continue;
            }
            let fu = self.su.first(k);
            let (du, d2u) = (self.su.derivative(k), self.su.second_derivative(k, l));
            let jk = pixel_jacobian(planes, lane, dof, k);
            let mut d_k = 0.0f64;
            for b in 0..4 {
                let j = fu + b;
                let d = du[b] as f64 * inv_z;
                for (g, v) in self.g0[j].iter_mut().zip(&jk) {
                    *g += d * v;
                }
                d_k += d2u[b] as f64 * inv_z * (self.px[j] / self.pu[j] - 1.0);
            }
            for r in 0..dof {
                for s in 0..dof {
                    h[r * dof + s] += d_k * jk[r] * jk[s];
                }
            }
        }
        for j in 0..l {
            let (g, w) = (self.g0[j], -self.px[j] / (self.pu[j] * self.pu[j]));
            for r in 0..dof {
                for s in 0..dof {
                    h[r * dof + s] += w * g[r] * g[s];
                }
            }
        }
    }

    /// The exact p-space Hessian of `f` along `x(p)` with the pixel Jacobian `planes` (`dof`
    /// planes of `lane` values, `dof ≤ 8`), of the last [`histogram`](Self::histogram), into `h`
    /// (`dof × dof`, row-major). `G` accumulates in fixed rows of 8 (no bounds checks, unrolled);
    /// the diagonal term `Σ_k c_k J_k J_kᵀ` is one weighted `reduce::jtj`. KLD has no cell
    /// term: its `G_x(i)` accumulates directly.
    pub fn hessian(&mut self, planes: &[f32], lane: usize, dof: usize, h: &mut [f64]) {
        let (l, z) = (self.l, self.z);
        let n = self.sx.first.len();
        assert!(dof <= 8 && planes.len() >= dof * lane && h.len() >= dof * dof && lane >= n);
        let kld = self.model == Model::Kld;
        self.g.clear();
        self.g.resize(if kld { 0 } else { l * l }, [0.0; 8]);
        self.gx.clear();
        self.gx.resize(l, [0.0; 8]);
        self.gblock.clear();
        self.gblock.resize(if kld { 0 } else { l * l }, [0.0; 8]);
        self.c.clear();
        self.c.resize(lane, 0.0);
        let inv_z = 1.0 / z;
        if kld {
            for k in 0..n {
                if self.su.w(k) == [0.0; 4] {
                    continue;
                }
                let fx = self.sx.first(k);
                let (dx, d2x) = self.x_derivatives(k);
                let jk = pixel_jacobian(planes, lane, dof, k);
                let mut c_k = 0.0f64;
                for a in 0..4 {
                    let da = dx[a] as f64 * inv_z;
                    for (g, v) in self.gx[fx + a].iter_mut().zip(&jk) {
                        *g += da * v;
                    }
                    c_k += d2x[a] as f64 * inv_z * self.table[fx + a] as f64;
                }
                self.c[k] = c_k as f32;
            }
        } else {
            // G's 16 cells of a pixel, 8 lanes each, in the f32 block (`cell_pass`).
            let pass = CellPass {
                sx: &self.sx,
                su: &self.su,
                table: &self.table,
                l,
                inv_z,
                ccre: self.model == Model::Ccre,
                planes,
                lane,
                dof,
            };
            cell_pass(pass, CellSums { g: &mut self.g, block: &mut self.gblock, c: &mut self.c });
        }
        crate::reduce::jtj(&mut h[..dof * dof], dof, &planes[..dof * lane], &self.c, crate::Accum::Replace);
        if !kld {
            for c in 0..l * l {
                let gc = self.g[c];
                let gi = &mut self.gx[c / l];
                for s in 0..8 {
                    gi[s] += gc[s];
                }
                let inv = 1.0 / self.p[c];
                for r in 0..dof {
                    for s in r..dof {
                        h[r * dof + s] += gc[r] * gc[s] * inv;
                    }
                }
            }
        }
        for i in 0..l {
            let gi = self.gx[i];
            let inv = 1.0 / self.px[i];
            for r in 0..dof {
                for s in r..dof {
                    h[r * dof + s] -= gi[r] * gi[s] * inv;
                }
            }
        }
        symmetrise(h, dof);
    }
}

/// `∂φ/∂x` and `∂²φ/∂x²` (raw units) of value `k`'s four bins among `l` of the supports `sx`:
/// `ψ'` and `ψ''` (MI, KLD), or `ψ` and `ψ'` (`ccre`: `∂ψ*(b − v)/∂v = ψ(b − v)`, spec §3.1).
#[inline(always)]
fn x_derivatives(sx: &Supports, ccre: bool, l: usize, k: usize) -> ([f32; 4], [f32; 4]) {
    if ccre {
        let (s, m) = (sx.slope[k], (l - 3) as f32 / 255.0);
        (weights4(sx.t[k]).to_array().map(|w| w * s), sx.derivative(k).map(|w| w * m))
    } else {
        (sx.derivative(k), sx.second_derivative(k, l))
    }
}

/// The inputs of the Hessian's cell pass ([`cell_pass`]): the supports and table of the last
/// joint histogram (MI or CCRE) and the pixel Jacobian, `dof ≤ 8` planes of `lane` values.
#[derive(Clone, Copy)]
pub struct CellPass<'a> {
    sx: &'a Supports,
    su: &'a Supports,
    table: &'a [f32],
    l: usize,
    inv_z: f64,
    ccre: bool,
    planes: &'a [f32],
    lane: usize,
    dof: usize,
}

/// The cell pass's sums: `G` (`L²` f64 rows of 8), its f32 block (flushed into `G` every
/// [`BLOCK`] pixels and at the end) and the pixels' diagonal weights `c_k`.
pub struct CellSums<'a> {
    g: &'a mut [[f64; 8]],
    block: &'a mut [[f32; 8]],
    c: &'a mut [f32],
}

/// Checks the cell pass's sizes; returns the pixel count.
fn check_cells(p: &CellPass<'_>, out: &CellSums<'_>) -> usize {
    let n = p.sx.first.len();
    let l2 = p.l * p.l;
    assert!(
        p.dof <= 8
            && p.lane >= n
            && p.planes.len() >= p.dof * p.lane
            && p.su.first.len() == n
            && p.table.len() == l2
            && out.g.len() == l2
            && out.block.len() == l2
            && out.c.len() >= n,
        "cell pass: sizes"
    );
    n
}

/// Pixel `k < n`'s Jacobian row, padded with zeros to 8.
///
/// # Safety
/// [`check_cells`] must have passed for `p` (so `s · lane + k < dof · lane ≤ planes.len()`).
#[inline(always)]
unsafe fn jacobian_row(p: &CellPass<'_>, k: usize) -> [f32; 8] {
    let mut jf = [0f32; 8];
    for (s, j) in jf.iter_mut().enumerate().take(p.dof) {
        // SAFETY: s < dof and k < n ≤ lane, checked by `check_cells`.
        *j = unsafe { *p.planes.get_unchecked(s * p.lane + k) };
    }
    jf
}

/// Pixel `k`'s diagonal weight `c_k = Σ_ab ∂²φ_a ψ_b / Z · T` over its cells from `row0`.
#[inline(always)]
fn diagonal_weight(p: &CellPass<'_>, row0: usize, d2x: &[f32; 4], wu: &[f32; 4]) -> f32 {
    let mut c4 = f32x4::splat(0.0);
    for (a, &d) in d2x.iter().enumerate() {
        let row = row0 + a * p.l;
        let t: [f32; 4] = p.table[row..row + 4].try_into().expect("four cells");
        c4 += f32x4::from(t) * f32x4::splat(d);
    }
    ((c4 * f32x4::from(*wu)).reduce_add() as f64 * p.inv_z) as f32
}

/// The Hessian's cell pass, scalar reference: for every pixel with support in `u`, its 16
/// cells `G(f_x + a, f_u + b) += ∂φ_a(x_k)/Z ψ_b(u_k) J_k` and its weight `c_k` (0 for pixels
/// without support).
///
/// # Panics
/// If the sizes do not match (`dof ≤ 8`, `L²` cells, `lane` at least the pixels).
pub fn cell_pass_scalar(p: CellPass<'_>, out: CellSums<'_>) {
    cell_pass_with(p, out, |jf| jf, |cell, jf, w| cell.iter_mut().zip(&jf).for_each(|(c, j)| *c += j * w));
}

dispatch! {
    /// The Hessian's cell pass (a cell's 8 lanes one vector, fused multiply-adds where the
    /// path has them); same contract as [`cell_pass_scalar`].
    pub fn cell_pass / cell_pass_on(p: CellPass<'_>, out: CellSums<'_>) = cell_pass_body, cell_pass_scalar;
    avx512 runs avx2;
}

#[inline(always)]
fn cell_pass_body<S: Simd>(s: S, p: CellPass<'_>, out: CellSums<'_>) {
    if S::LANES != 8 {
        return cell_pass_scalar(p, out);
    }
    cell_pass_with(
        p,
        out,
        |jf| s.load(&jf),
        |cell, jf, w| {
            let v = s.mul_add(jf, s.splat(w), s.load(cell));
            s.store(cell, v);
        },
    );
}

/// The cell pass over the pixels, with a pixel's Jacobian row made by `row` and a cell's
/// update `cell += row · w` by `add`.
#[inline(always)]
fn cell_pass_with<R: Copy>(
    p: CellPass<'_>,
    out: CellSums<'_>,
    row: impl Fn([f32; 8]) -> R,
    add: impl Fn(&mut [f32; 8], R, f32),
) {
    let n = check_cells(&p, &out);
    let mut since = 0usize;
    for k in 0..n {
        let wu = p.su.w(k);
        if wu == [0.0; 4] {
            out.c[k] = 0.0;
            continue;
        }
        let row0 = p.sx.first(k) * p.l + p.su.first(k);
        let (dx, d2x) = x_derivatives(p.sx, p.ccre, p.l, k);
        // SAFETY: `check_cells` passed and k < n.
        let jf = row(unsafe { jacobian_row(&p, k) });
        for (a, &d) in dx.iter().enumerate() {
            let da = d * p.inv_z as f32;
            let r = row0 + a * p.l;
            for (cell, &wb) in out.block[r..r + 4].iter_mut().zip(&wu) {
                add(cell, jf, da * wb);
            }
        }
        out.c[k] = diagonal_weight(&p, row0, &d2x, &wu);
        since += 1;
        if since == BLOCK {
            flush_rows(out.g, out.block);
            since = 0;
        }
    }
    flush_rows(out.g, out.block);
}

/// Adds the f32 rows `block` into the f64 rows `g` and clears them.
fn flush_rows(g: &mut [[f64; 8]], block: &mut [[f32; 8]]) {
    for (a, b) in g.iter_mut().zip(block.iter_mut()) {
        for (x, y) in a.iter_mut().zip(b.iter()) {
            *x += *y as f64;
        }
        *b = [0.0; 8];
    }
}

/// Copies the upper triangle of the `dof × dof` matrix `h` into its lower one.
fn symmetrise(h: &mut [f64], dof: usize) {
    for r in 0..dof {
        for s in 0..r {
            h[r * dof + s] = h[s * dof + r];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bspline;
    use crate::testutil::*;

    /// Each SIMD path's cell pass (the exact Hessian's `G` and pixel weights) against the scalar
    /// reference on random patches, for MI and CCRE, odd sizes and masked pixels, every `dof`
    /// up to 8: `G` to 1e-5 of its largest entry, the weights to 1e-5.
    #[test]
    fn cell_pass_matches_the_scalar_reference() {
        let mut rng = rng(83);
        for (isa, &n) in paths_and_lengths() {
            for (model, bins, dof) in [(Model::Mi, 10usize, 8usize), (Model::Ccre, 16, 6), (Model::Mi, 7, 3)] {
                let x = uniform_vec(&mut rng, n, 0.0, 255.0);
                let u: Vec<f32> = x.iter().map(|v| (v + uniform(&mut rng, -30.0, 30.0)).clamp(0.0, 255.0)).collect();
                let valid: Vec<f32> = (0..n).map(|k| if k % 7 == 3 { 0.0 } else { 1.0 }).collect();
                let planes = uniform_vec(&mut rng, dof * n, -2.0, 2.0);
                let mut js = JointScratch::default();
                js.histogram(model, &x, &u, &valid, bins, 10.0).unwrap();
                let l2 = bins * bins;
                let run = |isa: Option<Isa>| {
                    let (mut g, mut block, mut c) = (vec![[0.0f64; 8]; l2], vec![[0.0f32; 8]; l2], vec![0.0f32; n]);
                    let pass = CellPass {
                        sx: &js.sx,
                        su: &js.su,
                        table: &js.table,
                        l: bins,
                        inv_z: 1.0 / js.z,
                        ccre: model == Model::Ccre,
                        planes: &planes,
                        lane: n,
                        dof,
                    };
                    let out = CellSums { g: &mut g, block: &mut block, c: &mut c };
                    match isa {
                        Some(isa) => cell_pass_on(isa, pass, out),
                        None => cell_pass_scalar(pass, out),
                    }
                    assert!(block.iter().all(|r| *r == [0.0; 8]), "the block is flushed");
                    (g, c)
                };
                let (g0, c0) = run(None);
                let (g1, c1) = run(Some(isa));
                let top = g0.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                for (a, b) in g0.iter().flatten().zip(g1.iter().flatten()) {
                    assert!((a - b).abs() <= 1e-5 * top, "{isa:?} {model:?} n={n}: G {a} vs {b}");
                }
                let top = c0.iter().fold(0.0f32, |m, v| m.max(v.abs()));
                assert!(
                    (n == 0 || top > 0.0) && c0.iter().zip(&c1).all(|(a, b)| (a - b).abs() <= 1e-5 * top),
                    "{isa:?} {model:?} n={n}: weights {c0:?} vs {c1:?}"
                );
            }
        }
    }

    /// Each SIMD path's supports against the scalar reference, as weights per bin (a value
    /// within rounding of a bin edge may start one bin later with `t` near 0 instead of near 1:
    /// the same weights), for plain and cumulative splines, with masked values, NaN, the range's
    /// ends and values past them: weights to 1e-5, slopes equal, masked values all 0.
    #[test]
    fn supports_match_the_scalar_reference() {
        let mut rng = rng(81);
        for (isa, &n) in paths_and_lengths() {
            for (bins, cumulative) in [(4usize, false), (10, false), (16, true), (256, false), (12, true)] {
                let mut x = uniform_vec(&mut rng, n, -20.0, 280.0);
                for (k, v) in x.iter_mut().enumerate() {
                    match k % 11 {
                        3 => *v = 0.0,
                        5 => *v = 255.0,
                        7 => *v = f32::NAN,
                        _ => {}
                    }
                }
                let valid: Vec<f32> = (0..n).map(|k| if k % 13 == 6 { 0.0 } else { 1.0 }).collect();
                let out = |isa: Option<crate::isa::Isa>| {
                    let (mut f, mut t, mut s) = (vec![9.0; n], vec![9.0; n], vec![9.0; n]);
                    let mut w = vec![[9.0; 4]; n];
                    match isa {
                        Some(i) => {
                            let out = SupportPlanes { first: &mut f, t: &mut t, slope: &mut s, w: &mut w };
                            bspline_supports_on(i, &x, &valid, bins, cumulative, out)
                        }
                        None => {
                            let out = SupportPlanes { first: &mut f, t: &mut t, slope: &mut s, w: &mut w };
                            bspline_supports_scalar(&x, &valid, bins, cumulative, out)
                        }
                    }
                    (f, t, s, w)
                };
                let (fa, ta, sa, wa) = out(Some(isa));
                let (fb, _, sb, wb) = out(None);
                for k in 0..n {
                    let what = format!("{isa} n {n} bins {bins} cumulative {cumulative} x[{k}] = {}", x[k]);
                    if valid[k] <= 0.0 {
                        assert!([fa[k], ta[k], sa[k]] == [0.0; 3] && wa[k] == [0.0; 4], "{what}");
                        continue;
                    }
                    assert_eq!(sa[k], sb[k], "{what}: slope");
                    assert!((fa[k] - fb[k]).abs() <= 1.0, "{what}: first {} vs {}", fa[k], fb[k]);
                    // Weight of bin `first + b` of one against the other's on the same bin (a
                    // cumulative spline is 1 below its support).
                    let on = |f: f32, w: &[[f32; 4]], bin: i64| {
                        let i = bin - f as i64;
                        if (0..4).contains(&i) {
                            w[k][i as usize]
                        } else if cumulative && i > 3 {
                            0.0
                        } else if cumulative {
                            1.0
                        } else {
                            0.0
                        }
                    };
                    let lo = fa[k].min(fb[k]) as i64;
                    for bin in lo..lo + 5 {
                        let (p, q) = (on(fa[k], &wa, bin), on(fb[k], &wb, bin));
                        assert!((p - q).abs() < 1e-5, "{what}: bin {bin}: {p} vs {q}");
                    }
                }
            }
        }
    }

    /// Each SIMD path's joint gradient against the scalar reference, for MI's and CCRE's
    /// splines, on supports of random values (masked ones, the range's ends) and a random
    /// table, to 1e-5 of the largest output.
    #[test]
    fn joint_gradient_matches_the_scalar_reference() {
        let mut rng = rng(82);
        for (isa, &n) in paths_and_lengths() {
            for (bins, cumulative) in [(4usize, false), (10, false), (12, true), (33, false)] {
                let supports = |rng: &mut Rng| {
                    let mut x = uniform_vec(rng, n, -10.0, 265.0);
                    x.iter_mut().step_by(9).for_each(|v| *v = 255.0);
                    let valid: Vec<f32> = (0..n).map(|k| if k % 7 == 2 { 0.0 } else { 1.0 }).collect();
                    let (mut f, mut t, mut sl, mut w) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![[0.0; 4]; n]);
                    let out = SupportPlanes { first: &mut f, t: &mut t, slope: &mut sl, w: &mut w };
                    bspline_supports_scalar(&x, &valid, bins, cumulative, out);
                    (f, t, sl)
                };
                let ((fx, tx, sx), (fu, tu, _)) = (supports(&mut rng), supports(&mut rng));
                let table = uniform_vec(&mut rng, bins * bins, -3.0, 3.0);
                let lanes = JointLanes { table: &table, bins, fx: &fx, tx: &tx, sx: &sx, fu: &fu, tu: &tu };
                let (mut a, mut b) = (vec![7.0; n], vec![7.0; n]);
                joint_gradient_on(isa, &mut a, lanes, cumulative, 0.25);
                joint_gradient_scalar(&mut b, lanes, cumulative, 0.25);
                let scale = b.iter().fold(1e-6f32, |m, v| m.max(v.abs()));
                assert_close_slices(&a, &b, 1e-5 * scale, &format!("joint_gradient {isa} n {n} bins {bins}"));
            }
        }
    }

    /// One pixel's four bins among `L`: the first and the B-spline weights `ψ` with their first
    /// and second derivatives in raw units (0 where the value is clamped to the range).
    #[derive(Clone, Copy, Debug)]
    struct Spline {
        first: u8,
        w: [f32; 4],
        dw: [f32; 4],
        d2w: [f32; 4],
    }

    /// The support of raw value `x` among `bins` bins: the cubic B-spline's four pieces in closed
    /// form (the same values as `bspline::support`, which the tests check). `DERIVATIVES` false
    /// leaves the derivatives 0.
    fn support<const DERIVATIVES: bool>(x: f32, bins: usize) -> Spline {
        let (first, t, slope) = position(x, bins);
        let m = (bins - 3) as f32 / 255.0;
        let (dw, d2w) = if DERIVATIVES {
            (dweights4(t).to_array().map(|d| d * slope), d2weights4(t).to_array().map(|d| d * slope * m))
        } else {
            ([0.0; 4], [0.0; 4])
        };
        Spline { first, w: weights4(t).to_array(), dw, d2w }
    }

    /// The closed form equals `bspline::support` (with the fold at `v = L − 2`) across the
    /// range, the ends and past them, for several bin counts, to 1e-5.
    #[test]
    fn closed_form_supports_equal_the_spline() {
        for bins in [4usize, 10, 24, 256] {
            let m = (bins - 3) as f64 / 255.0;
            for i in 0..=2600 {
                let x = -20.0 + 300.0 * i as f64 / 2600.0;
                let Spline { first, w, dw, d2w } = support::<true>(x as f32, bins);
                // The same v as the kernel forms (in f32): only the formulas differ.
                let v32 = ((bins - 3) as f32 / 255.0) * x as f32 + 1.0;
                let v = (v32 as f64).clamp(1.0, (bins - 2) as f64);
                let inside = (1.0..=(bins - 2) as f32).contains(&v32);
                let (f0, w0, dw0, d2w0) = bspline::support(v);
                for b in 0..4 {
                    // The spline's weight on bin `first + b` (0 when outside its support).
                    let at = |a: [f64; 4]| {
                        let idx = first as i64 + b as i64 - f0;
                        if (0..4).contains(&idx) {
                            a[idx as usize]
                        } else {
                            0.0
                        }
                    };
                    let (ew, edw, ed2w) = (at(w0), at(dw0) * m, at(d2w0) * m * m);
                    let (edw, ed2w) = if inside { (edw, ed2w) } else { (0.0, 0.0) };
                    assert!((w[b] as f64 - ew).abs() < 1e-5, "bins {bins} x {x} bin {b}: {} vs {ew}", w[b]);
                    assert!((dw[b] as f64 - edw).abs() < 1e-5, "bins {bins} x {x} d bin {b}: {} vs {edw}", dw[b]);
                    assert!((d2w[b] as f64 - ed2w).abs() < 1e-5, "bins {bins} x {x} d2 bin {b}: {} vs {ed2w}", d2w[b]);
                }
                assert!(first as usize + 3 < bins);
            }
        }
    }
}
