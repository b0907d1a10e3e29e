//! The evaluation runner (`regtrack eval`): every tracker configuration on every sequence,
//! sequences in parallel (rayon), with a progress bar and ETA.
//!
//! The unit of work is a (tracker, sequence) pair; its result is written atomically when it is
//! done ([`super::results`]), and a restarted run skips the pairs already written, so an
//! interrupted run resumes without redoing finished pairs and without corrupt files. The pairs
//! of one sequence run in one pass over its frames (each frame is decoded and smoothed once for
//! all of them). `--shard K/N` takes the K-th of N contiguous blocks of the pair list (the same
//! list on every machine), for a batch scheduler; [`merge`] combines the shards' folders.
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::dataset::{EvalSequence, ProtocolKind};
use super::protocol::{Run, Scores, Trial};
use super::results::{load_pairs, pair_path, read_pair, write_pair, write_tables, PairResult, Timing};
use crate::composite::{CompositeTracker, FrameSet};
use crate::config::Par;
use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::image::{Frame, Smoothing};
use crate::io::{write_atomic, Sequence};
use crate::metrics::subsequence_starts;
use crate::pyramidal::{FramePyramid, PyramidalBatch, PyramidalId};
use crate::spec::Spec;
use crate::Tracker;

/// Which part of the pair list a run takes: the `index`-th (1-based) of `count` blocks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 1-based block index.
    pub index: usize,
    /// Number of blocks.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let bad = || format!("shard '{s}': expected K/N with 1 <= K <= N");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) =
            (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// Trackers × sequences.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The trackers.
    pub trackers: Vec<Spec>,
    /// The sequences.
    pub sequences: Vec<EvalSequence>,
}

/// `run.json`: what a results folder was asked to hold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunManifest {
    /// Canonical tracker specs.
    pub trackers: Vec<String>,
    /// `(dataset, sequence)` of every sequence.
    pub sequences: Vec<(String, String)>,
    /// The shard this folder ran (`None`: all pairs).
    pub shard: Option<String>,
    /// `t_p` of the tables.
    pub tp: f64,
    /// Every tracker's full settings, defaults resolved ([`Spec::settings`]), in the
    /// order of `trackers`: a folder started by a version with other defaults (or by one that
    /// did not record them: empty) is not resumed.
    #[serde(default)]
    pub settings: Vec<String>,
}

impl Plan {
    /// The plan's manifest.
    pub fn manifest(&self, shard: Option<Shard>, tp: f64) -> RunManifest {
        RunManifest {
            trackers: self.trackers.iter().map(|t| t.to_string()).collect(),
            sequences: self.sequences.iter().map(|s| (s.dataset.clone(), s.name.clone())).collect(),
            shard: shard.map(|s| s.to_string()),
            tp,
            settings: self.trackers.iter().map(|t| t.settings()).collect(),
        }
    }

    /// Checks the plan: at least one tracker and sequence, no duplicates.
    pub fn validate(&self) -> Result<()> {
        if self.trackers.is_empty() || self.sequences.is_empty() {
            return Err(Error::Config("the evaluation needs at least one tracker and one sequence".into()));
        }
        let m = self.manifest(None, 0.0);
        for (i, t) in m.trackers.iter().enumerate() {
            if m.trackers[..i].contains(t) {
                return Err(Error::Config(format!("tracker '{t}' is given twice")));
            }
        }
        for (i, s) in m.sequences.iter().enumerate() {
            if m.sequences[..i].contains(s) {
                return Err(Error::Config(format!("sequence {}/{} is given twice", s.0, s.1)));
            }
        }
        Ok(())
    }
}

/// The pairs `(sequence index, tracker index)` of a shard, in plan order.
pub fn shard_pairs(plan: &Plan, shard: Option<Shard>) -> Vec<(usize, usize)> {
    let t = plan.trackers.len();
    shard_range(plan.sequences.len() * t, shard).map(|k| (k / t, k % t)).collect()
}

