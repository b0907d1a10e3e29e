//! Small dense linear algebra in `f64`: Gaussian elimination for the DLT system and a
//! Cholesky factorisation for the (negated) Gauss-Newton Hessians (S ≤ 8).
use glam::{DMat3, DVec2, DVec3};

/// The largest number of parameters (SSM DOF + AM parameters) a Cholesky factor holds.
pub const MAX_PARAMS: usize = 18;

/// A 3×3 matrix from its entries in row-major order.
pub fn mat3_from_rows(r: [f64; 9]) -> DMat3 {
    DMat3::from_cols(DVec3::new(r[0], r[3], r[6]), DVec3::new(r[1], r[4], r[7]), DVec3::new(r[2], r[5], r[8]))
}

/// The entries of `m` in row-major order, as `f32`, scaled so that `m[2][2] = 1` when that
/// entry is not tiny (projective matrices are defined up to scale).
pub fn mat3_to_rows_f32(m: &DMat3) -> [f32; 9] {
    let s = if m.z_axis.z.abs() > 1e-12 { 1.0 / m.z_axis.z } else { 1.0 };
    let r = m.transpose().to_cols_array();
    r.map(|v| (v * s) as f32)
}

/// The entries of `m` in row-major order, as `f32`, unscaled (for derivative matrices and the
/// matrix they belong to, whose common scale matters).
pub fn mat3_to_rows_f32_unscaled(m: &DMat3) -> [f32; 9] {
    m.transpose().to_cols_array().map(|v| v as f32)
}

/// `h⁻¹(M · h(p))`: applies a projective matrix to a point.
pub fn project(m: &DMat3, p: DVec2) -> DVec2 {
    let v = *m * p.extend(1.0);
    DVec2::new(v.x / v.z, v.y / v.z)
}

/// Solves `A x = b` in place (`a` is n×n row-major, `b` becomes `x`) by Gaussian elimination
/// with partial pivoting. Returns `false` when a pivot is below `1e-12` times the largest
/// entry of `A` (singular system).
pub fn solve_in_place(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    assert!(a.len() == n * n && b.len() == n, "solve_in_place: size mismatch");
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return false;
    }
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i * n + c].abs().total_cmp(&a[j * n + c].abs())).expect("non-empty");
        if a[p * n + c].abs() <= 1e-12 * scale {
            return false;
        }
        if p != c {
            for k in 0..n {
                a.swap(p * n + k, c * n + k);
            }
            b.swap(p, c);
        }
        for r in c + 1..n {
            let f = a[r * n + c] / a[c * n + c];
            for k in c..n {
                a[r * n + k] -= f * a[c * n + k];
            }
            b[r] -= f * b[c];
        }
    }
    for c in (0..n).rev() {
        let s: f64 = (c + 1..n).map(|k| a[c * n + k] * b[k]).sum();
        b[c] = (b[c] - s) / a[c * n + c];
    }
    b.iter().all(|v| v.is_finite())
}

/// Cholesky factor `L` of a symmetric positive definite matrix `H = L Lᵀ`, used to solve the
/// Gauss-Newton step `H Δp = Jᵀr` without forming `H⁻¹`.
#[derive(Clone, Copy, Debug)]
pub struct Cholesky {
    n: usize,
    l: [f64; MAX_PARAMS * MAX_PARAMS],
}

impl Cholesky {
    /// Factors the n×n row-major `h`. Returns `None` when `h` is not positive definite or is
    /// numerically singular: some pivot `L_ii²` is below `rcond` times the largest diagonal
    /// entry of `h` (a textureless or degenerate patch).
    ///
    /// # Panics
    /// If `h.len() != n²` or `n > MAX_PARAMS`.
    pub fn new(h: &[f64], n: usize, rcond: f64) -> Option<Self> {
        assert!(n <= MAX_PARAMS && h.len() == n * n, "Cholesky: bad size");
        let dmax = (0..n).map(|i| h[i * n + i]).fold(0.0f64, f64::max);
        if !(dmax > 0.0 && dmax.is_finite()) {
            return None;
        }
        let mut l = [0.0f64; MAX_PARAMS * MAX_PARAMS];
        for j in 0..n {
            let d = h[j * n + j] - (0..j).map(|k| l[j * MAX_PARAMS + k].powi(2)).sum::<f64>();
            // NaN fails this test too.
            if d.is_nan() || d <= rcond * dmax {
                return None;
            }
            let ljj = d.sqrt();
            l[j * MAX_PARAMS + j] = ljj;
            for i in j + 1..n {
                let s: f64 = (0..j).map(|k| l[i * MAX_PARAMS + k] * l[j * MAX_PARAMS + k]).sum();
                l[i * MAX_PARAMS + j] = (h[i * n + j] - s) / ljj;
            }
        }
        Some(Self { n, l })
    }

    /// Solves `H x = b` in place.
    ///
    /// # Panics
    /// If `b.len()` differs from the factored size.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let (n, l) = (self.n, &self.l);
        assert_eq!(b.len(), n, "Cholesky::solve_in_place: size mismatch");
        for i in 0..n {
            let s: f64 = (0..i).map(|k| l[i * MAX_PARAMS + k] * b[k]).sum();
            b[i] = (b[i] - s) / l[i * MAX_PARAMS + i];
        }
        for i in (0..n).rev() {
            let s: f64 = (i + 1..n).map(|k| l[k * MAX_PARAMS + i] * b[k]).sum();
            b[i] = (b[i] - s) / l[i * MAX_PARAMS + i];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_elimination_solves_and_detects_singularity() {
        let mut a = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let mut b = [5.0, 2.0, 6.0]; // x = (1.25, 0.75, 2.25)... checked below
        let (a0, b0) = (a, b);
        assert!(solve_in_place(&mut a, &mut b, 3));
        for r in 0..3 {
            let v: f64 = (0..3).map(|k| a0[r * 3 + k] * b[k]).sum();
            assert!((v - b0[r]).abs() < 1e-12);
        }
        let mut s = [1.0, 2.0, 2.0, 4.0];
        assert!(!solve_in_place(&mut s, &mut [1.0, 2.0], 2));
    }

    #[test]
    fn cholesky_solves_spd_and_rejects_singular() {
        let h = [4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let c = Cholesky::new(&h, 3, 1e-12).unwrap();
        let mut x = [1.0, -2.0, 0.5];
        c.solve_in_place(&mut x);
        let b: Vec<f64> = (0..3).map(|r| (0..3).map(|k| h[r * 3 + k] * x[k]).sum()).collect();
        for (v, want) in b.iter().zip([1.0, -2.0, 0.5]) {
            assert!((v - want).abs() < 1e-12);
        }
        assert!(Cholesky::new(&[1.0, 1.0, 1.0, 1.0], 2, 1e-12).is_none());
        assert!(Cholesky::new(&[0.0; 4], 2, 1e-12).is_none());
        assert!(Cholesky::new(&[1.0, 0.0, 0.0, -1.0], 2, 1e-12).is_none());
    }

    #[test]
    fn rows_round_trip() {
        let m = mat3_from_rows([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 2.0]);
        assert_eq!(m.col(2).x, 3.0);
        assert_eq!(mat3_to_rows_f32(&m), [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 1.0]);
    }
}
