//! `regtrack track SEQ_DIR --out CORNERS.txt [--gt GT.txt | --init x1,y1,...]`.
use std::path::PathBuf;

use clap::Args;
use regtrack::composite::{CompositeTracker, FrameSet, LayerConfig};
use regtrack::image::Smoothing;
use regtrack::io::{check_output_file, read_corners, write_corners, CornerRow, Input, Sequence};
use regtrack::progress::Progress;
use regtrack::pyramidal::{FramePyramid, PyramidalBatch};
use regtrack::{Error, Frame, Quad, Result, Spec, Tracker, TrackerConfig, TrackerSpec};

use super::annotate::{add_annotated, print_annotated, Annotated, Annotation};
use super::run::{track_frames, BadFrames, Protocol, Pyramidal};
use super::{names_parser, sequence_inputs};

/// The options of `track` as `TrackerSpec` keys; `--config` conflicts with all of them.
const TRACKER_OPTIONS: [&str; 20] = [
    "sm",
    "am",
    "ssm",
    "c1",
    "c2",
    "riu_c",
    "ngf_eta",
    "bins",
    "preseed",
    "rgb",
    "ilm",
    "hessian",
    "second_order",
    "lm",
    "res",
    "res_x",
    "res_y",
    "max_iters",
    "epsilon",
    "pyramid",
];

