//! The evaluation toolkit as a library: a small synthetic benchmark (thesis §8.1.1) made in a
//! temporary folder, three trackers (two template trackers and LMES, a composite) run on it with the reset-to-init protocol, the success rates
//! read from the results.
//!
//! `cargo run --release -p regtrack --example evaluation`
use regtrack::eval::dataset::{load_dataset, Layout};
use regtrack::eval::results::load_pairs;
use regtrack::eval::runner::{run, Plan, RunOptions};
use regtrack::eval::synthetic::{generate_benchmark, BenchmarkSpec, SyntheticSet};
use regtrack::Spec;

fn main() -> regtrack::Result<()> {
    let root = std::env::temp_dir().join(format!("regtrack-example-eval-{}", std::process::id()));
    let spec = BenchmarkSpec {
        set: SyntheticSet::Clean,
        images: vec![concat!(env!("CARGO_MANIFEST_DIR"), "/../../fixtures/images/coins.png").into()],
        sigmas: vec![1.0, 3.0],
        frames: 10,
        seed: 1,
    };
    let data = generate_benchmark(&spec, &root.join("data"), &|| {})?;
    let trackers = ["iclk/ssd", "esm/ncc/affine", "lmes"].iter().map(|t| t.parse::<Spec>()).collect::<Result<_, _>>();
    let plan =
        Plan { trackers: trackers.map_err(regtrack::Error::Config)?, sequences: load_dataset(Layout::Mtf, &data)? };
    let opts = RunOptions { out: root.join("results"), shard: None, tp: 2.0, progress: false, force: false };
    let summary = run(&plan, &opts)?;
    for p in load_pairs(&opts.out)? {
        println!("{:<32} {:<14} success rate @ 2 px {:.2}", p.tracker, p.sequence, p.success_rate(2.0));
    }
    println!("evaluation: {} pairs, tables in {}", summary.pairs, opts.out.display());
    std::fs::remove_dir_all(&root).ok();
    Ok(())
}
