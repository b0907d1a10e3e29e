//! Tracker configuration: which search method, appearance model and state-space model, and
//! the thesis's experiment defaults (§8.3: 50×50 grid, 30 iterations, ε = 1e-4 px).
use std::fmt;
use std::str::FromStr;

pub use crate::am::{Am, AmKind, AmParams, AmTerm, IlmKind, NgfEta};
use crate::error::{Error, Result};
use crate::ssm::SsmKind;
use regtrack_kernels::histogram::Regions;

/// The constants of appearance model `am` for search method `sm`: the thesis's
/// ([`AmParams::thesis`]) with Table 8.5's histogram bins for the method (CCRE: 12 for ICLK,
/// 16 for the other gradient-descent methods; MI: 10 for all of them), and two departures:
/// NGF's `η` is the template's mean grid-gradient norm ([`NgfEta::DEFAULT`]), not the
/// thesis's 100, with which NGF converges to a biased point, and LKLD (not in the thesis)
/// takes small windows instead of MTF's (docs/RESULTS.md).
pub fn default_am_params(am: AmKind, sm: SmKind) -> AmParams {
    let mut p = AmParams::thesis(am);
    if am == AmKind::Ngf {
        p.ngf_eta = NgfEta::DEFAULT;
    }
    if am == AmKind::Ccre && sm == SmKind::Iclk {
        p.bins = 12;
    }
    if am == AmKind::Lkld {
        // Small windows: MTF's 3 × 3 windows of 30 × 30 points track no fixture image with the
        // homography (docs/RESULTS.md), 8 × 8 windows of 8 × 8 points (6 apart) with 6 bins
        // and pre-seed 3 track all 7 with ICLK, FCLK and ESM.
        (p.bins, p.preseed, p.regions) = (6, 3.0, Regions { ku: 8, kv: 8, spacing: 6 });
    }
    p
}

/// Search methods (thesis Ch. 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SmKind {
    /// Inverse compositional Lucas-Kanade (thesis §4.1, Eq. 4.7, 4.20; Alg. 1), with the self
    /// Hessian computed once from the template.
    Iclk,
    /// Forward compositional Lucas-Kanade (Eq. 4.5, 4.19; Alg. 2), current self Hessian.
    Fclk,
    /// Forward additive Lucas-Kanade (Eq. 4.4; Alg. 5), current self Hessian.
    Falk,
    /// Inverse additive Lucas-Kanade (Hager-Belhumeur, Eq. 4.8-4.9; Alg. 4), current self
    /// Hessian of the approximated pixel Jacobian.
    Ialk,
    /// Efficient second-order minimisation, in the thesis's general form (Eq. 4.10, 4.18;
    /// Alg. 3): difference of Jacobians, sum of the initial and current self Hessians.
    Esm,
}

/// Which Hessian a gradient-descent search method uses (thesis §4.1.2; spec §3.4). All are the
/// first-order ("self") forms at perfect alignment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum HessianKind {
    /// The template's self Hessian, `H_self(I_0)` with the template's pixel Jacobian (once per
    /// template; ICLK's default).
    InitialSelf,
    /// The current patch's self Hessian, `H_self(I_t)` with the method's current pixel Jacobian
    /// (every iteration; the default of FALK, IALK and FCLK).
    CurrentSelf,
    /// Their sum (Eq. 4.18; the thesis's ESM default).
    SumOfSelf,
    /// ESM only, and its default: the self Hessian of the **mean** pixel Jacobian
    /// `(J_0 + J_t)/2`, the Gauss-Newton Hessian of ESM's own linearisation (Benhimane and
    /// Malis's form; MTF's `esm_hess_type 3`, "Original"). Half the sum of the self Hessians
    /// exceeds it by `(J_0 − J_t)ᵀ(J_0 − J_t)/4`, a damping that grows with the misalignment:
    /// the sum's steps are short far from the optimum, and on large motion ESM with the sum runs
    /// out of iterations where this one converges (docs/RESULTS.md, "ESM's basin"). With an
    /// illumination model it is ESM's only Hessian.
    MeanOfJacobians,
    /// The "Std" Hessian of spec §3.4: Eq. 4.3 at the actual pair `(I_0, I_t)` with the
    /// method's pixel Jacobian, `Jᵀ ∂²f/∂I² J` with `∂²f/∂I_0²` for ICLK and `∂²f/∂I_t²` for
    /// the others (ESM: the current one, with half the difference of Jacobians); with
    /// [`TrackerConfig::second_order`] also `Σ_k ∂f/∂I_k ∂²I_k/∂p²`, the true Newton Hessian.
    /// It runs through the `f64` reference models of [`crate::am`], not the batched kernels:
    /// it is there to compare Hessians (the thesis and Baker-Matthews found it no better), not
    /// for speed. With NGF the whole sampling grid must stay inside the image, and the exact
    /// Hessian of NGF is not negative definite, so the step usually fails (`Singular`).
    Std,
}

