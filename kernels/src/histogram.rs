//! Nearest-bin joint statistics of the SCV family (spec `appearance-models.md` §3.3, §4.2-4.4;
//! thesis Eq. 5.8-5.10): the bins of a patch and the intensity map of SCV / RSCV.
//!
//! ```text
//! bin(v)  = ⌊v + 1/2⌋ clamped to 0..L        (ψ_nearest(s) = 1 for −1/2 < s ≤ 1/2, v in bin units)
//! H(i, j) = #{k : bin(a_k) = i, bin(c_k) = j}
//! h(j)    = Σ_i i H(i, j) / Σ_i H(i, j)       (E[bin(a) | bin(c) = j]; j when column j is empty)
//! ```
//!
//! `Σ_i i H(i, j)` is the sum of `bin(a_k)` over the pixels with `bin(c_k) = j`, and `Σ_i H(i, j)`
//! their count, so `h` needs one pass over the pixels and one over the bins, `O(P + L)`, instead
//! of clearing and scanning the `L × L` histogram. SCV takes `a = I_t`, `c = I_0` (the map of the
//! template into the current patch's intensities); RSCV the reverse.

/// The nearest bin of `v` (in bin units) among `bins`, `⌊v + 1/2⌋` clamped to `0..bins`
/// (non-finite values go to bin 0).
pub fn nearest_bin(v: f32, bins: usize) -> u16 {
    let b = (v + 0.5).floor();
    if b.is_nan() || b <= 0.0 {
        0
    } else {
        (b as usize).min(bins - 1) as u16
    }
}

/// The intensity map `h(j) = E[a | c = j]` over bins `0..h.len()` (see the module doc): `a` and
/// `c` are the pixels' bins, `sums` and `counts` scratch of one entry per bin. An empty bin
/// maps to itself.
///
/// # Panics
/// If `a` and `c` differ in length, the scratch is shorter than `h`, or a bin is out of range.
pub fn conditional_means(a: &[u16], c: &[u16], sums: &mut [u64], counts: &mut [u32], h: &mut [f32]) {
    let l = h.len();
    assert!(a.len() == c.len() && sums.len() >= l && counts.len() >= l, "conditional_means: sizes");
    sums[..l].fill(0);
    counts[..l].fill(0);
    for (&ak, &ck) in a.iter().zip(c) {
        assert!((ak as usize) < l, "conditional_means: bin {ak} of {l}");
        sums[ck as usize] += ak as u64;
        counts[ck as usize] += 1;
    }
    for (j, out) in h.iter_mut().enumerate() {
        *out = if counts[j] == 0 { j as f32 } else { (sums[j] as f64 / counts[j] as f64) as f32 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;

    #[test]
    fn nearest_bins_follow_the_half_open_rule() {
        for (v, b) in [(0.0, 0), (0.49, 0), (0.5, 1), (1.5, 2), (2.4999, 2), (62.6, 63), (63.4, 63), (70.0, 63)] {
            assert_eq!(nearest_bin(v, 64), b, "{v}");
        }
        assert_eq!((nearest_bin(-3.0, 64), nearest_bin(f32::NAN, 64)), (0, 0));
    }

    /// Against the definition: the `L × L` joint histogram and its column means.
    #[test]
    fn the_map_is_the_joint_histograms_conditional_mean() {
        let mut rng = rng(7);
        for (p, l) in [(1, 4), (17, 8), (2500, 64), (999, 256)] {
            let bins = |rng: &mut _| -> Vec<u16> {
                uniform_vec(rng, p, 0.0, l as f32 / 2.0).iter().map(|v| nearest_bin(*v, l)).collect()
            };
            let (a, c) = (bins(&mut rng), bins(&mut rng));
            let mut joint = vec![0u32; l * l];
            for (&i, &j) in a.iter().zip(&c) {
                joint[i as usize * l + j as usize] += 1;
            }
            let (mut sums, mut counts, mut h) = (vec![7; l], vec![3; l], vec![f32::NAN; l]);
            conditional_means(&a, &c, &mut sums, &mut counts, &mut h);
            let mut empty = 0;
            for (j, hj) in h.iter().enumerate() {
                let col: Vec<f64> = (0..l).map(|i| joint[i * l + j] as f64).collect();
                let n: f64 = col.iter().sum();
                let want = if n == 0.0 {
                    empty += 1;
                    j as f64
                } else {
                    col.iter().enumerate().map(|(i, h)| i as f64 * h).sum::<f64>() / n
                };
                assert!((*hj as f64 - want).abs() < 1e-5 * (1.0 + want), "p {p} L {l} bin {j}: {hj} against {want}");
            }
            // The upper half of the bins is empty here: they map to themselves.
            assert!(empty >= l / 2 - 1, "p {p} L {l}: {empty} empty bins");
        }
    }
}
