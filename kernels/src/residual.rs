//! The SSD residual `r = m ⊙ (I_t − I_0)` (thesis §5.1.1: `f = −½‖I_t − I_0‖²`, so
//! `∂f/∂I_0 = (I_t − I_0)ᵀ`), masked by the validity weights `m` of the sampled pixels.
use crate::simd::{dispatch, Simd};

/// `out[k] = mask[k] * (it[k] - i0[k])`, scalar reference.
///
/// # Panics
/// If the slices differ in length.
pub fn residual_scalar(out: &mut [f32], it: &[f32], i0: &[f32], mask: &[f32]) {
    let n = check(out, it, i0, mask);
    for k in 0..n {
        out[k] = mask[k] * (it[k] - i0[k]);
    }
}

dispatch! {
    /// `out = mask ⊙ (it − i0)` (SIMD); same contract as [`residual_scalar`].
    pub fn residual / residual_on(out: &mut [f32], it: &[f32], i0: &[f32], mask: &[f32]) = residual_body, residual_scalar;
}

#[inline(always)]
fn residual_body<S: Simd>(s: S, out: &mut [f32], it: &[f32], i0: &[f32], mask: &[f32]) {
    let n = check(out, it, i0, mask);
    let body = n - n % S::LANES;
    for k in (0..body).step_by(S::LANES) {
        s.store(&mut out[k..], s.load(&mask[k..]) * (s.load(&it[k..]) - s.load(&i0[k..])));
    }
    residual_scalar(&mut out[body..], &it[body..], &i0[body..], &mask[body..]);
}

fn check(out: &[f32], it: &[f32], i0: &[f32], mask: &[f32]) -> usize {
    let n = out.len();
    assert!(it.len() == n && i0.len() == n && mask.len() == n, "residual: slice lengths differ");
    n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn residual_matches_scalar_reference() {
        let mut rng = rng(30);
        for (isa, &n) in paths_and_lengths() {
            let it = uniform_vec(&mut rng, n, 0.0, 255.0);
            let i0 = uniform_vec(&mut rng, n, 0.0, 255.0);
            let m: Vec<f32> = (0..n).map(|k| (k % 3 != 0) as u8 as f32).collect();
            let (mut a, mut b) = (vec![7.0; n], vec![7.0; n]);
            residual_on(isa, &mut a, &it, &i0, &m);
            residual_scalar(&mut b, &it, &i0, &m);
            assert_close_slices(&a, &b, 1e-6, "residual");
            for k in (0..n).step_by(3) {
                assert_eq!(a[k], 0.0, "masked pixel {k} must have zero residual");
            }
        }
    }
}