impl SmKind {
    /// The Hessian the thesis uses with this method (spec §3.4 table).
    pub fn default_hessian(self) -> HessianKind {
        match self {
            SmKind::Iclk => HessianKind::InitialSelf,
            SmKind::Esm => HessianKind::MeanOfJacobians,
            _ => HessianKind::CurrentSelf,
        }
    }

    /// The gradient-descent search methods.
    pub const ALL: [SmKind; 5] = [SmKind::Falk, SmKind::Ialk, SmKind::Fclk, SmKind::Iclk, SmKind::Esm];

    /// Whether the method differentiates the current patch (everything but ICLK).
    pub fn is_forward(self) -> bool {
        self != SmKind::Iclk
    }

    /// Whether the update is additive (`p ← p + Δp`; FALK, IALK).
    pub fn is_additive(self) -> bool {
        matches!(self, SmKind::Falk | SmKind::Ialk)
    }
}

macro_rules! named_enum {
    ($t:ty, $what:literal, [$($v:path => $name:literal $(| $alias:literal)*),+]) => {
        impl $t {
            /// The name used on the command line and in configs.
            pub const fn name(self) -> &'static str {
                match self { $($v => $name),+ }
            }
        }
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
        impl FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> std::result::Result<Self, String> {
                match s.to_ascii_lowercase().as_str() {
                    $($name $(| $alias)* => Ok($v),)+
                    _ => Err(format!(concat!("unknown ", $what, " '{}' (expected one of: {})"), s, [$($name),+].join(", "))),
                }
            }
        }
    };
}
named_enum!(SmKind, "search method", [
    SmKind::Falk => "falk" | "fa",
    SmKind::Ialk => "ialk" | "ia",
    SmKind::Fclk => "fclk" | "fc",
    SmKind::Iclk => "iclk" | "ic",
    SmKind::Esm => "esm"
]);
named_enum!(HessianKind, "Hessian", [
    HessianKind::InitialSelf => "initial" | "initial-self",
    HessianKind::CurrentSelf => "current" | "current-self",
    HessianKind::SumOfSelf => "sum" | "sum-of-self",
    HessianKind::MeanOfJacobians => "mean" | "mean-of-jacobians",
    HessianKind::Std => "std" | "newton"
]);

/// How a batch spreads its trackers over threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Par {
    /// One thread (the caller's).
    Seq,
    /// Chunks of trackers on the current rayon thread pool (use `ThreadPool::install` to pick
    /// the thread count).
    #[default]
    Rayon,
}

/// One term of a sum of appearance models in a [`TrackerConfig`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AmTermConfig {
    /// The term's model (one of [`AmKind::SUMMABLE`]).
    pub am: AmKind,
    /// Its constants; `None` takes its defaults for the search method ([`default_am_params`]).
    pub am_params: Option<AmParams>,
}

