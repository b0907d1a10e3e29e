//! ICLK + SSD + homography at 50×50:
//! * `iclk_iteration/<path>`: the per-iteration kernel sequence (warp → sample with the residual
//!   → Jᵀr) on every SIMD path the CPU supports and on the scalar references (`scalar`);
//! * `iclk_step/<kernel>/<path>`: each kernel of that sequence alone (its share), and
//!   `iclk_step/sample_object_<s>px/<path>`: the sampling over objects of 32 and 256 px;
//!
//! The other groups run the tracker on the process's path (`REGTRACK_SIMD` forces one; the
//! path is printed first).
//! * `iclk_frame/50x50`: one full tracker update on a synthetic frame (reset to the initial box
//!   first, so every sample does the same work);
//! * `iclk_frame_ssm/<ssm>`: one update at 50×50 for every SSM, on a σ = 4 frame of that SSM's
//!   own kind of motion;
//! * `am_iteration/<am>`: one ICLK iteration (a tracker with `max_iters = 1`) at 50×50 per
//!   appearance model, throughput in pixels (`fclk_<am>`: one FCLK iteration);
//! * `iclk_iterations/<k>`: one update with exactly k = 1 or 5 iterations (the marginal cost of
//!   an iteration is `(t_5 − t_1) / 4`);
//! * `sm_iteration/<sm>[+lm]`: one iteration of each gradient-descent search method (SSD,
//!   homography, 50×50);
//! * `batch_1000/threads_<k>`: one update of a batch of 1000 trackers on a rayon pool of k threads.
use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use regtrack::geometry::mat3_from_rows;
use regtrack::synth::{default_box, generate, generate_motion, warp_image};
use regtrack::{AmKind, Quad, SsmKind, Tracker, TrackerBatch, TrackerConfig};
use regtrack_bench::{IterationBuffers, IterationData};
use regtrack_e2e::{fixture, frame};
use regtrack_kernels::isa::Isa;
use regtrack_kernels::{reduce, residual, sample, warp, Accum};

fn config() -> Criterion {
    eprintln!("SIMD path of the tracker benches: {} (REGTRACK_SIMD forces one)", regtrack::simd::active_name());
    Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30)
}

