//! Appearance models (thesis Ch. 5): the similarity `f(I_0, I_t)` that a tracker maximises,
//! its pixel gradients and Hessians contracted with pixel Jacobians (thesis §4.1, Eq. 4.2-4.18),
//! the particle-filter likelihood (§4.2.1.2, Table 8.4) and the nearest-neighbour distance
//! feature (§7.2.3).
//!
//! [`Am`] is the `f64` reference implementation over plain pixel vectors: the specification and
//! the test oracle. The batch engine computes the same quantities with the SIMD kernels
//! (`crate::sm`), and tests compare the two.
//!
//! Conventions (spec §0): `f` is maximised; `∂f/∂I` are row vectors; a pixel Jacobian `J` is
//! given as `S` planes of `P` values (`j[s*P + k] = ∂I_k/∂p_s`); p-space Hessians are `S×S`
//! row-major and negative semidefinite near a maximum.
mod ccre;
pub mod ilm;
mod kind;
mod kld;
mod lkld;
mod mi;
mod ncc;
mod ngf;
mod riu;
mod scv;
mod spss;
mod ssd;
mod ssim;
mod sum;

pub use ilm::IlmKind;
pub use kind::{AmKind, AmParams, NgfEta};
pub use sum::AmTerm;

use crate::error::{Error, Result};

/// An appearance model with its constants, or a sum of two ([`Am::sum`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Am {
    /// Which model ([`AmKind::Sum`] for a sum).
    pub kind: AmKind,
    /// Its constants (a sum's are unused but for the grid: each term has its own).
    pub params: AmParams,
    /// A sum's two terms; `None` for every other model.
    pub terms: Option<[AmTerm; 2]>,
}

/// The sampling-grid shape NGF needs for its patch gradients; set with [`Am::with_grid`].
fn grid_of(am: &Am, p: usize) -> Result<(usize, usize)> {
    let (x, y) = am.params.grid;
    if x * y != p || x < 2 || y < 2 {
        return Err(Error::Config(format!(
            "NGF needs the patch's grid shape: {x}x{y} does not hold {p} pixels (Am::with_grid)"
        )));
    }
    Ok((x, y))
}

fn check_pair(i0: &[f64], it: &[f64]) -> Result<usize> {
    if i0.len() != it.len() || i0.is_empty() {
        return Err(Error::Config(format!("patches of {} and {} pixels", i0.len(), it.len())));
    }
    if i0.iter().chain(it).any(|v| !v.is_finite()) {
        return Err(Error::Config("a pixel value is not finite".into()));
    }
    Ok(i0.len())
}

fn check_jacobian(p: usize, j: &[f64], dof: usize) -> Result<()> {
    if j.len() != p * dof || dof == 0 {
        return Err(Error::Config(format!(
            "a pixel Jacobian of {} values for {p} pixels and {dof} parameters",
            j.len()
        )));
    }
    Ok(())
}

impl Am {
    /// `kind` with its thesis constants.
    pub fn new(kind: AmKind) -> Self {
        Self { kind, params: AmParams::thesis(kind), terms: None }
    }

    /// The model with the template's constants resolved for template `i0`: NGF's
    /// template-relative `η` becomes the fixed value the tracker uses (`NgfEta::resolve`), the
    /// model the batch runs once the template is taken.
    pub fn for_template(&self, i0: &[f64]) -> Result<Am> {
        if self.kind == AmKind::Sum {
            let [a, b] = self.sum_terms()?;
            return Am::sum(a.for_template(i0)?, b.for_template(i0)?);
        }
        let mut a = *self;
        if let (AmKind::Ngf, NgfEta::Template(_)) = (self.kind, self.params.ngf_eta) {
            let (x, y) = grid_of(self, i0.len())?;
            a.params.ngf_eta = NgfEta::Fixed(self.params.ngf_eta.resolve(ngf::mean_gradient_norm(i0, x, y)));
        }
        Ok(a)
    }

    /// `kind` on patches sampled on a `res_x × res_y` grid (needed by NGF).
    pub fn with_grid(kind: AmKind, res_x: usize, res_y: usize) -> Self {
        let mut a = Self::new(kind);
        a.params.grid = (res_x, res_y);
        a
    }

