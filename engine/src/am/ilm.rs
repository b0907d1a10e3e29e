//! Illumination models (thesis §5.3, Table 7.2): the candidate patch becomes
//! `g(I_t, p_a) = (1 + Σ_j α_j ω_j) ⊙ I_t + β`, `p_a = [α_1 .. α_R, β]`, `A = R + 1`, where the
//! gain basis `ω_j` lives on the sampling grid:
//!
//! * **GB** (§5.3.1): one global gain, `R = 1`, `ω_1 = 1`;
//! * **PGB** (§5.3.2): piecewise gain on a 3×3 partition of the grid, `ω_j` = indicator of
//!   region `j`;
//! * **RBF** (§5.3.3): smooth gain from 3×3 control points at the centres of those regions,
//!   `ω_jk = W_jk / Σ_i W_ik`, `W_jk = 1/(1 + (k_x − c_jx)² + (k_y − c_jy)²)` in 1-based grid
//!   units, `c_j = ((2j − 1)Δu + 1)/2`, `Δu = N_x/3`.
//!
//! `g` is linear in `p_a`: `∂g/∂α_j = ω_j ⊙ I_t`, `∂g/∂β = 1`, `∂²g/∂p_a² = 0`,
//! `∂²g/∂I_t∂α_j = diag(ω_j)`. Updates are additive (MTF's default, `p⁻¹ = −p`).
use std::fmt;
use std::str::FromStr;

/// Regions per axis of PGB and RBF (the thesis's best grid, §9.2.3).
pub const ILM_GRID: usize = 3;

/// The illumination models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum IlmKind {
    /// Global gain and bias (`A = 2`).
    Gb,
    /// Piecewise gain on 3×3 regions and a bias (`A = 10`).
    Pgb,
    /// Radial-basis smooth gain from 3×3 control points and a bias (`A = 10`).
    Rbf,
}

impl IlmKind {
    /// Every ILM.
    pub const ALL: [IlmKind; 3] = [IlmKind::Gb, IlmKind::Pgb, IlmKind::Rbf];

    /// The name used on the command line and in configs.
    pub const fn name(self) -> &'static str {
        match self {
            IlmKind::Gb => "gb",
            IlmKind::Pgb => "pgb",
            IlmKind::Rbf => "rbf",
        }
    }

    /// Number of gain basis planes `R`.
    pub const fn regions(self) -> usize {
        match self {
            IlmKind::Gb => 1,
            IlmKind::Pgb | IlmKind::Rbf => ILM_GRID * ILM_GRID,
        }
    }

    /// Number of photometric parameters `A = R + 1`.
    pub const fn state_size(self) -> usize {
        self.regions() + 1
    }

    /// Writes the gain basis for a `res_x × res_y` grid (row-major points) plane by plane:
    /// `out[j*stride + k] = ω_j(k)`, 0 beyond the `res_x·res_y` points.
    ///
    /// # Panics
    /// If `out.len() != regions() * stride` or the grid does not fit in `stride`.
    pub fn gain_basis(self, res_x: usize, res_y: usize, stride: usize, out: &mut [f32]) {
        let (r, n) = (self.regions(), res_x * res_y);
        assert!(out.len() == r * stride && n <= stride, "gain_basis: bad output size");
        out.fill(0.0);
        let (dux, duy) = (res_x as f64 / ILM_GRID as f64, res_y as f64 / ILM_GRID as f64);
        for k in 0..n {
            // 1-based grid coordinates.
            let (kx, ky) = ((k % res_x + 1) as f64, (k / res_x + 1) as f64);
            match self {
                IlmKind::Gb => out[k] = 1.0,
                IlmKind::Pgb => {
                    let jx = (((kx - 1.0) / dux) as usize).min(ILM_GRID - 1);
                    let jy = (((ky - 1.0) / duy) as usize).min(ILM_GRID - 1);
                    out[(jy * ILM_GRID + jx) * stride + k] = 1.0;
                }
                IlmKind::Rbf => {
                    let c = |j: usize, du: f64| ((2 * j + 1) as f64 * du + 1.0) / 2.0;
                    let w: Vec<f64> = (0..r)
                        .map(|j| {
                            1.0 / (1.0 + (kx - c(j % ILM_GRID, dux)).powi(2) + (ky - c(j / ILM_GRID, duy)).powi(2))
                        })
                        .collect();
                    let s: f64 = w.iter().sum();
                    (0..r).for_each(|j| out[j * stride + k] = (w[j] / s) as f32);
                }
            }
        }
    }

    /// `g(I, p_a)` for a patch on the grid, given its gain basis (`basis[j*P + k]`).
    pub fn apply(self, basis: &[f64], i: &[f64], pa: &[f64], out: &mut [f64]) {
        let (p, r) = (i.len(), self.regions());
        assert!(basis.len() == r * p && pa.len() == r + 1 && out.len() == p, "apply: sizes");
        for k in 0..p {
            let gain: f64 = (0..r).map(|j| pa[j] * basis[j * p + k]).sum();
            out[k] = (1.0 + gain) * i[k] + pa[r];
        }
    }

    /// `∂g/∂p_a` as `A` planes of `P` values: `ω_j ⊙ I`, then `1`.
    pub fn param_jacobian(self, basis: &[f64], i: &[f64], out: &mut [f64]) {
        let (p, r) = (i.len(), self.regions());
        assert!(basis.len() == r * p && out.len() == (r + 1) * p, "param_jacobian: sizes");
        for j in 0..r {
            for k in 0..p {
                out[j * p + k] = basis[j * p + k] * i[k];
            }
        }
        out[r * p..].fill(1.0);
    }
}

