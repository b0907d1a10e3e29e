//! The "Std" Hessian of spec §3.4 and the optional second-order term (thesis Eq. 4.3,
//! 4.12-4.16, Algs. 1-5 with `sec_ord_hess`): the Hessian of `f` at the actual pair
//! `(I_0, I_t)` instead of at perfect alignment.
//!
//! ```text
//! ICLK:             Ĵ = Jᵀ ∂f/∂I_0,  Ĥ = Jᵀ ∂²f(I_0, I_t)/∂I_0² J  [+ Σ_k ∂f/∂I_0,k D_k]   J = sd
//! FALK, IALK, FCLK: Ĵ = Jᵀ ∂f/∂I_t,  Ĥ = Jᵀ ∂²f(I_0, I_t)/∂I_t² J  [+ Σ_k ∂f/∂I_t,k D_k]   J = sdt
//! ESM:              Ĵ = ½ (sdtᵀ ∂f/∂I_t − sdᵀ ∂f/∂I_0),  Ĥ as FCLK
//! D_k = ∂²I_k/∂p_i∂p_j = x_iᵀ ∇²I x_j + ∇I · x_ij     (Eq. 4.14-4.16)
//! ```
//! `x(p)` is where pixel `k` is sampled, as a function of the parameters:
//! - ICLK: `w(u, Δp) = h⁻¹(G(Δp) h(u))` at `Δp = 0`, `u` in template-frame units, with
//!   `∇_u I_0 = ∇_x I_0 / s` and `∇²_u I_0 = ∇²_x I_0 / s²`; computed once per template;
//! - FALK: `h⁻¹(N⁻¹ G(p) B h(n))`; FCLK and ESM: `h⁻¹(N⁻¹ W G(Δp) B h(n))` at `Δp = 0`, every
//!   iteration, with the sampled `∇I_t` and `∇²I_t` (central differences with a 1 px offset);
//! - IALK: `h⁻¹(G(p) B h(n))` in template-frame units, with the template's derivatives carried
//!   through the warp instead of the current image's (Eq. 4.9, 4.17):
//!   `∇I_t ≈ ∇I_0 J⁻¹`, `∇²I_t ≈ J⁻ᵀ (∇²I_0 − Σ_c (∇I_t)_c ∂²w_c/∂u²) J⁻¹`, `J = ∂w/∂u`.
//!
//! The gradient and both Hessian terms run through the `f64` reference models of
//! [`crate::am`] over the pixels inside the image, so that the step is consistent whatever a
//! model's normalisation (ZNCC runs as NCC: the same step). This path allocates and costs far
//! more than an iteration of the batched kernels; it exists to compare Hessians.
use std::cell::RefCell;

use glam::{DMat3, DVec2};

use regtrack_kernels::{sample::sample_bilinear, ImageView};

use super::failure::Failure;
use super::iclk::PatchOrigin;
use super::layout::{packed, Layout};
use crate::am::{Am, AmKind};
use crate::config::SmKind;
use crate::grid::SamplingGrid;
use crate::ssm::{derivatives::point_derivatives, MatrixHessian, MatrixJacobian, PointDerivatives, Ssm, MAX_DOF};

/// The point map `x(p) = h⁻¹(g(p) h(x))` of a method near its current state: `g`, `∂g/∂p_j` and
/// `∂²g/∂p_i∂p_j` (module docs).
pub(crate) struct PointWarp {
    g: DMat3,
    dg: MatrixJacobian,
    d2g: MatrixHessian,
    dof: usize,
}

impl PointWarp {
    /// ICLK: template-frame points moved by `G(Δp)` at `Δp = 0`.
    pub fn iclk(ssm: &Ssm) -> Option<Self> {
        let id = ssm.identity();
        let dof = ssm.dof();
        let (dg, d2g) = (ssm.matrix_jacobian(&id[..dof]).ok()?, ssm.matrix_hessian(&id[..dof]).ok()?);
        Some(Self { g: DMat3::IDENTITY, dg, d2g, dof })
    }

    /// FALK, FCLK or ESM at the state `p` (warp `w = G(p)`), for grid points, with `b = N B_0`
    /// and `n_inv = N⁻¹`; `None` for the other methods or when `G`'s derivatives fail.
    pub fn forward(sm: SmKind, ssm: &Ssm, p: &[f64], w: &DMat3, b: &DMat3, n_inv: &DMat3) -> Option<Self> {
        let dof = ssm.dof();
        let (left, right, at) = match sm {
            SmKind::Falk => (*n_inv, *b, p[..dof].to_vec()),
            SmKind::Fclk | SmKind::Esm => (*n_inv * *w, *b, ssm.identity()[..dof].to_vec()),
            SmKind::Ialk | SmKind::Iclk => return None,
        };
        let (dg0, d2g0) = (ssm.matrix_jacobian(&at).ok()?, ssm.matrix_hessian(&at).ok()?);
        let mut dg = [DMat3::ZERO; MAX_DOF];
        let mut d2g = [[DMat3::ZERO; MAX_DOF]; MAX_DOF];
        for i in 0..dof {
            dg[i] = left * dg0[i] * right;
            for j in 0..dof {
                d2g[i][j] = left * d2g0[i][j] * right;
            }
        }
        Some(Self { g: *n_inv * *w * *b, dg, d2g, dof })
    }

