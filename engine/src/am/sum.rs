//! A sum of two appearance models (MTF's SumOfAMs; spec `appearance-models.md` §15):
//! ```text
//! f(I_0, I_t) = f_1(I_0, I_t) + f_2(I_0, I_t)
//! ```
//! so that every derivative (`∂f/∂I` for either patch, the initial, current and self Hessians,
//! the second-order term, ESM's terms) is the sum of the terms' (Eq. 4.2-4.18 are linear in
//! `f`). Each term keeps its own constants ([`AmParams`]) and its own scale: `ssd+ncc` adds
//! `−½‖I_t − I_0‖²` and the correlation coefficient as they are, so SSD dominates unless the
//! patch is nearly aligned; MTF adds them the same way.
//!
//! The likelihood is the mean of the terms' likelihoods (the spec's normalised weighted sum
//! with equal weights), each from its own `f` ([`Am::likelihood_of`]); the distance feature
//! is the two terms' features one after the other, and the distance the sum of the terms'.
use super::{Am, AmKind, AmParams};
use crate::error::{Error, Result};

/// One term of a sum of models: a model other than a sum, with its constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AmTerm {
    /// Which model.
    pub kind: AmKind,
    /// Its constants.
    pub params: AmParams,
}

impl AmTerm {
    /// The term as a model of its own.
    pub fn am(&self) -> Am {
        Am { kind: self.kind, params: self.params, terms: None }
    }
}

impl Am {
    /// The sum `a + b` (module docs). Neither may itself be a sum.
    pub fn sum(a: Am, b: Am) -> Result<Am> {
        if a.kind == AmKind::Sum || b.kind == AmKind::Sum {
            return Err(Error::Config("a sum of models has two terms, neither of them a sum".into()));
        }
        let mut params = AmParams::thesis(AmKind::Sum);
        params.grid = a.params.grid;
        let term = |m: Am| AmTerm { kind: m.kind, params: m.params };
        Ok(Am { kind: AmKind::Sum, params, terms: Some([term(a), term(b)]) })
    }

    /// The models whose values add up to this one's: its two terms for a sum, else itself.
    pub fn parts(&self) -> impl Iterator<Item = Am> {
        let (single, terms) = match (self.kind, self.terms) {
            (AmKind::Sum, Some([a, b])) => (None, Some([a.am(), b.am()])),
            _ => (Some(*self), None),
        };
        single.into_iter().chain(terms.into_iter().flatten())
    }

    /// Whether any part ([`Am::parts`]) is of a kind `pred` accepts.
    pub fn any_part(&self, pred: impl Fn(AmKind) -> bool) -> bool {
        self.parts().any(|a| pred(a.kind))
    }

    /// The name: the model's, or the terms' joined by `+` (`ssd+ncc`).
    pub fn name(&self) -> String {
        self.parts().map(|a| a.kind.name()).collect::<Vec<_>>().join("+")
    }

    /// Sets the sampling grid the model's patches lie on (NGF's and LKLD's; every term's).
    pub fn set_grid(&mut self, grid: (usize, usize)) {
        self.params.grid = grid;
        for t in self.terms.iter_mut().flatten() {
            t.params.grid = grid;
        }
    }

    /// A sum's two terms; an error for a sum built without them.
    pub(super) fn sum_terms(&self) -> Result<[Am; 2]> {
        match self.terms {
            Some([a, b]) => Ok([a.am(), b.am()]),
            None => Err(Error::Config("a sum of models without its terms (build it with Am::sum)".into())),
        }
    }

    /// `out = d_1 + d_2` for the terms' derivatives written by `each` (a vector of `out`'s
    /// length per term).
    pub(super) fn add_terms(&self, out: &mut [f64], each: impl Fn(&Am, &mut [f64]) -> Result<()>) -> Result<()> {
        let [a, b] = self.sum_terms()?;
        each(&a, out)?;
        let mut second = vec![0.0; out.len()];
        each(&b, &mut second)?;
        out.iter_mut().zip(&second).for_each(|(o, v)| *o += v);
        Ok(())
    }

    /// The likelihood `L ∈ [0, 1]` of the pair (spec §11, Table 8.4), for the particle filter:
    /// [`likelihood_at`](Self::likelihood_at) of `f(I_0, I_t)` with `f* = f(I_0, I_0)` where
    /// the model needs it; for a sum, the mean of its terms' (module docs).
    pub fn likelihood_of(&self, i0: &[f64], it: &[f64]) -> Result<f64> {
        if self.kind == AmKind::Sum {
            let [a, b] = self.sum_terms()?;
            return Ok(0.5 * (a.likelihood_of(i0, it)? + b.likelihood_of(i0, it)?));
        }
        let f = self.similarity(i0, it)?;
        let f_star = if matches!(self.kind, AmKind::Ngf | AmKind::Ccre) { self.similarity(i0, i0)? } else { f64::NAN };
        Ok(self.likelihood_at(f, f_star, i0.len()))
    }
}
