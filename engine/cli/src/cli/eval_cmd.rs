//! `regtrack eval`: trackers × sequences with the thesis's protocols; `eval synth` makes the
//! synthetic benchmark, `eval merge` combines shards, `eval report` draws the plots.
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use regtrack::eval::dataset::{load_dataset, load_synthetic_subset, parse_dataset_arg};
use regtrack::eval::report::{write_report, ReportOptions};
use regtrack::eval::runner::{merge, run, shard_range, Plan, RunOptions, Shard};
use regtrack::eval::synthetic::{generate_benchmark_subset, BenchmarkManifest, BenchmarkSpec, SyntheticSet};
use regtrack::io::{check_output_dir, is_image_file, Input};
use regtrack::progress::Progress;
use regtrack::{Error, Result, Spec};

/// `regtrack eval [RUN OPTIONS] | eval synth | eval merge | eval report`.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct EvalArgs {
    #[command(subcommand)]
    command: Option<EvalCommand>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum EvalCommand {
    /// Write a synthetic benchmark (thesis §8.1.1) as datasets in the MTF layout.
    Synth(SynthBenchArgs),
    /// Combine the results folders of the shards of one run.
    Merge(MergeArgs),
    /// Draw the plots and the summary of a results folder.
    Report(ReportArgs),
}

/// What to evaluate.
#[derive(Args, Debug)]
struct RunArgs {
    /// A tracker: a short spec (SM/AM[/SSM][,options], e.g. esm/ncc/homography,lm) or a TOML
    /// file of [[tracker]] tables. Repeat for more.
    #[arg(long = "tracker", short = 't')]
    trackers: Vec<String>,
    /// A dataset as LAYOUT:PATH: mtf:ROOT/DATASET, pot:ROOT, folder:SEQ_DIR, synthetic:DIR.
    /// Repeat for more.
    #[arg(long = "dataset", short = 'd')]
    datasets: Vec<String>,
    /// Also evaluate on these synthetic sets (clean, noise, illumination, occlusion,
    /// translation, isometry, similitude, affine), made first (into --data) if they are not
    /// there yet.
    #[arg(long = "synthetic")]
    synthetic: Vec<SyntheticSet>,
    #[command(flatten)]
    bench: BenchSourceArgs,
    /// Where the synthetic sets are kept (default: OUT/data).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Results folder (created; a folder with results resumes).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only the K-th of N equal parts of the pair list (1-based), e.g. 2/3.
    #[arg(long)]
    shard: Option<Shard>,
    /// Threshold of the success rates in the tables, px (the thesis: 2; 4 for stochastic SMs).
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
    tp: f64,
    /// Worker threads (default: all cores).
    #[arg(long, allow_negative_numbers = true)]
    threads: Option<i64>,
    /// No progress output.
    #[arg(long, short = 'q')]
    quiet: bool,
    /// Do not draw the report after the run.
    #[arg(long)]
    no_report: bool,
    /// The results folder holds another plan's results: remove them (run.json, pairs/,
    /// results.csv, results.json, report/; the synthetic data stays) instead of refusing.
    #[arg(long)]
    force: bool,
}

/// The source images and size of a synthetic benchmark.
#[derive(Args, Debug)]
struct BenchSourceArgs {
    /// Source images: files, or folders whose images are taken in name order.
    #[arg(long = "images")]
    images: Vec<PathBuf>,
    /// Use only the first N source images.
    #[arg(long, allow_negative_numbers = true)]
    count: Option<i64>,
    /// Warp sigmas, px: a range A-B of integers or a list (e.g. 1-10, or 1,2,4,8) [default: 1-10].
    #[arg(long)]
    sigmas: Option<String>,
    /// Frames per sequence, the unwarped first one included (the thesis: 400) [default: 400].
    #[arg(long, allow_negative_numbers = true)]
    frames: Option<i64>,
    /// Seed [default: 1].
    #[arg(long)]
    seed: Option<u64>,
}