    fn fields(&self, i0: &[f64], it: &[f64]) -> Result<ngf::Fields> {
        let (x, y) = grid_of(self, it.len())?;
        // (A template-relative η is the template's constant: derivatives with respect to I_0
        // hold it fixed only when it is resolved first, `Am::for_template`.)
        let eta = self.params.ngf_eta.resolve(ngf::mean_gradient_norm(i0, x, y));
        Ok(ngf::Fields::new(i0, it, x, y, eta))
    }

    /// The SCV family's pair with its mapped side (`am::scv`).
    fn mapped(&self, i0: &[f64], it: &[f64]) -> Result<scv::Mapped> {
        let bins = self.params.bins;
        if !(2..=regtrack_kernels::histogram::MAX_BINS).contains(&bins) {
            return Err(Error::Config(format!(
                "{}: {bins} bins (2 to {})",
                self.kind,
                regtrack_kernels::histogram::MAX_BINS
            )));
        }
        match self.kind {
            AmKind::Scv => Ok(scv::Mapped::global(i0, it, bins, false)),
            AmKind::Rscv => Ok(scv::Mapped::global(i0, it, bins, true)),
            _ => scv::Mapped::local(i0, it, bins, self.params.grid, self.params.regions),
        }
    }

    /// MI's joint histogram of the pair (`am::mi`).
    fn joint(&self, i0: &[f64], it: &[f64]) -> Result<mi::Joint> {
        mi::Joint::new(i0, it, self.params.bins, self.params.preseed)
    }

    /// KLD's two marginals (`am::kld`).
    fn marginals(&self, i0: &[f64], it: &[f64]) -> Result<kld::Marginals> {
        kld::Marginals::new(i0, it, self.params.bins, self.params.preseed)
    }

    /// LKLD's windows of the pair on the model's grid (`am::lkld`; `Am::with_grid`).
    fn local(&self, i0: &[f64], it: &[f64]) -> Result<lkld::Local> {
        let p = &self.params;
        lkld::Local::new(i0, it, p.grid, p.regions, (p.bins, p.preseed), None)
    }

    /// CCRE's cumulative joint histogram of the pair (`am::ccre`).
    fn cumulative(&self, i0: &[f64], it: &[f64]) -> Result<ccre::Cumulative> {
        ccre::Cumulative::new(i0, it, self.params.bins, self.params.preseed)
    }

    fn no_derivatives(&self) -> Error {
        Error::Config(format!("{} has no derivatives; use it with the stochastic search methods", self.kind))
    }

    /// `f* = f(I, I)`, the maximum, for a patch of `p` pixels.
    /// For NGF, which depends on the patch, this is `f(I_0, I_0)` only when called through
    /// [`similarity`](Self::similarity); here it returns `NaN`. The SCV family's `f(I, I)`
    /// depends on the patch too (its quantisation floor, `am::scv`), and so do MI's and
    /// CCRE's: `NaN`.
    pub fn f_star(&self, p: usize) -> f64 {
        match self.kind {
            AmKind::Sum => self.sum_terms().map_or(f64::NAN, |[a, b]| a.f_star(p) + b.f_star(p)),
            AmKind::Ngf | AmKind::Scv | AmKind::Rscv | AmKind::Lscv | AmKind::Mi | AmKind::Ccre => f64::NAN,
            AmKind::Ssd | AmKind::Sad | AmKind::Zncc | AmKind::Riu | AmKind::Kld | AmKind::Lkld => 0.0,
            AmKind::Ncc | AmKind::Ssim => 1.0,
            AmKind::Spss => p as f64,
        }
    }

    /// Whether `f(a, b) = f(b, a)` (false for RIU, CCRE, KLD, LKLD and the SCV family, and a
    /// sum with one of them).
    pub fn is_symmetric(&self) -> bool {
        !self.any_part(|k| matches!(k, AmKind::Riu | AmKind::Ccre | AmKind::Kld | AmKind::Lkld) || k.is_conditional())
    }

    /// Whether the model has the derivatives gradient-descent search methods need.
    pub fn is_differentiable(&self) -> bool {
        !self.any_part(|k| k == AmKind::Sad)
    }

