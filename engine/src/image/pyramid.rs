//! Gaussian pyramids (thesis §7.1 PyramidalTracker, App. A.1.4: scale factor 0.5).
use super::{smooth, Plane, Smoothing};

/// `levels` planes: level 0 is `src`, level `l+1` is level `l` smoothed with `smoothing` and
/// subsampled by 2 (`out(x, y) = smoothed(2x, 2y)`, size `ceil(w/2) × ceil(h/2)`). Stops early
/// when a level would be smaller than 2×2.
pub fn gaussian_pyramid(src: &Plane, levels: usize, smoothing: &Smoothing) -> Vec<Plane> {
    let mut out = vec![src.clone()];
    while out.len() < levels {
        let prev = out.last().expect("at least one level");
        let (w, h) = (prev.width().div_ceil(2), prev.height().div_ceil(2));
        if w < 2 || h < 2 {
            break;
        }
        let s = smooth(prev, smoothing);
        out.push(Plane::from_fn(w, h, |x, y| s.at(2 * x, 2 * y)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_halve_and_constants_survive() {
        let p = Plane::from_fn(33, 20, |_, _| 7.0);
        let pyr = gaussian_pyramid(&p, 4, &Smoothing::default());
        let sizes: Vec<_> = pyr.iter().map(|l| (l.width(), l.height())).collect();
        assert_eq!(sizes, [(33, 20), (17, 10), (9, 5), (5, 3)]);
        assert!(pyr[3].data().iter().all(|&v| (v - 7.0).abs() < 1e-4));
        assert_eq!(gaussian_pyramid(&p, 10, &Smoothing::default()).len(), 5);
    }
}