/// Everything that defines a tracker; all trackers of a batch share one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Search method.
    pub sm: SmKind,
    /// Appearance model; [`AmKind::Sum`] for a sum of two, whose terms are [`Self::am_terms`].
    pub am: AmKind,
    /// Constants of the appearance model; `None` takes its defaults for the search method
    /// ([`default_am_params`]). Unused by a sum: each term has its own.
    pub am_params: Option<AmParams>,
    /// A sum's two terms (`am` is [`AmKind::Sum`], [`TrackerConfig::with_sum`]); `None` for
    /// every other model. A constant set by name (`bins=12`) applies to every term that reads
    /// it, so terms that read the same constant must agree on it unless both take their defaults.
    pub am_terms: Option<[AmTermConfig; 2]>,
    /// Illumination model optimised jointly with the warp (thesis §5.3); SSD only.
    pub ilm: Option<IlmKind>,
    /// Track on the three colour channels, concatenated (the thesis's multi-channel AMs,
    /// §A.3.3); frames must then be colour frames ([`crate::Frame::new_rgb`]).
    pub rgb: bool,
    /// State-space model.
    pub ssm: SsmKind,
    /// The Hessian; `None` takes the search method's default ([`SmKind::default_hessian`]).
    pub hessian: Option<HessianKind>,
    /// Adds the second-order term `Σ_k ∂f/∂I_k ∂²I_k/∂p²` (thesis Eq. 4.3, 4.14-4.16, Alg. 1's
    /// second branch; spec §3.4 `sec_ord_hess`) to the [`HessianKind::Std`] Hessian, with the
    /// image's second derivatives by central differences (1 px). Off by default, as in the
    /// thesis. (With a self Hessian the term is identically zero: `∂f(I, I)/∂I = 0` for every
    /// model here, so it is refused there.)
    pub second_order: bool,
    /// Levenberg-Marquardt damping of the gradient-descent steps (thesis §4.1.2.1: δ = 0.01 at
    /// the start of every frame, ×10 and the step undone when the similarity drops, ÷10 when
    /// it rises); `false` (the default) takes plain Gauss-Newton steps.
    pub lm: bool,
    /// Sampling points per row of the grid (default 50).
    pub res_x: usize,
    /// Sampling points per column of the grid (default 50).
    pub res_y: usize,
    /// Maximum iterations per frame (default 30).
    pub max_iters: u32,
    /// Stop when the L2 norm of the change of the 8 corner coordinates falls below this, in
    /// pixels (default 1e-4).
    pub epsilon: f64,
    /// A tracker fails (`LeftImage`) when fewer than this fraction of its sampling points fall
    /// inside the image, which for the gradient search methods ends [`crate::Frame::exact_margin`]
    /// (3 px) inside its edges (default 0.25).
    pub min_valid_fraction: f64,
    /// Selective pixel integration (thesis §4.3, §10.2; spec §3.9): each tracker carries a
    /// per-pixel mask ([`crate::TrackerBatch::set_pixel_mask`]; a cascade sets it from a grid
    /// layer's inliers) and the masked pixels drop out of f and all its derivatives. Off by
    /// default; with it off no mask is stored or applied.
    pub spi: bool,
    /// Selective pixel integration from the residual (`sm::spi`): at every iteration the pixels
    /// whose residual at the current estimate exceeds this many robust standard deviations
    /// (1.4826 × the median absolute residual; the residual of the standardised patches for
    /// every model but SSD) are masked for that iteration, on top of any mask set by the
    /// caller (ESM's self-SPI in MTF, with a robust threshold). Off by default; it costs a
    /// second sampling of the patch per iteration.
    pub spi_residual: Option<f64>,
    /// Threading (default: rayon).
    pub par: Par,
}

impl Default for TrackerConfig {
    /// ICLK + SSD + homography with the thesis defaults.
    fn default() -> Self {
        Self {
            sm: SmKind::Iclk,
            am: AmKind::Ssd,
            am_params: None,
            am_terms: None,
            ilm: None,
            rgb: false,
            ssm: SsmKind::Homography,
            hessian: None,
            second_order: false,
            lm: false,
            res_x: 50,
            res_y: 50,
            max_iters: 30,
            epsilon: 1e-4,
            min_valid_fraction: 0.25,
            spi: false,
            spi_residual: None,
            par: Par::Rayon,
        }
    }
}

