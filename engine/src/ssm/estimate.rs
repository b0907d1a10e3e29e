//! Estimating an SSM warp from point correspondences (thesis §4.2.2, §7.3.2; MTF's
//! `estimateWarpFromPts`, adapted from OpenCV's `findHomography`):
//!
//! * [`fit`]: least squares for every SSM (normalised DLT for the 8-DOF models);
//! * [`fit_robust`]: RANSAC (reprojection threshold, maximum and adaptive iteration count) or
//!   LMS (least median of squares, OpenCV's LMEDS), over random minimal subsets of
//!   [`SsmKind::min_points`] points, followed by a least-squares refit on the inliers and, for
//!   the projective models, a Levenberg-Marquardt refinement of the reprojection error
//!   (spec `search-methods.md` §5.2).
use glam::{DMat3, DVec2};

use super::SsmKind;
use crate::error::{Error, Result};
use crate::geometry::{
    homography_from_4, homography_from_points, lstsq, mat3_from_rows, point_normalizer as normalizer, project,
};
use crate::rng::{below, Rng};

fn degenerate(msg: impl Into<String>) -> Error {
    Error::DegeneratePoints(msg.into())
}

/// The least-squares warp `G` of kind `kind` with `h⁻¹(G src_i) ≈ dst_i`. Needs at least
/// [`SsmKind::min_points`] finite correspondences in general position. Allocates nothing.
pub fn fit(kind: SsmKind, src: &[DVec2], dst: &[DVec2]) -> Result<DMat3> {
    if src.len() != dst.len() {
        return Err(degenerate(format!("{} source and {} target points", src.len(), dst.len())));
    }
    if src.len() < kind.min_points() {
        return Err(degenerate(format!("{kind} needs at least {} points, got {}", kind.min_points(), src.len())));
    }
    if src.iter().chain(dst).any(|p| !p.is_finite()) {
        return Err(degenerate("a point is not finite"));
    }
    let g = match kind {
        SsmKind::Homography | SsmKind::Sl3 | SsmKind::Cbh => {
            match (<&[DVec2; 4]>::try_from(src), <&[DVec2; 4]>::try_from(dst)) {
                // A minimal subset: the closed form.
                (Ok(s4), Ok(d4)) => homography_from_4(s4, d4)?,
                _ => homography_from_points(src, dst)?,
            }
        }
        _ => {
            // One similarity for both sets keeps every low-DOF family closed: T G T⁻¹ is of the
            // same kind as G.
            let t = normalizer(src.iter().chain(dst).copied())?;
            t.inverse() * fit_low_dof(kind, &t, src, dst)? * t
        }
    };
    if !g.is_finite()
        || g.determinant().abs() < 1e-12 * g.abs().to_cols_array().iter().fold(0.0f64, |m, v| m.max(*v)).powi(3)
    {
        return Err(degenerate(format!("the {kind} fit is singular")));
    }
    Ok(g * (1.0 / g.z_axis.z))
}

