//! Analytic derivatives against central differences of the function they differentiate.
use crate::error::Result;

/// A similarity as a function of the SSM parameters with its analytic derivatives: the thing a
/// diagnosis compares with central differences. [`super::Pair::side`] is the real one; a
/// test wraps it to show that a wrong derivative is flagged.
pub trait Differentiable {
    /// Number of parameters.
    fn dof(&self) -> usize;
    /// `f(p)`.
    fn f(&self, p: &[f64]) -> Result<f64>;
    /// `∂f/∂p` at `p` into `out` (length `dof`).
    fn gradient(&self, p: &[f64], out: &mut [f64]) -> Result<()>;
    /// `∂²f/∂p²` at `p` into `out` (row-major `dof × dof`).
    fn hessian(&self, p: &[f64], out: &mut [f64]) -> Result<()>;
}

/// Which derivative a [`Check`] compares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// `∂f/∂p`.
    Gradient,
    /// `∂²f/∂p²`.
    Hessian,
}

/// One analytic derivative against its central differences.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// What is compared, in words (`"gradient, current image (FALK, FCLK, ESM)"`).
    pub name: String,
    /// Gradient or Hessian.
    pub quantity: Quantity,
    /// The formulas' value (a Hessian row-major).
    pub analytic: Vec<f64>,
    /// Central differences of `f` (a gradient's) or second differences (a Hessian's).
    pub numerical: Vec<f64>,
    /// `max |analytic − numerical| / max |numerical|`.
    pub error: f64,
    /// The cosine of the two as vectors.
    pub cosine: f64,
    /// Whether the formulas are exact for this model: then an error above
    /// [`Self::tolerance`] is a wrong derivative. An approximation (the SCV family's, or a
    /// derivative from the tracker's sampled gradients) is reported, not judged.
    pub exact: bool,
    /// The largest error an exact derivative may show (differences' truncation and rounding).
    pub tolerance: f64,
}

impl Check {
    /// An exact derivative whose error exceeds the tolerance (or is not a number).
    pub fn flagged(&self) -> bool {
        self.exact && (self.error.is_nan() || self.error > self.tolerance)
    }
}

/// The error measure and cosine of [`Check`].
pub(super) fn compare(analytic: &[f64], numerical: &[f64]) -> (f64, f64) {
    let scale = numerical.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = analytic.iter().zip(numerical).fold(0.0f64, |m, (a, n)| m.max((a - n).abs()));
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    let cosine = dot(analytic, numerical) / (dot(analytic, analytic) * dot(numerical, numerical)).sqrt();
    let error = if scale > 0.0 {
        diff / scale
    } else if diff == 0.0 {
        0.0
    } else {
        f64::INFINITY
    };
    (error, if cosine.is_finite() { cosine } else { 0.0 })
}

/// `∂f/∂p_s` by central differences with step `steps[s]`.
pub fn numerical_gradient(d: &dyn Differentiable, p: &[f64], steps: &[f64]) -> Result<Vec<f64>> {
    (0..d.dof())
        .map(|s| {
            let at = |t: f64| {
                let mut q = p.to_vec();
                q[s] += t * steps[s];
                d.f(&q)
            };
            Ok((at(1.0)? - at(-1.0)?) / (2.0 * steps[s]))
        })
        .collect()
}

/// `∂²f/∂p_a∂p_b` by second differences of `f` (four points per entry, `f` only: independent
/// of the analytic gradient) with steps `steps`.
pub fn numerical_hessian(d: &dyn Differentiable, p: &[f64], steps: &[f64]) -> Result<Vec<f64>> {
    let n = d.dof();
    let mut out = vec![0.0; n * n];
    for a in 0..n {
        for b in a..n {
            let at = |sa: f64, sb: f64| {
                let mut q = p.to_vec();
                q[a] += sa * steps[a];
                q[b] += sb * steps[b];
                d.f(&q)
            };
            let v = (at(1.0, 1.0)? - at(1.0, -1.0)? - at(-1.0, 1.0)? + at(-1.0, -1.0)?) / (4.0 * steps[a] * steps[b]);
            out[a * n + b] = v;
            out[b * n + a] = v;
        }
    }
    Ok(out)
}

/// Checks `d`'s gradient or Hessian at `p` against differences with steps `steps`.
pub fn check(
    name: impl Into<String>,
    d: &dyn Differentiable,
    quantity: Quantity,
    p: &[f64],
    steps: &[f64],
    exact: bool,
    tolerance: f64,
) -> Result<Check> {
    let n = d.dof();
    let (analytic, numerical) = match quantity {
        Quantity::Gradient => {
            let mut g = vec![0.0; n];
            d.gradient(p, &mut g)?;
            (g, numerical_gradient(d, p, steps)?)
        }
        Quantity::Hessian => {
            let mut h = vec![0.0; n * n];
            d.hessian(p, &mut h)?;
            (h, numerical_hessian(d, p, steps)?)
        }
    };
    let (error, cosine) = compare(&analytic, &numerical);
    Ok(Check { name: name.into(), quantity, analytic, numerical, error, cosine, exact, tolerance })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `f(p) = −(p₀ − 1)² − 3 p₀ p₁ − 2 p₁²` with its derivatives, and one with a wrong one.
    struct Quadratic {
        skew: f64,
    }

    impl Differentiable for Quadratic {
        fn dof(&self) -> usize {
            2
        }
        fn f(&self, p: &[f64]) -> Result<f64> {
            Ok(-(p[0] - 1.0).powi(2) - 3.0 * p[0] * p[1] - 2.0 * p[1] * p[1])
        }
        fn gradient(&self, p: &[f64], out: &mut [f64]) -> Result<()> {
            out[0] = -2.0 * (p[0] - 1.0) - 3.0 * p[1];
            out[1] = -3.0 * p[0] - 4.0 * p[1] * self.skew;
            Ok(())
        }
        fn hessian(&self, _: &[f64], out: &mut [f64]) -> Result<()> {
            out.copy_from_slice(&[-2.0, -3.0, -3.0, -4.0 * self.skew]);
            Ok(())
        }
    }

    #[test]
    fn exact_derivatives_pass_and_a_wrong_one_is_flagged() {
        let p = [0.3, -0.7];
        for q in [Quantity::Gradient, Quantity::Hessian] {
            let ok = check("q", &Quadratic { skew: 1.0 }, q, &p, &[1e-3, 1e-3], true, 1e-6).unwrap();
            assert!(!ok.flagged() && ok.error < 1e-8 && ok.cosine > 1.0 - 1e-12, "{ok:?}");
            let bad = check("q", &Quadratic { skew: 1.01 }, q, &p, &[1e-3, 1e-3], true, 1e-6).unwrap();
            assert!(bad.flagged() && bad.error > 1e-3, "{bad:?}");
            // An approximation is reported, never flagged.
            let approx = check("q", &Quadratic { skew: 1.01 }, q, &p, &[1e-3, 1e-3], false, 1e-6).unwrap();
            assert!(!approx.flagged());
        }
        assert_eq!(compare(&[0.0, 0.0], &[0.0, 0.0]).0, 0.0);
        assert!(compare(&[1.0, 0.0], &[0.0, 0.0]).0.is_infinite());
    }
}