    /// The similarity `f(I_0, I_t)`.
    pub fn similarity(&self, i0: &[f64], it: &[f64]) -> Result<f64> {
        check_pair(i0, it)?;
        Ok(match self.kind {
            AmKind::Sum => {
                let [a, b] = self.sum_terms()?;
                a.similarity(i0, it)? + b.similarity(i0, it)?
            }
            AmKind::Ssd => ssd::f(i0, it),
            AmKind::Sad => -i0.iter().zip(it).map(|(a, b)| (a - b).abs()).sum::<f64>(),
            AmKind::Ncc => ncc::Pair::new(i0, it)?.f,
            AmKind::Zncc => it.len() as f64 * (ncc::Pair::new(i0, it)?.f - 1.0),
            AmKind::Ssim => ssim::Stats::new(i0, it, self.params.c1, self.params.c2).f,
            AmKind::Spss => spss::f(i0, it, self.params.c1),
            AmKind::Riu => self.ratio(i0, it)?.f,
            AmKind::Ngf => self.fields(i0, it)?.f(),
            AmKind::Scv | AmKind::Rscv | AmKind::Lscv => self.mapped(i0, it)?.f(),
            AmKind::Mi => self.joint(i0, it)?.f(),
            AmKind::Ccre => self.cumulative(i0, it)?.f(),
            AmKind::Kld => self.marginals(i0, it)?.f(),
            AmKind::Lkld => self.local(i0, it)?.f(),
        })
    }

    /// `∂f/∂I_t` into `out` (length `P`).
    pub fn df_dit(&self, i0: &[f64], it: &[f64], out: &mut [f64]) -> Result<()> {
        let p = check_pair(i0, it)?;
        assert_eq!(out.len(), p, "df_dit: output length");
        match self.kind {
            AmKind::Sum => self.add_terms(out, |a, o| a.df_dit(i0, it, o))?,
            AmKind::Ssd => ssd::df_dit(i0, it, out),
            AmKind::Sad => return Err(self.no_derivatives()),
            AmKind::Ncc | AmKind::Zncc => {
                ncc::Pair::new(i0, it)?.df_dit(out);
                self.zncc_scale(out, p);
            }
            AmKind::Ssim => ssim::Stats::new(i0, it, self.params.c1, self.params.c2).df_dit(out),
            AmKind::Spss => spss::df_dit(i0, it, self.params.c1, out),
            AmKind::Riu => self.ratio(i0, it)?.df_dit(out),
            AmKind::Ngf => self.fields(i0, it)?.df_dit(out),
            AmKind::Scv | AmKind::Rscv | AmKind::Lscv => self.mapped(i0, it)?.df_dit(out),
            AmKind::Mi => self.joint(i0, it)?.gradient(out),
            AmKind::Ccre => self.cumulative(i0, it)?.gradient_t(out),
            AmKind::Kld => self.marginals(i0, it)?.gradient_t(out),
            AmKind::Lkld => self.local(i0, it)?.gradient(false, out),
        }
        Ok(())
    }

    /// `∂f/∂I_0` into `out` (length `P`).
    pub fn df_di0(&self, i0: &[f64], it: &[f64], out: &mut [f64]) -> Result<()> {
        if self.kind == AmKind::Sum {
            check_pair(i0, it)?;
            assert_eq!(out.len(), i0.len(), "df_di0: output length");
            return self.add_terms(out, |a, o| a.df_di0(i0, it, o));
        }
        if !self.is_symmetric() {
            // The asymmetric models' template derivatives of their own.
            check_pair(i0, it)?;
            assert_eq!(out.len(), i0.len(), "df_di0: output length");
            match self.kind {
                AmKind::Riu => self.ratio(i0, it)?.df_di0(out),
                AmKind::Ccre => self.cumulative(i0, it)?.gradient_0(out),
                AmKind::Kld => self.marginals(i0, it)?.gradient_0(out),
                AmKind::Lkld => self.local(i0, it)?.gradient(true, out),
                _ => self.mapped(i0, it)?.df_di0(out),
            }
            return Ok(());
        }
        // The symmetric models: ∂f(I0, It)/∂I0 = ∂f(It, I0)/∂It.
        self.df_dit(it, i0, out)
    }

    fn ratio(&self, i0: &[f64], it: &[f64]) -> Result<riu::Ratio> {
        if i0.iter().chain(it).any(|v| v + self.params.riu_c <= 0.0) {
            return Err(Error::Config(format!("RIU needs pixel values above −C = {}", -self.params.riu_c)));
        }
        Ok(riu::Ratio::new(i0, it, self.params.riu_c))
    }

    fn zncc_scale(&self, v: &mut [f64], p: usize) {
        if self.kind == AmKind::Zncc {
            v.iter_mut().for_each(|x| *x *= p as f64);
        }
    }