fn iteration(c: &mut Criterion) {
    let d = IterationData::new(50);
    let mut b = IterationBuffers::new(d.n);
    let img = d.frame.image().view();
    let mut g = c.benchmark_group("iclk_iteration");
    g.throughput(Throughput::Elements(d.n as u64));
    for isa in Isa::supported() {
        g.bench_function(isa.name(), |bch| {
            bch.iter(|| {
                warp::warp_projective_on(isa, &mut b.xs, &mut b.ys, &d.gx, &d.gy, black_box(&d.m));
                sample::sample_residual_on(isa, &mut b.it, &mut b.valid, &mut b.r, &img, &b.xs, &b.ys, &d.i0);
                reduce::jtr_on(isa, &mut b.g, &d.sd, &b.r, Accum::Replace);
                black_box(b.g[0])
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("iclk_step");
    g.throughput(Throughput::Elements(d.n as u64));
    for isa in Isa::supported() {
        let p = isa.name();
        g.bench_function(format!("warp/{p}"), |x| {
            x.iter(|| warp::warp_projective_on(isa, &mut b.xs, &mut b.ys, &d.gx, &d.gy, black_box(&d.m)))
        });
        g.bench_function(format!("sample/{p}"), |x| {
            x.iter(|| sample::sample_bilinear_on(isa, &mut b.it, &mut b.valid, &img, black_box(&b.xs), &b.ys))
        });
        g.bench_function(format!("sample_residual/{p}"), |x| {
            x.iter(|| {
                sample::sample_residual_on(isa, &mut b.it, &mut b.valid, &mut b.r, &img, black_box(&b.xs), &b.ys, &d.i0)
            })
        });
        g.bench_function(format!("residual/{p}"), |x| {
            x.iter(|| residual::residual_on(isa, &mut b.r, black_box(&b.it), &d.i0, &b.valid))
        });
        g.bench_function(format!("jtr/{p}"), |x| {
            x.iter(|| reduce::jtr_on(isa, &mut b.g, black_box(&d.sd), &b.r, Accum::Replace))
        });
    }
    // The same 50×50 grid over objects of 32 and 256 px: whether sampling is bound by the
    // image region's cache misses (it would then be much faster on the small object).
    for size in [32.0, 256.0] {
        let q = Quad::from_rect(100.0, 100.0, size, size);
        let m = regtrack::geometry::mat3_to_rows_f32(
            &regtrack::geometry::homography_from_quads(&Quad::UNIT_SQUARE, &q).expect("h"),
        );
        let (mut xs, mut ys) = (vec![0.0; d.n], vec![0.0; d.n]);
        warp::warp_projective(&mut xs, &mut ys, &d.gx, &d.gy, &m);
        g.bench_function(format!("sample_object_{size}px/{}", regtrack::simd::active_name()), |x| {
            x.iter(|| sample::sample_bilinear(&mut b.it, &mut b.valid, &img, black_box(&xs), &ys))
        });
    }
    g.finish();
}

fn full_frame(c: &mut Criterion) {
    let src = fixture("camera.png");
    let object = default_box(src.width(), src.height());
    let seq = generate(&src, &object, 4.0, 2, 7).expect("synthetic frame");
    let (f0, f1) = (frame(&seq.frames[0]), frame(&seq.frames[1]));
    let mut t = Tracker::new(TrackerConfig { par: regtrack::Par::Seq, ..Default::default() }).expect("tracker");
    t.initialize(&f0, &object).expect("init");
    c.bench_function("iclk_frame/50x50", |b| {
        b.iter(|| {
            t.reset().expect("reset");
            black_box(t.update(&f1).expect("update"))
        })
    });
}

fn ssm_frames(c: &mut Criterion) {
    let src = fixture("camera.png");
    let object = default_box(src.width(), src.height());
    let mut g = c.benchmark_group("iclk_frame_ssm");
    for kind in SsmKind::ALL {
        let seq = generate_motion(&src, &object, kind, 4.0, 2, 11).expect("synthetic frame");
        let (f0, f1) = (frame(&seq.frames[0]), frame(&seq.frames[1]));
        let mut t =
            Tracker::new(TrackerConfig { ssm: kind, par: regtrack::Par::Seq, ..Default::default() }).expect("tracker");
        t.initialize(&f0, &object).expect("init");
        g.bench_function(kind.name(), |b| {
            b.iter(|| {
                t.reset().expect("reset");
                black_box(t.update(&f1).expect("update"))
            })
        });
    }
    g.finish();
}

fn am_iterations(c: &mut Criterion) {
    let src = fixture("camera.png");
    let object = default_box(src.width(), src.height());
    let seq = generate(&src, &object, 4.0, 2, 7).expect("synthetic frame");
    let (f0, f1) = (frame(&seq.frames[0]), frame(&seq.frames[1]));
    let mut g = c.benchmark_group("am_iteration");
    g.throughput(Throughput::Elements(2500));
    let rgb = |p: &regtrack::Plane| {
        regtrack::Frame::new_rgb(&[p.clone(), p.clone(), p.clone()], Some(&Default::default())).expect("rgb")
    };
    let (r0, r1) = (rgb(&seq.frames[0]), rgb(&seq.frames[1]));
    let mut cases: Vec<(String, TrackerConfig)> =
        [AmKind::Ssd, AmKind::Zncc, AmKind::Ncc, AmKind::Ssim, AmKind::Spss, AmKind::Riu]
            .into_iter()
            .map(|am| (am.name().to_string(), TrackerConfig { am, ..Default::default() }))
            .collect();
    for ilm in [regtrack::IlmKind::Gb, regtrack::IlmKind::Rbf] {
        cases.push((format!("ssd+{ilm}"), TrackerConfig { ilm: Some(ilm), ..Default::default() }));
    }
    cases.push(("ssd+lm".into(), TrackerConfig { lm: true, ..Default::default() }));
    cases.push(("ngf+lm".into(), TrackerConfig { am: AmKind::Ngf, lm: true, ..Default::default() }));
    // The histogram models (issue 15): ICLK, and FCLK, which builds the self pair's histogram
    // and Hessian every iteration.
    for am in [AmKind::Scv, AmKind::Rscv, AmKind::Lscv, AmKind::Mi, AmKind::Ccre, AmKind::Kld, AmKind::Lkld] {
        cases.push((am.name().to_string(), TrackerConfig { am, ..Default::default() }));
    }
    for am in [AmKind::Ssd, AmKind::Scv, AmKind::Mi, AmKind::Ccre, AmKind::Kld, AmKind::Lkld] {
        let sm = regtrack::SmKind::Fclk;
        cases.push((format!("fclk_{}", am.name()), TrackerConfig { sm, am, ..Default::default() }));
    }
    cases.push(("ssd_rgb".into(), TrackerConfig { rgb: true, ..Default::default() }));
    cases.push(("ncc_rgb".into(), TrackerConfig { am: AmKind::Ncc, rgb: true, ..Default::default() }));
    for (name, cfg) in cases {
        let (a, b) = if cfg.rgb { (&r0, &r1) } else { (&f0, &f1) };
        let mut t = Tracker::new(TrackerConfig { max_iters: 1, par: regtrack::Par::Seq, ..cfg }).expect("tracker");
        t.initialize(a, &object).expect("init");
        g.bench_function(name, |bch| {
            bch.iter(|| {
                t.reset().expect("reset");
                black_box(t.update(b).expect("update"))
            })
        });
    }
    g.finish();
}

/// One iteration of each gradient-descent search method (SSD, homography, 50×50), GN and LM.
/// `iclk_iterations/<k>`: one ICLK + SSD + homography update at 50×50 with exactly `k`
/// iterations (the σ = 4 frame needs more than 5); `(t_5 − t_1) / 4` is the marginal cost of
/// one iteration, without the per-update work.
fn iteration_counts(c: &mut Criterion) {
    let src = fixture("camera.png");
    let object = default_box(src.width(), src.height());
    let seq = generate(&src, &object, 4.0, 2, 7).expect("synthetic frame");
    let (f0, f1) = (frame(&seq.frames[0]), frame(&seq.frames[1]));
    let mut g = c.benchmark_group("iclk_iterations");
    for iters in [1, 5] {
        let cfg = TrackerConfig { max_iters: iters, par: regtrack::Par::Seq, ..Default::default() };
        let mut t = Tracker::new(cfg).expect("tracker");
        t.initialize(&f0, &object).expect("init");
        t.reset().expect("reset");
        let used = t.update(&f1).expect("update").iterations;
        assert_eq!(used, iters, "the frame must need more than {iters} iterations");
        g.bench_function(iters.to_string(), |bch| {
            bch.iter(|| {
                t.reset().expect("reset");
                black_box(t.update(&f1).expect("update"))
            })
        });
    }
    g.finish();
}

fn sm_iterations(c: &mut Criterion) {
    let src = fixture("camera.png");
    let object = default_box(src.width(), src.height());
    let seq = generate(&src, &object, 4.0, 2, 7).expect("synthetic frame");
    let (f0, f1) = (frame(&seq.frames[0]), frame(&seq.frames[1]));
    let mut g = c.benchmark_group("sm_iteration");
    g.throughput(Throughput::Elements(2500));
    for sm in regtrack::SmKind::ALL {
        for lm in [false, true] {
            let cfg = TrackerConfig { sm, lm, max_iters: 1, par: regtrack::Par::Seq, ..Default::default() };
            let mut t = Tracker::new(cfg).expect("tracker");
            t.initialize(&f0, &object).expect("init");
            t.update(&f1).expect("warm-up: the frame's gradients");
            g.bench_function(format!("{sm}{}", if lm { "+lm" } else { "" }), |bch| {
                bch.iter(|| {
                    t.reset().expect("reset");
                    black_box(t.update(&f1).expect("update"))
                })
            });
        }
    }
    g.finish();
}

fn batch(c: &mut Criterion) {
    let src = fixture("gravel.png");
    let f0 = frame(&src);
    let f1 = frame(&warp_image(&src, &mat3_from_rows([1.005, 0.002, 0.8, -0.002, 0.996, -0.6, 0.0, 0.0, 1.0])));
    let mut batch = TrackerBatch::new(TrackerConfig::default()).expect("batch");
    let mut ids = Vec::new();
    for k in 0..1000 {
        let (x, y) = (10.0 + (k % 40) as f64 * 10.5, 10.0 + (k / 40) as f64 * 16.0);
        ids.push(batch.add(&f0, &Quad::from_rect(x, y, 60.0, 60.0)).expect("add"));
    }
    let mut g = c.benchmark_group("batch_1000");
    g.throughput(Throughput::Elements(1000));
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        g.bench_function(format!("threads_{threads}"), |b| {
            b.iter(|| {
                for id in &ids {
                    batch.reset(*id).expect("reset");
                }
                pool.install(|| batch.update(&f1)).expect("update");
            })
        });
    }
    g.finish();
}

/// The per-frame preprocessing: the 5×5 Gaussian smoothing (allocating and in place) and the
/// whole-image gradients of a 512×512 frame.
fn preprocess(c: &mut Criterion) {
    use regtrack::image::{gradients, smooth, smooth_in_place, BorderPolicy, Smoothing};
    let src = fixture("camera.png");
    let s = Smoothing::default();
    let mut g = c.benchmark_group("preprocess");
    g.throughput(Throughput::Elements((src.width() * src.height()) as u64));
    g.bench_function("smooth/512x512", |b| b.iter(|| black_box(smooth(&src, &s))));
    g.bench_function("smooth_in_place/512x512", |b| {
        b.iter_batched_ref(|| src.clone(), |work| smooth_in_place(work, &s), criterion::BatchSize::LargeInput)
    });
    g.bench_function("gradients/512x512", |b| b.iter(|| black_box(gradients(&src, BorderPolicy::Reflect101))));
    g.finish();
}

criterion_group! { name = benches; config = config(); targets = preprocess, iteration, full_frame, ssm_frames, am_iterations, iteration_counts, sm_iterations, batch }
criterion_main!(benches);