    /// IALK at the state `p`: the grid points' map `x(p) = h⁻¹(G(p) B h(n))` in template-frame
    /// units (with `b = B`), and the local warp `w(u) = h⁻¹(G(p) h(u))` whose spatial
    /// derivatives give the approximations of Eq. 4.9 and 4.17.
    pub fn ialk(ssm: &Ssm, p: &[f64], b: &DMat3) -> Option<(Self, Self)> {
        let dof = ssm.dof();
        let g = ssm.matrix(&p[..dof]).ok()?;
        let (dg0, d2g0) = (ssm.matrix_jacobian(&p[..dof]).ok()?, ssm.matrix_hessian(&p[..dof]).ok()?);
        let mut dg = [DMat3::ZERO; MAX_DOF];
        let mut d2g = [[DMat3::ZERO; MAX_DOF]; MAX_DOF];
        for i in 0..dof {
            dg[i] = dg0[i] * *b;
            for j in 0..dof {
                d2g[i][j] = d2g0[i][j] * *b;
            }
        }
        Some((Self { g: g * *b, dg, d2g, dof }, Self { g, dg: dg0, d2g: d2g0, dof }))
    }

    /// IALK's approximate packed `D_k` (Eq. 4.17) into `out[ij * np + k]` (gray): with
    /// `J = ∂w/∂u` at the template point `u_k`, `∇I_t ≈ ∇I_0 J⁻¹` and
    /// `∇²I_t ≈ J⁻ᵀ (∇²I_0 − Σ_c (∇I_t)_c ∂²w_c/∂u²) J⁻¹`, from the template's gradient `g0`
    /// and second derivatives `h0` (3 planes of `np`, template-frame units) at `u_k`; `self` is
    /// the grid points' map and `local` the warp (from [`Self::ialk`]).
    #[allow(clippy::too_many_arguments)]
    pub fn ialk_pixel_hessians(
        &self,
        local: &PointWarp,
        layout: &Layout,
        grid: &SamplingGrid,
        b: &DMat3,
        g0: (&[f32], &[f32]),
        h0: &[f64],
        valid: &[f32],
        out: &mut [f64],
    ) {
        let (n, np, dof) = (layout.n, layout.n_pad, self.dof);
        for k in 0..n {
            let nk = DVec2::new(grid.xs()[k] as f64, grid.ys()[k] as f64);
            let pd = point_derivatives(&self.g, &self.dg, &self.d2g, dof, nk);
            let u = crate::geometry::project(b, nk);
            let lw = point_derivatives(&local.g, &local.dg, &local.d2g, dof, u);
            let jm = glam::DMat2::from_cols_array(&[lw.dw_dx[0][0], lw.dw_dx[1][0], lw.dw_dx[0][1], lw.dw_dx[1][1]]);
            let ok = valid[k] > 0.0 && jm.determinant().abs() > 1e-12;
            let (g, hh) = if ok {
                let ji = jm.inverse();
                // ∇I_t ≈ ∇I_0 J⁻¹ (row vector): component c = Σ_a g0_a (J⁻¹)_{a c}.
                let g0v = DVec2::new(g0.0[k] as f64, g0.1[k] as f64);
                let gt = ji.transpose() * g0v;
                let mut m = glam::DMat2::from_cols_array(&[h0[k], h0[np + k], h0[np + k], h0[2 * np + k]]);
                for c in 0..2 {
                    let gc = if c == 0 { gt.x } else { gt.y };
                    let d2 = lw.d2w_dx2[c];
                    m -= glam::DMat2::from_cols_array(&[d2[0][0], d2[1][0], d2[0][1], d2[1][1]]) * gc;
                }
                let ht = ji.transpose() * m * ji;
                ([gt.x, gt.y], [ht.x_axis.x, ht.y_axis.x, ht.y_axis.y])
            } else {
                ([0.0; 2], [0.0; 3])
            };
            pack_pixel_hessian(&pd, dof, g, hh, out, np, k);
        }
    }

    /// Packed `D_k` (module docs) of the `n` points `(xs, ys)` of each of `nc` channels into
    /// `out[ij * lane + c * np + k]`, from the gradient `(gx, gy)` and the second derivatives
    /// `h[c] = (∂²I/∂x², ∂²I/∂x∂y, ∂²I/∂y²)` times `h_scale` at the points (lanes of `nc · np`
    /// values; `h[c]` holds `n` values). Points with `valid = 0` get 0.
    #[allow(clippy::too_many_arguments)]
    pub fn pixel_hessians(
        &self,
        layout: &Layout,
        xs: &[f32],
        ys: &[f32],
        gx: &[f32],
        gy: &[f32],
        h: &[[&[f32]; 3]],
        h_scale: f64,
        valid: &[f32],
        out: &mut [f64],
    ) {
        let (n, np, lane, dof) = (layout.n, layout.n_pad, layout.lane(), self.dof);
        debug_assert!(out.len() >= packed(dof) * lane);
        for k in 0..n {
            let pd = point_derivatives(&self.g, &self.dg, &self.d2g, dof, DVec2::new(xs[k] as f64, ys[k] as f64));
            for (c, hc) in h.iter().enumerate().take(layout.channels) {
                let l = c * np + k;
                let (g, hh) = if valid[l] > 0.0 {
                    ([gx[l] as f64, gy[l] as f64], [0, 1, 2].map(|a| hc[a][k] as f64 * h_scale))
                } else {
                    ([0.0; 2], [0.0; 3])
                };
                pack_pixel_hessian(&pd, dof, g, hh, out, lane, l);
            }
        }
    }
}