/// The low-DOF fit in the frame of the normaliser `t` (applied to both point sets here).
fn fit_low_dof(kind: SsmKind, t: &DMat3, src: &[DVec2], dst: &[DVec2]) -> Result<DMat3> {
    let n = src.len() as f64;
    let pairs = || src.iter().zip(dst).map(|(a, b)| (project(t, *a), project(t, *b)));
    let m = match kind {
        SsmKind::Translation => {
            let t = pairs().map(|(a, b)| b - a).sum::<DVec2>() / n;
            [1.0, 0.0, t.x, 0.0, 1.0, t.y]
        }
        SsmKind::Ist => {
            let rows = pairs().flat_map(|(a, b)| [([a.x, 1.0, 0.0], b.x), ([a.y, 0.0, 1.0], b.y)]);
            let [k, tx, ty] = lstsq(rows)?;
            [k, 0.0, tx, 0.0, k, ty]
        }
        SsmKind::Ast => {
            let [kx, tx] = lstsq(pairs().map(|(a, b)| ([a.x, 1.0], b.x)))?;
            let [ky, ty] = lstsq(pairs().map(|(a, b)| ([a.y, 1.0], b.y)))?;
            [kx, 0.0, tx, 0.0, ky, ty]
        }
        SsmKind::Similitude | SsmKind::Isometry => {
            let rows = pairs().flat_map(|(p, q)| [([p.x, -p.y, 1.0, 0.0], q.x), ([p.y, p.x, 0.0, 1.0], q.y)]);
            let [a, b, tx, ty] = lstsq(rows)?;
            if kind == SsmKind::Similitude {
                [a, -b, tx, b, a, ty]
            } else {
                // Isometry: the similitude's rotation, scale dropped; translation refitted.
                let (sn, cs) = b.atan2(a).sin_cos();
                let rot = |p: DVec2| DVec2::new(cs * p.x - sn * p.y, sn * p.x + cs * p.y);
                let t = pairs().map(|(p, q)| q - rot(p)).sum::<DVec2>() / n;
                [cs, -sn, t.x, sn, cs, t.y]
            }
        }
        SsmKind::Affine => {
            let x = lstsq(pairs().map(|(a, b)| ([a.x, a.y, 1.0], b.x)))?;
            let y = lstsq(pairs().map(|(a, b)| ([a.x, a.y, 1.0], b.y)))?;
            [x[0], x[1], x[2], y[0], y[1], y[2]]
        }
        SsmKind::Homography | SsmKind::Sl3 | SsmKind::Cbh => unreachable!(),
    };
    Ok(mat3_from_rows([m[0], m[1], m[2], m[3], m[4], m[5], 0.0, 0.0, 1.0]))
}

/// Which robust estimator [`fit_robust`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RobustMethod {
    /// Maximise the number of points within the reprojection threshold.
    Ransac,
    /// Least median of squares (the thesis's LMS, OpenCV's LMEDS): minimise the median squared
    /// reprojection error; needs ≥ 50 % inliers and no threshold. The inliers are then the
    /// points within `σ = 2.5 · 1.4826 · (1 + 5/(n − m)) · √median` (at least 0.001 px).
    Lms,
    /// Plain least squares on all points.
    LeastSquares,
}

impl RobustMethod {
    /// Every estimator.
    pub const ALL: [RobustMethod; 3] = [RobustMethod::Ransac, RobustMethod::Lms, RobustMethod::LeastSquares];

    /// The name in tracker specs (`est=`).
    pub const fn name(self) -> &'static str {
        match self {
            RobustMethod::Ransac => "ransac",
            RobustMethod::Lms => "lms",
            RobustMethod::LeastSquares => "ls",
        }
    }
}

impl std::fmt::Display for RobustMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for RobustMethod {
    type Err = String;

    /// `ransac`, `lms` (or `lmeds`: the same estimator) and `ls` (or `least-squares`).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "ransac" => Ok(RobustMethod::Ransac),
            "lms" | "lmeds" => Ok(RobustMethod::Lms),
            "ls" | "least-squares" | "lstsq" => Ok(RobustMethod::LeastSquares),
            o => Err(format!("unknown estimator '{o}' (expected ransac, lms, lmeds or ls)")),
        }
    }
}

/// Parameters of [`fit_robust`] (defaults: thesis §8.3 and MTF's `est_*`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustParams {
    /// The estimator.
    pub method: RobustMethod,
    /// RANSAC inlier threshold on the reprojection error, pixels (default 5).
    pub threshold: f64,
    /// Maximum number of minimal subsets (default 1000).
    pub max_iters: usize,
    /// Confidence of the adaptive iteration count (default 0.995).
    pub confidence: f64,
    /// Tries to draw a non-degenerate minimal subset (default 300).
    pub max_subset_attempts: usize,
    /// Refine a projective warp on the inliers by Levenberg-Marquardt on the reprojection
    /// error, at most 10 iterations, ending when a step gains less than 1e-10 of the cost
    /// (MTF's `est_refine`, default on). The lower-DOF least-squares fits already minimise it
    /// (they are linear in their parameters), so it only acts on the homography family.
    pub refine: bool,
}

