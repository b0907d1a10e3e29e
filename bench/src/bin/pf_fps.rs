//! Update-only frames per second of the particle filter (`regtrack::stochastic`): the random
//! walk of `frames_per_s` (camera.png, σ = 2 px a step, `walk_box`), 50×50 grid, homography,
//! the thesis's defaults (500 particles, N_hom(mix), AR1 a = 0.5, max-weight estimate),
//! tracked continuously; only `ParticleFilter::update` is timed. One JSON line per AM (and
//! thread count): frames/s (1 / mean update), median update, how well it tracked (mean error,
//! frames over 5 px).
//!
//! `cargo run --release -p regtrack-bench --bin pf_fps [-- --frames N --particles P --threads T AM...]`
//! (default 100 frames, 500 particles, one thread, `ssd`). `--threads T` runs the particles'
//! evaluation on a pool of T threads (`Par::Rayon`); 1 is `Par::Seq`.
use regtrack::stochastic::{ParticleFilter, PfConfig};
use regtrack::{AmKind, Par, SsmKind};
use regtrack_bench::{merged, walk, walk_box, Timed};
use regtrack_e2e::fixture;

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut particles, mut threads, mut ams) = (100usize, 500usize, 1usize, vec![]);
    while let Some(a) = args.next() {
        let mut value = |what: &str| args.next().unwrap_or_else(|| panic!("{what} needs a value"));
        match a.as_str() {
            "--frames" => frames = value("--frames").parse().expect("--frames N"),
            "--particles" => particles = value("--particles").parse().expect("--particles P"),
            "--threads" => threads = value("--threads").parse().expect("--threads T"),
            s => ams.push(s.parse::<AmKind>().unwrap_or_else(|e| panic!("{e}"))),
        }
    }
    if ams.is_empty() {
        ams.push(AmKind::Ssd);
    }
    let src = fixture("camera.png");
    let object = walk_box(&src);
    let (seq, truth) = walk(&src, 2.0, frames, 13);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    for am in ams {
        let par = if threads == 1 { Par::Seq } else { Par::Rayon };
        let cfg = PfConfig { particles, par, ..PfConfig::new(am, SsmKind::Homography) };
        let mut t = ParticleFilter::new(cfg).expect("filter");
        t.initialize(&seq[0], &object).expect("init");
        let timed = pool.install(|| Timed::run(&seq, &truth, |f| t.update(f).expect("update")));
        let head = serde_json::json!({
            "am": am.name(), "particles": particles, "threads": threads, "frames": frames,
            "simd": regtrack::simd::active_name(),
        });
        println!("{}", merged(head, timed.summary()));
    }
}