/// The positions, in the sequence-major pair list of `pairs` pairs, that `shard` takes: the
/// `index`-th of `count` contiguous blocks (all of them without a shard). Pair `k` is sequence
/// `k / trackers`, tracker `k % trackers`.
pub fn shard_range(pairs: usize, shard: Option<Shard>) -> std::ops::Range<usize> {
    match shard {
        None => 0..pairs,
        Some(Shard { index, count }) => (index - 1) * pairs / count..index * pairs / count,
    }
}

/// Options of a run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The results folder.
    pub out: PathBuf,
    /// The shard, if any.
    pub shard: Option<Shard>,
    /// `t_p` of the tables (2 px in the thesis's synthetic plots).
    pub tp: f64,
    /// Show progress (a bar on a terminal, a line per sequence otherwise).
    pub progress: bool,
    /// Clear the results of another plan found in `out` instead of refusing to run.
    pub force: bool,
}

/// The files and folders a run writes in its results folder; `--force` removes these and
/// nothing else (the synthetic data under `OUT/data` stays).
pub const RESULT_ENTRIES: [&str; 5] = ["run.json", "pairs", "results.csv", "results.json", "report"];

/// Makes `out` ready for a run of `manifest`: a folder of the same plan resumes; one that holds
/// another plan's results (or results without a `run.json`) is refused, or cleared with
/// `force`, so that its tables and report never mix two plans.
pub fn prepare_results_dir(out: &Path, manifest: &RunManifest, force: bool) -> Result<()> {
    let run_json = out.join("run.json");
    let other = if run_json.is_file() {
        let text = std::fs::read_to_string(&run_json).map_err(|e| Error::io(&run_json, e))?;
        match serde_json::from_str::<RunManifest>(&text) {
            Ok(old) if &old == manifest => return Ok(()),
            Ok(old) => describe_difference(&old, manifest),
            Err(_) => "an unreadable run.json".to_string(),
        }
    } else if RESULT_ENTRIES.iter().any(|e| out.join(e).exists()) {
        "results without a run.json".to_string()
    } else {
        return Ok(());
    };
    if !force {
        return Err(Error::Output {
            path: out.to_path_buf(),
            msg: format!(
                "holds the results of another plan ({other}); give another --out, or --force to remove them ({})",
                RESULT_ENTRIES.join(", ")
            ),
        });
    }
    for e in RESULT_ENTRIES {
        let p = out.join(e);
        let r = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
        match r {
            Err(err) if err.kind() != std::io::ErrorKind::NotFound => return Err(Error::io(&p, err)),
            _ => {}
        }
    }
    Ok(())
}

/// What differs between two plans, in a few words.
fn describe_difference(old: &RunManifest, new: &RunManifest) -> String {
    let mut d = Vec::new();
    if old.trackers != new.trackers {
        d.push(format!("trackers {} vs {}", old.trackers.len(), new.trackers.len()));
    }
    if old.sequences != new.sequences {
        d.push(format!("sequences {} vs {}", old.sequences.len(), new.sequences.len()));
    }
    if old.shard != new.shard {
        d.push(format!(
            "shard {} vs {}",
            old.shard.as_deref().unwrap_or("none"),
            new.shard.as_deref().unwrap_or("none")
        ));
    }
    if old.tp != new.tp {
        d.push(format!("t_p {} vs {}", old.tp, new.tp));
    }
    if old.trackers == new.trackers && old.settings != new.settings {
        match old.trackers.iter().zip(&old.settings).zip(&new.settings).find(|((_, a), b)| a != b) {
            Some(((t, a), b)) => d.push(format!("'{t}' with other settings ({a} vs {b} now)")),
            None => d.push("a version that did not record the trackers' settings".into()),
        }
    }
    format!("it ran {}", d.join(", "))
}

/// What a run did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunSummary {
    /// Pairs of this run (shard).
    pub pairs: usize,
    /// Of which were already done.
    pub resumed: usize,
}