/// One point's packed `D = x_iᵀ ∇²I x_j + ∇I · x_ij` (`i ≤ j`) into `out[ij * stride + l]`, from
/// its point derivatives, the gradient `g` and the second derivatives `h = (xx, xy, yy)`.
fn pack_pixel_hessian(
    pd: &PointDerivatives,
    dof: usize,
    g: [f64; 2],
    h: [f64; 3],
    out: &mut [f64],
    stride: usize,
    l: usize,
) {
    let mut ij = 0;
    for i in 0..dof {
        let xi = [pd.dw_dp[0][i], pd.dw_dp[1][i]];
        for j in i..dof {
            let xj = [pd.dw_dp[0][j], pd.dw_dp[1][j]];
            let quad = xi[0] * (h[0] * xj[0] + h[1] * xj[1]) + xi[1] * (h[1] * xj[0] + h[2] * xj[1]);
            out[ij * stride + l] = quad + g[0] * pd.d2w_dp2[0][i][j] + g[1] * pd.d2w_dp2[1][i][j];
            ij += 1;
        }
    }
}

/// What the std step is computed from (lanes of one tracker block).
pub(crate) struct StdInputs<'a> {
    pub sm: SmKind,
    pub am: &'a Am,
    pub layout: &'a Layout,
    pub i0: &'a [f32],
    pub valid: &'a [f32],
    /// The current frame's channels, the sampling grid and the grid → image matrix: `I_t` is
    /// warped and sampled again here (the kernels may have reused those lanes).
    pub imgs: &'a [ImageView<'a>],
    pub grid: &'a SamplingGrid,
    pub m: &'a DMat3,
    /// The template's steepest-descent planes.
    pub sd: &'a [f32],
    /// The current pixel Jacobian's planes (the forward methods).
    pub sdt: Option<&'a [f32]>,
    /// Where the second-order term's pixel Hessians come from.
    pub second: SecondOrder<'a>,
}

/// The pixel Hessians `D_k` of the second-order term.
pub(crate) enum SecondOrder<'a> {
    /// No second-order term.
    Off,
    /// Packed planes computed once (ICLK's template, [`PointWarp::pixel_hessians`]).
    Template(&'a [f64]),
    /// Computed each iteration from the current state (FALK, FCLK, ESM): the point map, the
    /// grid points, the sampled current gradient (`gx`, `gy`, lanes) and the frame's second
    /// derivatives per channel, sampled at the warped points `xs`, `ys`.
    Current {
        warp: &'a PointWarp,
        grid: (&'a [f32], &'a [f32]),
        gx: &'a [f32],
        gy: &'a [f32],
        hess_imgs: &'a [[ImageView<'a>; 3]],
    },
    /// IALK's approximations (Eq. 4.17) from the template's gradient and second derivatives
    /// at the template points (gray).
    Approximate { warp: &'a PointWarp, local: &'a PointWarp, b: DMat3, g0: (&'a [f32], &'a [f32]), h0: &'a [f64] },
}

/// Reused `f64` buffers of the std step (one set per thread).
#[derive(Default)]
struct Scratch {
    idx: Vec<usize>,
    i0: Vec<f64>,
    it: Vec<f64>,
    j: Vec<f64>,
    j0: Vec<f64>,
    g: Vec<f64>,
    g0: Vec<f64>,
    h: Vec<f64>,
    /// Current pixel Hessians (packed planes) and the sampled second derivatives.
    d2: Vec<f64>,
    hs: [Vec<f32>; 3],
    mask: Vec<f32>,
    /// `I_t`, sampled again, at the warped points.
    cur: Vec<f32>,
    xs: Vec<f32>,
    ys: Vec<f32>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::default();
}

/// Writes the std gradient `Ĵᵀ` into `jac` and `−Ĥ` into `hess` (row-major `S × S`), over the
/// pixels inside the image (module docs).
pub(crate) fn std_step(inp: &StdInputs<'_>, jac: &mut [f64], hess: &mut [f64]) -> Result<(), Failure> {
    SCRATCH.with(|s| std_step_with(inp, &mut s.borrow_mut(), jac, hess))
}

