//! Image gradients by central differences, `∂I/∂x ≈ (I[x+1] − I[x−1]) / 2`, with an explicit
//! border policy. Sampled bilinearly at sub-pixel points, they give `∇I` of thesis Eq. 4.2.
use super::{BorderPolicy, Plane};

/// The `(∂I/∂x, ∂I/∂y)` planes of `src`.
pub fn gradients(src: &Plane, border: BorderPolicy) -> (Plane, Plane) {
    let (w, h) = (src.width(), src.height());
    let d = src.data();
    let mut gx = vec![0.0f32; w * h];
    let mut gy = vec![0.0f32; w * h];
    for y in 0..h {
        let row = &d[y * w..(y + 1) * w];
        let o = &mut gx[y * w..(y + 1) * w];
        for x in 1..w - 1 {
            o[x] = 0.5 * (row[x + 1] - row[x - 1]);
        }
        for x in [0, w - 1] {
            let (a, b) = (border.index(x as isize + 1, w), border.index(x as isize - 1, w));
            o[x] = 0.5 * (row[a] - row[b]);
        }
        let (ya, yb) = (border.index(y as isize + 1, h), border.index(y as isize - 1, h));
        let (ra, rb) = (&d[ya * w..(ya + 1) * w], &d[yb * w..(yb + 1) * w]);
        for (x, o) in gy[y * w..(y + 1) * w].iter_mut().enumerate() {
            *o = 0.5 * (ra[x] - rb[x]);
        }
    }
    (Plane::from_parts(w, h, gx), Plane::from_parts(w, h, gy))
}

/// The second derivatives `(∂²I/∂x², ∂²I/∂x∂y, ∂²I/∂y²)` of `src` by central differences
/// with a 1 px offset (spec §3.4, `hess_eps = 1`): `I[x+1] − 2I[x] + I[x−1]`, and the mixed
/// `(I[x+1,y+1] − I[x+1,y−1] − I[x−1,y+1] + I[x−1,y−1]) / 4`, with the border policy.
pub fn hessians(src: &Plane, border: BorderPolicy) -> [Plane; 3] {
    let (w, h) = (src.width(), src.height());
    let d = src.data();
    let at = |x: isize, y: isize| d[border.index(y, h) * w + border.index(x, w)];
    let (mut xx, mut xy, mut yy) = (vec![0.0f32; w * h], vec![0.0f32; w * h], vec![0.0f32; w * h]);
    for y in 0..h as isize {
        for x in 0..w as isize {
            let (k, c) = (y as usize * w + x as usize, at(x, y));
            xx[k] = at(x + 1, y) - 2.0 * c + at(x - 1, y);
            yy[k] = at(x, y + 1) - 2.0 * c + at(x, y - 1);
            xy[k] = 0.25 * (at(x + 1, y + 1) - at(x + 1, y - 1) - at(x - 1, y + 1) + at(x - 1, y - 1));
        }
    }
    [Plane::from_parts(w, h, xx), Plane::from_parts(w, h, xy), Plane::from_parts(w, h, yy)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hessians_of_a_quadratic_are_exact_inside() {
        // I = x² − 3xy + 2y²: I_xx = 2, I_xy = −3, I_yy = 4.
        let p = Plane::from_fn(7, 6, |x, y| {
            let (x, y) = (x as f32, y as f32);
            x * x - 3.0 * x * y + 2.0 * y * y
        });
        let [xx, xy, yy] = hessians(&p, BorderPolicy::Replicate);
        for y in 1..5 {
            for x in 1..6 {
                assert_eq!((xx.at(x, y), xy.at(x, y), yy.at(x, y)), (2.0, -3.0, 4.0), "at ({x}, {y})");
            }
        }
    }

    #[test]
    fn gradient_of_a_linear_ramp_is_exact_inside() {
        let p = Plane::from_fn(6, 5, |x, y| 2.0 * x as f32 - 3.0 * y as f32);
        let (gx, gy) = gradients(&p, BorderPolicy::Replicate);
        for y in 1..4 {
            for x in 1..5 {
                assert_eq!(gx.at(x, y), 2.0);
                assert_eq!(gy.at(x, y), -3.0);
            }
        }
        // Replicate: one-sided half difference at the border; reflect-101: zero.
        assert_eq!(gx.at(0, 2), 1.0);
        let (gx, _) = gradients(&p, BorderPolicy::Reflect101);
        assert_eq!(gx.at(0, 2), 0.0);
    }
}