/// Runs the plan's pending pairs and writes the tables ([`write_tables`]) of all this run's
/// pairs.
pub fn run(plan: &Plan, opts: &RunOptions) -> Result<RunSummary> {
    plan.validate()?;
    for t in &plan.trackers {
        t.validate()?;
    }
    let out = &opts.out;
    let manifest = plan.manifest(opts.shard, opts.tp);
    prepare_results_dir(out, &manifest, opts.force)?;
    // pairs/ exists even when this shard has no pairs: an empty results folder is a valid one.
    std::fs::create_dir_all(out.join("pairs")).map_err(|e| Error::io(out, e))?;
    remove_stale_temporaries(&out.join("pairs"))?;
    write_atomic(out.join("run.json"), serde_json::to_string_pretty(&manifest).expect("serialises").as_bytes())?;
    let pairs = shard_pairs(plan, opts.shard);
    let names: Vec<String> = manifest.trackers.clone();
    // Group the pending pairs by sequence.
    let mut groups: Vec<(usize, Vec<usize>)> = Vec::new();
    let mut resumed = 0;
    for &(s, t) in &pairs {
        let seq = &plan.sequences[s];
        if read_pair(out, &seq.dataset, &seq.name, &names[t]).is_some() {
            resumed += 1;
            continue;
        }
        match groups.last_mut() {
            Some((gs, ts)) if *gs == s => ts.push(t),
            _ => groups.push((s, vec![t])),
        }
    }
    // Fewer sequences than threads (a few long sequences, many trackers): split the trackers of
    // each sequence so that every thread has work; each part decodes the frames itself, which
    // costs little next to the tracking.
    let per_group = rayon::current_num_threads().div_ceil(groups.len().max(1));
    let groups: Vec<(usize, Vec<usize>)> = groups
        .into_iter()
        .flat_map(|(s, ts)| {
            let size = ts.len().div_ceil(per_group.clamp(1, ts.len()));
            ts.chunks(size).map(|c| (s, c.to_vec())).collect::<Vec<_>>()
        })
        .collect();
    let work: u64 = groups.iter().map(|(s, ts)| (plan.sequences[*s].frames.len() * ts.len()) as u64).sum();
    let bar = progress_bar(work, opts.progress);
    if resumed > 0 && opts.progress {
        let msg = format!("resuming: {resumed} of {} pairs already done", pairs.len());
        if bar.is_hidden() {
            eprintln!("{msg}");
        } else {
            bar.println(msg);
        }
    }
    let done_groups = AtomicUsize::new(0);
    let started = Instant::now();
    groups.par_iter().with_max_len(1).try_for_each(|(s, ts)| -> Result<()> {
        let seq = &plan.sequences[*s];
        let specs: Vec<&Spec> = ts.iter().map(|&t| &plan.trackers[t]).collect();
        let results = evaluate_sequence(seq, &specs, &|| bar.inc(specs.len() as u64))?;
        for r in &results {
            write_pair(out, r)?;
        }
        let k = done_groups.fetch_add(1, Ordering::Relaxed) + 1;
        if opts.progress && bar.is_hidden() {
            let elapsed = started.elapsed().as_secs_f64();
            let eta = elapsed / k as f64 * (groups.len() - k) as f64;
            eprintln!(
                "[{k}/{}] {}/{}: {} trackers done ({elapsed:.0} s, ETA {eta:.0} s)",
                groups.len(),
                seq.dataset,
                seq.name,
                specs.len()
            );
        }
        Ok(())
    })?;
    bar.finish_and_clear();
    let mine: Vec<PairResult> = pairs
        .iter()
        .map(|&(s, t)| {
            let seq = &plan.sequences[s];
            read_pair(out, &seq.dataset, &seq.name, &names[t]).ok_or_else(|| Error::Sequence {
                path: pair_path(out, &seq.dataset, &seq.name, &names[t]),
                msg: "the result just written cannot be read back".into(),
            })
        })
        .collect::<Result<_>>()?;
    write_tables(out, &mine, opts.tp)?;
    Ok(RunSummary { pairs: pairs.len(), resumed })
}