fn std_step_with(inp: &StdInputs<'_>, s: &mut Scratch, jac: &mut [f64], hess: &mut [f64]) -> Result<(), Failure> {
    let (lane, dof) = (inp.layout.lane(), inp.layout.dof);
    let mut am = Am { kind: if inp.am.kind == AmKind::Zncc { AmKind::Ncc } else { inp.am.kind }, ..*inp.am };
    s.idx.clear();
    s.idx.extend((0..lane).filter(|&l| inp.valid[l] > 0.0));
    let m = s.idx.len();
    if m <= dof {
        return Err(Failure::LeftImage);
    }
    if am.any_part(|k| matches!(k, AmKind::Ngf | AmKind::Lscv | AmKind::Lkld)) {
        // NGF differentiates along the sampling grid and LSCV's and LKLD's windows lie on it, so the
        // reference model needs all of it: with the std Hessian, a point outside the image ends
        // the frame.
        if m != inp.layout.n {
            return Err(Failure::LeftImage);
        }
        am.set_grid((inp.grid.res_x(), inp.grid.res_y()));
    }
    let gather = |out: &mut Vec<f64>, src: &[f32], planes: usize, idx: &[usize]| {
        out.clear();
        for j in 0..planes {
            out.extend(idx.iter().map(|&l| src[j * lane + l] as f64));
        }
    };
    let np = inp.layout.n_pad;
    s.cur.resize(lane, 0.0);
    s.mask.resize(np, 0.0);
    s.xs.resize(np, 0.0);
    s.ys.resize(np, 0.0);
    // The same points, relative to the same origin, as the iteration's own sampling.
    let o = PatchOrigin::warp(&mut s.xs, &mut s.ys, inp.grid, inp.m, &inp.imgs[0]);
    for (c, img) in inp.imgs.iter().enumerate().take(inp.layout.channels) {
        sample_bilinear(&mut s.cur[c * np..(c + 1) * np], &mut s.mask, &o.view(img), &s.xs, &s.ys);
    }
    gather(&mut s.i0, inp.i0, 1, &s.idx);
    gather(&mut s.it, &s.cur, 1, &s.idx);
    // The pixel Jacobian the method differentiates with, and (ESM) the template's.
    let forward = inp.sm.is_forward();
    match inp.sdt {
        Some(sdt) if forward => gather(&mut s.j, sdt, dof, &s.idx),
        _ => gather(&mut s.j, inp.sd, dof, &s.idx),
    }
    let flat = |_| Failure::Flat;
    s.g.resize(m, 0.0);
    s.h.resize(dof * dof, 0.0);
    if forward {
        am.df_dit(&s.i0, &s.it, &mut s.g).map_err(flat)?;
        am.curr_hessian(&s.i0, &s.it, &s.j, dof, &mut s.h).map_err(flat)?;
    } else {
        am.df_di0(&s.i0, &s.it, &mut s.g).map_err(flat)?;
        am.init_hessian(&s.i0, &s.it, &s.j, dof, &mut s.h).map_err(flat)?;
    }
    Am::jacobian(&s.g, &s.j, dof, &mut jac[..dof]);
    let d2: Option<&[f64]> = match &inp.second {
        SecondOrder::Off => None,
        SecondOrder::Template(d) => Some(d),
        SecondOrder::Current { warp, grid, gx, gy, hess_imgs } => {
            let (n, xs, ys) = (inp.layout.n, &s.xs, &s.ys);
            s.d2.resize(packed(dof) * lane, 0.0);
            let mut d2 = std::mem::take(&mut s.d2);
            for h in &mut s.hs {
                h.resize(lane, 0.0);
            }
            for (c, imgs) in hess_imgs.iter().enumerate().take(inp.layout.channels) {
                for (a, img) in imgs.iter().enumerate() {
                    sample_bilinear(&mut s.hs[a][c * np..(c + 1) * np], &mut s.mask, &o.view(img), xs, ys);
                }
            }
            let h: Vec<[&[f32]; 3]> =
                (0..inp.layout.channels).map(|c| [0, 1, 2].map(|a| &s.hs[a][c * np..c * np + n])).collect();
            warp.pixel_hessians(inp.layout, grid.0, grid.1, gx, gy, &h, 1.0, inp.valid, &mut d2);
            s.d2 = d2;
            Some(&s.d2)
        }
        SecondOrder::Approximate { warp, local, b, g0, h0 } => {
            s.d2.resize(packed(dof) * lane, 0.0);
            warp.ialk_pixel_hessians(local, inp.layout, inp.grid, b, *g0, h0, inp.valid, &mut s.d2);
            Some(&s.d2)
        }
    };
    if let Some(d2) = d2 {
        let mut ij = 0;
        for i in 0..dof {
            for j in i..dof {
                let plane = &d2[ij * lane..(ij + 1) * lane];
                let v: f64 = s.idx.iter().zip(&s.g).map(|(&l, g)| g * plane[l]).sum();
                s.h[i * dof + j] += v;
                if i != j {
                    s.h[j * dof + i] += v;
                }
                ij += 1;
            }
        }
    }
    if inp.sm == SmKind::Esm {
        // Ĵ = ½ (Ĵ_fc − Ĵ_ic): the difference of Jacobians with a single (current) Hessian.
        gather(&mut s.j0, inp.sd, dof, &s.idx);
        s.g0.resize(m, 0.0);
        am.df_di0(&s.i0, &s.it, &mut s.g0).map_err(flat)?;
        let mut jic = [0.0f64; MAX_DOF];
        Am::jacobian(&s.g0, &s.j0, dof, &mut jic[..dof]);
        jac[..dof].iter_mut().zip(&jic).for_each(|(a, b)| *a = 0.5 * (*a - b));
    }
    hess[..dof * dof].iter_mut().zip(&s.h).for_each(|(o, v)| *o = -v);
    if jac[..dof].iter().chain(&hess[..dof * dof]).all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(Failure::NonFinite)
    }
}

#[cfg(test)]
mod tests {
    use super::super::forward::{self, ForwardWarp};
    use super::super::iclk::test_support::{gradient_views, smooth_frame, template, Template};
    use super::*;
    use crate::config::HessianKind;
    use crate::geometry::{mat3_from_rows, mat3_to_rows_f32, project, Quad};
    use crate::ssm::SsmKind;
    use regtrack_kernels::warp::warp_projective;

