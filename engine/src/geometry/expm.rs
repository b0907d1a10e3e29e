//! Matrix exponential and logarithm in `f64` (for SL3, thesis §6.6, Eq. 6.30-6.31), and the
//! first and second Fréchet derivatives of the exponential through block-triangular
//! exponentials (Mathias 1996): for `M = [[X, E], [0, X]]`, `exp(M)₁₂ = D exp(X)[E]`; for
//! `M = [[X, E, 0], [0, X, F], [0, 0, X]]`, `exp(M)₁₃ + (E ↔ F) = D² exp(X)[E, F]`.
use glam::DMat3;

/// A dense `N×N` matrix, row-major.
pub type Mat<const N: usize> = [[f64; N]; N];

fn matmul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let mut c = [[0.0; N]; N];
    for i in 0..N {
        for k in 0..N {
            let aik = a[i][k];
            for j in 0..N {
                c[i][j] += aik * b[k][j];
            }
        }
    }
    c
}

fn identity<const N: usize>() -> Mat<N> {
    let mut m = [[0.0; N]; N];
    (0..N).for_each(|i| m[i][i] = 1.0);
    m
}

/// `exp(A)` by scaling and squaring with an 18-term Taylor series (error ≈ 1e-16 relative for
/// the scaled matrix, whose 1-norm is at most 1/2).
pub fn expm<const N: usize>(a: &Mat<N>) -> Mat<N> {
    let norm = (0..N).map(|j| (0..N).map(|i| a[i][j].abs()).sum::<f64>()).fold(0.0, f64::max);
    let squarings = if norm > 0.5 { (norm / 0.5).log2().ceil() as i32 } else { 0 }.clamp(0, 60);
    let scale = 0.5f64.powi(squarings);
    let s: Mat<N> = a.map(|r| r.map(|v| v * scale));
    let mut result = identity::<N>();
    let mut term = identity::<N>();
    for k in 1..=18 {
        term = matmul(&term, &s).map(|r| r.map(|v| v / k as f64));
        for i in 0..N {
            for j in 0..N {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        result = matmul(&result, &result);
    }
    result
}

/// Row-major `[[f64; 3]; 3]` of a `DMat3`.
pub fn to_rows(m: &DMat3) -> Mat<3> {
    let c = m.to_cols_array_2d();
    [[c[0][0], c[1][0], c[2][0]], [c[0][1], c[1][1], c[2][1]], [c[0][2], c[1][2], c[2][2]]]
}

/// The `DMat3` of a row-major matrix.
pub fn from_rows(r: &Mat<3>) -> DMat3 {
    DMat3::from_cols_array_2d(&[[r[0][0], r[1][0], r[2][0]], [r[0][1], r[1][1], r[2][1]], [r[0][2], r[1][2], r[2][2]]])
}

/// `exp(X)` of a 3×3 matrix.
pub fn expm3(x: &DMat3) -> DMat3 {
    from_rows(&expm(&to_rows(x)))
}

/// First Fréchet derivative `D exp(X)[E]`.
pub fn expm3_frechet(x: &DMat3, e: &DMat3) -> DMat3 {
    let (xr, er) = (to_rows(x), to_rows(e));
    let mut m = [[0.0; 6]; 6];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = xr[i][j];
            m[i + 3][j + 3] = xr[i][j];
            m[i][j + 3] = er[i][j];
        }
    }
    let r = expm(&m);
    from_rows(&std::array::from_fn(|i| std::array::from_fn(|j| r[i][j + 3])))
}

/// Second Fréchet derivative `D² exp(X)[E, F] = ∂² exp(X + aE + bF)/∂a∂b` at `a = b = 0`.
pub fn expm3_frechet2(x: &DMat3, e: &DMat3, f: &DMat3) -> DMat3 {
    let block = |e: &DMat3, f: &DMat3| {
        let (xr, er, fr) = (to_rows(x), to_rows(e), to_rows(f));
        let mut m = [[0.0; 9]; 9];
        for i in 0..3 {
            for j in 0..3 {
                for b in 0..3 {
                    m[3 * b + i][3 * b + j] = xr[i][j];
                }
                m[i][j + 3] = er[i][j];
                m[i + 3][j + 6] = fr[i][j];
            }
        }
        let r = expm(&m);
        from_rows(&std::array::from_fn(|i| std::array::from_fn(|j| r[i][j + 6])))
    };
    block(e, f) + block(f, e)
}