    /// `Jᵀ (∂²f/∂I_t²) J` (first-order "current" Hessian, Eq. 4.13 form at the actual pair).
    pub fn curr_hessian(&self, i0: &[f64], it: &[f64], j: &[f64], dof: usize, out: &mut [f64]) -> Result<()> {
        let p = check_pair(i0, it)?;
        check_jacobian(p, j, dof)?;
        assert_eq!(out.len(), dof * dof, "curr_hessian: output size");
        match self.kind {
            AmKind::Sum => self.add_terms(out, |a, o| a.curr_hessian(i0, it, j, dof, o))?,
            AmKind::Ssd => ssd::neg_jtj(j, dof, p, out),
            AmKind::Sad => return Err(self.no_derivatives()),
            AmKind::Ncc | AmKind::Zncc => {
                ncc::Pair::new(i0, it)?.hessian_t(j, dof, out);
                self.zncc_scale(out, p);
            }
            AmKind::Ssim => ssim::Stats::new(i0, it, self.params.c1, self.params.c2).hessian_t(j, dof, out),
            AmKind::Spss => spss::hessian_t(i0, it, self.params.c1, j, dof, out),
            AmKind::Riu => self.ratio(i0, it)?.hessian_t(j, dof, out),
            AmKind::Ngf => self.fields(i0, it)?.hessian_t(j, dof, out),
            AmKind::Scv | AmKind::Rscv | AmKind::Lscv => self.mapped(i0, it)?.hessian(j, dof, out),
            AmKind::Mi => self.joint(i0, it)?.hessian(j, dof, out),
            AmKind::Ccre => self.cumulative(i0, it)?.hessian_t(j, dof, out),
            AmKind::Kld => self.marginals(i0, it)?.hessian(false, j, dof, out),
            AmKind::Lkld => self.local(i0, it)?.hessian(false, j, dof, out),
        }
        Ok(())
    }

    /// `Jᵀ (∂²f/∂I_0²) J` (first-order "initial" Hessian, Eq. 4.12 form at the actual pair).
    pub fn init_hessian(&self, i0: &[f64], it: &[f64], j: &[f64], dof: usize, out: &mut [f64]) -> Result<()> {
        if self.kind == AmKind::Sum {
            let p = check_pair(i0, it)?;
            check_jacobian(p, j, dof)?;
            assert_eq!(out.len(), dof * dof, "init_hessian: output size");
            return self.add_terms(out, |a, o| a.init_hessian(i0, it, j, dof, o));
        }
        if self.kind.is_conditional() {
            // The Gauss-Newton Hessian, the same for either argument.
            return self.curr_hessian(i0, it, j, dof, out);
        }
        if !self.is_symmetric() {
            let p = check_pair(i0, it)?;
            check_jacobian(p, j, dof)?;
            assert_eq!(out.len(), dof * dof, "init_hessian: output size");
            match self.kind {
                AmKind::Riu => self.ratio(i0, it)?.hessian_0(j, dof, out),
                AmKind::Ccre => self.cumulative(i0, it)?.hessian_0(j, dof, out),
                AmKind::Kld => self.marginals(i0, it)?.hessian(true, j, dof, out),
                _ => self.local(i0, it)?.hessian(true, j, dof, out),
            }
            return Ok(());
        }
        self.curr_hessian(it, i0, j, dof, out)
    }

    /// The self Hessian `Jᵀ ∂²f(I, I)/∂I² J` (Eq. 4.12/4.13): the Hessian at perfect alignment.
    pub fn self_hessian(&self, i: &[f64], j: &[f64], dof: usize, out: &mut [f64]) -> Result<()> {
        self.curr_hessian(i, i, j, dof, out)
    }

    /// Adds the second-order term `Σ_k (∂f/∂I_k) ∂²I_k/∂p²` to `out`, given the pixel gradient
    /// `df_di` and the pixel Hessians `d2i[(a*dof + b)*P + k] = ∂²I_k/∂p_a∂p_b`.
    pub fn add_second_order(&self, df_di: &[f64], d2i: &[f64], dof: usize, out: &mut [f64]) {
        let p = df_di.len();
        assert!(d2i.len() == dof * dof * p && out.len() == dof * dof, "add_second_order: sizes");
        for ab in 0..dof * dof {
            out[ab] += (0..p).map(|k| df_di[k] * d2i[ab * p + k]).sum::<f64>();
        }
    }

