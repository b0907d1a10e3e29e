//! One criterion group per kernel; ids `<simd|scalar>/<pixels>`, throughput in elements (pixels).
use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use regtrack_bench::{IterationBuffers, IterationData};
use regtrack_kernels::{reduce, residual, sample, sd, stats, warp, Accum};

const GRIDS: [usize; 3] = [25, 50, 100];

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(30)
}

macro_rules! pair {
    ($c:expr, $group:expr, $n:expr, |$d:ident, $b:ident| simd: $simd:expr, scalar: $scalar:expr) => {{
        let mut g = $c.benchmark_group($group);
        g.throughput(Throughput::Elements($n as u64));
        g.bench_function(BenchmarkId::new("simd", $n), |bch| bch.iter(|| $simd));
        g.bench_function(BenchmarkId::new("scalar", $n), |bch| bch.iter(|| $scalar));
        g.finish();
    }};
}

fn kernels(c: &mut Criterion) {
    for res in GRIDS {
        let d = IterationData::new(res);
        let mut b = IterationBuffers::new(d.n);
        let n = d.n;
        let img = d.frame.image().view();
        let (gxp, gyp) = d.frame.gradients();
        let (gxv, gyv) = (gxp.view(), gyp.view());
        warp::warp_projective_scalar(&mut b.xs, &mut b.ys, &d.gx, &d.gy, &d.m);
        let (mut o1, mut o2) = (vec![0.0f32; n], vec![0.0f32; n]);
        let mut out8 = vec![0.0f32; 8 * n];
        let dw: Vec<f32> = d.sd.iter().map(|v| v * 1e-3).collect();
        let mut h = [0.0f64; 64];

        pair!(c, "warp_projective", n, |d, b| simd: warp::warp_projective(&mut o1, &mut o2, &d.gx, &d.gy, black_box(&d.m)),
            scalar: warp::warp_projective_scalar(&mut o1, &mut o2, &d.gx, &d.gy, black_box(&d.m)));
        pair!(c, "warp_affine", n, |d, b| simd: warp::warp_affine(&mut o1, &mut o2, &d.gx, &d.gy, black_box(&d.m)),
            scalar: warp::warp_affine_scalar(&mut o1, &mut o2, &d.gx, &d.gy, black_box(&d.m)));
        pair!(c, "sample_bilinear", n, |d, b| simd: sample::sample_bilinear(&mut o1, &mut o2, &img, black_box(&b.xs), &b.ys),
            scalar: sample::sample_bilinear_scalar(&mut o1, &mut o2, &img, black_box(&b.xs), &b.ys));
        pair!(c, "sample_gradient", n, |d, b| simd: sample::sample_gradient(&mut o1, &mut o2, &gxv, &gyv, black_box(&b.xs), &b.ys),
            scalar: sample::sample_gradient_scalar(&mut o1, &mut o2, &gxv, &gyv, black_box(&b.xs), &b.ys));
        pair!(c, "steepest_descent_s8", n, |d, b| simd: sd::steepest_descent(&mut out8, 8, black_box(&d.i0), &d.i0, &dw, &dw),
            scalar: sd::steepest_descent_scalar(&mut out8, 8, black_box(&d.i0), &d.i0, &dw, &dw));
        pair!(c, "residual", n, |d, b| simd: residual::residual(&mut o1, black_box(&d.i0), &b.xs, &b.ys),
            scalar: residual::residual_scalar(&mut o1, black_box(&d.i0), &b.xs, &b.ys));
        pair!(c, "jtr_s8", n, |d, b| simd: reduce::jtr(&mut b.g, black_box(&d.sd), &d.i0, Accum::Replace),
            scalar: reduce::jtr_scalar(&mut b.g, black_box(&d.sd), &d.i0, Accum::Replace));
        pair!(c, "jtj_s8", n, |d, b| simd: reduce::jtj(&mut h, 8, black_box(&d.sd), &d.i0, Accum::Replace),
            scalar: reduce::jtj_scalar(&mut h, 8, black_box(&d.sd), &d.i0, Accum::Replace));
        pair!(c, "patch_stats", n, |d, b| simd: stats::patch_stats(black_box(&d.i0), &b.xs),
            scalar: stats::patch_stats_scalar(black_box(&d.i0), &b.xs));
    }
}

criterion_group! { name = benches; config = config(); targets = kernels }
criterion_main!(benches);
