//! Estimating an SSM warp from point correspondences (thesis §4.2.2, §7.3.2; MTF's
//! `estimateWarpFromPts`, adapted from OpenCV's `findHomography`):
//!
//! * [`fit`]: least squares for every SSM (normalised DLT for the 8-DOF models);
//! * [`fit_robust`]: RANSAC (reprojection threshold, maximum and adaptive iteration count) or
//!   LMedS (least median of squares), over random minimal subsets of
//!   [`SsmKind::min_points`] points, followed by a least-squares refit on the inliers.
use glam::{DMat3, DVec2};

use super::SsmKind;
use crate::error::{Error, Result};
use crate::geometry::{homography_from_points, lstsq, mat3_from_rows, point_normalizer as normalizer, project};
use crate::rng::{below, Rng};

fn degenerate(msg: impl Into<String>) -> Error {
    Error::DegeneratePoints(msg.into())
}

/// The least-squares warp `G` of kind `kind` with `h⁻¹(G src_i) ≈ dst_i`. Needs at least
/// [`SsmKind::min_points`] finite correspondences in general position.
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
        SsmKind::Homography | SsmKind::Sl3 | SsmKind::Cbh => homography_from_points(src, dst)?,
        _ => {
            // One similarity for both sets keeps every low-DOF family closed: T G T⁻¹ is of the
            // same kind as G.
            let all: Vec<DVec2> = src.iter().chain(dst).copied().collect();
            let t = normalizer(&all)?;
            let s: Vec<DVec2> = src.iter().map(|p| project(&t, *p)).collect();
            let d: Vec<DVec2> = dst.iter().map(|p| project(&t, *p)).collect();
            t.inverse() * fit_low_dof(kind, &s, &d)? * t
        }
    };
    if !g.is_finite()
        || g.determinant().abs() < 1e-12 * g.abs().to_cols_array().iter().fold(0.0f64, |m, v| m.max(*v)).powi(3)
    {
        return Err(degenerate(format!("the {kind} fit is singular")));
    }
    Ok(g * (1.0 / g.z_axis.z))
}

fn fit_low_dof(kind: SsmKind, s: &[DVec2], d: &[DVec2]) -> Result<DMat3> {
    let n = s.len() as f64;
    let m = match kind {
        SsmKind::Translation => {
            let t = d.iter().zip(s).map(|(a, b)| *a - *b).sum::<DVec2>() / n;
            [1.0, 0.0, t.x, 0.0, 1.0, t.y]
        }
        SsmKind::Ist => {
            let rows: Vec<([f64; 3], f64)> =
                s.iter().zip(d).flat_map(|(a, b)| [([a.x, 1.0, 0.0], b.x), ([a.y, 0.0, 1.0], b.y)]).collect();
            let [k, tx, ty] = lstsq(&rows)?;
            [k, 0.0, tx, 0.0, k, ty]
        }
        SsmKind::Ast => {
            let rx: Vec<([f64; 2], f64)> = s.iter().zip(d).map(|(a, b)| ([a.x, 1.0], b.x)).collect();
            let ry: Vec<([f64; 2], f64)> = s.iter().zip(d).map(|(a, b)| ([a.y, 1.0], b.y)).collect();
            let ([kx, tx], [ky, ty]) = (lstsq(&rx)?, lstsq(&ry)?);
            [kx, 0.0, tx, 0.0, ky, ty]
        }
        SsmKind::Similitude | SsmKind::Isometry => {
            let rows: Vec<([f64; 4], f64)> = s
                .iter()
                .zip(d)
                .flat_map(|(p, q)| [([p.x, -p.y, 1.0, 0.0], q.x), ([p.y, p.x, 0.0, 1.0], q.y)])
                .collect();
            let [a, b, tx, ty] = lstsq(&rows)?;
            if kind == SsmKind::Similitude {
                [a, -b, tx, b, a, ty]
            } else {
                // Isometry: the similitude's rotation, scale dropped; translation refitted.
                let (sn, cs) = b.atan2(a).sin_cos();
                let rot = |p: &DVec2| DVec2::new(cs * p.x - sn * p.y, sn * p.x + cs * p.y);
                let t = d.iter().zip(s).map(|(q, p)| *q - rot(p)).sum::<DVec2>() / n;
                [cs, -sn, t.x, sn, cs, t.y]
            }
        }
        SsmKind::Affine => {
            let rx: Vec<([f64; 3], f64)> = s.iter().zip(d).map(|(a, b)| ([a.x, a.y, 1.0], b.x)).collect();
            let ry: Vec<([f64; 3], f64)> = s.iter().zip(d).map(|(a, b)| ([a.x, a.y, 1.0], b.y)).collect();
            let (x, y) = (lstsq(&rx)?, lstsq(&ry)?);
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
    /// Minimise the median squared reprojection error (needs ≥ 50 % inliers, no threshold).
    Lmeds,
    /// Plain least squares on all points.
    LeastSquares,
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
}

impl Default for RobustParams {
    fn default() -> Self {
        Self {
            method: RobustMethod::Ransac,
            threshold: 5.0,
            max_iters: 1000,
            confidence: 0.995,
            max_subset_attempts: 300,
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
    let n = src.len();
    let m = kind.min_points();
    if params.method == RobustMethod::LeastSquares {
        let warp = fit(kind, src, dst)?;
        return Ok(RobustFit { warp, inliers: vec![true; n], iterations: 0 });
    }
    if dst.len() != n || n < m || src.iter().chain(dst).any(|p| !p.is_finite()) {
        return Err(degenerate(format!(
            "{kind} needs at least {m} finite correspondences, got {n} source and {} target points",
            dst.len()
        )));
    }
    let residual2 = |g: &DMat3, i: usize| project(g, src[i]).distance_squared(dst[i]);
    let mut best: Option<(DMat3, f64)> = None; // (model, score: inliers for RANSAC, −median for LMedS)
    let mut limit = match params.method {
        RobustMethod::Lmeds => needed_iterations(params.confidence, 0.55, m, params.max_iters).max(3),
        _ => params.max_iters,
    };
    let mut idx = vec![0usize; m];
    let mut r2 = vec![0.0f64; n];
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
            if subset_ok(src, &idx) && subset_ok(dst, &idx) {
                drawn = true;
                break;
            }
        }
        if !drawn {
            break;
        }
        let s: Vec<DVec2> = idx.iter().map(|&i| src[i]).collect();
        let d: Vec<DVec2> = idx.iter().map(|&i| dst[i]).collect();
        let Ok(g) = fit(kind, &s, &d) else { continue };
        (0..n).for_each(|i| r2[i] = residual2(&g, i));
        let score = match params.method {
            RobustMethod::Ransac => r2.iter().filter(|&&r| r <= params.threshold * params.threshold).count() as f64,
            _ => -median(&mut r2.clone()),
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
    let mut inliers: Vec<bool> = (0..n).map(|i| residual2(&g, i) <= thresh2).collect();
    let (s, d): (Vec<DVec2>, Vec<DVec2>) = (0..n).filter(|&i| inliers[i]).map(|i| (src[i], dst[i])).unzip();
    let warp = fit(kind, &s, &d).unwrap_or(g);
    if params.method == RobustMethod::Ransac {
        inliers = (0..n).map(|i| residual2(&warp, i) <= thresh2).collect();
    }
    Ok(RobustFit { warp, inliers, iterations })
}

fn median(v: &mut [f64]) -> f64 {
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}