    /// The analytic image `smooth_frame` samples at the integer pixels.
    pub(super) fn image(x: f64, y: f64) -> f64 {
        128.0 + 60.0 * (x / 9.0).sin() * (y / 13.0).cos() + 30.0 * ((x + 2.0 * y) / 17.0).sin()
    }

    /// The analytic image on the grid moved by `m` (grid → image).
    fn patch(grid: &SamplingGrid, m: &DMat3) -> Vec<f64> {
        (0..grid.len())
            .map(|k| {
                let q = project(m, DVec2::new(grid.xs()[k] as f64, grid.ys()[k] as f64));
                image(q.x, q.y)
            })
            .collect()
    }

    /// Gradient and Hessian of `f` by central differences (step `h`).
    fn differences(f: impl Fn(&[f64]) -> f64, dof: usize, h: f64) -> (Vec<f64>, Vec<f64>) {
        let at = |d: &[(usize, f64)]| {
            let mut q = vec![0.0; dof];
            d.iter().for_each(|&(j, s)| q[j] += s * h);
            f(&q)
        };
        let g = (0..dof).map(|j| (at(&[(j, 1.0)]) - at(&[(j, -1.0)])) / (2.0 * h)).collect();
        let mut hm = vec![0.0; dof * dof];
        for i in 0..dof {
            for j in 0..dof {
                hm[i * dof + j] = (at(&[(i, 1.0), (j, 1.0)]) - at(&[(i, 1.0), (j, -1.0)]) - at(&[(i, -1.0), (j, 1.0)])
                    + at(&[(i, -1.0), (j, -1.0)]))
                    / (4.0 * h * h);
            }
        }
        (g, hm)
    }

    fn rel(a: &[f64], b: &[f64]) -> f64 {
        let d: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt();
        d / b.iter().map(|y| y * y).sum::<f64>().sqrt()
    }