/// `log(A)` of a 3×3 matrix with no eigenvalue on the closed negative real axis, by inverse
/// scaling and squaring: repeated square roots (Denman-Beavers) until `A` is near the
/// identity, then the Mercator series. Returns `None` when the square roots do not converge
/// or the result is not finite.
pub fn logm3(a: &DMat3) -> Option<DMat3> {
    let mut y = *a;
    let mut k = 0;
    while (y - DMat3::IDENTITY).to_cols_array().iter().map(|v| v.abs()).fold(0.0, f64::max) > 0.1 {
        if k > 40 {
            return None;
        }
        y = sqrtm3(&y)?;
        k += 1;
    }
    let e = y - DMat3::IDENTITY;
    let mut term = e;
    let mut sum = e;
    for m in 2..=30 {
        term *= e;
        sum += term * ((if m % 2 == 0 { -1.0 } else { 1.0 }) / m as f64);
    }
    let out = sum * 2f64.powi(k);
    out.is_finite().then_some(out)
}

/// Principal square root by the Denman-Beavers iteration.
fn sqrtm3(a: &DMat3) -> Option<DMat3> {
    let (mut y, mut z) = (*a, DMat3::IDENTITY);
    for _ in 0..100 {
        let (yi, zi) = (y.inverse(), z.inverse());
        if !(yi.is_finite() && zi.is_finite()) {
            return None;
        }
        let yn = (y + zi) * 0.5;
        let zn = (z + yi) * 0.5;
        let done = (yn - y).to_cols_array().iter().map(|v| v.abs()).fold(0.0, f64::max)
            < 1e-15 * (1.0 + yn.abs().to_cols_array().iter().fold(0.0f64, |m, v| m.max(*v)));
        y = yn;
        z = zn;
        if done {
            return Some(y);
        }
    }
    y.is_finite().then_some(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mat3_from_rows;

    #[test]
    fn exp_log_round_trip_and_known_values() {
        let x = mat3_from_rows([0.1, -0.3, 2.0, 0.25, -0.05, -1.5, 0.01, -0.02, -0.05]);
        let g = expm3(&x);
        assert!(logm3(&g).unwrap().abs_diff_eq(x, 1e-12));
        // exp of a rotation generator is a rotation.
        let r = expm3(&mat3_from_rows([0.0, -0.7, 0.0, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert!((r.x_axis.x - 0.7f64.cos()).abs() < 1e-14 && (r.x_axis.y - 0.7f64.sin()).abs() < 1e-14);
        // det(exp(X)) = exp(trace X).
        assert!((g.determinant() - (0.1f64 - 0.05 - 0.05).exp()).abs() < 1e-13);
        // A larger matrix exercises the squaring and the repeated square roots.
        let big = x * 4.0;
        assert!(logm3(&expm3(&big)).unwrap().abs_diff_eq(big, 1e-9));
    }

    #[test]
    fn frechet_derivatives_match_central_differences() {
        let x = mat3_from_rows([0.2, -0.1, 1.0, 0.3, -0.15, 0.5, 0.05, -0.02, -0.05]);
        let e = mat3_from_rows([0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let f = mat3_from_rows([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let h = 1e-5;
        let fd1 = (expm3(&(x + e * h)) - expm3(&(x - e * h))) * (0.5 / h);
        assert!(expm3_frechet(&x, &e).abs_diff_eq(fd1, 1e-8));
        let h = 1e-4;
        let g = |a: f64, b: f64| expm3(&(x + e * a + f * b));
        let fd2 = (g(h, h) - g(h, -h) - g(-h, h) + g(-h, -h)) * (0.25 / (h * h));
        assert!(expm3_frechet2(&x, &e, &f).abs_diff_eq(fd2, 1e-6), "{:?} vs {fd2:?}", expm3_frechet2(&x, &e, &f));
    }
}