impl TrackerConfig {
    /// Colour channels per pixel: 3 with `rgb`, else 1.
    pub fn channels(&self) -> usize {
        if self.rgb {
            3
        } else {
            1
        }
    }

    /// The Hessian in use.
    pub fn hessian_kind(&self) -> HessianKind {
        self.hessian.unwrap_or(self.sm.default_hessian())
    }

    /// The configuration with the sum of models `a + b` (SumOfAMs, [`Am::sum`]), each term
    /// with its default constants.
    pub fn with_sum(self, a: AmKind, b: AmKind) -> Self {
        let term = |am| AmTermConfig { am, am_params: None };
        Self { am: AmKind::Sum, am_params: None, am_terms: Some([term(a), term(b)]), ..self }
    }

    /// The models whose values add up to the configured one, with their constants: the two
    /// terms of a sum, else the model itself.
    pub fn am_parts(&self) -> Vec<(AmKind, AmParams)> {
        let resolved = |am: AmKind, p: Option<AmParams>| (am, p.unwrap_or_else(|| default_am_params(am, self.sm)));
        match (self.am, self.am_terms) {
            (AmKind::Sum, Some(terms)) => terms.iter().map(|t| resolved(t.am, t.am_params)).collect(),
            (am, _) => vec![resolved(am, self.am_params)],
        }
    }

    /// The appearance model's name: the model's, or a sum's terms joined by `+` (`ssd+ncc`).
    pub fn am_name(&self) -> String {
        match (self.am, self.am_terms) {
            (AmKind::Sum, Some([a, b])) => format!("{}+{}", a.am, b.am),
            (am, _) => am.name().to_string(),
        }
    }

    /// Sets the constant `name` (its option name, `AmKind::constants`) with `apply` on the
    /// model's constants, or on those of every term of a sum that reads it; an error naming
    /// the models that read it when none does.
    pub fn set_am_constant(&mut self, name: &str, apply: impl Fn(&mut AmParams)) -> std::result::Result<(), String> {
        let sm = self.sm;
        let set = |am: AmKind, params: &mut Option<AmParams>| {
            let reads = am.constants().contains(&name);
            if reads {
                let mut p = params.unwrap_or_else(|| default_am_params(am, sm));
                apply(&mut p);
                *params = Some(p);
            }
            reads
        };
        let any = match (self.am, self.am_terms.as_mut()) {
            (AmKind::Sum, Some(terms)) => terms.iter_mut().fold(false, |any, t| set(t.am, &mut t.am_params) | any),
            (am, _) => set(am, &mut self.am_params),
        };
        if any {
            Ok(())
        } else {
            Err(unused_constant(name, self.am_name()))
        }
    }