#[derive(Args, Debug)]
#[command(after_long_help = "OUTPUT: one row per frame, 'NAME x_ul y_ul x_ur y_ur x_lr y_lr x_ll y_ll' (MTF format), \
or 'NAME tracker_failed' for a lost frame (the tracker reported failure).\n\
SUMMARY: frames; lost frames (reported failures; eval's 'failures' are frames over 20 px or \
re-initialisations, another thing); mean update time; update-only frames/s; with ground truth the mean \
alignment error over all frames (a lost frame counts 1000 px, as in eval) and over the frames not lost, \
and the success rate at 2 px.")]
pub struct TrackArgs {
    /// Folder of frames (frame00001.jpg, ...; any common image format, natural order).
    pub seq_dir: PathBuf,
    /// Search method [default: iclk]: a gradient-descent method, or the stochastic nn
    /// (nearest neighbour) and pf (particle filter), which take --samples / --particles,
    /// --sampler, --index, --checks, --seed, --res and the AM and SSM options.
    #[arg(long, value_parser = names_parser(&sm_names()))]
    pub sm: Option<String>,
    /// Appearance model [default: ssd]: ssd, sad, zncc, ncc, ssim, spss, riu, ngf, scv, rscv,
    /// lscv, mi, ccre, kld, lkld, or a sum of two, `ssd+ncc` (sad has no derivatives: for
    /// stochastic search methods).
    #[arg(long, value_parser = super::am_name_parser)]
    pub am: Option<String>,
    /// SSIM/SPSS constant C1 (default (0.01*255)^2 = 6.5025; only with ssim, spss).
    #[arg(long, allow_negative_numbers = true)]
    pub c1: Option<f64>,
    /// SSIM constant C2 (default (0.03*255)^2 = 58.5225; only with ssim).
    #[arg(long, allow_negative_numbers = true)]
    pub c2: Option<f64>,
    /// RIU offset C (default 1; only with riu).
    #[arg(long, allow_negative_numbers = true)]
    pub riu_c: Option<f64>,
    /// NGF constant η (only with ngf): a number is a fixed η (the thesis's is 100), `Kx` is K
    /// times the template's mean grid-gradient norm (default 1x; see RESULTS.md).
    #[arg(long, allow_negative_numbers = true)]
    pub ngf_eta: Option<String>,
    /// Histogram bins of scv, rscv, lscv (default 64; 2 to 256), mi (default 10; 4 to 256),
    /// ccre (default 12 with iclk, 16 with the other methods; 4 to 256) and kld (default 16).
    #[arg(long, allow_negative_numbers = true)]
    pub bins: Option<i64>,
    /// The count every cell of mi's, ccre's and kld's joint histograms starts with (default 10).
    #[arg(long, allow_negative_numbers = true)]
    pub preseed: Option<f64>,
    /// Track on the three colour channels (concatenated), not the gray image.
    #[arg(long)]
    pub rgb: bool,
    /// Illumination model optimised with the warp (with ssd).
    #[arg(long, value_parser = names_parser(&regtrack::IlmKind::ALL.map(|k| k.name())))]
    pub ilm: Option<String>,
    /// State-space model [default: homography].
    #[arg(long, value_parser = names_parser(&regtrack::SsmKind::ALL.map(|k| k.name())))]
    pub ssm: Option<String>,
    /// Hessian: initial, current or sum (of the self Hessians), mean (esm: the self Hessian of
    /// the mean of the two pixel Jacobians), or std (at the actual pair). Default: the
    /// method's own, initial for iclk, mean for esm, current otherwise.
    #[arg(long, value_parser = names_parser(&["initial", "current", "sum", "mean", "std"]))]
    pub hessian: Option<String>,
    /// Add the second-order term Σ ∂f/∂I ∂²I/∂p² to the std Hessian (the true Newton step).
    #[arg(long)]
    pub second_order: bool,
    /// Levenberg-Marquardt damping (δ 0.01 per frame, ×10 after a worse step, which is undone,
    /// ÷10 after a better one) instead of plain Gauss-Newton steps. Needed by ngf.
    #[arg(long)]
    pub lm: bool,
    /// Ground truth in the MTF format; its first row initialises the tracker (unless --init).
    #[arg(long)]
    pub gt: Option<PathBuf>,
    /// Initial corners x1,y1,...,x4,y4 (UL, UR, LR, LL).
    #[arg(long, value_parser = super::parse_quad, allow_hyphen_values = true)]
    pub init: Option<Quad>,
    /// Output corners file (MTF format, see below), written atomically; checked before any
    /// frame is read, and never one of the inputs.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write every frame with the tracker's quad in red (a red border on a lost frame) and
    /// the ground truth in green: as PNGs into this folder (made if missing; never the sequence
    /// folder), or as one video when the name ends in .mp4, .mov, .m4v (H.264) or .mkv, .nut
    /// (lossless FFV1), written by ffmpeg.
    #[arg(long)]
    pub annotate: Option<PathBuf>,
    /// Frames per second of an --annotate video.
    #[arg(long, default_value_t = 25.0, requires = "annotate")]
    pub annotate_fps: f64,
    /// Sampling resolution of both axes [default: 50] (or --res-x and --res-y, not both).
    #[arg(long, allow_negative_numbers = true, conflicts_with_all = ["res_x", "res_y"])]
    pub res: Option<i64>,
    /// Sampling points per row [default: 50].
    #[arg(long, allow_negative_numbers = true)]
    pub res_x: Option<i64>,
    /// Sampling points per column [default: 50].
    #[arg(long, allow_negative_numbers = true)]
    pub res_y: Option<i64>,
    /// Maximum iterations per frame [default: 30].
    #[arg(long, allow_negative_numbers = true)]
    pub max_iters: Option<i64>,
    /// Convergence threshold: L2 norm of the corner change, pixels [default: 1e-4].
    #[arg(long, allow_negative_numbers = true)]
    pub epsilon: Option<f64>,
    /// Start every frame from the initial region (the thesis's synthetic-sequence protocol).
    #[arg(long)]
    pub reset_to_init: bool,
    /// Track coarse to fine over a Gaussian pyramid of this many levels (gray only).
    #[arg(long, allow_negative_numbers = true)]
    pub pyramid: Option<i64>,
    /// nn: stored samples [default: 2000].
    #[arg(long)]
    pub samples: Option<usize>,
    /// pf: particles [default: 500].
    #[arg(long)]
    pub particles: Option<usize>,
    /// nn, pf: the perturbations' distribution, nhom1 .. nhom5, nhom-mix (pf also nsl31 ..
    /// nsl35, nsl3-mix) [default: nhom4 for nn, nhom-mix for pf].
    #[arg(long)]
    pub sampler: Option<String>,
    /// nn: the index, exact, kdt, hkmt or gnn [default: hkmt].
    #[arg(long, value_parser = names_parser(&["exact", "kdt", "hkmt", "gnn"]))]
    pub index: Option<String>,
    /// nn: stored features compared per query by kdt and hkmt [default: the index's].
    #[arg(long)]
    pub checks: Option<usize>,
    /// nn, pf: the random generator's seed [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// A frame that cannot be read (undecodable, truncated, another size than the first) is a
    /// lost frame instead of an error; the tracker keeps its estimate.
    #[arg(long)]
    pub skip_bad_frames: bool,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// No progress output on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// The tracker as a spec (SM/AM[/SSM][,options], e.g. esm/ncc/homography,lm,res=40; or a
    /// composite: lmes, rklt, grid,est=lms + esm/ncc, iclk/ssd | fclk/ssd; see the README) or a
    /// TOML file with one tracker, as `regtrack eval` takes them; replaces the tracker options.
    #[arg(long, conflicts_with_all = TRACKER_OPTIONS)]
    pub config: Option<String>,
}

/// `--sm`'s values: the gradient-descent methods and the stochastic `nn` and `pf`.
fn sm_names() -> Vec<&'static str> {
    regtrack::SmKind::ALL.iter().map(|k| k.name()).chain(["nn", "pf"]).collect()
}