impl Default for RobustParams {
    fn default() -> Self {
        Self {
            method: RobustMethod::Ransac,
            threshold: 5.0,
            max_iters: 1000,
            confidence: 0.995,
            max_subset_attempts: 300,
            refine: true,
        }
    }
}

/// A robust fit.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustFit {
    /// The warp, refitted by least squares on the inliers.
    pub warp: DMat3,
    /// `inliers[i]`: whether correspondence `i` agrees with the warp.
    pub inliers: Vec<bool>,
    /// Minimal subsets tried.
    pub iterations: usize,
}

/// Reusable buffers of [`fit_robust_into`], so that a tracker's per-frame fit allocates nothing
/// once they have grown to its point count.
#[derive(Clone, Debug, Default)]
pub struct RobustScratch {
    r2: Vec<f64>,
    src: Vec<DVec2>,
    dst: Vec<DVec2>,
    /// The refinement's normalised correspondences.
    pairs: Vec<(DVec2, DVec2)>,
}

/// `log(1 − conf) / log(1 − w^m)`, the subsets needed to draw an all-inlier one with
/// confidence `conf` when a fraction `w` of points are inliers.
fn needed_iterations(conf: f64, w: f64, m: usize, max: usize) -> usize {
    let good = w.powi(m as i32);
    if good >= 1.0 {
        return 1;
    }
    if good <= 0.0 {
        return max;
    }
    let n = ((1.0 - conf).ln() / (1.0 - good).ln()).ceil();
    if n.is_finite() {
        (n as usize).clamp(1, max)
    } else {
        max
    }
}

fn collinear(a: DVec2, b: DVec2, c: DVec2) -> bool {
    let scale = (b - a).length_squared().max((c - a).length_squared());
    (b - a).perp_dot(c - a).abs() <= 1e-9 * scale.max(f64::MIN_POSITIVE)
}

fn subset_ok(pts: &[DVec2], idx: &[usize]) -> bool {
    for i in 0..idx.len() {
        for j in i + 1..idx.len() {
            if pts[idx[i]].distance_squared(pts[idx[j]]) < 1e-18 {
                return false;
            }
            for k in j + 1..idx.len() {
                if collinear(pts[idx[i]], pts[idx[j]], pts[idx[k]]) {
                    return false;
                }
            }
        }
    }
    true
}

/// Robust fit of `kind` to `src → dst` with `params`, drawing subsets from `rng`.
pub fn fit_robust(
    kind: SsmKind,
    src: &[DVec2],
    dst: &[DVec2],
    params: &RobustParams,
    rng: &mut Rng,
) -> Result<RobustFit> {
    let mut inliers = vec![false; src.len()];
    let (warp, iterations) = fit_robust_into(kind, src, dst, params, rng, &mut RobustScratch::default(), &mut inliers)?;
    Ok(RobustFit { warp, inliers, iterations })
}