impl BenchSourceArgs {
    /// The options given (they only mean something with a synthetic set).
    fn given(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        if !self.images.is_empty() {
            v.push("--images");
        }
        if self.count.is_some() {
            v.push("--count");
        }
        if self.sigmas.is_some() {
            v.push("--sigmas");
        }
        if self.frames.is_some() {
            v.push("--frames");
        }
        if self.seed.is_some() {
            v.push("--seed");
        }
        v
    }

    fn frames(&self) -> Result<usize> {
        match self.frames {
            None => Ok(400),
            Some(n) if n >= 2 => Ok(n as usize),
            Some(n) => Err(Error::Config(format!("--frames {n}: a synthetic sequence needs at least 2 frames"))),
        }
    }

    /// The benchmark of `set`.
    fn spec(&self, set: SyntheticSet) -> Result<BenchmarkSpec> {
        Ok(BenchmarkSpec {
            set,
            images: source_images(self)?,
            sigmas: parse_sigmas(self.sigmas.as_deref().unwrap_or("1-10"))?,
            frames: self.frames()?,
            seed: self.seed.unwrap_or(1),
        })
    }
}

#[derive(Args, Debug)]
struct SynthBenchArgs {
    /// The sets to make.
    #[arg(required = true)]
    sets: Vec<SyntheticSet>,
    #[command(flatten)]
    bench: BenchSourceArgs,
    /// Output folder: OUT/synthetic-SET/ per set.
    #[arg(long)]
    out: PathBuf,
    /// No progress output.
    #[arg(long, short = 'q')]
    quiet: bool,
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// The merged results folder (created; not one of the shards).
    out: PathBuf,
    /// The merged folder holds another plan's results: remove them instead of refusing.
    #[arg(long)]
    force: bool,
    /// The shards' results folders.
    #[arg(required = true)]
    shards: Vec<PathBuf>,
    /// Do not draw the report after merging.
    #[arg(long)]
    no_report: bool,
}

#[derive(Args, Debug)]
struct ReportArgs {
    /// A results folder.
    dir: PathBuf,
    /// Threshold of the success rates, px (default: the run's).
    #[arg(long, allow_negative_numbers = true)]
    tp: Option<f64>,
    /// Show only these trackers (specs), in this order; repeat for more.
    #[arg(long = "tracker", short = 't')]
    trackers: Vec<String>,
    /// Output folder (default: DIR/report).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn parse_sigmas(s: &str) -> Result<Vec<f64>> {
    let bad = || Error::Config(format!("sigmas '{s}': expected a range A-B of integers or a comma-separated list"));
    if let Some((a, b)) = s.split_once('-').filter(|_| !s.contains(',')) {
        let (a, b): (u32, u32) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
        if a > b {
            return Err(bad());
        }
        return Ok((a..=b).map(f64::from).collect());
    }
    s.split(',').map(|t| t.trim().parse::<f64>().map_err(|_| bad())).collect()
}

fn source_images(a: &BenchSourceArgs) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in &a.images {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| Error::io(p, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|q| is_image_file(q))
                .collect();
            v.sort();
            out.extend(v);
        } else if p.is_file() {
            out.push(p.clone());
        } else {
            return Err(Error::io(p, std::io::Error::new(std::io::ErrorKind::NotFound, "no such image or folder")));
        }
    }
    if let Some(n) = a.count {
        if n < 1 {
            return Err(Error::Config(format!("--count {n}: must be at least 1")));
        }
        let n = n as usize;
        if n > out.len() {
            return Err(Error::Config(format!("--count {n}: only {} source images given", out.len())));
        }
        out.truncate(n);
    }
    if out.is_empty() {
        return Err(Error::Config("a synthetic benchmark needs source images (--images FILE_OR_FOLDER)".into()));
    }
    Ok(out)
}