impl TrackArgs {
    /// The tracker: `--config`, or the options through the same rules as a spec string.
    fn spec(&self) -> Result<Spec> {
        if let Some(c) = &self.config {
            let mut specs = Spec::parse_arg(c)?;
            if specs.len() != 1 {
                return Err(Error::Config(format!("--config {c}: holds {} trackers; track takes one", specs.len())));
            }
            return Ok(specs.remove(0));
        }
        if let Some(sm @ ("nn" | "pf")) = self.sm.as_deref() {
            return self.stochastic_spec(sm);
        }
        let stochastic = [
            ("--samples", self.samples.is_some()),
            ("--particles", self.particles.is_some()),
            ("--sampler", self.sampler.is_some()),
            ("--index", self.index.is_some()),
            ("--checks", self.checks.is_some()),
            ("--seed", self.seed.is_some()),
        ];
        if let Some((flag, _)) = stochastic.iter().find(|(_, given)| *given) {
            return Err(Error::Config(format!("{flag} is an option of the stochastic methods (--sm nn or --sm pf)")));
        }
        let text = |v: Option<String>| v;
        let num = |v: Option<i64>| v.map(|x| x.to_string());
        let float = |v: Option<f64>| v.map(|x| x.to_string());
        let flag = |b: bool| b.then(|| "true".to_string());
        let values: [(&str, Option<String>); 20] = [
            ("sm", Some(self.sm.clone().unwrap_or_else(|| "iclk".into()))),
            ("am", Some(self.am.clone().unwrap_or_else(|| "ssd".into()))),
            ("ssm", text(self.ssm.clone())),
            ("c1", float(self.c1)),
            ("c2", float(self.c2)),
            ("riu-c", float(self.riu_c)),
            ("ngf-eta", text(self.ngf_eta.clone())),
            ("bins", num(self.bins)),
            ("preseed", float(self.preseed)),
            ("rgb", flag(self.rgb)),
            ("ilm", text(self.ilm.clone())),
            ("hessian", text(self.hessian.clone())),
            ("second-order", flag(self.second_order)),
            ("lm", flag(self.lm)),
            ("res", num(self.res)),
            ("res-x", num(self.res_x)),
            ("res-y", num(self.res_y)),
            ("max-iters", num(self.max_iters)),
            ("epsilon", float(self.epsilon)),
            ("pyramid", num(self.pyramid)),
        ];
        let options: Vec<(&str, Option<&str>)> =
            values.iter().filter_map(|(k, v)| v.as_deref().map(|v| (*k, Some(v)))).collect();
        Ok(TrackerSpec::from_options(&options).map_err(|(_, e)| Error::Config(e))?.into())
    }
}

impl TrackArgs {
    /// `--sm nn` or `--sm pf` as the composite spec `nn/AM/SSM,options` (one layer); the
    /// gradient-descent options are refused.
    fn stochastic_spec(&self, sm: &str) -> Result<Spec> {
        let refused = [
            ("--c1", self.c1.is_some()),
            ("--c2", self.c2.is_some()),
            ("--riu-c", self.riu_c.is_some()),
            ("--ngf-eta", self.ngf_eta.is_some()),
            ("--bins", self.bins.is_some()),
            ("--preseed", self.preseed.is_some()),
            ("--rgb", self.rgb),
            ("--ilm", self.ilm.is_some()),
            ("--hessian", self.hessian.is_some()),
            ("--second-order", self.second_order),
            ("--lm", self.lm),
            ("--res-x", self.res_x.is_some()),
            ("--res-y", self.res_y.is_some()),
            ("--max-iters", self.max_iters.is_some()),
            ("--epsilon", self.epsilon.is_some()),
            ("--pyramid", self.pyramid.is_some()),
            ("--particles", sm == "nn" && self.particles.is_some()),
            ("--samples", sm == "pf" && self.samples.is_some()),
            ("--index", sm == "pf" && self.index.is_some()),
            ("--checks", sm == "pf" && self.checks.is_some()),
        ];
        if let Some((flag, _)) = refused.iter().find(|(_, given)| *given) {
            return Err(Error::Config(format!("{flag} is not an option of --sm {sm}")));
        }
        let mut text =
            format!("{sm}/{}/{}", self.am.as_deref().unwrap_or("ssd"), self.ssm.as_deref().unwrap_or("homography"));
        let options = [
            ("samples", self.samples.map(|v| v.to_string())),
            ("particles", self.particles.map(|v| v.to_string())),
            ("sampler", self.sampler.clone()),
            ("index", self.index.clone()),
            ("checks", self.checks.map(|v| v.to_string())),
            ("seed", self.seed.map(|v| v.to_string())),
            ("res", self.res.map(|v| v.to_string())),
        ];
        for (k, v) in options.iter().filter_map(|(k, v)| v.as_ref().map(|v| (k, v))) {
            text.push_str(&format!(",{k}={v}"));
        }
        Ok(Spec::Composite(text.parse::<LayerConfig>().map_err(|e| Error::Config(format!("--sm {sm}: {e}")))?))
    }
}