/// Removes the temporary files that writes interrupted by a kill left (`.NAME.PID.tmp`).
fn remove_stale_temporaries(dir: &Path) -> Result<()> {
    for (p, name) in super::results::files_under(dir)? {
        if name.starts_with('.') && name.ends_with(".tmp") {
            std::fs::remove_file(&p).map_err(|e| Error::io(&p, e))?;
        }
    }
    Ok(())
}

fn progress_bar(len: u64, show: bool) -> ProgressBar {
    let target = if show { ProgressDrawTarget::stderr() } else { ProgressDrawTarget::hidden() };
    let bar = ProgressBar::with_draw_target(Some(len), target);
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {percent:>3}% {pos}/{len} tracker-frames, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

/// Merges the results folders of the shards of one plan into `out` and writes its tables.
/// Errors: folders of different plans, conflicting results for a pair, pairs missing.
pub fn merge(out: &Path, shards: &[PathBuf], force: bool) -> Result<usize> {
    if shards.is_empty() {
        return Err(Error::Config("give the shards' results folders to merge".into()));
    }
    let mut plan: Option<RunManifest> = None;
    let mut all: Vec<PairResult> = Vec::new();
    for dir in shards {
        let p = dir.join("run.json");
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        let m: RunManifest = serde_json::from_str(&text).map_err(|e| Error::Parse {
            path: p.clone(),
            line: e.line(),
            msg: format!("malformed run manifest: {e}"),
        })?;
        match &plan {
            Some(first) if (&first.trackers, &first.sequences, first.tp) != (&m.trackers, &m.sequences, m.tp) => {
                return Err(Error::Sequence {
                    path: p,
                    msg: "this folder ran a different plan (trackers, sequences or t_p) from the first one".into(),
                })
            }
            Some(_) => {}
            None => plan = Some(m),
        }
        for r in load_pairs(dir)? {
            match all.iter().find(|a| (&a.dataset, &a.sequence, &a.tracker) == (&r.dataset, &r.sequence, &r.tracker)) {
                Some(a) if (&a.errors, a.failures) != (&r.errors, r.failures) => {
                    return Err(Error::Sequence {
                        path: dir.clone(),
                        msg: format!("conflicting results for {} on {}/{}", r.tracker, r.dataset, r.sequence),
                    })
                }
                Some(_) => {}
                None => all.push(r),
            }
        }
    }
    let plan = plan.expect("at least one shard");
    let missing: Vec<String> = plan
        .sequences
        .iter()
        .flat_map(|(d, s)| plan.trackers.iter().map(move |t| (d, s, t)))
        .filter(|(d, s, t)| !all.iter().any(|a| (&a.dataset, &a.sequence, &a.tracker) == (*d, *s, *t)))
        .map(|(d, s, t)| format!("{t} on {d}/{s}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Sequence {
            path: out.to_path_buf(),
            msg: format!(
                "{} pairs of the plan are in none of the shards (first: {}); finish those shards first",
                missing.len(),
                missing[0]
            ),
        });
    }
    let merged = RunManifest { shard: None, ..plan.clone() };
    if let Some(s) = shards.iter().find(|s| crate::io::same_path(s, out)) {
        return Err(Error::Output {
            path: out.to_path_buf(),
            msg: format!("is the shard {}; merge into a new folder", s.display()),
        });
    }
    prepare_results_dir(out, &merged, force)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    for r in &all {
        write_pair(out, r)?;
    }
    // Tables in plan order, as an unsharded run writes them.
    let ordered: Vec<PairResult> = plan
        .sequences
        .iter()
        .flat_map(|(d, s)| plan.trackers.iter().map(move |t| (d, s, t)))
        .map(|(d, s, t)| {
            all.iter().find(|a| (&a.dataset, &a.sequence, &a.tracker) == (d, s, t)).cloned().expect("checked above")
        })
        .collect();
    write_atomic(out.join("run.json"), serde_json::to_string_pretty(&merged).expect("serialises").as_bytes())?;
    write_tables(out, &ordered, merged.tp)?;
    Ok(ordered.len())
}