/// Makes the synthetic benchmarks `specs` under `out` (only the sequences `wanted` accepts) with
/// progress on stderr: a bar on a terminal, a line every few seconds otherwise.
fn make_sets(
    specs: &[BenchmarkSpec],
    out: &Path,
    quiet: bool,
    wanted: &(dyn Fn(&str, &str) -> bool + Sync),
) -> Result<Vec<(PathBuf, BenchmarkManifest)>> {
    let mut dirs = Vec::new();
    for spec in specs {
        let manifest = spec.manifest()?;
        let dataset = spec.dataset_name();
        let n = manifest.sequences.iter().filter(|s| wanted(&dataset, &s.name)).count() as u64;
        let progress = Progress::new(&dataset, "sequences", n, quiet);
        let t0 = std::time::Instant::now();
        let dir = generate_benchmark_subset(spec, out, &|name| wanted(&dataset, name), &|| progress.inc(1))?;
        progress.finish();
        if !quiet {
            eprintln!("{}: {n} sequences ready ({:.0} s)", dir.display(), t0.elapsed().as_secs_f64());
        }
        dirs.push((dir, manifest));
    }
    Ok(dirs)
}

pub fn run_cmd(a: EvalArgs) -> Result<()> {
    match a.command {
        Some(EvalCommand::Synth(s)) => {
            check_output_dir(&s.out, &[])?;
            let specs = s.sets.iter().map(|&set| s.bench.spec(set)).collect::<Result<Vec<_>>>()?;
            for (d, _) in make_sets(&specs, &s.out, s.quiet, &|_, _| true)? {
                println!("wrote {}", d.display());
            }
            Ok(())
        }
        Some(EvalCommand::Merge(m)) => {
            let inputs: Vec<Input> = m.shards.iter().map(|p| Input { what: "a shard", path: p }).collect();
            check_output_dir(&m.out, &inputs)?;
            let n = merge(&m.out, &m.shards, m.force)?;
            println!("merged {n} pairs from {} shards into {}", m.shards.len(), m.out.display());
            if !m.no_report && n > 0 {
                report(&m.out, None, &ReportOptions::default())?;
            }
            Ok(())
        }
        Some(EvalCommand::Report(r)) => {
            if let Some(o) = &r.out {
                check_output_dir(o, &[Input { what: "the results folder", path: &r.dir }])?;
            }
            let mut trackers = Vec::new();
            for t in &r.trackers {
                trackers.extend(Spec::parse_arg(t)?.iter().map(|s| s.to_string()));
            }
            report(&r.dir, r.tp, &ReportOptions { trackers, out: r.out })
        }
        None => match a.run.threads {
            Some(t) if t < 1 => Err(Error::Config(format!("--threads {t}: must be at least 1"))),
            Some(t) => rayon::ThreadPoolBuilder::new()
                .num_threads(t as usize)
                .build()
                .map_err(|e| Error::Config(format!("--threads {t}: {e}")))?
                .install(|| evaluate(a.run)),
            None => evaluate(a.run),
        },
    }
}

fn report(dir: &Path, tp: Option<f64>, opts: &ReportOptions) -> Result<()> {
    let tp = match tp {
        Some(t) if !(t.is_finite() && t > 0.0) => {
            return Err(Error::Config(format!("--tp {t}: must be a positive number of pixels")))
        }
        Some(t) => t,
        None => {
            let p = dir.join("run.json");
            if !p.is_file() {
                return Err(Error::Sequence { path: dir.into(), msg: "no run.json: not a results folder".into() });
            }
            let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
            let m: regtrack::eval::runner::RunManifest = serde_json::from_str(&text).map_err(|e| Error::Parse {
                path: p,
                line: e.line(),
                msg: format!("malformed run manifest: {e}"),
            })?;
            m.tp
        }
    };
    let files = write_report(dir, tp, opts)?;
    let out = opts.out.clone().unwrap_or_else(|| dir.join("report"));
    println!("report: {} ({} plots, summary.md)", out.display(), files.len());
    Ok(())
}