    /// The std Hessian with the second-order term is the Hessian of the method's objective:
    /// ICLK `f(I_0(w(x_0, Δp)), I_t)`, FALK `f(I_0, I_t(w(p)))` and FCLK `f(I_0, I_t(w(p̂ ∘ Δp)))`,
    /// against second differences of the analytic image `smooth_frame` samples, at a state 1-2 px
    /// from alignment, for SSD, NCC, SSIM and NGF and homographies (within 2 % in Frobenius norm;
    /// the engine's patches are bilinear samples and its ∇I, ∇²I central differences of the
    /// sampled plane). Without the term the Hessian misses the target by far more: the test
    /// fails if the term is dropped. The gradient matches to 2 %. ESM's gradient is half the
    /// difference of FCLK's and ICLK's.
    #[test]
    fn second_order_std_hessians_match_second_differences() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(24, 20).unwrap();
        let quad = Quad::from_rect(45.0, 40.0, 60.0, 50.0);
        let grads = gradient_views(&frame);
        let hess_imgs = vec![frame.hessians_of(0).each_ref().map(|p| p.view())];
        let imgs = [frame.image().view()];
        for amk in [AmKind::Ssd, AmKind::Ncc, AmKind::Ssim, AmKind::Ngf] {
            let am = if amk == AmKind::Ngf {
                let mut am = Am::with_grid(amk, grid.res_x(), grid.res_y());
                am.params.ngf_eta = crate::am::NgfEta::Fixed(10.0);
                am
            } else {
                Am::new(amk)
            };
            let Template { layout, mut block, chol, stats, b0, norm, ssm } =
                template(&frame, &grid, &quad, SsmKind::Homography, &am, None);
            let (n, np, dof, lane) = (layout.n, layout.n_pad, layout.dof, layout.lane());
            let (b, n_inv) = (norm * b0, norm.inverse());
            let target = mat3_from_rows([1.01, 0.02, 0.03, -0.015, 0.99, -0.02, 0.002, -0.001, 1.0]);
            let q = ssm.corners_ref().warped(&target);
            let p_hat = ssm.params_from_corners(&q).unwrap()[..dof].to_vec();
            let w = ssm.matrix(&p_hat).unwrap();
            let m = n_inv * w * b;
            let i0_exact = patch(&grid, &(n_inv * b));
            let it_exact = patch(&grid, &m);
            // ICLK's template pixel Hessians, as the batch computes them at template time.
            let mut d0 = vec![0.0; packed(dof) * lane];
            {
                let l = layout.split(&mut block);
                let (mut ux, mut uy) = (vec![0.0f32; np], vec![0.0f32; np]);
                warp_projective(&mut ux, &mut uy, grid.xs(), grid.ys(), &mat3_to_rows_f32(&b));
                let (mut hs, mut mask) = (vec![vec![0.0f32; np]; 3], vec![0.0f32; np]);
                // The template step's points, relative to the template patch's origin.
                let o = PatchOrigin::of(&b0, &imgs[0]);
                for a in 0..3 {
                    sample_bilinear(&mut hs[a], &mut mask, &o.view(&hess_imgs[0][a]), l.xs, l.ys);
                }
                let h = [[&hs[0][..n], &hs[1][..n], &hs[2][..n]]];
                let s = norm.x_axis.x;
                PointWarp::iclk(&ssm).unwrap().pixel_hessians(
                    &layout,
                    &ux,
                    &uy,
                    l.gx,
                    l.gy,
                    &h,
                    1.0 / (s * s),
                    l.valid,
                    &mut d0,
                );
            }
            for sm in [SmKind::Iclk, SmKind::Falk, SmKind::Fclk, SmKind::Esm] {
                let (mut jac, mut hess) = ([0.0; 8], [0.0; 64]);
                {
                    // The lanes an iteration leaves: warped points, samples, the current Jacobian.
                    let l = layout.split(&mut block);
                    warp_projective(l.xs, l.ys, grid.xs(), grid.ys(), &mat3_to_rows_f32(&m));
                    sample_bilinear(l.it, l.valid, &imgs[0], l.xs, l.ys);
                }
                if sm.is_forward() {
                    let fw = ForwardWarp::new(sm, &ssm, &p_hat, &w, &b, &n_inv).unwrap();
                    let (mut j2, mut h2) = ([0.0; MAX_PARAMS_T], [0.0; MAX_PARAMS_T * MAX_PARAMS_T]);
                    forward::evaluate(
                        sm,
                        HessianKind::Std,
                        layout.split(&mut block),
                        &layout,
                        &grid,
                        &imgs,
                        &grads,
                        &m,
                        &fw,
                        &chol,
                        &stats,
                        &am,
                        &[],
                        10,
                        false,
                        true,
                        &mut j2,
                        &mut h2,
                    )
                    .unwrap();
                }
                let l = layout.split(&mut block);
                let fwd_warp =
                    PointWarp::forward(sm, &ssm, &p_hat, &w, &b, &n_inv).unwrap_or(PointWarp::iclk(&ssm).unwrap());
                let second = match sm {
                    SmKind::Iclk => SecondOrder::Template(&d0),
                    _ => SecondOrder::Current {
                        warp: &fwd_warp,
                        grid: (grid.xs(), grid.ys()),
                        gx: &l.aux[..lane],
                        gy: &l.aux[lane..2 * lane],
                        hess_imgs: &hess_imgs,
                    },
                };
                let sdt = sm.is_forward().then_some(&*l.sdt);
                let inp = StdInputs {
                    sm,
                    am: &am,
                    layout: &layout,
                    i0: l.i0,
                    valid: l.valid,
                    imgs: &imgs,
                    grid: &grid,
                    m: &m,
                    sd: l.sd,
                    sdt,
                    second,
                };
                std_step(&inp, &mut jac, &mut hess).unwrap();
                let first = StdInputs { second: SecondOrder::Off, ..inp };
                let (mut jac1, mut hess1) = ([0.0; 8], [0.0; 64]);
                std_step(&first, &mut jac1, &mut hess1).unwrap();
                // The objectives, on the analytic image.
                let f_fc = |d: &[f64]| {
                    am.similarity(&i0_exact, &patch(&grid, &(n_inv * w * ssm.matrix(d).unwrap() * b))).unwrap()
                };
                let f_ic =
                    |d: &[f64]| am.similarity(&patch(&grid, &(n_inv * ssm.matrix(d).unwrap() * b)), &it_exact).unwrap();
                let f_fa = |d: &[f64]| {
                    let p: Vec<f64> = p_hat.iter().zip(d).map(|(a, b)| a + b).collect();
                    am.similarity(&i0_exact, &patch(&grid, &(n_inv * ssm.matrix(&p).unwrap() * b))).unwrap()
                };
                let h = 1e-3;
                let (g_ref, h_ref) = match sm {
                    SmKind::Iclk => differences(f_ic, dof, h),
                    SmKind::Falk => differences(f_fa, dof, h),
                    _ => differences(f_fc, dof, h),
                };
                let g_ref = if sm == SmKind::Esm {
                    let (g_ic, _) = differences(f_ic, dof, h);
                    g_ref.iter().zip(&g_ic).map(|(a, b)| 0.5 * (a - b)).collect()
                } else {
                    g_ref
                };
                let neg = |h: &[f64]| h[..dof * dof].iter().map(|v| -v).collect::<Vec<f64>>();
                let (e2, e1, eg) = (rel(&neg(&hess), &h_ref), rel(&neg(&hess1), &h_ref), rel(&jac[..dof], &g_ref));
                println!(
                    "{sm} {amk}: Hessian error {:.2} % (first order alone {:.1} %), gradient {:.2} %",
                    100.0 * e2,
                    100.0 * e1,
                    100.0 * eg
                );
                assert!(e2 < 0.02, "{sm} {amk}: second-order std Hessian {:.2} % off", 100.0 * e2);
                assert!(e1 > 2.0 * e2, "{sm} {amk}: the second-order term should matter here ({e1} vs {e2})");
                assert!(eg < 0.02, "{sm} {amk}: gradient {:.2} % off", 100.0 * eg);
            }
        }
    }

    const MAX_PARAMS_T: usize = crate::geometry::MAX_PARAMS;
}

#[cfg(test)]
mod ialk_tests {
    use super::super::forward::{self, ForwardWarp};
    use super::super::iclk::test_support::{gradient_views, smooth_frame, template, Template};
    use super::tests::image;
    use super::*;
    use crate::config::HessianKind;
    use crate::geometry::{mat3_from_rows, mat3_to_rows_f32, project, Quad, MAX_PARAMS};
    use crate::ssm::SsmKind;

