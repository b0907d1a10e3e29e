//! Steepest-descent images `∂I/∂p` (thesis Eq. 4.2): per pixel, the 1×2 image gradient times
//! the 2×S warp Jacobian, `sd[j][k] = ∇I_k · ∂w(x_k)/∂p_j`.
//!
//! Layout, all plane by plane (`n` pixels, `S` = `dof` parameters):
//!
//! ```text
//! gx, gy          : [k = 0..n]
//! dwx_dp, dwy_dp  : [p_0: k = 0..n][p_1: k = 0..n] ... [p_{S-1}: k = 0..n]
//! sd (output)     : [p_0: k = 0..n][p_1: k = 0..n] ... [p_{S-1}: k = 0..n]
//! ```
//!
//! The warp Jacobian is passed as planes so one kernel serves every SSM with S = 2..8; the
//! SSM fills `dwx_dp`, `dwy_dp` (once per template for the compositional methods).
use crate::simd::{dispatch, Simd};

fn check(out: &[f32], dof: usize, gx: &[f32], gy: &[f32], dwx_dp: &[f32], dwy_dp: &[f32]) -> usize {
    let n = gx.len();
    assert!((2..=8).contains(&dof), "steepest_descent: dof must be 2..=8, got {dof}");
    assert_eq!(gy.len(), n, "steepest_descent: gx and gy lengths differ");
    assert!(
        out.len() == dof * n && dwx_dp.len() == dof * n && dwy_dp.len() == dof * n,
        "steepest_descent: out, dwx_dp and dwy_dp must hold dof planes of n values"
    );
    n
}

/// `out[j*n + k] = gx[k] * dwx_dp[j*n + k] + gy[k] * dwy_dp[j*n + k]`, scalar reference.
///
/// # Panics
/// If `dof` is not in `2..=8` or the slice lengths do not match the layout above.
pub fn steepest_descent_scalar(out: &mut [f32], dof: usize, gx: &[f32], gy: &[f32], dwx_dp: &[f32], dwy_dp: &[f32]) {
    let n = check(out, dof, gx, gy, dwx_dp, dwy_dp);
    for j in 0..dof {
        let o = j * n;
        for k in 0..n {
            out[o + k] = gx[k] * dwx_dp[o + k] + gy[k] * dwy_dp[o + k];
        }
    }
}

dispatch! {
    /// Steepest-descent images (SIMD); same contract as [`steepest_descent_scalar`].
    pub fn steepest_descent / steepest_descent_on(out: &mut [f32], dof: usize, gx: &[f32], gy: &[f32], dwx_dp: &[f32], dwy_dp: &[f32])
        = steepest_descent_body, steepest_descent_scalar;
}

#[inline(always)]
fn steepest_descent_body<S: Simd>(
    s: S,
    out: &mut [f32],
    dof: usize,
    gx: &[f32],
    gy: &[f32],
    dwx_dp: &[f32],
    dwy_dp: &[f32],
) {
    let n = check(out, dof, gx, gy, dwx_dp, dwy_dp);
    let body = n - n % S::LANES;
    for j in 0..dof {
        let o = j * n;
        for k in (0..body).step_by(S::LANES) {
            let v = s.mul_add(s.load(&gx[k..]), s.load(&dwx_dp[o + k..]), s.load(&gy[k..]) * s.load(&dwy_dp[o + k..]));
            s.store(&mut out[o + k..], v);
        }
        for k in body..n {
            out[o + k] = gx[k] * dwx_dp[o + k] + gy[k] * dwy_dp[o + k];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn steepest_descent_matches_scalar_reference() {
        let mut rng = rng(40);
        for dof in 2..=8 {
            for (isa, &n) in paths_and_lengths() {
                let gx = uniform_vec(&mut rng, n, -100.0, 100.0);
                let gy = uniform_vec(&mut rng, n, -100.0, 100.0);
                let dx = uniform_vec(&mut rng, dof * n, -2.0, 2.0);
                let dy = uniform_vec(&mut rng, dof * n, -2.0, 2.0);
                let (mut a, mut b) = (vec![0.0; dof * n], vec![0.0; dof * n]);
                steepest_descent_on(isa, &mut a, dof, &gx, &gy, &dx, &dy);
                steepest_descent_scalar(&mut b, dof, &gx, &gy, &dx, &dy);
                assert_close_slices(&a, &b, 1e-5, "steepest_descent");
            }
        }
    }

    #[test]
    #[should_panic(expected = "dof must be 2..=8")]
    fn rejects_unsupported_dof() {
        steepest_descent(&mut [0.0; 9], 9, &[0.0], &[0.0], &[0.0; 9], &[0.0; 9]);
    }
}
