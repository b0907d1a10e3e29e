//! The appearance-model catalogue and the models' constants (thesis Table 8.4, §8.3).
use std::fmt;
use std::str::FromStr;

use regtrack_kernels::histogram::Regions;

/// Appearance models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AmKind {
    /// Sum of squared differences, `f = −½‖I_t − I_0‖²` (§5.1.1).
    Ssd,
    /// Sum of absolute differences, `f = −Σ|I_t − I_0|` (MTF; no derivatives: stochastic SMs).
    Sad,
    /// Zero-mean normalised cross-correlation as an L2 model, `f = −½‖Î_t − Î_0‖²` with
    /// `Î = (I − μ)/σ` (§5.1.5); `f = P (NCC − 1)`.
    Zncc,
    /// Normalised cross-correlation, `f = î_0 · î_t ∈ [−1, 1]` (§5.2.1).
    Ncc,
    /// Structural similarity over the whole patch (§5.2.4), `f ∈ (0, 1]`.
    Ssim,
    /// Sum of pixel-wise SSIM (§5.2.5), `f ≤ P`.
    Spss,
    /// Ratio image uniformity (§5.2.6), `f = −Var(R)/mean(R) ≤ 0`, `R = (I_t + C)/(I_0 + C)`.
    Riu,
    /// Normalised gradient fields (§5.2.7), `f = Σ_k r_k²` over the patch grid.
    Ngf,
    /// Sum of conditional variance (§5.1.2): SSD in bin units against the template mapped
    /// through the joint histogram's conditional means, `Î_0 = E[I_t | I_0]`.
    Scv,
    /// Reversed SCV (§5.1.3): the current patch mapped into the template's intensities,
    /// `Î_t = E[I_0 | I_t]`.
    Rscv,
    /// Localised SCV (§5.1.4): affine fits of SCV's map over overlapping windows of the patch,
    /// blended per pixel.
    Lscv,
    /// Mutual information (§5.2.2) of the cubic B-spline Parzen joint histogram (partition of
    /// unity, pre-seeded), `f ≤ min(H_t, H_0)`.
    Mi,
    /// Cross cumulative residual entropy (§5.2.3): the current patch's cumulative B-spline
    /// histogram against the template's Parzen window (pre-seeded, partition of unity); not
    /// symmetric.
    Ccre,
    /// The negated Kullback-Leibler divergence of the two patches' B-spline Parzen histograms
    /// (MTF; thesis Ch. 5 intro: excluded from the study, weak with high-DOF SSMs), `f ≤ 0`;
    /// not symmetric.
    Kld,
    /// Localised KLD (MTF; spec §15): KLD summed over LSCV's overlapping windows of the
    /// sampling grid, each window's marginals over its own pixels, `f ≤ 0`; not symmetric.
    Lkld,
    /// A sum of two models (MTF's SumOfAMs; spec §15), `f = f_1 + f_2`, every derivative the
    /// sum of the terms' (`Am::sum`; written `ssd+ncc`). Not in [`AmKind::ALL`]: the kind of
    /// an [`Am`](super::Am) whose terms are two of the others.
    Sum,
}

impl AmKind {
    /// Every model.
    pub const ALL: [AmKind; 15] = [
        AmKind::Ssd,
        AmKind::Sad,
        AmKind::Zncc,
        AmKind::Ncc,
        AmKind::Ssim,
        AmKind::Spss,
        AmKind::Riu,
        AmKind::Ngf,
        AmKind::Scv,
        AmKind::Rscv,
        AmKind::Lscv,
        AmKind::Mi,
        AmKind::Ccre,
        AmKind::Kld,
        AmKind::Lkld,
    ];

    /// The name used on the command line and in configs.
    pub const fn name(self) -> &'static str {
        match self {
            AmKind::Ssd => "ssd",
            AmKind::Sad => "sad",
            AmKind::Zncc => "zncc",
            AmKind::Ncc => "ncc",
            AmKind::Ssim => "ssim",
            AmKind::Spss => "spss",
            AmKind::Riu => "riu",
            AmKind::Ngf => "ngf",
            AmKind::Scv => "scv",
            AmKind::Rscv => "rscv",
            AmKind::Lscv => "lscv",
            AmKind::Mi => "mi",
            AmKind::Ccre => "ccre",
            AmKind::Kld => "kld",
            AmKind::Lkld => "lkld",
            AmKind::Sum => "sum",
        }
    }

    /// Whether the model is of the conditional-variance family (SCV, RSCV, LSCV): SSD in bin
    /// units against a patch remapped through the joint histogram (`am::scv`).
    pub const fn is_conditional(self) -> bool {
        matches!(self, AmKind::Scv | AmKind::Rscv | AmKind::Lscv)
    }

    /// The models a sum of models runs with in the gradient-descent search methods (SSD, ZNCC,
    /// NCC, SSIM, MI, CCRE, KLD, LKLD): the ones whose batch derivatives need no lane of their
    /// own. SPSS and RIU keep per-pixel weights in the block, NGF the template's grid
    /// gradient, the SCV family corrects the current patch for SSD, and SAD has no derivatives;
    /// the `f64` reference [`Am::sum`](super::Am::sum) takes any two.
    pub const SUMMABLE: [AmKind; 8] =
        [AmKind::Ssd, AmKind::Zncc, AmKind::Ncc, AmKind::Ssim, AmKind::Mi, AmKind::Ccre, AmKind::Kld, AmKind::Lkld];

    /// Whether the model is one of the information-theoretic ones on B-spline Parzen
    /// histograms (MI, CCRE, KLD: `kernels::mutual`; LKLD: `kernels::local_kld`).
    pub const fn is_parzen(self) -> bool {
        matches!(self, AmKind::Mi | AmKind::Ccre | AmKind::Kld | AmKind::Lkld)
    }
}

