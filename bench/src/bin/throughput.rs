//! Throughput of the batch engine against the number of concurrent trackers: ICLK + SSD +
//! homography, 25×25 sampling grids on 40×40 px boxes of `gravel.png`, tracked continuously
//! through a sequence that alternates between the image and its warp by a small homography (so
//! every update has real motion to recover, as in a front end's steady state); the median
//! update time on rayon pools of 1 and 2 threads. Prints one JSON line per (trackers, threads),
//! after two lines with the pool's wake-up latency (see `wake_latency_us`).
//!
//! `cargo run --release -p regtrack-bench --bin throughput [-- --max 10000]`
use std::time::Instant;

use regtrack::geometry::mat3_from_rows;
use regtrack::synth::warp_image;
use regtrack::{Quad, TrackerBatch, TrackerConfig};
use regtrack_e2e::{fixture, frame};

/// How long a 2-thread rayon pool takes to start work on its second thread after it has been
/// idle for `idle_us`: the median over 50 trials of the delay between `rayon::join` being
/// called and its second closure starting on the other thread (the floor of the per-update
/// overhead that small batches pay on 2 threads).
fn wake_latency_us(idle_us: u64) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("pool");
    let mut lat: Vec<f64> = pool.install(|| {
        (0..50)
            .map(|_| {
                std::thread::sleep(std::time::Duration::from_micros(idle_us));
                let t = Instant::now();
                let here = rayon::current_thread_index();
                let spin = |until: Instant| while Instant::now() < until {};
                // The first closure keeps its thread busy for 2 ms, so the second one runs on the
                // other thread once that one is awake (or after the 2 ms, if it never wakes).
                let (_, l) = rayon::join(
                    || spin(t + std::time::Duration::from_millis(2)),
                    || (rayon::current_thread_index() != here).then(|| t.elapsed().as_secs_f64() * 1e6),
                );
                l.unwrap_or(2000.0)
            })
            .collect()
    });
    lat.sort_by(f64::total_cmp);
    lat[lat.len() / 2]
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let max: usize =
        args.iter().position(|a| a == "--max").and_then(|i| args.get(i + 1)?.parse().ok()).unwrap_or(10000);
    let src = fixture("gravel.png");
    let f0 = frame(&src);
    let f1 = frame(&warp_image(&src, &mat3_from_rows([1.004, 0.002, 0.7, -0.002, 0.997, -0.5, 0.0, 0.0, 1.0])));
    let cfg = TrackerConfig { res_x: 25, res_y: 25, ..Default::default() };
    for idle in [0, 1000] {
        println!("{{\"wake_latency_us\": {:.1}, \"idle_us\": {idle}}}", wake_latency_us(idle));
    }
    for n in [1usize, 10, 100, 1000, 10000].into_iter().filter(|&n| n <= max) {
        let mut batch = TrackerBatch::with_capacity(cfg.clone(), n).expect("batch");
        let ids: Vec<_> = (0..n)
            .map(|k| {
                // A deterministic layout of boxes over the central region (they may overlap).
                let (x, y) = (30.0 + ((k * 37) % 400) as f64, 30.0 + ((k * 53) % 400) as f64);
                batch.add(&f0, &Quad::from_rect(x, y, 40.0, 40.0)).expect("add")
            })
            .collect();
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            let runs = (20000 / n).clamp(30, 200) / 2 * 2;
            let mut times = Vec::with_capacity(runs);
            pool.install(|| {
                for r in 0..runs {
                    let t = Instant::now();
                    batch.update(if r % 2 == 0 { &f1 } else { &f0 }).expect("update");
                    times.push(t.elapsed().as_secs_f64());
                }
            });
            times.sort_by(f64::total_cmp);
            let med = times[times.len() / 2];
            let iters: u32 = ids.iter().map(|&id| batch.result(id).expect("result").iterations).sum();
            println!(
                "{{\"trackers\": {n}, \"threads\": {threads}, \"median_ms\": {:.4}, \"tracker_updates_per_s\": {:.0}, \"iterations_per_tracker\": {:.2}, \"runs\": {runs}, \"simd\": \"{}\"}}",
                1e3 * med,
                n as f64 / med,
                iters as f64 / n as f64,
                regtrack::simd::active_name()
            );
        }
    }
}