impl fmt::Display for IlmKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for IlmKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        IlmKind::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown illumination model '{s}' (expected one of: gb, pgb, rbf)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{gaussian, seeded, uniform};

    fn basis(kind: IlmKind, rx: usize, ry: usize) -> Vec<f64> {
        let mut b = vec![0.0f32; kind.regions() * rx * ry];
        kind.gain_basis(rx, ry, rx * ry, &mut b);
        b.into_iter().map(f64::from).collect()
    }

    #[test]
    fn bases_partition_unity_and_regions_are_3x3() {
        for kind in IlmKind::ALL {
            let (rx, ry) = (12, 9);
            let b = basis(kind, rx, ry);
            let p = rx * ry;
            for k in 0..p {
                let s: f64 = (0..kind.regions()).map(|j| b[j * p + k]).sum();
                assert!((s - 1.0).abs() < 1e-6, "{kind}: basis sums to {s} at {k}");
            }
        }
        let b = basis(IlmKind::Pgb, 12, 9);
        // Point (0, 0) is region 0, point (11, 8) region 8, point (5, 4) the centre region 4.
        assert_eq!((b[0], b[8 * 108 + 107], b[4 * 108 + 4 * 12 + 5]), (1.0, 1.0, 1.0));
    }

    /// SSD with an ILM, `f = −½‖g(I_t, p_a) − I_0‖²`: the chain rule of §13 against central
    /// differences in `p_a` (gradient and Hessian, `∂²f/∂p_a² = −G_aᵀG_a`) and in `I_t`.
    #[test]
    fn ssd_with_ilm_derivatives_match_central_differences() {
        let mut rng = seeded(9);
        let (rx, ry) = (6, 5);
        let p = rx * ry;
        for kind in IlmKind::ALL {
            let b = basis(kind, rx, ry);
            let a = kind.state_size();
            let i0: Vec<f64> = (0..p).map(|_| 40.0 + 170.0 * uniform(&mut rng)).collect();
            let it: Vec<f64> = i0.iter().map(|v| v + 10.0 * gaussian(&mut rng)).collect();
            let pa: Vec<f64> =
                (0..a).map(|j| if j + 1 < a { 0.1 * gaussian(&mut rng) } else { 5.0 * gaussian(&mut rng) }).collect();
            let f = |it: &[f64], pa: &[f64]| {
                let mut g = vec![0.0; p];
                kind.apply(&b, it, pa, &mut g);
                -0.5 * g.iter().zip(&i0).map(|(x, y)| (x - y).powi(2)).sum::<f64>()
            };
            let mut g = vec![0.0; p];
            kind.apply(&b, &it, &pa, &mut g);
            let mut ga = vec![0.0; a * p];
            kind.param_jacobian(&b, &it, &mut ga);
            let h = 1e-4;
            for j in 0..a {
                let an: f64 = -(0..p).map(|k| (g[k] - i0[k]) * ga[j * p + k]).sum::<f64>();
                let (mut pp, mut pm) = (pa.clone(), pa.clone());
                pp[j] += h;
                pm[j] -= h;
                let fd = (f(&it, &pp) - f(&it, &pm)) / (2.0 * h);
                assert!((an - fd).abs() <= 1e-4 * an.abs().max(1.0), "{kind} df/dpa[{j}]: {an} vs {fd}");
                for l in 0..a {
                    let an2: f64 = -(0..p).map(|k| ga[j * p + k] * ga[l * p + k]).sum::<f64>();
                    let e = |sj: f64, sl: f64| {
                        let mut q = pa.clone();
                        q[j] += sj * 1e-3;
                        q[l] += sl * 1e-3;
                        f(&it, &q)
                    };
                    let fd2 = (e(1.0, 1.0) - e(1.0, -1.0) - e(-1.0, 1.0) + e(-1.0, -1.0)) / 4e-6;
                    assert!(
                        (an2 - fd2).abs() <= 1e-4 * an2.abs().max(1.0),
                        "{kind} d2f/dpa2[{j}][{l}]: {an2} vs {fd2}"
                    );
                }
            }
            // ∂f/∂I_t = −(g − I_0) ⊙ (1 + gain).
            for k in [0, p / 2, p - 1] {
                let gain: f64 = (0..kind.regions()).map(|j| pa[j] * b[j * p + k]).sum();
                let an = -(g[k] - i0[k]) * (1.0 + gain);
                let (mut a1, mut a2) = (it.clone(), it.clone());
                a1[k] += h;
                a2[k] -= h;
                let fd = (f(&a1, &pa) - f(&a2, &pa)) / (2.0 * h);
                assert!((an - fd).abs() <= 1e-4 * an.abs().max(1.0), "{kind} df/dIt[{k}]");
            }
        }
    }
}