impl AmKind {
    /// The constants of [`AmParams`] this model reads, by their option names (`c1`, `c2`,
    /// `riu-c`, `ngf-eta`, `bins`, `preseed`); setting any other one is a mistake the configuration refuses.
    pub const fn constants(self) -> &'static [&'static str] {
        match self {
            AmKind::Ssim => &["c1", "c2"],
            AmKind::Spss => &["c1"],
            AmKind::Riu => &["riu-c"],
            AmKind::Ngf => &["ngf-eta"],
            AmKind::Scv | AmKind::Rscv | AmKind::Lscv => &["bins"],
            AmKind::Mi | AmKind::Ccre | AmKind::Kld | AmKind::Lkld => &["bins", "preseed"],
            // (A sum reads its terms' constants: `Am::terms`.)
            AmKind::Ssd | AmKind::Sad | AmKind::Zncc | AmKind::Ncc | AmKind::Sum => &[],
        }
    }

    /// The models that read the constant `name` (see [`AmKind::constants`]).
    pub fn using_constant(name: &str) -> Vec<&'static str> {
        AmKind::ALL.iter().filter(|k| k.constants().contains(&name)).map(|k| k.name()).collect()
    }
}

/// Constants of an appearance model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AmParams {
    /// `α` of the likelihood (Table 8.4).
    pub likelihood_alpha: f64,
    /// `β` of the likelihood (Table 8.4).
    pub likelihood_beta: f64,
    /// SSIM and SPSS stabiliser `C1 = (K1 L)²` (§8.3: `K1 = 0.01`, `L = 255`, so 6.5025).
    pub c1: f64,
    /// SSIM stabiliser `C2 = (K2 L)²` (`K2 = 0.03`, so 58.5225).
    pub c2: f64,
    /// RIU offset `C` added to both images before the ratio (§8.3: 1).
    pub riu_c: f64,
    /// NGF's `η`: the thesis's fixed 100 (§8.3) or, the engine's default
    /// (`config::default_am_params`), the template's mean grid-gradient norm.
    pub ngf_eta: NgfEta,
    /// The sampling grid `(res_x, res_y)` of the patches (NGF differentiates along it);
    /// `(0, 0)` when unknown.
    pub grid: (usize, usize),
    /// Histogram bins `L`: the SCV family's (64, spec §3.3 and §12; 2 to 256), MI's (10, the
    /// gradient-descent methods' of Table 8.5; 4 to 256) and CCRE's (16, Table 8.5's for every
    /// gradient-descent method but ICLK, which takes 12: `config::default_am_params`), KLD's
    /// (16) and LKLD's (6; MTF's 8).
    pub bins: usize,
    /// The counts every cell of MI's and CCRE's joint histograms starts with (10, thesis §8.3);
    /// KLD's and LKLD's marginal bins start with `L` times it (the margins of such a joint
    /// histogram).
    pub preseed: f64,
    /// LSCV's and LKLD's windows (3 × 3, 10 grid points apart: spec §4.4, MTF's for both).
    pub regions: Regions,
    /// Whether LSCV fits its maps on the first iteration of a frame only (MTF's
    /// `scv_once_per_frame`, spec §4.4) instead of every iteration (the default: a map fitted
    /// to the misaligned first patch biases the frame's optimum; docs/RESULTS.md).
    pub lscv_once_per_frame: bool,
}

