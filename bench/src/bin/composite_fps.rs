//! Update-only frames per second of any tracker spec through `composite::CompositeTracker` on one
//! core: the random walk of `frames_per_s` and `pf_fps` (camera.png, σ = 2 px a step,
//! `walk_box`, the same seed), tracked continuously from the first frame. The frames (smoothed, with the
//! gradients the forward methods sample) are made before the clock starts; only
//! `CompositeTracker::update` is timed. One JSON line per spec: frames/s (1 / mean update),
//! mean and median update, how well it tracked (mean error, frames over 5 px). Made for the
//! stochastic cascades (`pffc`, `nnic`, `nn3ic`) and their layers alone.
//!
//! `cargo run --release -p regtrack-bench --bin composite_fps [-- --frames N SPEC...]`
//! (default 100 frames, `nn pf iclk/ssd nnic pffc`).
use regtrack::composite::{CompositeTracker, FrameSet, LayerConfig};
use regtrack::synth::FrameStream;
use regtrack::{Par, Quad, SsmKind};
use regtrack_bench::{merged, walk_box, Timed};
use regtrack_e2e::fixture;

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut frames, mut specs) = (100usize, vec![]);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--frames" => frames = args.next().expect("--frames N").parse().expect("--frames N"),
            s => specs.push(s.to_string()),
        }
    }
    if specs.is_empty() {
        specs = ["nn", "pf", "iclk/ssd", "nnic", "pffc"].map(String::from).to_vec();
    }
    let src = fixture("camera.png");
    let object = walk_box(&src);
    let made: Vec<_> = FrameStream::new(&src, &object, SsmKind::Homography, 2.0, frames, 13, None)
        .and_then(FrameStream::random_walk)
        .expect("walk")
        .map(|f| f.expect("frame"))
        .collect();
    let truth: Vec<Quad> = made.iter().map(|f| f.ground_truth).collect();
    let sets: Vec<FrameSet> = made.into_iter().map(|f| FrameSet::new(f.frame)).collect();
    sets.iter().for_each(|s| {
        s.frame().gradients();
    });
    for spec in specs {
        let mut cfg: LayerConfig = spec.parse().unwrap_or_else(|e| panic!("{spec}: {e}"));
        cfg.set_par(Par::Seq);
        let mut t = CompositeTracker::new(cfg.clone()).expect("tracker");
        t.start(&sets[0], &object).expect("start");
        let timed = Timed::run(&sets, &truth, |f| t.update(f).expect("update"));
        let head =
            serde_json::json!({"spec": cfg.to_string(), "frames": frames, "simd": regtrack::simd::active_name()});
        println!("{}", merged(head, timed.summary()));
    }
}
