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

/// Factors the row-major `n × n` symmetric matrix `a = L Lᵀ` in place (right-looking, so each
/// column's updates are independent of each other, and with the reciprocal of each pivot, so
/// the factorisation and the solves have no division on their dependency chains). On success
/// the lower triangle holds `L` off the diagonal and `1 / L_ii` on it; the upper triangle is
/// left as it was. Returns false when `a` is not positive definite or numerically singular:
/// some pivot `L_ii²` is below `rcond` times the largest diagonal entry of `a` (a textureless or
/// degenerate patch), or an entry is not finite.
///
/// # Panics
/// If `a.len() < n²`.
pub fn cholesky_in_place(a: &mut [f64], n: usize, rcond: f64) -> bool {
    assert!(a.len() >= n * n, "cholesky_in_place: bad size");
    let dmax = (0..n).map(|i| a[i * n + i]).fold(0.0f64, f64::max);
    if !(dmax > 0.0 && dmax.is_finite()) {
        return false;
    }
    for j in 0..n {
        let d = a[j * n + j];
        // NaN fails this test too.
        if d.is_nan() || d <= rcond * dmax {
            return false;
        }
        let inv = 1.0 / d.sqrt();
        a[j * n + j] = inv;
        for i in j + 1..n {
            a[i * n + j] *= inv;
        }
        // Trailing update of the lower triangle: a_ik −= L_ij L_kj.
        for i in j + 1..n {
            let lij = a[i * n + j];
            for k in j + 1..=i {
                a[i * n + k] -= lij * a[k * n + j];
            }
        }
    }
    a[..n * n].iter().all(|v| v.is_finite())
}

/// Solves `L Lᵀ x = b` in place with a factor from [`cholesky_in_place`].
///
/// # Panics
/// If `l.len() < n²` or `b.len() < n`.
pub fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    assert!(l.len() >= n * n && b.len() >= n, "cholesky_solve: bad size");
    // Forward, column by column: y_j = b_j / L_jj, then b_i −= L_ij y_j.
    for j in 0..n {
        let y = b[j] * l[j * n + j];
        b[j] = y;
        for i in j + 1..n {
            b[i] -= l[i * n + j] * y;
        }
    }
    // Backward with Lᵀ: x_i = (y_i − Σ_{k>i} L_ki x_k) / L_ii.
    for i in (0..n).rev() {
        let x = b[i] * l[i * n + i];
        b[i] = x;
        for k in 0..i {
            b[k] -= l[i * n + k] * x;
        }
    }
}

/// Cholesky factor `L` of a symmetric positive definite matrix `H = L Lᵀ`, used to solve the
/// Gauss-Newton step `H Δp = Jᵀr` without forming `H⁻¹`.
#[derive(Clone, Copy, Debug)]
pub struct Cholesky {
    n: usize,
    /// [`cholesky_in_place`]'s output, `n × n` row-major.
    l: [f64; MAX_PARAMS * MAX_PARAMS],
}

impl Cholesky {
    /// Factors the n×n row-major `h`. Returns `None` when `h` is not positive definite or is
    /// numerically singular (see [`cholesky_in_place`]).
    ///
    /// # Panics
    /// If `h.len() != n²` or `n > MAX_PARAMS`.
    pub fn new(h: &[f64], n: usize, rcond: f64) -> Option<Self> {
        assert!(n <= MAX_PARAMS && h.len() == n * n, "Cholesky: bad size");
        let mut l = [0.0f64; MAX_PARAMS * MAX_PARAMS];
        l[..n * n].copy_from_slice(h);
        cholesky_in_place(&mut l, n, rcond).then_some(Self { n, l })
    }

    /// Solves `H x = b` in place.
    ///
    /// # Panics
    /// If `b.len()` differs from the factored size.
    pub fn solve_in_place(&self, b: &mut [f64]) {
        assert_eq!(b.len(), self.n, "Cholesky::solve_in_place: size mismatch");
        cholesky_solve(&self.l, self.n, b);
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

    /// The in-place factor solves random SPD systems of every size to 1e-10, and a matrix made
    /// singular by one repeated row is refused.
    #[test]
    fn in_place_factor_solves_random_spd_systems() {
        let mut seed = 7u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for n in 1..=MAX_PARAMS {
            let m: Vec<f64> = (0..n * n).map(|_| rnd()).collect();
            // H = M Mᵀ + 0.1 I.
            let h: Vec<f64> = (0..n * n)
                .map(|e| {
                    (0..n).map(|k| m[(e / n) * n + k] * m[(e % n) * n + k]).sum::<f64>()
                        + if e / n == e % n { 0.1 } else { 0.0 }
                })
                .collect();
            let x: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let mut b: Vec<f64> = (0..n).map(|r| (0..n).map(|k| h[r * n + k] * x[k]).sum()).collect();
            let mut l = h.clone();
            assert!(cholesky_in_place(&mut l, n, 1e-12), "n = {n}");
            cholesky_solve(&l, n, &mut b);
            for (a, want) in b.iter().zip(&x) {
                assert!((a - want).abs() < 1e-10, "n = {n}: {a} vs {want}");
            }
            if n > 1 {
                let mut s = h.clone();
                for k in 0..n {
                    s[(n - 1) * n + k] = h[k];
                    s[k * n + n - 1] = h[k];
                }
                s[(n - 1) * n + n - 1] = h[0];
                assert!(!cholesky_in_place(&mut s, n, 1e-9), "singular n = {n} accepted");
            }
        }
    }

    #[test]
    fn rows_round_trip() {
        let m = mat3_from_rows([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 2.0]);
        assert_eq!(m.col(2).x, 3.0);
        assert_eq!(mat3_to_rows_f32(&m), [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 1.0]);
    }
}