/// The inputs one frame gives the trackers: what each configuration needs, made once.
pub struct FrameInputs {
    gray: Option<Frame>,
    rgb: Option<Frame>,
    pyramids: Vec<(usize, FramePyramid)>,
    /// The frame as composites take it (they derive what they need from it once).
    composite: Option<FrameSet>,
}

/// The tracker behind a [`Trial`]: single-resolution, coarse to fine, or a composite.
enum Engine {
    Single(Box<Tracker>),
    Pyramid(PyramidalBatch, Option<PyramidalId>),
    Composite(Box<CompositeTracker>),
}

/// A regtrack tracker as the protocols drive it, timing its updates.
struct EngineTrial {
    engine: Engine,
    rgb: bool,
    levels: Option<usize>,
    n: usize,
    sum: f64,
    sum_sq: f64,
}

impl EngineTrial {
    fn new(spec: &Spec) -> Result<Self> {
        let spec = match spec {
            Spec::Tracker(t) => t,
            Spec::Composite(c) => {
                let mut cfg = c.clone();
                cfg.set_par(Par::Seq);
                let engine = Engine::Composite(Box::new(CompositeTracker::new(cfg)?));
                return Ok(Self { engine, rgb: false, levels: None, n: 0, sum: 0.0, sum_sq: 0.0 });
            }
        };
        let mut cfg = spec.config.clone();
        // Parallelism is across sequences; each tracker runs on its worker's thread.
        cfg.par = Par::Seq;
        let engine = match spec.pyramid {
            Some(l) => Engine::Pyramid(PyramidalBatch::new(cfg, l)?, None),
            None => Engine::Single(Box::new(Tracker::new(cfg)?)),
        };
        Ok(Self { engine, rgb: spec.config.rgb, levels: spec.pyramid, n: 0, sum: 0.0, sum_sq: 0.0 })
    }

    fn frame<'a>(&self, i: &'a FrameInputs) -> &'a Frame {
        if self.rgb {
            i.rgb.as_ref().expect("rgb frames made when needed")
        } else {
            i.gray.as_ref().expect("gray frames made when needed")
        }
    }

    fn pyramid<'a>(&self, i: &'a FrameInputs) -> &'a FramePyramid {
        let l = self.levels.expect("pyramidal");
        &i.pyramids.iter().find(|(k, _)| *k == l).expect("pyramids made when needed").1
    }
}

fn cannot_start(e: &Error) -> bool {
    matches!(e, Error::DegenerateQuad { .. } | Error::QuadOutsideImage { .. } | Error::Textureless(_))
}

impl Trial<FrameInputs> for EngineTrial {
    fn start(&mut self, input: &FrameInputs, corners: &Quad) -> Result<bool> {
        let r = match &mut self.engine {
            Engine::Single(t) => {
                let f = if self.rgb { input.rgb.as_ref() } else { input.gray.as_ref() };
                t.initialize(f.expect("frames made when needed"), corners)
            }
            Engine::Pyramid(b, id) => {
                if let Some(old) = id.take() {
                    b.remove(old)?;
                }
                let l = self.levels.expect("pyramidal");
                let pyr = &input.pyramids.iter().find(|(k, _)| *k == l).expect("pyramids made when needed").1;
                b.add(pyr, corners).map(|new| *id = Some(new))
            }
            Engine::Composite(c) => {
                c.start(input.composite.as_ref().expect("composite frames made when needed"), corners)
            }
        };
        match r {
            Ok(()) => Ok(true),
            Err(e) if cannot_start(&e) => Ok(false),
            Err(e) => Err(e),
        }
    }

    fn reset(&mut self) -> Result<()> {
        match &mut self.engine {
            Engine::Single(t) => t.reset(),
            Engine::Pyramid(b, id) => b.reset(id.ok_or(Error::NotInitialized)?),
            Engine::Composite(c) => c.reset(),
        }
    }