    /// The constants set that differ from the model's defaults (a sum's: its terms', each
    /// once), by option name with the value written out: what a spec string carries.
    pub fn am_changed(&self) -> Vec<(&'static str, String)> {
        let mut out: Vec<(&'static str, String)> = Vec::new();
        let given: Vec<(AmKind, Option<AmParams>)> = match (self.am, self.am_terms) {
            (AmKind::Sum, Some(terms)) => terms.iter().map(|t| (t.am, t.am_params)).collect(),
            (am, _) => vec![(am, self.am_params)],
        };
        for (am, p) in given {
            for c in p.map(|p| p.changed(&default_am_params(am, self.sm))).unwrap_or_default() {
                if !out.iter().any(|(n, _)| *n == c.0) {
                    out.push(c);
                }
            }
        }
        out
    }

    /// Drops constants stored as overrides that equal their model's defaults, so that equal
    /// trackers compare equal.
    pub fn normalize_am(&mut self) {
        let sm = self.sm;
        let drop = |am: AmKind, p: &mut Option<AmParams>| {
            if *p == Some(default_am_params(am, sm)) {
                *p = None;
            }
        };
        drop(self.am, &mut self.am_params);
        for t in self.am_terms.iter_mut().flatten() {
            drop(t.am, &mut t.am_params);
        }
    }

    /// Whether the model, or a term of the sum, is one `pred` accepts.
    pub fn has_am(&self, pred: impl Fn(AmKind) -> bool) -> bool {
        self.am_parts().iter().any(|(k, _)| pred(*k))
    }

    /// The appearance model with its constants, on the configured sampling grid (called
    /// every frame: it allocates nothing).
    pub fn appearance_model(&self) -> Am {
        let grid = (self.res_x, self.res_y);
        let model = |kind: AmKind, p: Option<AmParams>| {
            let mut params = p.unwrap_or_else(|| default_am_params(kind, self.sm));
            params.grid = grid;
            Am { kind, params, terms: None }
        };
        match (self.am, self.am_terms) {
            // (Not `Am::sum`: `validate` reports a term that is itself a sum.)
            (AmKind::Sum, Some(terms)) => {
                let term = |t: &AmTermConfig| AmTerm { kind: t.am, params: model(t.am, t.am_params).params };
                let mut params = AmParams::thesis(AmKind::Sum);
                params.grid = grid;
                Am { kind: AmKind::Sum, params, terms: Some(terms.each_ref().map(term)) }
            }
            (am, _) => model(am, self.am_params),
        }
    }

    /// Checks ranges (the grid resolution is checked when the grid is built).
    pub fn validate(&self) -> Result<()> {
        self.validate_model()?;
        if self.hessian_kind() == HessianKind::MeanOfJacobians && self.sm != SmKind::Esm {
            return Err(Error::Config(format!(
                "the mean-of-Jacobians Hessian is ESM's (the mean of the template's and the current pixel Jacobian); {} has no such pair",
                self.sm
            )));
        }
        if let (true, Some(ilm)) = (self.sm.is_forward(), self.ilm) {
            // The forward methods' ILM path takes the self Hessians of the current and the
            // template's pixel Jacobians; ESM's takes that of their mean only.
            let ok = match self.sm {
                SmKind::Esm => self.hessian_kind() == HessianKind::MeanOfJacobians,
                _ => self.hessian_kind() != HessianKind::Std,
            };
            if !ok {
                return Err(Error::Config(format!(
                    "--ilm {ilm} runs with iclk, falk, ialk and fclk with the self Hessians and with esm with the mean of Jacobians; not with {} and the {} Hessian",
                    self.sm,
                    self.hessian_kind()
                )));
            }
        }
        if let (HessianKind::Std, Some(ilm)) = (self.hessian_kind(), self.ilm) {
            return Err(Error::Config(format!("the std Hessian runs without an illumination model, not with {ilm}")));
        }
        if self.second_order && self.hessian_kind() != HessianKind::Std {
            return Err(Error::Config(format!(
                "the second-order term needs the std Hessian (--hessian std): with the {} self Hessian it is zero, since ∂f(I, I)/∂I = 0",
                self.hessian_kind()
            )));
        }
        if let (Some(ilm), true) = (self.ilm, self.rgb) {
            return Err(Error::Config(format!("the illumination model {ilm} is implemented for gray tracking only")));
        }
        if let (Some(ilm), false) = (self.ilm, self.am == AmKind::Ssd) {
            return Err(Error::Config(format!(
                "the illumination model {ilm} combines with ssd only (thesis §5.3, §9.2.3), not with {}",
                self.am_name()
            )));
        }
        if let Some(c) = self.spi_residual {
            if !(c.is_finite() && c > 0.0) {
                return Err(Error::Config(format!("spi-residual = {c}: must be a positive number of deviations")));
            }
        }
        for (am, p) in self.am_parts().into_iter().filter(|(k, _)| matches!(k, AmKind::Lscv | AmKind::Lkld)) {
            let r = p.regions;
            if r.size(self.res_x, self.res_y).is_none() {
                return Err(Error::Config(format!(
                    "{am}'s {}x{} windows {} points apart do not fit a {}x{} sampling grid",
                    r.ku, r.kv, r.spacing, self.res_x, self.res_y
                )));
            }
        }
        if (self.spi || self.spi_residual.is_some()) && self.am == AmKind::Ngf {
            return Err(Error::Config(
                "spi: ngf differentiates along the sampling grid, so it cannot drop single pixels".into(),
            ));
        }
        if self.max_iters == 0 {
            return Err(Error::Config("max_iters must be at least 1".into()));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return Err(Error::Config(format!("epsilon = {}: must be a positive number", self.epsilon)));
        }
        if !(self.min_valid_fraction > 0.0 && self.min_valid_fraction <= 1.0) {
            return Err(Error::Config(format!("min_valid_fraction = {}: must be in (0, 1]", self.min_valid_fraction)));
        }
        Ok(())
    }
}

impl TrackerConfig {
    /// Checks the appearance model: the constants given of each part (in range, read by the
    /// model), and a sum's terms (two, each of [`AmKind::SUMMABLE`], agreeing on the
    /// constants they share).
    fn validate_model(&self) -> Result<()> {
        match (self.am, &self.am_terms) {
            (AmKind::Sum, None) => return Err(Error::Config("a sum of models needs its two terms (am_terms)".into())),
            (AmKind::Sum, Some(_)) if self.am_params.is_some() => {
                return Err(Error::Config(format!(
                    "{}: a sum's constants are its terms' (am_terms), not am_params",
                    self.am_name()
                )))
            }
            (AmKind::Sum, Some(terms)) => {
                for t in terms {
                    if !AmKind::SUMMABLE.contains(&t.am) {
                        let names: Vec<&str> = AmKind::SUMMABLE.iter().map(|k| k.name()).collect();
                        return Err(Error::Config(format!(
                            "{}: a sum of models takes {} ({} is not one: spss and riu keep per-pixel weights of their own, ngf the template's grid gradient, the scv family runs as ssd on a corrected patch, sad has no derivatives)",
                            self.am_name(),
                            names.join(", "),
                            t.am
                        )));
                    }
                    if let Some(p) = t.am_params {
                        check_constants(t.am, &p, self.sm)?;
                    }
                }
                self.check_shared_constants(terms)?;
            }
            (_, Some(_)) => {
                return Err(Error::Config(format!("am_terms are a sum's; {} is not a sum (am = sum)", self.am)))
            }
            (am, None) => {
                if let Some(p) = self.am_params {
                    check_constants(am, &p, self.sm)?;
                }
            }
        }
        Ok(())
    }