    /// IALK's approximate second-order std Hessian (Eq. 4.17) near alignment, where its
    /// approximations hold (a tenth of the 1-2 px state of the other methods' test), against
    /// second differences of FALK's objective `f(I_0, I_t(w(p)))` on the analytic image, for SSD
    /// and NCC: within 2 %. (So near alignment the term is small; the next test checks the
    /// approximate pixel Hessians themselves.)
    #[test]
    fn ialk_second_order_hessian_is_close_near_alignment() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(24, 20).unwrap();
        let quad = Quad::from_rect(45.0, 40.0, 60.0, 50.0);
        let grads = gradient_views(&frame);
        let imgs = [frame.image().view()];
        for amk in [AmKind::Ssd, AmKind::Ncc] {
            let am = Am::new(amk);
            let Template { layout, mut block, chol, stats, b0, norm, ssm } =
                template(&frame, &grid, &quad, SsmKind::Homography, &am, None);
            let (n, np, dof) = (layout.n, layout.n_pad, layout.dof);
            let (b, n_inv) = (norm * b0, norm.inverse());
            let target = mat3_from_rows([1.01, 0.02, 0.03, -0.015, 0.99, -0.02, 0.002, -0.001, 1.0]);
            let q = ssm.corners_ref().warped(&target);
            let p_far = ssm.params_from_corners(&q).unwrap()[..dof].to_vec();
            let p: Vec<f64> = p_far.iter().zip(&ssm.identity()).map(|(a, i)| i + 0.1 * (a - i)).collect();
            let w = ssm.matrix(&p).unwrap();
            let m = n_inv * w * b;
            // The template's second derivatives at the template points, template-frame units.
            let s = norm.x_axis.x;
            let mut h0 = vec![0.0; 3 * np];
            {
                let l = layout.split(&mut block);
                let (mut hs, mut mask) = (vec![0.0f32; np], vec![0.0f32; np]);
                let h = frame.hessians_of(0);
                let o = PatchOrigin::of(&b0, &imgs[0]);
                for a in 0..3 {
                    sample_bilinear(&mut hs, &mut mask, &o.view(&h[a].view()), l.xs, l.ys);
                    for k in 0..n {
                        h0[a * np + k] = hs[k] as f64 / (s * s);
                    }
                }
            }
            let fw = ForwardWarp::new(SmKind::Ialk, &ssm, &p, &w, &b, &n_inv).unwrap();
            let (mut j2, mut h2) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS * MAX_PARAMS]);
            forward::evaluate(
                SmKind::Ialk,
                HessianKind::Std,
                layout.split(&mut block),
                &layout,
                &grid,
                &imgs,
                &grads,
                &m,
                &fw,
                &chol,
                &stats,
                &am,
                &[],
                10,
                false,
                true,
                &mut j2,
                &mut h2,
            )
            .unwrap();
            let l = layout.split(&mut block);
            let lane = layout.lane();
            let (warp, local) = PointWarp::ialk(&ssm, &p, &b).unwrap();
            let second = SecondOrder::Approximate {
                warp: &warp,
                local: &local,
                b,
                g0: (&l.aux[4 * lane..5 * lane], &l.aux[5 * lane..6 * lane]),
                h0: &h0,
            };
            let inp = StdInputs {
                sm: SmKind::Ialk,
                am: &am,
                layout: &layout,
                i0: l.i0,
                valid: l.valid,
                imgs: &imgs,
                grid: &grid,
                m: &m,
                sd: l.sd,
                sdt: Some(&*l.sdt),
                second,
            };
            let (mut jac, mut hess) = ([0.0; 8], [0.0; 64]);
            std_step(&inp, &mut jac, &mut hess).unwrap();
            let (mut jac1, mut hess1) = ([0.0; 8], [0.0; 64]);
            std_step(&StdInputs { second: SecondOrder::Off, ..inp }, &mut jac1, &mut hess1).unwrap();
            let i0_exact: Vec<f64> = (0..n)
                .map(|k| {
                    let q = project(&(n_inv * b), DVec2::new(grid.xs()[k] as f64, grid.ys()[k] as f64));
                    image(q.x, q.y)
                })
                .collect();
            let f = |d: &[f64]| {
                let pp: Vec<f64> = p.iter().zip(d).map(|(a, b)| a + b).collect();
                let mm = n_inv * ssm.matrix(&pp).unwrap() * b;
                let it: Vec<f64> = (0..n)
                    .map(|k| {
                        let q = project(&mm, DVec2::new(grid.xs()[k] as f64, grid.ys()[k] as f64));
                        image(q.x, q.y)
                    })
                    .collect();
                am.similarity(&i0_exact, &it).unwrap()
            };
            let h = 1e-3;
            let at = |d: &[(usize, f64)]| {
                let mut q = vec![0.0; dof];
                d.iter().for_each(|&(j, s)| q[j] += s * h);
                f(&q)
            };
            let (mut err, mut err1, mut norm2) = (0.0f64, 0.0f64, 0.0f64);
            for i in 0..dof {
                for j in 0..dof {
                    let fd = (at(&[(i, 1.0), (j, 1.0)]) - at(&[(i, 1.0), (j, -1.0)]) - at(&[(i, -1.0), (j, 1.0)])
                        + at(&[(i, -1.0), (j, -1.0)]))
                        / (4.0 * h * h);
                    err += (-hess[i * dof + j] - fd).powi(2);
                    err1 += (-hess1[i * dof + j] - fd).powi(2);
                    norm2 += fd * fd;
                }
            }
            let (e, e1) = ((err / norm2).sqrt(), (err1 / norm2).sqrt());
            println!(
                "ialk {amk}: approximate second-order std Hessian {:.2} % off (first order alone {:.2} %)",
                100.0 * e,
                100.0 * e1
            );
            assert!(e < 0.02, "ialk {amk}: {:.2} % off", 100.0 * e);
        }
    }

    /// Eq. 4.17 itself: when the current image is exactly the template warped by the current
    /// state, `I_t(w(u)) = I_0(u)`, IALK's approximate pixel Hessians from the template equal
    /// FALK's from the current image's own derivatives, under a strong warp: within 0.5 % over
    /// all pixels and parameter pairs (measured 0.12 %; without the `∂²w/∂u²` term of Eq. 4.17,
    /// 1.6 %).
    #[test]
    fn ialk_pixel_hessians_equal_falks_on_an_exactly_warped_image() {
        let frame = smooth_frame();
        let grid = SamplingGrid::new(24, 20).unwrap();
        let quad = Quad::from_rect(45.0, 40.0, 60.0, 50.0);
        let am = Am::new(AmKind::Ssd);
        let Template { layout, mut block, b0, norm, ssm, .. } =
            template(&frame, &grid, &quad, SsmKind::Homography, &am, None);
        let (n, np, dof) = (layout.n, layout.n_pad, layout.dof);
        let (b, n_inv) = (norm * b0, norm.inverse());
        // A strong warp (20 % scale, 10° rotation, clear perspective), so that J⁻¹ and ∂²w/∂u²
        // matter.
        let (c, sn) = (1.2 * 10f64.to_radians().cos(), 1.2 * 10f64.to_radians().sin());
        let target = mat3_from_rows([c, -sn, 0.03, sn, c, -0.02, 0.06, -0.04, 1.0]);
        let q = ssm.corners_ref().warped(&target);
        let p = ssm.params_from_corners(&q).unwrap()[..dof].to_vec();
        let w = ssm.matrix(&p).unwrap();
        // The current frame: the analytic image moved by H = N⁻¹ W N, so I_t(H x) = I_0(x).
        let h_inv = (n_inv * w * norm).inverse();
        let cur = crate::image::Frame::from_smoothed(
            crate::image::Plane::from_fn(160, 140, |x, y| {
                let q = project(&h_inv, DVec2::new(x as f64, y as f64));
                image(q.x, q.y) as f32
            }),
            crate::image::BorderPolicy::Replicate,
        );
        let l = layout.split(&mut block);
        let lane = layout.lane();
        // FALK: the current image's gradient and second derivatives at x(p).
        let (mut xs, mut ys, mut mask) = (vec![0.0f32; np], vec![0.0f32; np], vec![0.0f32; np]);
        regtrack_kernels::warp::warp_projective(
            &mut xs,
            &mut ys,
            grid.xs(),
            grid.ys(),
            &mat3_to_rows_f32(&(n_inv * w * b)),
        );
        let (gxp, gyp) = cur.gradients_of(0);
        let (mut gx, mut gy) = (vec![0.0f32; np], vec![0.0f32; np]);
        regtrack_kernels::sample::sample_gradient(&mut gx, &mut gy, &gxp.view(), &gyp.view(), &xs, &ys);
        let mut hs = vec![vec![0.0f32; np]; 3];
        for (plane, img) in hs.iter_mut().zip(cur.hessians_of(0)) {
            sample_bilinear(plane, &mut mask, &img.view(), &xs, &ys);
        }
        let h = [[&hs[0][..n], &hs[1][..n], &hs[2][..n]]];
        let mut d_falk = vec![0.0; packed(dof) * lane];
        let falk = PointWarp::forward(SmKind::Falk, &ssm, &p, &w, &b, &n_inv).unwrap();
        falk.pixel_hessians(&layout, grid.xs(), grid.ys(), &gx, &gy, &h, 1.0, l.valid, &mut d_falk);
        // IALK: the template's, carried through the warp.
        let s = norm.x_axis.x;
        let mut h0 = vec![0.0; 3 * np];
        let mut t = vec![0.0f32; np];
        let o = PatchOrigin::of(&b0, &frame.image().view());
        for a in 0..3 {
            sample_bilinear(&mut t, &mut mask, &o.view(&frame.hessians_of(0)[a].view()), l.xs, l.ys);
            (0..n).for_each(|k| h0[a * np + k] = t[k] as f64 / (s * s));
        }
        let (warp, local) = PointWarp::ialk(&ssm, &p, &b).unwrap();
        let mut d_ialk = vec![0.0; packed(dof) * lane];
        let g0 = (&l.aux[4 * lane..5 * lane], &l.aux[5 * lane..6 * lane]);
        warp.ialk_pixel_hessians(&local, &layout, &grid, &b, g0, &h0, l.valid, &mut d_ialk);
        let (mut err, mut norm2) = (0.0f64, 0.0f64);
        for ij in 0..packed(dof) {
            for k in 0..n {
                err += (d_ialk[ij * np + k] - d_falk[ij * np + k]).powi(2);
                norm2 += d_falk[ij * np + k].powi(2);
            }
        }
        let e = (err / norm2).sqrt();
        println!("ialk pixel Hessians against falk's: {:.2} %", 100.0 * e);
        assert!(e < 0.005, "ialk pixel Hessians {:.2} % off falk's", 100.0 * e);
    }
}
