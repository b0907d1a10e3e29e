//! Resampling of a weighted particle set (thesis §4.2.1.2; spec `search-methods.md` §4.3.3):
//! which particles the next frame starts from, as indices into the current set.
//!
//! - **Binary multinomial** (the thesis's, used for all its experiments): the cumulative
//!   weights normalised to end at 1; each new particle draws `u ~ U(0, 1)` and copies the first
//!   particle whose cumulative weight reaches `u` (a binary search).
//! - **Residual**: `⌊N w_i⌋` copies of particle `i`, the remaining `N − Σ ⌊N w_i⌋` drawn
//!   multinomially from the residual weights `N w_i − ⌊N w_i⌋`. MTF fills the remainder with the
//!   best particle instead, which biases the set towards it; this is the unbiased textbook form.
//!
//! Both are unbiased: particle `i` is copied `N w_i` times in expectation (tested).
use std::fmt;
use std::str::FromStr;

use crate::rng::{uniform, Rng};

/// How the particles are resampled.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Resampling {
    /// Binary multinomial (the thesis's).
    #[default]
    Multinomial,
    /// Residual resampling.
    Residual,
}

impl Resampling {
    /// The name used on the command line and in configs.
    pub const fn name(self) -> &'static str {
        match self {
            Resampling::Multinomial => "multinomial",
            Resampling::Residual => "residual",
        }
    }

    /// Writes into `out` (cleared) the indices of the `n` particles drawn from `weights`
    /// (non-negative, not all 0: the caller checks), with `cumulative` as scratch.
    pub fn draw(self, weights: &[f64], n: usize, rng: &mut Rng, cumulative: &mut Vec<f64>, out: &mut Vec<usize>) {
        out.clear();
        let total: f64 = weights.iter().sum();
        debug_assert!(total > 0.0 && total.is_finite(), "resampling needs a positive total weight");
        match self {
            Resampling::Multinomial => multinomial(weights.iter().map(|w| w / total), n, rng, cumulative, out),
            Resampling::Residual => {
                let scale = n as f64 / total;
                for (i, w) in weights.iter().enumerate() {
                    let copies = (w * scale).floor() as usize;
                    out.extend(std::iter::repeat_n(i, copies));
                }
                // (Σ ⌊N w_i⌋ ≤ N.)
                let rest = n - out.len();
                if rest > 0 {
                    let residual = weights.iter().map(|w| {
                        let e = w * scale;
                        e - e.floor()
                    });
                    multinomial(residual, rest, rng, cumulative, out);
                }
            }
        }
    }
}

/// Appends `n` indices drawn from the (unnormalised) `weights` by binary search of their
/// cumulative sums.
fn multinomial(
    weights: impl Iterator<Item = f64>,
    n: usize,
    rng: &mut Rng,
    cumulative: &mut Vec<f64>,
    out: &mut Vec<usize>,
) {
    cumulative.clear();
    let mut acc = 0.0;
    cumulative.extend(weights.map(|w| {
        acc += w;
        acc
    }));
    let total = acc;
    let last = cumulative.len() - 1;
    for _ in 0..n {
        let u = uniform(rng) * total;
        // The first i with C_i > u (C_i ≥ u but for the measure-zero ties), so that a particle
        // of weight 0 is never drawn.
        let i = cumulative.partition_point(|&c| c <= u).min(last);
        out.push(i);
    }
}

impl fmt::Display for Resampling {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Resampling {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        [Resampling::Multinomial, Resampling::Residual]
            .into_iter()
            .find(|r| r.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| format!("unknown resampling '{s}' (expected multinomial or residual)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::seeded;

    /// Unbiased: over many resamplings each particle is copied `N w_i` times on average, for
    /// both schemes, including a particle of weight 0 (never copied) and one above `1/N`.
    #[test]
    fn resampling_is_unbiased() {
        let weights = [0.5, 0.0, 0.05, 0.2, 0.25 * 0.7, 0.25 * 0.3];
        let (n, rounds) = (40usize, 20_000usize);
        let mut rng = seeded(41);
        let (mut cum, mut out) = (Vec::new(), Vec::new());
        for scheme in [Resampling::Multinomial, Resampling::Residual] {
            let mut counts = [0usize; 6];
            for _ in 0..rounds {
                // Unnormalised weights: the schemes normalise.
                let scaled: Vec<f64> = weights.iter().map(|w| 3.0 * w).collect();
                scheme.draw(&scaled, n, &mut rng, &mut cum, &mut out);
                assert_eq!(out.len(), n, "{scheme}");
                out.iter().for_each(|&i| counts[i] += 1);
            }
            for (i, w) in weights.iter().enumerate() {
                let mean = counts[i] as f64 / rounds as f64;
                let want = n as f64 * w;
                // Multinomial: the mean's standard error is sqrt(n w (1 − w) / rounds) ≤ 0.022.
                assert!((mean - want).abs() < 0.1, "{scheme}: particle {i} copied {mean:.3} times, want {want}");
            }
            assert_eq!(counts[1], 0, "{scheme}: a particle of weight 0 is never drawn");
        }
        // Residual resampling copies ⌊N w⌋ deterministically: particle 0 (w = 0.5) exactly 20 times.
        Resampling::Residual.draw(&weights, n, &mut rng, &mut cum, &mut out);
        assert!(out.iter().filter(|&&i| i == 0).count() >= 20);
        assert_eq!("Residual".parse::<Resampling>().unwrap(), Resampling::Residual);
        assert!("systematic".parse::<Resampling>().unwrap_err().contains("multinomial"));
    }
}