pub fn run(a: TrackArgs) -> Result<()> {
    let spec = a.spec()?;
    let seq = Sequence::open(&a.seq_dir)?;
    // Check the output before any frame is read.
    let mut inputs = sequence_inputs(&seq);
    if let Some(g) = &a.gt {
        inputs.push(Input { what: "the ground truth", path: g });
    }
    let config_path = a.config.as_deref().map(std::path::Path::new).filter(|p| p.is_file());
    if let Some(c) = config_path {
        inputs.push(Input { what: "the tracker config", path: c });
    }
    check_output_file(&a.out, &inputs)?;
    let annotation = a.annotate.as_deref().map(|d| Annotation::new(d, a.annotate_fps, &seq, &inputs)).transpose()?;
    let gt = match &a.gt {
        Some(p) => {
            let rows = read_corners(p, false)?;
            if rows.len() < seq.len() {
                return Err(Error::Sequence {
                    path: p.clone(),
                    msg: format!(
                        "{} ground-truth rows for {} frames in {}",
                        rows.len(),
                        seq.len(),
                        a.seq_dir.display()
                    ),
                });
            }
            Some(rows.into_iter().map(|r| r.corners.expect("ground truth has corners")).collect::<Vec<_>>())
        }
        None => None,
    };
    let init = match (a.init, &gt) {
        (Some(q), _) => q,
        (None, Some(g)) => g[0],
        (None, None) => return Err(Error::Config("give --gt GT.txt or --init x1,y1,...,x4,y4".into())),
    };
    let smoothing = Smoothing::default();
    let init_error = |e: Error| match e {
        Error::DegenerateQuad { .. } | Error::QuadOutsideImage { .. } | Error::Textureless(_) => {
            Error::Sequence { path: seq.path(0).to_path_buf(), msg: format!("cannot initialise the tracker: {e}") }
        }
        e => e,
    };
    // The corners file, then the annotated frames: how many were written.
    let finish = |rows: &[CornerRow]| -> Result<Option<Annotated>> {
        write_corners(&a.out, rows)?;
        annotation.as_ref().map(|an| an.quads(&seq, rows, gt.as_deref())).transpose()
    };
    let protocol = if a.reset_to_init { Protocol::ResetToInit } else { Protocol::Continuous };
    let bad = if a.skip_bad_frames { BadFrames::Skip } else { BadFrames::Error };
    let names = |i: usize| seq.name(i);
    let progress = Progress::new("track", "frames", seq.len().saturating_sub(1) as u64, a.quiet || a.json);
    let (cfg, pyramid) = match spec {
        Spec::Tracker(t) => (t.config, t.pyramid),
        Spec::Composite(c) => {
            let mut load = |i: usize| -> Result<FrameSet> { Ok(FrameSet::new(seq.load(i)?)) };
            let mut tracker = CompositeTracker::new(c)?;
            tracker.start(&load(0)?, &init).map_err(init_error)?;
            let (rows, summary) = track_frames(
                &mut tracker,
                seq.len(),
                &names,
                &mut load,
                &init,
                gt.as_deref(),
                protocol,
                bad,
                &progress,
            )?;
            progress.finish();
            let annotated = finish(&rows)?;
            return report_composite(&a, tracker.config(), summary, annotated);
        }
    };
    if let Some(levels) = pyramid {
        let load = |i: usize| -> Result<FramePyramid> { Ok(FramePyramid::new(&seq.load(i)?, levels, &smoothing)) };
        let mut batch = PyramidalBatch::new(cfg.clone(), levels)?;
        let id = batch.add(&load(0)?, &init).map_err(init_error)?;
        let mut tracker = Pyramidal { batch, id };
        let mut load = load;
        let (rows, summary) =
            track_frames(&mut tracker, seq.len(), &names, &mut load, &init, gt.as_deref(), protocol, bad, &progress)?;
        progress.finish();
        let annotated = finish(&rows)?;
        return report(&a, &cfg, pyramid, summary, annotated);
    }
    let rgb = cfg.rgb;
    let mut tracker = Tracker::new(cfg)?;
    let load_frame = |i: usize| -> Result<Frame> {
        if rgb {
            Frame::new_rgb(&seq.load_rgb(i)?, Some(&smoothing))
        } else {
            Ok(Frame::from_plane(seq.load(i)?, Some(&smoothing)))
        }
    };
    // The first frame (with the gradients the template took) is dropped before tracking: on
    // large frames it is most of the memory.
    tracker.initialize(&load_frame(0)?, &init).map_err(init_error)?;
    let mut load = |i: usize| load_frame(i);
    let (rows, summary) =
        track_frames(&mut tracker, seq.len(), &names, &mut load, &init, gt.as_deref(), protocol, bad, &progress)?;
    progress.finish();
    let annotated = finish(&rows)?;
    report(&a, tracker.config(), pyramid, summary, annotated)
}