/// [`fit_robust`] with caller-owned buffers: the inlier mask goes to `inliers` (one per
/// correspondence); returns the warp and the number of minimal subsets tried. Nothing is
/// allocated once `scratch` has grown to the point count.
pub fn fit_robust_into(
    kind: SsmKind,
    src: &[DVec2],
    dst: &[DVec2],
    params: &RobustParams,
    rng: &mut Rng,
    scratch: &mut RobustScratch,
    inliers: &mut [bool],
) -> Result<(DMat3, usize)> {
    let n = src.len();
    let m = kind.min_points();
    if inliers.len() != n {
        return Err(degenerate(format!("{n} correspondences and {} inlier flags", inliers.len())));
    }
    if params.method == RobustMethod::LeastSquares {
        let mut warp = fit(kind, src, dst)?;
        inliers.fill(true);
        if params.refine {
            warp = refine(kind, &warp, src, dst, &mut scratch.pairs);
        }
        return Ok((warp, 0));
    }
    if dst.len() != n || n < m || src.iter().chain(dst).any(|p| !p.is_finite()) {
        return Err(degenerate(format!(
            "{kind} needs at least {m} finite correspondences, got {n} source and {} target points",
            dst.len()
        )));
    }
    let residual2 = |g: &DMat3, i: usize| project(g, src[i]).distance_squared(dst[i]);
    let RobustScratch { r2, src: s_in, dst: d_in, pairs } = scratch;
    r2.resize(n, 0.0);
    let mut best: Option<(DMat3, f64)> = None; // (model, score: inliers for RANSAC, −median for LMS)
    let mut limit = match params.method {
        RobustMethod::Lms => needed_iterations(params.confidence, 0.55, m, params.max_iters).max(3),
        _ => params.max_iters,
    };
    let mut idx = [0usize; 4];
    let idx = &mut idx[..m];
    let mut iterations = 0;
    while iterations < limit {
        iterations += 1;
        let mut drawn = false;
        for _ in 0..params.max_subset_attempts {
            for k in 0..m {
                loop {
                    let c = below(rng, n);
                    if !idx[..k].contains(&c) {
                        idx[k] = c;
                        break;
                    }
                }
            }
            if subset_ok(src, idx) && subset_ok(dst, idx) {
                drawn = true;
                break;
            }
        }
        if !drawn {
            break;
        }
        let (mut s, mut d) = ([DVec2::ZERO; 4], [DVec2::ZERO; 4]);
        for (k, &i) in idx.iter().enumerate() {
            (s[k], d[k]) = (src[i], dst[i]);
        }
        let Ok(g) = fit(kind, &s[..m], &d[..m]) else { continue };
        (0..n).for_each(|i| r2[i] = residual2(&g, i));
        let score = match params.method {
            RobustMethod::Ransac => r2.iter().filter(|&&r| r <= params.threshold * params.threshold).count() as f64,
            // (The residuals are recomputed for each subset, so the selection may reorder them.)
            _ => -median(r2),
        };
        if best.is_none_or(|(_, b)| score > b) {
            best = Some((g, score));
            if params.method == RobustMethod::Ransac {
                limit = needed_iterations(params.confidence, score / n as f64, m, params.max_iters);
            }
        }
    }
    let (g, score) = best.ok_or_else(|| degenerate("no non-degenerate minimal subset could be drawn"))?;
    let thresh2 = match params.method {
        RobustMethod::Ransac => params.threshold * params.threshold,
        _ => {
            let sigma = (2.5 * 1.4826 * (1.0 + 5.0 / (n.saturating_sub(m).max(1)) as f64) * (-score).sqrt()).max(0.001);
            sigma * sigma
        }
    };
    let mark = |g: &DMat3, inliers: &mut [bool], s_in: &mut Vec<DVec2>, d_in: &mut Vec<DVec2>| {
        s_in.clear();
        d_in.clear();
        for i in 0..n {
            inliers[i] = residual2(g, i) <= thresh2;
            if inliers[i] {
                s_in.push(src[i]);
                d_in.push(dst[i]);
            }
        }
    };
    mark(&g, inliers, s_in, d_in);
    let mut warp = fit(kind, s_in, d_in).unwrap_or(g);
    if params.refine {
        warp = refine(kind, &warp, s_in, d_in, pairs);
    }
    if params.method == RobustMethod::Ransac {
        // The refitted model's inliers (it fits all of them, not one minimal subset).
        mark(&warp, inliers, s_in, d_in);
    }
    Ok((warp, iterations))
}

