//! Pixel Jacobians of projective warps, for the search methods that recompute them every
//! iteration (thesis §4.1.1: FALK Eq. 4.4, FCLK Eq. 4.5-4.6, IALK Eq. 4.8-4.9).
//!
//! Every warp of the engine maps the normalised sampling grid `n` through a 3×3 matrix,
//! `x(p) = h⁻¹(T(p) · h(n))`. For one parameter `p_j` with `D = ∂T/∂p_j`:
//!
//! ```text
//! (X, Y, Z) = T h(n),   x = X/Z, y = Y/Z,   (P, Q, R) = D h(n)
//! ∂x/∂p_j = (P − x R, Q − y R) / Z
//! sd_j    = ∇I · ∂x/∂p_j                       (one steepest-descent plane)
//! ```
//!
//! All `S` planes at once ([`sd_planes`]): every search method's `∂T/∂p_j` factors as
//! `L · ∂G/∂p_j · B` with a sparse generator `∂G/∂p_j` (one entry per parameter for the
//! homography), so with `ĝ = (g_x, g_y, −(g_x x + g_y y)) / Z`,
//!
//! ```text
//! sd_j = ĝ · (L ∂G/∂p_j B h(n)) = (Lᵀ ĝ)ᵀ ∂G/∂p_j (B h(n))
//! ```
//!
//! one pass computes `Lᵀĝ` and `B h(n)` once per pixel and each plane from the generator's
//! non-zero entries (a product each), instead of one pass per plane with a division per pixel.
//!
//! For IALK the current image's gradient is approximated by the template's through the
//! inverse of the warp's spatial Jacobian (Eq. 4.9): `∇I_t ≈ ∇I_0 (∂w/∂u)⁻¹`, with
//! `w(u) = h⁻¹(G h(u))` and `u = h⁻¹(B h(n))`:
//!
//! ```text
//! ∂w/∂u = [[g00 − w_x g20, g01 − w_x g21], [g10 − w_y g20, g11 − w_y g21]] / (G h(u))_z
//! ```
//!
//! Matrices are row-major `[m00, m01, m02, m10, …, m22]`. Points with `mask = 0` (outside the
//! image, or NaN grid padding) give exactly 0.
use crate::simd::{dispatch, Simd};

fn check(n: usize, lens: &[usize], what: &str) {
    assert!(lens.iter().all(|&l| l == n), "{what}: slice lengths differ");
}

/// One steepest-descent plane of a projective warp (the reference [`sd_planes`] is checked
/// against, plane by plane):
/// `out[k] = mask[k] > 0 ? (gx (P − x R) + gy (Q − y R)) / Z : 0` (module docs).
///
/// # Panics
/// If the slices differ in length.
#[allow(clippy::too_many_arguments)]
pub fn sd_projective_scalar(
    out: &mut [f32],
    gx: &[f32],
    gy: &[f32],
    nx: &[f32],
    ny: &[f32],
    t: &[f32; 9],
    d: &[f32; 9],
    mask: &[f32],
) {
    let n = out.len();
    check(n, &[gx.len(), gy.len(), nx.len(), ny.len(), mask.len()], "sd_projective");
    for k in 0..n {
        if mask[k] <= 0.0 {
            out[k] = 0.0;
            continue;
        }
        let (u, v) = (nx[k], ny[k]);
        let z = t[6] * u + t[7] * v + t[8];
        let x = (t[0] * u + t[1] * v + t[2]) / z;
        let y = (t[3] * u + t[4] * v + t[5]) / z;
        let (p, q, r) = (d[0] * u + d[1] * v + d[2], d[3] * u + d[4] * v + d[5], d[6] * u + d[7] * v + d[8]);
        out[k] = (gx[k] * (p - x * r) + gy[k] * (q - y * r)) / z;
    }
}

