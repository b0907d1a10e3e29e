//! One criterion group per kernel; ids `<path>/<pixels>` for every SIMD path this CPU supports and
//! the scalar reference (`scalar`), throughput in elements (pixels).
use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use regtrack_bench::{IterationBuffers, IterationData};
use regtrack_kernels::isa::Isa;
use regtrack_kernels::{reduce, residual, sample, sd, stats, warp, Accum};

const GRIDS: [usize; 3] = [25, 50, 100];

fn config() -> Criterion {
    eprintln!("SIMD path of the tracker benches: {} (REGTRACK_SIMD forces one)", regtrack::simd::active_name());
    Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
        .sample_size(30)
}

/// Benchmarks `$on(isa, args)` on every supported path (`Isa::Scalar` runs the reference).
macro_rules! paths {
    ($c:expr, $group:expr, $n:expr, |$isa:ident| $run:expr) => {{
        let mut g = $c.benchmark_group($group);
        g.throughput(Throughput::Elements($n as u64));
        for $isa in Isa::supported() {
            g.bench_function(BenchmarkId::new($isa.name(), $n), |bch| bch.iter(|| $run));
        }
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

        paths!(c, "warp_projective", n, |isa| warp::warp_projective_on(
            isa,
            &mut o1,
            &mut o2,
            &d.gx,
            &d.gy,
            black_box(&d.m)
        ));
        paths!(c, "warp_affine", n, |isa| warp::warp_affine_on(isa, &mut o1, &mut o2, &d.gx, &d.gy, black_box(&d.m)));
        paths!(c, "sample_bilinear", n, |isa| sample::sample_bilinear_on(
            isa,
            &mut o1,
            &mut o2,
            &img,
            black_box(&b.xs),
            &b.ys
        ));
        paths!(c, "sample_gradient", n, |isa| sample::sample_gradient_on(
            isa,
            &mut o1,
            &mut o2,
            &gxv,
            &gyv,
            black_box(&b.xs),
            &b.ys
        ));
        paths!(c, "steepest_descent_s8", n, |isa| sd::steepest_descent_on(
            isa,
            &mut out8,
            8,
            black_box(&d.i0),
            &d.i0,
            &dw,
            &dw
        ));
        paths!(c, "residual", n, |isa| residual::residual_on(isa, &mut o1, black_box(&d.i0), &b.xs, &b.ys));
        paths!(c, "jtr_s8", n, |isa| reduce::jtr_on(isa, &mut b.g, black_box(&d.sd), &d.i0, Accum::Replace));
        paths!(c, "jtj_s8", n, |isa| reduce::jtj_on(isa, &mut h, 8, black_box(&d.sd), &d.i0, Accum::Replace));
        paths!(c, "patch_stats", n, |isa| stats::patch_stats_on(isa, black_box(&d.i0), &b.xs));
    }
}

criterion_group! { name = benches; config = config(); targets = kernels }
criterion_main!(benches);