fn median(v: &mut [f64]) -> f64 {
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Levenberg-Marquardt on `Σ ‖h⁻¹(G src_i) − dst_i‖²` over the 8 entries of a projective `G`
/// (`G₂₂ = 1`), in Hartley-normalised coordinates, with the stopping rule of
/// [`RobustParams::refine`]; `g` itself for the other kinds and whenever no step lowers the
/// error. `pairs` holds the normalised correspondences.
fn refine(kind: SsmKind, g: &DMat3, src: &[DVec2], dst: &[DVec2], pairs: &mut Vec<(DVec2, DVec2)>) -> DMat3 {
    if !matches!(kind, SsmKind::Homography | SsmKind::Sl3 | SsmKind::Cbh) || src.len() <= 4 {
        return *g;
    }
    let (Ok(ts), Ok(td)) = (normalizer(src.iter().copied()), normalizer(dst.iter().copied())) else {
        return *g;
    };
    let hn = td * *g * ts.inverse();
    let hn = hn * (1.0 / hn.z_axis.z);
    let r = hn.transpose().to_cols_array(); // row-major
    let mut h = [r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7]];
    pairs.clear();
    pairs.extend(src.iter().zip(dst).map(|(a, b)| (project(&ts, *a), project(&td, *b))));
    let pairs = &pairs[..];
    let cost = |h: &[f64; 8]| -> f64 {
        pairs
            .iter()
            .map(|(p, q)| {
                let w = h[6] * p.x + h[7] * p.y + 1.0;
                let u = (h[0] * p.x + h[1] * p.y + h[2]) / w;
                let v = (h[3] * p.x + h[4] * p.y + h[5]) / w;
                (u - q.x).powi(2) + (v - q.y).powi(2)
            })
            .sum()
    };
    let mut f = cost(&h);
    let mut lambda = 1e-3;
    for _ in 0..10 {
        let (mut jtj, mut jtr) = ([0.0f64; 64], [0.0f64; 8]);
        for (p, q) in pairs {
            let w = h[6] * p.x + h[7] * p.y + 1.0;
            let u = (h[0] * p.x + h[1] * p.y + h[2]) / w;
            let v = (h[3] * p.x + h[4] * p.y + h[5]) / w;
            let ju = [p.x / w, p.y / w, 1.0 / w, 0.0, 0.0, 0.0, -u * p.x / w, -u * p.y / w];
            let jv = [0.0, 0.0, 0.0, p.x / w, p.y / w, 1.0 / w, -v * p.x / w, -v * p.y / w];
            let (eu, ev) = (u - q.x, v - q.y);
            for i in 0..8 {
                jtr[i] += ju[i] * eu + jv[i] * ev;
                // The upper triangle; the lower is its mirror.
                for j in i..8 {
                    jtj[i * 8 + j] += ju[i] * ju[j] + jv[i] * jv[j];
                }
            }
        }
        for i in 0..8 {
            for j in 0..i {
                jtj[i * 8 + j] = jtj[j * 8 + i];
            }
        }
        let (mut improved, mut converged) = (false, false);
        for _ in 0..8 {
            let mut a = jtj;
            (0..8).for_each(|i| a[i * 8 + i] *= 1.0 + lambda);
            let mut step = jtr;
            if !crate::geometry::solve_in_place(&mut a, &mut step, 8) {
                lambda *= 10.0;
                continue;
            }
            let trial: [f64; 8] = std::array::from_fn(|i| h[i] - step[i]);
            let ft = cost(&trial);
            if ft.is_finite() && ft < f {
                // Converged when a step gains less than 1e-10 of the cost: Gauss-Newton's
                // next one would gain about its square (the later steps measured 1e-15).
                converged = f - ft <= 1e-10 * f;
                (h, f) = (trial, ft);
                lambda = (lambda / 10.0).max(1e-12);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved || converged {
            break;
        }
    }
    let out = td.inverse() * mat3_from_rows([h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0]) * ts;
    if out.is_finite() && out.z_axis.z != 0.0 {
        out * (1.0 / out.z_axis.z)
    } else {
        *g
    }
}