/// The identity matrix, row-major.
pub const IDENTITY: [f32; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

/// The first factor of every plane at one pixel, scalar: `gt = Lᵀĝ` with
/// `ĝ = (gx, gy, −(gx x + gy y)) / Z`, `(X, Y, Z) = T (u, v, 1)`, `x = X/Z`, `y = Y/Z` (module
/// docs; the scalar references' one formula).
pub(crate) fn plane_factor_at(t: &[f32; 9], l: &[f32; 9], (u, v): (f32, f32), gx: f32, gy: f32) -> [f32; 3] {
    let z = t[6] * u + t[7] * v + t[8];
    let x = (t[0] * u + t[1] * v + t[2]) / z;
    let y = (t[3] * u + t[4] * v + t[5]) / z;
    let gh = [gx / z, gy / z, -(gx * x + gy * y) / z];
    core::array::from_fn(|a| l[a] * gh[0] + l[3 + a] * gh[1] + l[6 + a] * gh[2])
}

/// The most planes [`sd_planes`] writes (the SSMs' largest DOF).
pub const MAX_PLANES: usize = 8;

fn check_planes(out: &[f32], n: usize, stride: usize, gens: &[[f32; 9]], lens: &[usize]) {
    assert!(gens.len() <= MAX_PLANES, "sd_planes: at most {MAX_PLANES} planes");
    assert!(stride >= n, "sd_planes: the plane stride must be at least n");
    assert!(
        gens.is_empty() || out.len() >= (gens.len() - 1) * stride + n,
        "sd_planes: out must hold one plane of n values per generator, `stride` apart"
    );
    check(n, lens, "sd_planes");
}

/// Every steepest-descent plane of a projective warp `T` whose derivatives are
/// `∂T/∂p_j = L · gens[j] · B` (module docs), scalar reference: plane `j` of `out`, the
/// `n = gx.len()` values from `j * stride`, is `mask > 0 ? (Lᵀĝ)ᵀ gens[j] (B h(n)) : 0` with
/// `ĝ = (gx, gy, −(gx x + gy y)) / Z`, `(X, Y, Z) = T h(n)`, `x = X/Z`, `y = Y/Z`.
///
/// With `mean_with = Some(m)` each value is instead the mean `½ (plane + m)` with the value of
/// `m` at the same position (ESM's mean of the current and the template's pixel Jacobians, in
/// the same pass; masked points then hold `½ m`).
///
/// # Panics
/// If the slices differ in length, `stride < n`, `out` is shorter than `gens.len()` planes
/// `stride` apart, `mean_with` is shorter than `out`, or there are more than [`MAX_PLANES`]
/// generators.
#[allow(clippy::too_many_arguments)]
pub fn sd_planes_scalar(
    out: &mut [f32],
    stride: usize,
    gx: &[f32],
    gy: &[f32],
    nx: &[f32],
    ny: &[f32],
    t: &[f32; 9],
    l: &[f32; 9],
    b: &[f32; 9],
    gens: &[[f32; 9]],
    mask: &[f32],
    mean_with: Option<&[f32]>,
) {
    let n = gx.len();
    check_planes(out, n, stride, gens, &[gy.len(), nx.len(), ny.len(), mask.len()]);
    check_mean_with(mean_with, out.len());
    for k in 0..n {
        let mean = |j: usize, v: f32| mean_with.map_or(v, |m| 0.5 * (v + m[j * stride + k]));
        if mask[k] <= 0.0 {
            (0..gens.len()).for_each(|j| out[j * stride + k] = mean(j, 0.0));
            continue;
        }
        let (u, v) = (nx[k], ny[k]);
        let gt = plane_factor_at(t, l, (u, v), gx[k], gy[k]);
        let yv: [f32; 3] = core::array::from_fn(|a| b[3 * a] * u + b[3 * a + 1] * v + b[3 * a + 2]);
        for (j, g) in gens.iter().enumerate() {
            out[j * stride + k] = mean(j, (0..9).map(|e| g[e] * gt[e / 3] * yv[e % 3]).sum());
        }
    }
}

fn check_mean_with(mean_with: Option<&[f32]>, len: usize) {
    assert!(
        mean_with.is_none_or(|m| m.len() >= len),
        "sd_planes: mean_with must hold the planes at the same positions as out"
    );
}

dispatch! {
    /// Every steepest-descent plane in one pass (SIMD); same contract as [`sd_planes_scalar`].
    /// Each plane costs one product per non-zero entry of its generator.
    pub fn sd_planes / sd_planes_on(
        out: &mut [f32],
        stride: usize,
        gx: &[f32],
        gy: &[f32],
        nx: &[f32],
        ny: &[f32],
        t: &[f32; 9],
        l: &[f32; 9],
        b: &[f32; 9],
        gens: &[[f32; 9]],
        mask: &[f32],
        mean_with: Option<&[f32]>,
    ) = sd_planes_body, sd_planes_scalar;
}

/// What [`sd_planes`] reads per pixel, and its matrices splatted.
struct PlaneInputs<'a, F> {
    gx: &'a [f32],
    gy: &'a [f32],
    nx: &'a [f32],
    ny: &'a [f32],
    mask: &'a [f32],
    t: [F; 9],
    l: [F; 9],
    b: [F; 9],
}