/// Prints a composite's summary (text or JSON) with its canonical spec.
fn report_composite(
    a: &TrackArgs,
    c: &LayerConfig,
    summary: super::run::Summary,
    annotated: Option<Annotated>,
) -> Result<()> {
    if a.json {
        let mut j = summary.json();
        add_annotated(&mut j, annotated.as_ref());
        j["output"] = serde_json::json!(a.out.display().to_string());
        j["spec"] = serde_json::json!(c.to_string());
        j["simd"] = serde_json::json!(regtrack::simd::active_name());
        println!("{j}");
    } else {
        println!("tracked {} with {c} -> {}", a.seq_dir.display(), a.out.display());
        summary.print();
        print_annotated(annotated.as_ref());
    }
    Ok(())
}

/// Prints the summary (text or JSON) with the configuration the tracker actually runs.
fn report(
    a: &TrackArgs,
    c: &TrackerConfig,
    pyramid: Option<usize>,
    summary: super::run::Summary,
    annotated: Option<Annotated>,
) -> Result<()> {
    if a.json {
        let mut j = summary.json();
        add_annotated(&mut j, annotated.as_ref());
        j["output"] = serde_json::json!(a.out.display().to_string());
        j["pyramid_levels"] = serde_json::json!(pyramid.unwrap_or(1));
        // NGF's η: a number when fixed, "Kx" when a multiple of the template's mean gradient.
        let ngf_eta = |p: &regtrack::config::AmParams| match p.ngf_eta {
            regtrack::config::NgfEta::Fixed(v) => serde_json::json!(v),
            relative => serde_json::json!(relative.to_string()),
        };
        let parts = c.am_parts();
        let p = &parts[0].1;
        j["config"] = serde_json::json!({"sm": c.sm.name(), "am": c.am_name(), "am_params": {"c1": p.c1, "c2": p.c2, "riu_c": p.riu_c}, "ilm": c.ilm.map(|i| i.name()), "rgb": c.rgb, "ssm": c.ssm.name(), "hessian": c.hessian_kind().name(), "second_order": c.second_order, "lm": c.lm, "ngf_eta": ngf_eta(p), "bins": p.bins, "preseed": p.preseed, "res_x": c.res_x, "res_y": c.res_y, "max_iters": c.max_iters, "epsilon": c.epsilon});
        if parts.len() > 1 {
            // A sum: each term's constants; the top-level ones are then its first term's.
            j["config"]["am_terms"] = parts
                .iter()
                .map(|(k, p)| serde_json::json!({"am": k.name(), "c1": p.c1, "c2": p.c2, "riu_c": p.riu_c, "ngf_eta": ngf_eta(p), "bins": p.bins, "preseed": p.preseed}))
                .collect();
        }
        j["spec"] = serde_json::json!(TrackerSpec { config: c.clone(), pyramid }.to_string());
        j["simd"] = serde_json::json!(regtrack::simd::active_name());
        println!("{j}");
    } else {
        println!("tracked {} with {}+{}+{} -> {}", a.seq_dir.display(), c.sm, c.am_name(), c.ssm, a.out.display());
        summary.print();
        print_annotated(annotated.as_ref());
    }
    Ok(())
}