    fn step(&mut self, input: &FrameInputs) -> Result<Option<Quad>> {
        let composite = matches!(self.engine, Engine::Composite(_));
        let frame = (self.levels.is_none() && !composite).then(|| self.frame(input));
        let pyr = self.levels.is_some().then(|| self.pyramid(input));
        let t0 = Instant::now();
        let r = match &mut self.engine {
            Engine::Single(t) => t.update(frame.expect("single"))?,
            Engine::Pyramid(b, id) => {
                b.update(pyr.expect("pyramidal"))?;
                b.result(id.ok_or(Error::NotInitialized)?)?
            }
            Engine::Composite(c) => c.update(input.composite.as_ref().expect("composite frames made when needed"))?,
        };
        let ms = 1e3 * t0.elapsed().as_secs_f64();
        (self.n, self.sum, self.sum_sq) = (self.n + 1, self.sum + ms, self.sum_sq + ms * ms);
        Ok(r.status.is_ok().then_some(r.corners))
    }
}

/// Runs `trackers` on `seq` in one pass over its frames; `tick` is called after each frame.
pub fn evaluate_sequence(seq: &EvalSequence, trackers: &[&Spec], tick: &dyn Fn()) -> Result<Vec<PairResult>> {
    let n = seq.frames.len();
    if seq.ground_truth.len() != n {
        return Err(Error::Sequence {
            path: seq.frames.first().cloned().unwrap_or_default(),
            msg: format!("{}/{}: ground truth and frames differ in number", seq.dataset, seq.name),
        });
    }
    // Per tracker: its runs, their trials and scores.
    let mut runs: Vec<Vec<(Run, EngineTrial, Scores)>> = Vec::with_capacity(trackers.len());
    for spec in trackers {
        let kinds: Vec<Run> = match seq.protocol {
            ProtocolKind::ResetToInit => vec![Run::reset_to_init()],
            ProtocolKind::Subsequences => {
                let mut v: Vec<Run> = subsequence_starts(n).into_iter().map(Run::subsequence).collect();
                v.push(Run::reinit());
                v
            }
        };
        runs.push(
            kinds.into_iter().map(|r| Ok((r, EngineTrial::new(spec)?, Scores::default()))).collect::<Result<_>>()?,
        );
    }
    let singles: Vec<_> = trackers.iter().filter_map(|t| t.tracker()).collect();
    let need_gray = singles.iter().any(|t| !t.config.rgb && t.pyramid.is_none());
    let need_rgb = singles.iter().any(|t| t.config.rgb);
    let need_composite = singles.len() < trackers.len();
    let mut levels: Vec<usize> = singles.iter().filter_map(|t| t.pyramid).collect();
    levels.sort_unstable();
    levels.dedup();
    let smoothing = Smoothing::default();
    let mut diagonal = f64::INFINITY;
    // The frames as a `Sequence`, which loads them as `track` does: a video decoded once, in
    // order, by its own ffmpeg processes (gray, and RGB if needed); every frame of the first
    // one's size (an error naming the file otherwise).
    let source = match &seq.video {
        Some(v) => Some(Sequence::open(v)?),
        None if n > 0 => Some(Sequence::from_frames(seq.frames.clone())?),
        None => None,
    };
    for f in 0..n {
        let mut cached: Option<Rc<FrameInputs>> = None;
        let source = source.as_ref().expect("a sequence with frames");
        let mut load = || -> Result<Rc<FrameInputs>> {
            if let Some(c) = &cached {
                return Ok(c.clone());
            }
            let gray = source.load(f)?;
            let inputs = FrameInputs {
                gray: need_gray.then(|| Frame::new(&gray, Some(&smoothing))),
                rgb: if need_rgb { Some(Frame::new_rgb(&source.load_rgb(f)?, Some(&smoothing))?) } else { None },
                pyramids: levels.iter().map(|&l| (l, FramePyramid::new(&gray, l, &smoothing))).collect(),
                composite: need_composite.then(|| FrameSet::with_smoothing(gray.clone(), smoothing)),
            };
            let c = Rc::new(inputs);
            cached = Some(c.clone());
            Ok(c)
        };
        if f == 0 {
            let i = load()?;
            let any = i.gray.as_ref().or(i.rgb.as_ref()).map(|fr| fr.image());
            let (w, h) = match (any, &i.composite) {
                (Some(p), _) => (p.width(), p.height()),
                (None, Some(c)) => c.size(),
                (None, None) => {
                    let p = i.pyramids[0].1.level(0).image();
                    (p.width(), p.height())
                }
            };
            diagonal = (w as f64).hypot(h as f64);
        }
        let gt = seq.ground_truth[f].as_ref();
        for tracker_runs in runs.iter_mut() {
            for (run, trial, scores) in tracker_runs.iter_mut() {
                run.frame(f, gt, &mut load, diagonal, trial, scores)?;
            }
        }
        tick();
    }
    Ok(trackers
        .iter()
        .zip(runs)
        .map(|(spec, tracker_runs)| {
            let mut errors = Vec::new();
            let (mut failures, mut reinit_frames, mut not_initialised) = (0, 0, 0);
            let (mut tn, mut ts, mut tq) = (0, 0.0, 0.0);
            for (run, trial, scores) in tracker_runs {
                (tn, ts, tq) = (tn + trial.n, ts + trial.sum, tq + trial.sum_sq);
                not_initialised += scores.not_initialised;
                match run {
                    Run::Reinit { .. } => {
                        failures += scores.failures;
                        reinit_frames += scores.errors.len();
                    }
                    _ => {
                        failures += scores.failures;
                        errors.extend(scores.errors);
                    }
                }
            }
            PairResult {
                tracker: spec.to_string(),
                dataset: seq.dataset.clone(),
                sequence: seq.name.clone(),
                sigma: seq.sigma,
                protocol: seq.protocol,
                frames: n,
                errors,
                failures,
                reinit_frames,
                not_initialised,
                timing: Timing::from_sums(tn, ts, tq),
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn manifest(specs: &[&str]) -> RunManifest {
        let t: Vec<Spec> = specs.iter().map(|s| s.parse().unwrap()).collect();
        RunManifest {
            trackers: t.iter().map(|t| t.to_string()).collect(),
            sequences: vec![("d".into(), "s".into())],
            shard: None,
            tp: 2.0,
            settings: t.iter().map(|t| t.settings()).collect(),
        }
    }

    /// A folder resumes only when its trackers had the same settings: ESM's default Hessian
    /// changed (the sum of the self Hessians before), and `esm/ssd` names both; a `run.json`
    /// from before the settings were recorded is refused too; `force` clears the folder.
    #[test]
    fn a_folder_resumes_only_with_the_same_settings() {
        let dir = std::env::temp_dir().join(format!("regtrack-runner-settings-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("pairs")).unwrap();
        let now = manifest(&["esm/ssd", "iclk/ncc"]);
        assert!(now.settings[0].contains("hessian=mean"), "{}", now.settings[0]);
        let write = |text: String| std::fs::write(dir.join("run.json"), text).unwrap();
        write(serde_json::to_string(&now).unwrap());
        prepare_results_dir(&dir, &now, false).unwrap();
        let mut old = now.clone();
        old.settings[0] = manifest(&["esm/ssd,hessian=sum"]).settings[0].clone();
        assert_eq!(old.trackers, now.trackers);
        write(serde_json::to_string(&old).unwrap());
        let e = prepare_results_dir(&dir, &now, false).unwrap_err().to_string();
        assert!(e.contains("'esm/ssd/homography' with other settings") && e.contains("hessian=sum"), "{e}");
        let mut unrecorded = serde_json::to_value(&now).unwrap();
        unrecorded.as_object_mut().unwrap().remove("settings");
        write(unrecorded.to_string());
        let e = prepare_results_dir(&dir, &now, false).unwrap_err().to_string();
        assert!(e.contains("did not record the trackers' settings") && e.contains("--force"), "{e}");
        prepare_results_dir(&dir, &now, true).unwrap();
        assert!(!dir.join("run.json").exists() && !dir.join("pairs").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