    /// A constant set by name applies to every term that reads it (`TrackerConfig::am_terms`):
    /// a value one term changes from its default, the other term must have too if it reads it.
    fn check_shared_constants(&self, terms: &[AmTermConfig; 2]) -> Result<()> {
        let resolved = |t: &AmTermConfig| t.am_params.unwrap_or_else(|| default_am_params(t.am, self.sm));
        for (i, t) in terms.iter().enumerate() {
            let other = &terms[1 - i];
            let theirs = resolved(other).written();
            for (name, v) in resolved(t).changed(&default_am_params(t.am, self.sm)) {
                let Some((_, w)) = theirs.iter().find(|(n, _)| *n == name && other.am.constants().contains(n)) else {
                    continue;
                };
                if *w != v {
                    return Err(Error::Config(format!(
                        "{}: an option applies to every term that reads it, but {} has {name} = {v} and {} {name} = {w}",
                        self.am_name(),
                        t.am,
                        other.am
                    )));
                }
            }
        }
        Ok(())
    }
}

/// Checks the constants `p` given for the model `am` (not a sum): in range, and only those
/// it reads changed from its defaults for `sm`.
fn check_constants(am: AmKind, p: &AmParams, sm: SmKind) -> Result<()> {
    let eta = p.ngf_eta.value();
    let ok = [p.likelihood_alpha, p.likelihood_beta, p.c1, p.c2, p.riu_c, eta].iter().all(|v| v.is_finite())
        && p.c1 > 0.0
        && p.c2 > 0.0
        && p.riu_c >= 0.0
        && eta > 0.0;
    if !ok {
        return Err(Error::Config(format!(
            "invalid appearance-model constants: c1 = {}, c2 = {}, riu-c = {}, ngf-eta = {} (c1, c2, ngf-eta > 0, riu-c >= 0, all finite)",
            short(p.c1),
            short(p.c2),
            short(p.riu_c),
            p.ngf_eta
        )));
    }
    if let Some((name, _)) =
        p.changed(&default_am_params(am, sm)).into_iter().find(|(n, _)| !am.constants().contains(n))
    {
        return Err(Error::Config(unused_constant(name, am)));
    }
    let max = regtrack_kernels::histogram::MAX_BINS;
    let least = if am.is_parzen() { 4 } else { 2 };
    if am.constants().contains(&"bins") && !(least..=max).contains(&p.bins) {
        return Err(Error::Config(format!("bins = {}: {am} takes {least} to {max} histogram bins", p.bins)));
    }
    if !(p.preseed.is_finite() && p.preseed >= 0.0) {
        return Err(Error::Config(format!("preseed = {}: must be a count >= 0", p.preseed)));
    }
    Ok(())
}

/// A number for a message: at most 6 decimals, trailing zeros dropped (`6.502500000000001`
/// prints as `6.5025`).
pub fn short(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// The message for a model constant set for a model that does not read it (`am` its name).
pub fn unused_constant(name: &str, am: impl fmt::Display) -> String {
    format!("{name} is a constant of {}; {am} does not use it", AmKind::using_constant(name).join(" and "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_defaults_validate() {
        assert_eq!("ICLK".parse::<SmKind>().unwrap(), SmKind::Iclk);
        assert_eq!("ssd".parse::<AmKind>().unwrap().to_string(), "ssd");
        assert_eq!("esm".parse::<SmKind>().unwrap(), SmKind::Esm);
        assert!("lk".parse::<SmKind>().unwrap_err().contains("iclk"));
        TrackerConfig::default().validate().unwrap();
        assert_eq!(
            (short(6.502500000000001), short(-1.0), short(1e-4), short(58.5225)),
            ("6.5025".into(), "-1".into(), "0.0001".into(), "58.5225".into())
        );
        let bad = TrackerConfig { epsilon: f64::NAN, ..Default::default() };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn the_mean_of_jacobians_hessian_is_esms_alone() {
        assert_eq!("mean".parse::<HessianKind>().unwrap(), HessianKind::MeanOfJacobians);
        let mean = |sm, am, ilm| TrackerConfig {
            sm,
            am,
            ilm,
            hessian: Some(HessianKind::MeanOfJacobians),
            ..Default::default()
        };
        assert_eq!(SmKind::Esm.default_hessian(), HessianKind::MeanOfJacobians);
        for am in [AmKind::Ssd, AmKind::Ncc, AmKind::Ngf] {
            mean(SmKind::Esm, am, None).validate().unwrap();
        }
        mean(SmKind::Esm, AmKind::Ssd, Some(IlmKind::Gb)).validate().unwrap();
        for sm in [SmKind::Iclk, SmKind::Fclk, SmKind::Falk, SmKind::Ialk] {
            let e = mean(sm, AmKind::Ssd, None).validate().unwrap_err().to_string();
            assert!(e.contains("mean-of-Jacobians Hessian is ESM's"), "{e}");
        }
        let sum_ilm = TrackerConfig {
            hessian: Some(HessianKind::SumOfSelf),
            ..mean(SmKind::Esm, AmKind::Ssd, Some(IlmKind::Gb))
        };
        assert!(sum_ilm.validate().unwrap_err().to_string().contains("esm with the mean of Jacobians"));
    }
}
