//! The sampling grid `x_0` on the normalised unit square (thesis §3.1, §8.3): `res_x × res_y`
//! points, `linspace(−0.5, 0.5, res)` in each direction with the endpoints included, row-major
//! (`k = kx + ky·res_x`).
use regtrack_kernels::{moments::GridAxes, pad_to_lanes};

use crate::error::{Error, Result};

/// A sampling grid stored struct-of-arrays and padded to a multiple of the SIMD lane width.
/// The padding points are NaN, so every kernel marks them invalid (mask 0) without special
/// cases.
#[derive(Clone, Debug)]
pub struct SamplingGrid {
    res_x: usize,
    res_y: usize,
    xs: Vec<f32>,
    ys: Vec<f32>,
    /// `x` of each column and `y` of each row.
    axis_x: Vec<f32>,
    axis_y: Vec<f32>,
}

impl SamplingGrid {
    /// The largest supported resolution per axis.
    pub const MAX_RES: usize = 1000;

    /// A `res_x × res_y` grid; each resolution must be in `2..=1000`.
    pub fn new(res_x: usize, res_y: usize) -> Result<Self> {
        for (name, r) in [("res_x", res_x), ("res_y", res_y)] {
            if !(2..=Self::MAX_RES).contains(&r) {
                return Err(Error::Config(format!(
                    "{name} = {r}: the sampling resolution must be in 2..={}",
                    Self::MAX_RES
                )));
            }
        }
        let n = res_x * res_y;
        let np = pad_to_lanes(n);
        let lin = |i: usize, r: usize| (-0.5 + i as f64 / (r - 1) as f64) as f32;
        let mut xs = vec![f32::NAN; np];
        let mut ys = vec![f32::NAN; np];
        for k in 0..n {
            xs[k] = lin(k % res_x, res_x);
            ys[k] = lin(k / res_x, res_y);
        }
        let axis_x = xs[..res_x].to_vec();
        let axis_y = (0..res_y).map(|j| ys[j * res_x]).collect();
        Ok(Self { res_x, res_y, xs, ys, axis_x, axis_y })
    }

    /// Points per row.
    pub fn res_x(&self) -> usize {
        self.res_x
    }
    /// Points per column.
    pub fn res_y(&self) -> usize {
        self.res_y
    }
    /// Number of real points `N = res_x · res_y`.
    pub fn len(&self) -> usize {
        self.res_x * self.res_y
    }
    /// Always false (a grid has at least 2×2 points).
    pub fn is_empty(&self) -> bool {
        false
    }
    /// `N` padded to a multiple of the lane width: the length of every per-pixel buffer.
    pub fn padded_len(&self) -> usize {
        self.xs.len()
    }
    /// x coordinates (padded).
    pub fn xs(&self) -> &[f32] {
        &self.xs
    }
    /// y coordinates (padded).
    pub fn ys(&self) -> &[f32] {
        &self.ys
    }
    /// The grid's two axes (`x` of each column, `y` of each row), for the kernels that use its
    /// row structure.
    pub fn axes(&self) -> GridAxes<'_> {
        GridAxes { us: &self.axis_x, vs: &self.axis_y }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_spans_the_unit_square_row_major() {
        let g = SamplingGrid::new(3, 2).unwrap();
        assert_eq!(g.len(), 6);
        assert_eq!(g.padded_len(), 16);
        assert_eq!(&g.xs()[..6], &[-0.5, 0.0, 0.5, -0.5, 0.0, 0.5]);
        assert_eq!(&g.ys()[..6], &[-0.5, -0.5, -0.5, 0.5, 0.5, 0.5]);
        assert!(g.xs()[6].is_nan() && g.ys()[15].is_nan());
        // The axes give every point: k = i + j · res_x is (us[i], vs[j]).
        let axes = g.axes();
        assert_eq!((axes.us, axes.vs), (&[-0.5, 0.0, 0.5][..], &[-0.5, 0.5][..]));
        assert!((0..6).all(|k| g.xs()[k] == axes.us[k % 3] && g.ys()[k] == axes.vs[k / 3]));
        assert!(SamplingGrid::new(1, 50).is_err());
        assert!(SamplingGrid::new(50, 1001).is_err());
    }
}