fn evaluate(a: RunArgs) -> Result<()> {
    let out = a.out.clone().ok_or_else(|| Error::Config("give the results folder: --out DIR".into()))?;
    if !(a.tp.is_finite() && a.tp > 0.0) {
        return Err(Error::Config(format!("--tp {}: must be a positive number of pixels", a.tp)));
    }
    if a.synthetic.is_empty() {
        if let Some(opt) = a.bench.given().first() {
            return Err(Error::Config(format!("{opt} describes a synthetic benchmark: it needs --synthetic SET")));
        }
        if a.data.is_some() {
            return Err(Error::Config("--data is where synthetic sets are kept: it needs --synthetic SET".into()));
        }
    }
    let mut trackers = Vec::new();
    for t in &a.trackers {
        trackers.extend(Spec::parse_arg(t)?);
    }
    if trackers.is_empty() {
        return Err(Error::Config("give at least one --tracker (e.g. iclk/ssd/homography)".into()));
    }
    let datasets = a.datasets.iter().map(|d| parse_dataset_arg(d)).collect::<Result<Vec<_>>>()?;
    if datasets.is_empty() && a.synthetic.is_empty() {
        return Err(Error::Config("give at least one --dataset LAYOUT:PATH or --synthetic SET".into()));
    }
    // The output is checked before any data is made or read.
    let mut inputs: Vec<Input> = datasets.iter().map(|(_, p)| Input { what: "a dataset", path: p }).collect();
    let tracker_files: Vec<PathBuf> = a.trackers.iter().map(PathBuf::from).filter(|p| p.is_file()).collect();
    inputs.extend(tracker_files.iter().map(|p| Input { what: "a tracker file", path: p }));
    check_output_dir(&out, &inputs)?;
    let data = a.data.clone().unwrap_or_else(|| out.join("data"));
    if !a.synthetic.is_empty() {
        check_output_dir(&data, &inputs)?;
    }
    // The plan's sequences: the synthetic sets' from their manifests (nothing made yet), then
    // the datasets'.
    let mut real = Vec::new();
    for (layout, path) in &datasets {
        real.extend(load_dataset(*layout, path)?);
    }
    let specs = a.synthetic.iter().map(|&set| a.bench.spec(set)).collect::<Result<Vec<_>>>()?;
    let mut synthetic_names: Vec<(String, String)> = Vec::new();
    for spec in &specs {
        let mut names: Vec<String> = spec.manifest()?.sequences.into_iter().map(|s| s.name).collect();
        names.sort();
        synthetic_names.extend(names.into_iter().map(|n| (spec.dataset_name(), n)));
    }
    let all_names: Vec<(String, String)> =
        synthetic_names.iter().cloned().chain(real.iter().map(|s| (s.dataset.clone(), s.name.clone()))).collect();
    // Only the synthetic sequences this shard's pairs need are made (the pair list is
    // sequence-major, as the runner's).
    let needed: std::collections::BTreeSet<usize> =
        shard_range(all_names.len() * trackers.len(), a.shard).map(|k| k / trackers.len()).collect();
    let wanted = |d: &str, n: &str| {
        all_names.iter().position(|(a, b)| (a.as_str(), b.as_str()) == (d, n)).is_some_and(|i| needed.contains(&i))
    };
    let mut sequences = Vec::new();
    if !a.synthetic.is_empty() {
        for (dir, manifest) in make_sets(&specs, &data, a.quiet, &wanted)? {
            let dataset = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            sequences.extend(load_synthetic_subset(&dir, &manifest, &|n| wanted(&dataset, n))?);
        }
    }
    sequences.extend(real);
    let plan = Plan { trackers, sequences };
    let opts = RunOptions { out: out.clone(), shard: a.shard, tp: a.tp, progress: !a.quiet, force: a.force };
    let s = run(&plan, &opts)?;
    println!(
        "evaluated {} pairs ({} trackers x {} sequences{}; {} resumed) -> {}",
        s.pairs,
        plan.trackers.len(),
        plan.sequences.len(),
        a.shard.map(|s| format!(", shard {s}")).unwrap_or_default(),
        s.resumed,
        out.display()
    );
    if s.pairs == 0 {
        println!(
            "this shard has no pairs (more shards than pairs): its results folder is empty, and eval merge takes it"
        );
    } else if !a.no_report {
        report(&out, Some(a.tp), &ReportOptions::default())?;
    }
    Ok(())
}