impl AmParams {
    /// The thesis constants: Table 8.4 (`α`: SSD 5, NCC 50, ZNCC 50, SSIM 100, SPSS 1, RIU 1000,
    /// NGF 300, SCV, RSCV and LSCV 50, MI 1, CCRE 100; `β` 0, NGF and CCRE 1), §8.3 (`C1`, `C2`,
    /// the pre-seed 10) and spec §12 (64 bins, LSCV's 3 × 3 windows 10 apart; MI 10 bins and
    /// CCRE 16, Table 8.5's for the forward gradient-descent methods). KLD and LKLD are not in
    /// the study: KLD takes 16 bins (MTF's 8 leave its self Hessian singular for the
    /// homography, rank ≤ L − 1), LKLD MTF's 8 (its windows' Hessians add up), its
    /// pre-seed and its 3 × 3 windows. SAD, KLD and LKLD are not in Table 8.4; they get `α = 1`
    /// (a sum's likelihood is its terms', `Am::likelihood_of`).
    pub fn thesis(kind: AmKind) -> Self {
        let likelihood_alpha = match kind {
            AmKind::Ssd => 5.0,
            AmKind::Sad | AmKind::Spss | AmKind::Mi | AmKind::Kld | AmKind::Lkld | AmKind::Sum => 1.0,
            AmKind::Zncc | AmKind::Ncc | AmKind::Scv | AmKind::Rscv | AmKind::Lscv => 50.0,
            AmKind::Ssim | AmKind::Ccre => 100.0,
            AmKind::Riu => 1000.0,
            AmKind::Ngf => 300.0,
        };
        Self {
            likelihood_alpha,
            likelihood_beta: if matches!(kind, AmKind::Ngf | AmKind::Ccre) { 1.0 } else { 0.0 },
            c1: (0.01f64 * 255.0).powi(2),
            c2: (0.03f64 * 255.0).powi(2),
            riu_c: 1.0,
            ngf_eta: NgfEta::Fixed(100.0),
            grid: (0, 0),
            bins: match kind {
                AmKind::Mi => 10,
                AmKind::Kld => 16,
                AmKind::Lkld => 8,
                AmKind::Ccre => 16,
                _ => 64,
            },
            // (LKLD: MTF's 10 counts a marginal bin, 1.25 L with its 8 bins.)
            preseed: if kind == AmKind::Lkld { 1.25 } else { 10.0 },
            regions: Regions { ku: 3, kv: 3, spacing: 10 },
            lscv_once_per_frame: false,
        }
    }
}

impl AmParams {
    /// The constants a configuration can set, by their option names (`AmKind::constants`),
    /// each with its value written out as a spec string writes it.
    pub fn written(&self) -> [(&'static str, String); 6] {
        [
            ("c1", self.c1.to_string()),
            ("c2", self.c2.to_string()),
            ("riu-c", self.riu_c.to_string()),
            ("preseed", self.preseed.to_string()),
            ("ngf-eta", self.ngf_eta.to_string()),
            ("bins", self.bins.to_string()),
        ]
    }

    /// The constants a configuration can set ([`AmParams::written`]) whose value differs from
    /// `defaults` (the model's for the search method), with that value written out: what a
    /// spec string must carry, and what the configuration checks the model reads.
    pub fn changed(&self, defaults: &AmParams) -> Vec<(&'static str, String)> {
        let d = defaults.written();
        self.written().into_iter().zip(d).filter(|((_, v), (_, w))| v != w).map(|(c, _)| c).collect()
    }
}

impl fmt::Display for AmKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for AmKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        AmKind::ALL.into_iter().find(|k| k.name().eq_ignore_ascii_case(s)).ok_or_else(|| {
            let names: Vec<&str> = AmKind::ALL.iter().map(|k| k.name()).collect();
            format!("unknown appearance model '{s}' (expected one of: {})", names.join(", "))
        })
    }
}

/// NGF's `η` (thesis §5.2.7, Eq. 5.97: `n(g) = √(|g|² + η²)`), below which a gradient counts as
/// noise. The thesis's 100 (§8.3) is large against the grid gradients of 8-bit images (tens of
/// units a grid step), so that `f` tends to an unnormalised gradient correlation whose optimum is
/// biased (docs/RESULTS.md); the engine's default scales `η` with the template instead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum NgfEta {
    /// A fixed `η` in intensity units per grid step (written as the number, `ngf-eta=100`).
    Fixed(f64),
    /// `η = κ · mean_k |∇I_0(k)|`, the template's mean grid-gradient norm times `κ`, fixed when
    /// the template is taken (written `ngf-eta=1x`; the default, `κ = 1`).
    Template(f64),
}

impl NgfEta {
    /// The engine's default, the template's mean grid-gradient norm.
    pub const DEFAULT: NgfEta = NgfEta::Template(1.0);

    /// The value, `Fixed`'s or `Template`'s multiple of the template's `mean_gradient` norm.
    pub fn resolve(self, mean_gradient: f64) -> f64 {
        match self {
            NgfEta::Fixed(v) => v,
            NgfEta::Template(k) => k * mean_gradient,
        }
    }

    /// The number given (`η` or `κ`): finite and positive when valid.
    pub fn value(self) -> f64 {
        match self {
            NgfEta::Fixed(v) | NgfEta::Template(v) => v,
        }
    }
}

impl fmt::Display for NgfEta {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            NgfEta::Fixed(v) => write!(f, "{v}"),
            NgfEta::Template(k) => write!(f, "{k}x"),
        }
    }
}

impl FromStr for NgfEta {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let (num, relative) = match s.strip_suffix(['x', 'X']) {
            Some(n) => (n, true),
            None => (s, false),
        };
        let v: f64 = num.trim().parse().map_err(|_| {
            format!(
                "ngf-eta '{s}': a number (a fixed η, e.g. 100) or a multiple of the template's mean gradient (e.g. 1x)"
            )
        })?;
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("ngf-eta '{s}': needs ngf-eta > 0, finite"));
        }
        Ok(if relative { NgfEta::Template(v) } else { NgfEta::Fixed(v) })
    }
}