/// The two factors of every plane at the pixels `k..k + LANES`: `gt = Lᵀĝ` and `yv = B h(n)`
/// (module docs), both 0 in masked lanes (outside the image, or NaN grid padding), so every
/// plane is exactly 0 there. The fourth entries are 0, for indices `& 3`.
#[inline(always)]
fn plane_factors<S: Simd>(s: S, p: &PlaneInputs<'_, S::F>, k: usize) -> ([S::F; 4], [S::F; 4]) {
    // Every input holds the same number of values (sliced by the caller).
    assert!(k + S::LANES <= p.mask.len());
    // SAFETY: k + LANES ≤ the length of each input (asserted; `sd_planes_body` slices them all
    // to n, and LLVM hoists the assertion out of the pixel loop).
    let ld = |v: &[f32]| unsafe { s.load_ptr(v.as_ptr().add(k)) };
    let zero = s.splat(0.0);
    let (u, v) = (ld(p.nx), ld(p.ny));
    let row = |m: &[S::F; 9], i: usize| s.mul_add(m[3 * i], u, s.mul_add(m[3 * i + 1], v, m[3 * i + 2]));
    let keep = s.gt(ld(p.mask), zero);
    let iz = s.recip(row(&p.t, 2));
    let (x, y) = (row(&p.t, 0) * iz, row(&p.t, 1) * iz);
    let (g0, g1) = (ld(p.gx) * iz, ld(p.gy) * iz);
    let g2 = zero - s.mul_add(g0, x, g1 * y);
    let l = &p.l;
    let gt = |a: usize| s.select(keep, s.mul_add(l[a], g0, s.mul_add(l[3 + a], g1, l[6 + a] * g2)), zero);
    let yv = |a: usize| s.select(keep, row(&p.b, a), zero);
    ([gt(0), gt(1), gt(2), zero], [yv(0), yv(1), yv(2), zero])
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn sd_planes_body<S: Simd>(
    s: S,
    out: &mut [f32],
    stride: usize,
    gx: &[f32],
    gy: &[f32],
    nx: &[f32],
    ny: &[f32],
    t: &[f32; 9],
    l: &[f32; 9],
    b: &[f32; 9],
    gens: &[[f32; 9]],
    mask: &[f32],
    mean_with: Option<&[f32]>,
) {
    let n = gx.len();
    check_planes(out, n, stride, gens, &[gy.len(), nx.len(), ny.len(), mask.len()]);
    check_mean_with(mean_with, out.len());
    let dof = gens.len();
    // The non-zero entries of each generator: (entry e = 3a + b, coefficient), plane by plane.
    let mut terms = [(0usize, 0.0f32); 9 * MAX_PLANES];
    let mut ends = [0usize; MAX_PLANES];
    let mut count = 0;
    for (j, g) in gens.iter().enumerate() {
        for (e, &c) in g.iter().enumerate() {
            if c != 0.0 {
                terms[count] = (e, c);
                count += 1;
            }
        }
        ends[j] = count;
    }
    // Whether every generator has exactly one entry: then `terms[j]` is plane j's, and the
    // plane is `c · gt[a] · yv[b]` for its entry `e = 3a + b`.
    let single = ends[..dof].iter().enumerate().all(|(j, &e)| e == j + 1);
    let one: [(usize, usize, S::F); MAX_PLANES] = core::array::from_fn(|j| {
        let (e, c) = terms[j];
        (e / 3, e % 3, s.splat(c))
    });
    // Each plane as its own slice of exactly `n` values, so a store needs one bounds check.
    let mut planes: [&mut [f32]; MAX_PLANES] = Default::default();
    for (p, chunk) in planes.iter_mut().zip(out.chunks_mut(stride)).take(dof) {
        *p = &mut chunk[..n];
    }
    let planes = &mut planes[..dof];
    // The planes of `mean_with` at the same positions, likewise.
    let mut means: [&[f32]; MAX_PLANES] = Default::default();
    if let Some(m) = mean_with {
        for (p, chunk) in means.iter_mut().zip(m.chunks(stride)).take(dof) {
            *p = &chunk[..n];
        }
    }
    let (gx, gy, nx, ny, mask) = (&gx[..n], &gy[..n], &nx[..n], &ny[..n], &mask[..n]);
    let body = n - n % S::LANES;
    let (tv, lv, bv) = (t.map(|v| s.splat(v)), l.map(|v| s.splat(v)), b.map(|v| s.splat(v)));
    let (zero, half) = (s.splat(0.0), s.splat(0.5));
    let inputs = PlaneInputs { gx, gy, nx, ny, mask, t: tv, l: lv, b: bv };
    let factors = |k: usize| plane_factors(s, &inputs, k);
    // Whether plane j's one entry is entry j (the homography's 8 and the affine's 6 generators
    // in this engine's parameterisation): then every index is known at compile time and the
    // factors stay in registers.
    let diagonal = single && (dof == 8 || dof == 6) && (0..dof).all(|j| terms[j].0 == j);
    // The planes' starts, for the single-entry loops' unchecked stores.
    let out: [*mut f32; MAX_PLANES] =
        core::array::from_fn(|j| planes.get_mut(j).map_or(core::ptr::null_mut(), |p| p.as_mut_ptr()));
    if diagonal {
        let coef: [f32; MAX_PLANES] = core::array::from_fn(|j| if j < dof { terms[j].1 } else { 0.0 });
        let means = mean_with.map(|_| means.map(<[f32]>::as_ptr));
        // SAFETY: the planes and mean planes hold n ≥ body values each (sliced above).
        unsafe {
            if dof == 8 {
                diagonal_planes::<S, 8>(s, &inputs, body, &coef, &out, means.as_ref());
            } else {
                diagonal_planes::<S, 6>(s, &inputs, body, &coef, &out, means.as_ref());
            }
        }
    }
    // Three loops, so that the common ones test nothing per plane.
    match (single, mean_with.is_some()) {
        // Written above.
        _ if diagonal => {}
        // One entry per generator (the homography, affine and translation SSMs).
        (true, false) => {
            let mut k = 0;
            while k < body {
                let (gt, yv) = factors(k);
                for (&o, &(a, b, c)) in out[..dof].iter().zip(&one) {
                    // SAFETY: k + LANES ≤ body ≤ n, the length of every plane.
                    unsafe { s.store_ptr(o.add(k), c * gt[a & 3] * yv[b & 3]) };
                }
                k += S::LANES;
            }
        }
        (true, true) => {
            let mut k = 0;
            while k < body {
                let (gt, yv) = factors(k);
                for ((&o, mean), &(a, b, c)) in out[..dof].iter().zip(&means).zip(&one) {
                    // SAFETY: k + LANES ≤ body ≤ n, the length of every plane and mean plane.
                    unsafe {
                        let m = s.load_ptr(mean.as_ptr().add(k));
                        s.store_ptr(o.add(k), half * s.mul_add(c * gt[a & 3], yv[b & 3], m));
                    }
                }
                k += S::LANES;
            }
        }
        (false, with_mean) => {
            for k in (0..body).step_by(S::LANES) {
                let (gt, yv) = factors(k);
                // The nine products, padded to 16 so that an entry index `& 15` needs no bounds
                // check.
                let o: [S::F; 16] = core::array::from_fn(|e| if e < 9 { gt[e / 3] * yv[e % 3] } else { zero });
                let mut start = 0;
                for ((plane, mean), &end) in planes.iter_mut().zip(&means).zip(&ends) {
                    let mut acc = zero;
                    for &(e, c) in &terms[start..end] {
                        acc = s.mul_add(s.splat(c), o[e & 15], acc);
                    }
                    let at = k..k + S::LANES;
                    let v = if with_mean { half * (acc + s.load(&mean[at.clone()])) } else { acc };
                    s.store(&mut plane[at], v);
                    start = end;
                }
            }
        }
    }
    // The tail: the reference on the remaining pixels, plane by plane.
    if body < n {
        let m = n - body;
        let (mut tail, mut tail_means) = ([0.0f32; MAX_PLANES * 16], [0.0f32; MAX_PLANES * 16]);
        if mean_with.is_some() {
            for (t, plane) in tail_means.chunks_exact_mut(m).zip(&means[..dof]) {
                t.copy_from_slice(&plane[body..]);
            }
        }
        sd_planes_scalar(
            &mut tail[..dof * m],
            m,
            &gx[body..],
            &gy[body..],
            &nx[body..],
            &ny[body..],
            t,
            l,
            b,
            gens,
            &mask[body..],
            mean_with.map(|_| &tail_means[..dof * m]),
        );
        for (plane, t) in planes.iter_mut().zip(tail.chunks_exact(m)) {
            plane[body..].copy_from_slice(t);
        }
    }
}

/// The first factor of every plane, `gt = Lᵀĝ` (module docs), at each pixel into `out`'s
/// three planes, scalar reference: `mask > 0 ? gt_a : 0` with `ĝ = (gx, gy, −(gx x + gy y)) / Z`,
/// `(X, Y, Z) = T h(n)` as in [`sd_planes_scalar`] (ESM's template factor for
/// [`crate::moments`], with `T = B` and `L = I`).
///
/// # Panics
/// If the slices differ in length.
#[allow(clippy::too_many_arguments)]
pub fn plane_factor_scalar(
    out: [&mut [f32]; 3],
    gx: &[f32],
    gy: &[f32],
    nx: &[f32],
    ny: &[f32],
    t: &[f32; 9],
    l: &[f32; 9],
    mask: &[f32],
) {
    let n = gx.len();
    check(n, &[out[0].len(), out[1].len(), out[2].len(), gy.len(), nx.len(), ny.len(), mask.len()], "plane_factor");
    let [o0, o1, o2] = out;
    for k in 0..n {
        let gt = if mask[k] > 0.0 { plane_factor_at(t, l, (nx[k], ny[k]), gx[k], gy[k]) } else { [0.0; 3] };
        (o0[k], o1[k], o2[k]) = (gt[0], gt[1], gt[2]);
    }
}

dispatch! {
    /// The planes' first factor (SIMD); same contract as [`plane_factor_scalar`].
    pub fn plane_factor / plane_factor_on(
        out: [&mut [f32]; 3],
        gx: &[f32],
        gy: &[f32],
        nx: &[f32],
        ny: &[f32],
        t: &[f32; 9],
        l: &[f32; 9],
        mask: &[f32],
    ) = plane_factor_body, plane_factor_scalar;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn plane_factor_body<S: Simd>(
    s: S,
    out: [&mut [f32]; 3],
    gx: &[f32],
    gy: &[f32],
    nx: &[f32],
    ny: &[f32],
    t: &[f32; 9],
    l: &[f32; 9],
    mask: &[f32],
) {
    let n = gx.len();
    check(n, &[out[0].len(), out[1].len(), out[2].len(), gy.len(), nx.len(), ny.len(), mask.len()], "plane_factor");
    let body = n - n % S::LANES;
    let (tv, lv) = (t.map(|v| s.splat(v)), l.map(|v| s.splat(v)));
    let inputs = PlaneInputs { gx, gy, nx, ny, mask, t: tv, l: lv, b: IDENTITY.map(|v| s.splat(v)) };
    let [o0, o1, o2] = out;
    for k in (0..body).step_by(S::LANES) {
        let (gt, _) = plane_factors(s, &inputs, k);
        s.store(&mut o0[k..], gt[0]);
        s.store(&mut o1[k..], gt[1]);
        s.store(&mut o2[k..], gt[2]);
    }
    let tail = [&mut o0[body..], &mut o1[body..], &mut o2[body..]];
    plane_factor_scalar(tail, &gx[body..], &gy[body..], &nx[body..], &ny[body..], t, l, &mask[body..]);
}

/// The planes of `D` generators whose entry `j` is plane `j`'s only one, coefficient `coef[j]`:
/// plane `j` is `coef[j] · gt[j / 3] · yv[j % 3]` (or its mean with `means[j]`), over the pixels
/// `0..body` (a multiple of the lanes).
///
/// # Safety
/// `out[j]` (and `means[j]`) must point to at least `body` values for `j < D`.
#[inline(always)]
unsafe fn diagonal_planes<S: Simd, const D: usize>(
    s: S,
    inputs: &PlaneInputs<'_, S::F>,
    body: usize,
    coef: &[f32; MAX_PLANES],
    out: &[*mut f32; MAX_PLANES],
    means: Option<&[*const f32; MAX_PLANES]>,
) {
    let c: [S::F; D] = core::array::from_fn(|j| s.splat(coef[j]));
    let half = s.splat(0.5);
    let mut k = 0;
    while k < body {
        let (gt, yv) = plane_factors(s, inputs, k);
        let cg: [S::F; 3] = [gt[0], gt[1], gt[2]];
        for j in 0..D {
            let v = c[j] * cg[j / 3] * yv[j % 3];
            // SAFETY: k + LANES ≤ body ≤ the planes' lengths (the caller's contract).
            unsafe {
                match means {
                    None => s.store_ptr(out[j].add(k), v),
                    Some(m) => s.store_ptr(out[j].add(k), half * (v + s.load_ptr(m[j].add(k)))),
                }
            }
        }
        k += S::LANES;
    }
}

/// IALK's approximate current gradient `∇I_0 (∂w/∂u)⁻¹` (scalar reference; module docs), for
/// the warp `g` of template-frame points `u = h⁻¹(b h(n))`. Where the spatial Jacobian is
/// singular, or `mask = 0`, the output is 0.
///
/// # Panics
/// If the slices differ in length.
#[allow(clippy::too_many_arguments)]
pub fn inverse_warp_gradient_scalar(
    out_x: &mut [f32],
    out_y: &mut [f32],
    gx: &[f32],
    gy: &[f32],
    nx: &[f32],
    ny: &[f32],
    b: &[f32; 9],
    g: &[f32; 9],
    mask: &[f32],
) {
    let n = out_x.len();
    check(n, &[out_y.len(), gx.len(), gy.len(), nx.len(), ny.len(), mask.len()], "inverse_warp_gradient");
    for k in 0..n {
        let (a, c) = (nx[k], ny[k]);
        let bz = b[6] * a + b[7] * c + b[8];
        let u = (b[0] * a + b[1] * c + b[2]) / bz;
        let v = (b[3] * a + b[4] * c + b[5]) / bz;
        let z = g[6] * u + g[7] * v + g[8];
        let wx = (g[0] * u + g[1] * v + g[2]) / z;
        let wy = (g[3] * u + g[4] * v + g[5]) / z;
        let (a00, a01) = ((g[0] - wx * g[6]) / z, (g[1] - wx * g[7]) / z);
        let (a10, a11) = ((g[3] - wy * g[6]) / z, (g[4] - wy * g[7]) / z);
        let det = a00 * a11 - a01 * a10;
        if mask[k] <= 0.0 || det == 0.0 || !det.is_finite() {
            out_x[k] = 0.0;
            out_y[k] = 0.0;
            continue;
        }
        out_x[k] = (gx[k] * a11 - gy[k] * a10) / det;
        out_y[k] = (gy[k] * a00 - gx[k] * a01) / det;
    }
}

dispatch! {
    /// IALK's approximate current gradient (SIMD); same contract as
    /// [`inverse_warp_gradient_scalar`].
    pub fn inverse_warp_gradient / inverse_warp_gradient_on(
        out_x: &mut [f32],
        out_y: &mut [f32],
        gx: &[f32],
        gy: &[f32],
        nx: &[f32],
        ny: &[f32],
        b: &[f32; 9],
        g: &[f32; 9],
        mask: &[f32],
    ) = inverse_warp_gradient_body, inverse_warp_gradient_scalar;
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn inverse_warp_gradient_body<S: Simd>(
    s: S,
    out_x: &mut [f32],
    out_y: &mut [f32],
    gx: &[f32],
    gy: &[f32],
    nx: &[f32],
    ny: &[f32],
    b: &[f32; 9],
    g: &[f32; 9],
    mask: &[f32],
) {
    let n = out_x.len();
    check(n, &[out_y.len(), gx.len(), gy.len(), nx.len(), ny.len(), mask.len()], "inverse_warp_gradient");
    let body = n - n % S::LANES;
    let (bv, gv) = (b.map(|v| s.splat(v)), g.map(|v| s.splat(v)));
    let (zero, inf) = (s.splat(0.0), s.splat(f32::INFINITY));
    for k in (0..body).step_by(S::LANES) {
        let (a, c) = (s.load(&nx[k..]), s.load(&ny[k..]));
        let bz = bv[6] * a + bv[7] * c + bv[8];
        let u = (bv[0] * a + bv[1] * c + bv[2]) / bz;
        let v = (bv[3] * a + bv[4] * c + bv[5]) / bz;
        let z = gv[6] * u + gv[7] * v + gv[8];
        let wx = (gv[0] * u + gv[1] * v + gv[2]) / z;
        let wy = (gv[3] * u + gv[4] * v + gv[5]) / z;
        let (a00, a01) = ((gv[0] - wx * gv[6]) / z, (gv[1] - wx * gv[7]) / z);
        let (a10, a11) = ((gv[3] - wy * gv[6]) / z, (gv[4] - wy * gv[7]) / z);
        let det = a00 * a11 - a01 * a10;
        let (x, y) = (s.load(&gx[k..]), s.load(&gy[k..]));
        let (ox, oy) = ((x * a11 - y * a10) / det, (y * a00 - x * a01) / det);
        // NaN (singular or padding) fails `abs < ∞`, as does an infinite quotient.
        let ad = s.abs(det);
        let keep = s.gt(s.load(&mask[k..]), zero) & s.gt(inf, ad) & s.gt(ad, zero);
        s.store(&mut out_x[k..], s.select(keep, ox, zero));
        s.store(&mut out_y[k..], s.select(keep, oy, zero));
    }
    inverse_warp_gradient_scalar(
        &mut out_x[body..],
        &mut out_y[body..],
        &gx[body..],
        &gy[body..],
        &nx[body..],
        &ny[body..],
        b,
        g,
        &mask[body..],
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    /// Masks with zeros, and NaN grid points where the mask is 0 (the engine's padding).
    fn inputs(rng: &mut Rng, n: usize) -> [Vec<f32>; 5] {
        let mask: Vec<f32> = (0..n).map(|k| (k % 5 != 3) as u8 as f32).collect();
        let mut nx = uniform_vec(rng, n, -0.5, 0.5);
        let ny = uniform_vec(rng, n, -0.5, 0.5);
        nx.iter_mut().skip(3).step_by(10).for_each(|x| *x = f32::NAN);
        [uniform_vec(rng, n, -50.0, 50.0), uniform_vec(rng, n, -50.0, 50.0), nx, ny, mask]
    }

    #[test]
    fn sd_projective_matches_central_differences() {
        let mut rng = rng(90);
        for &n in TEST_LENGTHS {
            let [gx, gy, nx, ny, mask] = inputs(&mut rng, n);
            let (t, d) = (near_identity(&mut rng, 0.2), near_identity(&mut rng, 0.2));
            let mut b = vec![9.0; n];
            sd_projective_scalar(&mut b, &gx, &gy, &nx, &ny, &t, &d, &mask);
            for k in 0..n {
                if mask[k] == 0.0 {
                    assert_eq!(b[k], 0.0);
                    continue;
                }
                // The derivative of x(e) = h(T + e D) at e = 0, in f64.
                let h = 1e-4f64;
                let at = |e: f64| {
                    let m: Vec<f64> = (0..9).map(|i| t[i] as f64 + e * d[i] as f64).collect();
                    let (u, v) = (nx[k] as f64, ny[k] as f64);
                    let z = m[6] * u + m[7] * v + m[8];
                    ((m[0] * u + m[1] * v + m[2]) / z, (m[3] * u + m[4] * v + m[5]) / z)
                };
                let ((xp, yp), (xm, ym)) = (at(h), at(-h));
                let fd = gx[k] as f64 * (xp - xm) / (2.0 * h) + gy[k] as f64 * (yp - ym) / (2.0 * h);
                assert!((fd - b[k] as f64).abs() <= 1e-3 * (fd.abs() + 1.0), "fd {fd} vs {}", b[k]);
            }
        }
    }

    #[test]
    fn inverse_warp_gradient_matches_scalar_reference_and_inverts_the_jacobian() {
        let mut rng = rng(91);
        for (isa, &n) in paths_and_lengths() {
            let [gx, gy, nx, ny, mask] = inputs(&mut rng, n);
            let (b, g) = (near_identity(&mut rng, 0.2), near_identity(&mut rng, 0.1));
            let (mut ax, mut ay, mut bx, mut by) = (vec![9.0; n], vec![9.0; n], vec![9.0; n], vec![9.0; n]);
            inverse_warp_gradient_on(isa, &mut ax, &mut ay, &gx, &gy, &nx, &ny, &b, &g, &mask);
            inverse_warp_gradient_scalar(&mut bx, &mut by, &gx, &gy, &nx, &ny, &b, &g, &mask);
            assert_close_slices(&ax, &bx, 1e-4, "inverse_warp_gradient x");
            assert_close_slices(&ay, &by, 1e-4, "inverse_warp_gradient y");
            // (out · ∂w/∂u) = ∇I_0, with ∂w/∂u by central differences in f64.
            for k in (0..n).filter(|&k| mask[k] > 0.0) {
                let (p, q) = (nx[k] as f64, ny[k] as f64);
                let bz = b[6] as f64 * p + b[7] as f64 * q + b[8] as f64;
                let u = (b[0] as f64 * p + b[1] as f64 * q + b[2] as f64) / bz;
                let v = (b[3] as f64 * p + b[4] as f64 * q + b[5] as f64) / bz;
                let w = |u: f64, v: f64| {
                    let gg: Vec<f64> = g.iter().map(|&x| x as f64).collect();
                    let z = gg[6] * u + gg[7] * v + gg[8];
                    ((gg[0] * u + gg[1] * v + gg[2]) / z, (gg[3] * u + gg[4] * v + gg[5]) / z)
                };
                let h = 1e-5;
                let ((xu, yu), (xu2, yu2)) = (w(u + h, v), w(u - h, v));
                let ((xv, yv), (xv2, yv2)) = (w(u, v + h), w(u, v - h));
                let j =
                    [(xu - xu2) / (2.0 * h), (xv - xv2) / (2.0 * h), (yu - yu2) / (2.0 * h), (yv - yv2) / (2.0 * h)];
                let (ox, oy) = (bx[k] as f64, by[k] as f64);
                let back = (ox * j[0] + oy * j[2], ox * j[1] + oy * j[3]);
                let scale = (gx[k].abs() + gy[k].abs()) as f64 + 1.0;
                assert!((back.0 - gx[k] as f64).abs() < 1e-3 * scale, "x: {} vs {}", back.0, gx[k]);
                assert!((back.1 - gy[k] as f64).abs() < 1e-3 * scale, "y: {} vs {}", back.1, gy[k]);
            }
        }
    }

    /// Every path against the reference, and the reference against `sd_planes_scalar`: a
    /// generator with one entry `e = 3a + c` gives the plane `gt_a yv_c`.
    #[test]
    fn plane_factor_matches_scalar_reference_and_the_planes() {
        let mut rng = rng(93);
        for (isa, &n) in paths_and_lengths() {
            let [gx, gy, nx, ny, mask] = inputs(&mut rng, n);
            let (t, l) = (near_identity(&mut rng, 0.2), near_identity(&mut rng, 0.2));
            let (mut a, mut b) =
                ([vec![9.0; n], vec![9.0; n], vec![9.0; n]], [vec![0.0; n], vec![0.0; n], vec![0.0; n]]);
            let [a0, a1, a2] = &mut a;
            plane_factor_on(isa, [a0, a1, a2], &gx, &gy, &nx, &ny, &t, &l, &mask);
            let [b0, b1, b2] = &mut b;
            plane_factor_scalar([b0, b1, b2], &gx, &gy, &nx, &ny, &t, &l, &mask);
            for q in 0..3 {
                assert_close_slices(&a[q], &b[q], 1e-4, &format!("plane_factor ({isa}) [{q}]"));
            }
            // gt_a · yv_c with yv = I h(n) = (u, v, 1), for e = 3a + 2 (yv_c = 1).
            let gens: Vec<[f32; 9]> = (0..3).map(|a| core::array::from_fn(|e| (e == 3 * a + 2) as u8 as f32)).collect();
            let mut planes = vec![0.0; 3 * n];
            sd_planes_scalar(&mut planes, n, &gx, &gy, &nx, &ny, &t, &l, &IDENTITY, &gens, &mask, None);
            for q in 0..3 {
                assert_close_slices(
                    &b[q],
                    &planes[q * n..(q + 1) * n],
                    1e-6,
                    &format!("plane_factor vs sd_planes [{q}]"),
                );
            }
        }
    }

    #[test]
    fn sd_planes_match_scalar_reference_and_one_sd_projective_per_plane() {
        let mut rng = rng(92);
        for (isa, &n) in paths_and_lengths() {
            let [gx, gy, nx, ny, mask] = inputs(&mut rng, n);
            let (l, bm) = (near_identity(&mut rng, 0.2), near_identity(&mut rng, 0.2));
            // T = L B (FCLK at the identity), generators: the homography's 8 plus a dense one.
            let mul = |a: &[f32; 9], c: &[f32; 9]| -> [f32; 9] {
                core::array::from_fn(|e| (0..3).map(|q| a[3 * (e / 3) + q] * c[3 * q + e % 3]).sum())
            };
            let t = mul(&l, &bm);
            // Single-entry generators (the fast path), then with a dense one (the general path).
            let mut gens: Vec<[f32; 9]> =
                (0..8).map(|j| core::array::from_fn(|e| if e == j { 0.5 + j as f32 } else { 0.0 })).collect();
            if n % 2 == 1 {
                gens[7] = near_identity(&mut rng, 0.5);
            }
            let planes = gens.len();
            // Planes `st = n + 5` apart; the gaps must stay untouched.
            let st = n + 5;
            let (mut a, mut b) = (vec![9.0; planes * st], vec![9.0; planes * st]);
            sd_planes_on(isa, &mut a, st, &gx, &gy, &nx, &ny, &t, &l, &bm, &gens, &mask, None);
            sd_planes_scalar(&mut b, st, &gx, &gy, &nx, &ny, &t, &l, &bm, &gens, &mask, None);
            assert!((0..planes).all(|j| a[j * st + n..j * st + st].iter().all(|&v| v == 9.0)), "gap written");
            // The mean with other planes (ESM), against the mean of the planes just computed.
            let other = uniform_vec(&mut rng, planes * st, -5.0, 5.0);
            let mut m = vec![9.0; planes * st];
            sd_planes_on(isa, &mut m, st, &gx, &gy, &nx, &ny, &t, &l, &bm, &gens, &mask, Some(&other));
            for j in 0..planes {
                for k in 0..st {
                    let i = j * st + k;
                    let want = if k < n { 0.5 * (a[i] + other[i]) } else { 9.0 };
                    assert!((m[i] - want).abs() <= 1e-5 * (want.abs() + 1.0), "sd_planes mean ({isa}) [{j}][{k}]");
                }
            }
            for (j, g) in gens.iter().enumerate() {
                // The same plane by the one-plane kernel, with D = L G B.
                let d = mul(&mul(&l, g), &bm);
                let mut c = vec![0.0; n];
                sd_projective_scalar(&mut c, &gx, &gy, &nx, &ny, &t, &d, &mask);
                for k in 0..n {
                    let (x, y, z) = (a[j * st + k], b[j * st + k], c[k]);
                    let scale = z.abs() + 1.0;
                    assert!((x - y).abs() <= 1e-4 * scale, "sd_planes ({isa}) [{j}][{k}]: {x} vs {y}");
                    assert!((y - z).abs() <= 1e-4 * scale, "sd_planes reference [{j}][{k}]: {y} vs sd_projective {z}");
                }
            }
        }
    }
}