    /// `∂f/∂p = (∂f/∂I) J` (Eq. 4.2) into `out` (length `dof`).
    pub fn jacobian(df_di: &[f64], j: &[f64], dof: usize, out: &mut [f64]) {
        let p = df_di.len();
        assert!(j.len() == dof * p && out.len() == dof, "jacobian: sizes");
        for s in 0..dof {
            out[s] = (0..p).map(|k| df_di[k] * j[s * p + k]).sum();
        }
    }

    /// The ESM Jacobian `∂f/∂I_t J_t − ∂f/∂I_0 J_0` (Eq. 4.10).
    pub fn difference_of_jacobians(
        &self,
        i0: &[f64],
        it: &[f64],
        j0: &[f64],
        jt: &[f64],
        dof: usize,
        out: &mut [f64],
    ) -> Result<()> {
        let p = check_pair(i0, it)?;
        let (mut gt, mut g0) = (vec![0.0; p], vec![0.0; p]);
        self.df_dit(i0, it, &mut gt)?;
        self.df_di0(i0, it, &mut g0)?;
        let (mut a, mut b) = (vec![0.0; dof], vec![0.0; dof]);
        Self::jacobian(&gt, jt, dof, &mut a);
        Self::jacobian(&g0, j0, dof, &mut b);
        out.iter_mut().zip(a.iter().zip(&b)).for_each(|(o, (x, y))| *o = x - y);
        Ok(())
    }

    /// The ESM Hessian `H_self(I_0, J_0) + H_self(I_t, J_t)` (Eq. 4.18).
    pub fn sum_of_self_hessians(
        &self,
        i0: &[f64],
        it: &[f64],
        j0: &[f64],
        jt: &[f64],
        dof: usize,
        out: &mut [f64],
    ) -> Result<()> {
        let mut h = vec![0.0; dof * dof];
        self.self_hessian(i0, j0, dof, out)?;
        self.self_hessian(it, jt, dof, &mut h)?;
        out.iter_mut().zip(&h).for_each(|(o, v)| *o += v);
        Ok(())
    }

    /// The particle-filter likelihood `L_f ∈ [0, 1]` of a similarity value `f` over `p` pixels,
    /// in the per-model form MTF uses (spec §11) with the Table 8.4 constants.
    /// A sum's is `NaN`: its terms' need their own `f` ([`likelihood_of`](Self::likelihood_of)).
    pub fn likelihood(&self, f: f64, p: usize) -> f64 {
        if self.kind == AmKind::Sum {
            return f64::NAN;
        }
        let (a, n) = (self.params.likelihood_alpha, p.max(1) as f64);
        let l = match self.kind {
            // (The SCV family: f in bin units, spec §11.)
            AmKind::Ssd | AmKind::Scv | AmKind::Rscv | AmKind::Lscv => (-a * (-f / n).max(0.0).sqrt()).exp(),
            AmKind::Sad => (-a * (-f / n).max(0.0)).exp(),
            // f = P(NCC − 1): exp(−2α(1 − NCC)) = exp(2α f / P).
            AmKind::Zncc => (2.0 * a * f / n).exp(),
            // (MI: MTF's numerator 1, not f*, spec §11.)
            AmKind::Ncc | AmKind::Ssim | AmKind::Mi => {
                if f <= 0.0 {
                    0.0
                } else {
                    (-a * (1.0 / f - 1.0).powi(2)).exp()
                }
            }
            // SPSS: f* = P.
            AmKind::Spss => (a * (f - n)).exp(),
            // RIU: f <= 0. KLD and LKLD: f <= 0, LKLD's form in MTF (spec §15).
            AmKind::Riu | AmKind::Kld | AmKind::Lkld => (a * f).exp(),
            // NGF: exp(−α (1 − f/(f* + β))²) and CCRE, Eq. 4.22, need f*; see
            // `likelihood_at`. (A sum: above.)
            AmKind::Ngf | AmKind::Ccre | AmKind::Sum => f64::NAN,
        };
        if l.is_finite() {
            l.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// The likelihood of the models whose maximum `f* = f(I_0, I_0)` depends on the template
    /// (spec §11): NGF's `exp(−α (1 − f/(f* + β))²)` and CCRE's Eq. 4.22,
    /// `exp(−α ((f* + β)/f − 1)²)` (0 for `f ≤ 0`); the others' [`likelihood`](Self::likelihood).
    pub fn likelihood_at(&self, f: f64, f_star: f64, p: usize) -> f64 {
        let (a, b) = (self.params.likelihood_alpha, self.params.likelihood_beta);
        let l = match self.kind {
            AmKind::Ngf => (-a * (1.0 - f / (f_star + b)).powi(2)).exp(),
            AmKind::Ccre if f <= 0.0 => 0.0,
            AmKind::Ccre => (-a * ((f_star + b) / f - 1.0).powi(2)).exp(),
            _ => return self.likelihood(f, p),
        };
        if l.is_finite() {
            l.clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Length of the nearest-neighbour distance feature of a `p`-pixel patch (a sum's: its
    /// terms' one after the other).
    pub fn dist_feature_len(&self, p: usize) -> usize {
        self.parts().count() * p
    }

    /// Whether the distance feature is the patch itself (every model but NCC, ZNCC and sums).
    pub fn dist_feature_is_patch(&self) -> bool {
        !matches!(self.kind, AmKind::Ncc | AmKind::Zncc | AmKind::Sum)
    }

    /// The distance feature `D(I)` (spec §1: as much work as possible goes here).
    pub fn dist_feature(&self, i: &[f64], out: &mut [f64]) -> Result<()> {
        assert_eq!(out.len(), self.dist_feature_len(i.len()), "dist_feature: output length");
        check_pair(i, i)?;
        match self.kind {
            AmKind::Sum => {
                let [a, b] = self.sum_terms()?;
                let (oa, ob) = out.split_at_mut(i.len());
                a.dist_feature(i, oa)?;
                b.dist_feature(i, ob)?;
            }
            _ if self.dist_feature_is_patch() => out.copy_from_slice(i),
            _ => {
                let (mean, norm) = ncc::centre(i)?;
                let s = if self.kind == AmKind::Ncc { 1.0 / norm } else { (i.len() as f64).sqrt() / norm };
                out.iter_mut().zip(i).for_each(|(o, v)| *o = (v - mean) * s);
            }
        }
        Ok(())
    }

    /// The cheap distance between two features, a dissimilarity (`≈ −f` up to constants). For the
    /// asymmetric RIU and the SCV family, `a` is the template's feature.
    pub fn distance(&self, a: &[f64], b: &[f64]) -> f64 {
        let it = a.iter().zip(b);
        match self.kind {
            // The terms' features one after the other (`dist_feature`).
            AmKind::Sum => self.sum_terms().map_or(f64::INFINITY, |[x, y]| {
                let h = a.len() / 2;
                x.distance(&a[..h], &b[..h]) + y.distance(&a[h..], &b[h..])
            }),
            AmKind::Ssd | AmKind::Zncc => it.map(|(x, y)| (x - y) * (x - y)).sum(),
            AmKind::Sad => it.map(|(x, y)| (x - y).abs()).sum(),
            AmKind::Ncc => -it.map(|(x, y)| x * y).sum::<f64>(),
            // The structural models keep the patch as their feature; the distance is −f.
            AmKind::Ssim => -ssim::Stats::new(a, b, self.params.c1, self.params.c2).f,
            AmKind::Spss => -spss::f(a, b, self.params.c1),
            // Not symmetric: `a` is the template's feature, `b` the candidate's.
            AmKind::Riu => self.ratio(a, b).map_or(f64::INFINITY, |r| -r.f),
            AmKind::Ngf => self.fields(a, b).map_or(f64::INFINITY, |f| -f.f()),
            // The histogram is rebuilt from the pair (spec §4.2: O(P + L)).
            AmKind::Scv | AmKind::Rscv | AmKind::Lscv => self.mapped(a, b).map_or(f64::INFINITY, |m| -m.f()),
            // The joint histogram is rebuilt from the pair (spec §6: O(16 P + L²)).
            AmKind::Mi => self.joint(a, b).map_or(f64::INFINITY, |j| -j.f()),
            // Not symmetric: `a` is the template's feature (spec §7).
            AmKind::Ccre => self.cumulative(a, b).map_or(f64::INFINITY, |j| -j.f()),
            AmKind::Kld => self.marginals(a, b).map_or(f64::INFINITY, |m| -m.f()),
            AmKind::Lkld => self.local(a, b).map_or(f64::INFINITY, |m| -m.f()),
        }
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_ccre;
#[cfg(test)]
mod tests_kld;
#[cfg(test)]
mod tests_lkld;
#[cfg(test)]
mod tests_mi;
#[cfg(test)]
mod tests_parzen;
#[cfg(test)]
mod tests_scv;
#[cfg(test)]
mod tests_sum;
