//! `regtrack diagnose SEQ_DIR --gt GT.txt --out DIR [--tracker SPEC | --am LIST --ssm LIST]`:
//! the derivative checks and cost surfaces of [`regtrack::diagnose`] for each AM × SSM.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use rayon::prelude::*;
use regtrack::diagnose::{diagnose, DiagnoseOptions, Pair, Report};
use regtrack::diagnosis::{to_json, write_surfaces};
use regtrack::io::{check_not_an_input, check_output_dir, read_corners, write_atomic, Input, Sequence};
use regtrack::progress::Progress;
use regtrack::{AmKind, Error, Frame, Quad, Result, SsmKind, TrackerSpec};

use super::sequence_inputs;

#[derive(Args, Debug)]
#[command(after_long_help = "OUTPUT (in --out): report.txt, one table per AM x SSM; report.json, the same with every \
value and the surfaces; AM_SSM.png, the cost surfaces: per SSM parameter, f around the ground truth (on the \
B-spline image and as the trackers read it, bilinear) and df/dp (analytic and central differences).\n\
CHECKS: on the frames as cubic B-splines every derivative is exact, so each analytic gradient and Hessian the search \
methods use (current image: FALK, IALK, FCLK, ESM; template: ICLK; Hessians with the second-order term) must match \
central differences of f: an error above the tolerance is FLAGGED, a wrong formula. The SCV family's derivatives are \
approximations (Eq. 5.2-5.3) and the trackers' own gradients (bilinear samples, gradient planes), checked 1 px off the \
optimum, are a linearisation: both are reported with their cosine to the differences, not judged.")]
pub struct DiagnoseArgs {
    /// Folder of frames, or a video file.
    pub seq_dir: PathBuf,
    /// Ground truth (MTF format): the template is the first frame at its first row, the current
    /// frame --frame at its row.
    #[arg(long)]
    pub gt: PathBuf,
    /// Output folder (made if missing; never the sequence folder).
    #[arg(long)]
    pub out: PathBuf,
    /// The current frame, 0-based (default 1).
    #[arg(long, default_value_t = 1)]
    pub frame: usize,
    /// One tracker spec whose AM (with its constants), SSM and grid are diagnosed, e.g.
    /// `fclk/ncc/homography,res=40`.
    #[arg(long, conflicts_with_all = ["am", "ssm", "res"])]
    pub tracker: Option<String>,
    /// Appearance models, comma-separated (sums as `ssd+ncc`), or `all` [default: all].
    #[arg(long)]
    pub am: Option<String>,
    /// SSMs, comma-separated, or `all` [default: all].
    #[arg(long)]
    pub ssm: Option<String>,
    /// Sampling points per side of the grid (default 50).
    #[arg(long)]
    pub res: Option<usize>,
    /// Half-width of each surface in pixels of corner motion.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub range_px: f64,
    /// Samples per surface.
    #[arg(long, default_value_t = 41)]
    pub samples: usize,
    /// No progress output on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// The tracker specs to diagnose: `--tracker`, or every pair of `--am` × `--ssm`, each as
/// `fclk/AM/SSM,res=R` (FCLK's AM constants; the search method only picks the defaults).
fn specs(a: &DiagnoseArgs) -> Result<Vec<TrackerSpec>> {
    if let Some(t) = &a.tracker {
        let spec: TrackerSpec = t.parse().map_err(Error::Config)?;
        if spec.config.rgb || spec.config.ilm.is_some() {
            return Err(Error::Config(format!(
                "{t}: diagnose covers the gray AM x SSM; colour (rgb) and illumination models (ilm) are not diagnosed"
            )));
        }
        return Ok(vec![spec]);
    }
    let list = |v: &Option<String>, all: Vec<String>| -> Vec<String> {
        match v.as_deref().map(str::trim) {
            None | Some("all") => all,
            Some(s) => s.split(',').map(|x| x.trim().to_string()).filter(|x| !x.is_empty()).collect(),
        }
    };
    let ams = list(&a.am, AmKind::ALL.iter().map(|k| k.name().to_string()).collect());
    let ssms = list(&a.ssm, SsmKind::ALL.iter().map(|k| k.to_string()).collect());
    let res = a.res.unwrap_or(50);
    let mut out = Vec::new();
    for am in &ams {
        for ssm in &ssms {
            out.push(
                format!("fclk/{am}/{ssm},res={res}")
                    .parse()
                    .map_err(|e| Error::Config(format!("{am} x {ssm}: {e}")))?,
            );
        }
    }
    if out.is_empty() {
        return Err(Error::Config("--am and --ssm leave nothing to diagnose".into()));
    }
    Ok(out)
}

fn ground_truth(path: &Path, seq: &Sequence, frame: usize) -> Result<(Quad, Quad)> {
    let rows = read_corners(path, false)?;
    if frame >= seq.len() || frame >= rows.len() {
        return Err(Error::Config(format!(
            "--frame {frame}: the sequence has {} frames and {} has {} rows",
            seq.len(),
            path.display(),
            rows.len()
        )));
    }
    let quad = |i: usize| rows[i].corners.expect("ground truth has corners");
    Ok((quad(0), quad(frame)))
}

pub fn run(a: DiagnoseArgs) -> Result<()> {
    if !(a.range_px.is_finite() && a.range_px > 0.0) {
        return Err(Error::Config(format!("--range-px {}: a positive number of pixels", a.range_px)));
    }
    if a.samples < 2 {
        return Err(Error::Config(format!("--samples {}: at least 2", a.samples)));
    }
    let specs = specs(&a)?;
    let seq = Sequence::open(&a.seq_dir)?;
    let mut inputs = sequence_inputs(&seq);
    inputs.push(Input { what: "the ground truth", path: &a.gt });
    inputs.push(Input { what: "the sequence folder", path: seq.dir() });
    check_output_dir(&a.out, &inputs)?;
    // The files it writes there must not be inputs either (a ground truth named report.txt).
    for name in ["report.txt", "report.json"] {
        check_not_an_input(&a.out.join(name), &inputs)?;
    }
    let (q0, qt) = ground_truth(&a.gt, &seq, a.frame)?;
    let (f0, ft) = (Frame::from_plane(seq.load(0)?, None), Frame::from_plane(seq.load(a.frame)?, None));
    if (f0.image().width(), f0.image().height()) != (ft.image().width(), ft.image().height()) {
        return Err(Error::InvalidImage(format!("frame {} differs in size from the first frame", a.frame)));
    }
    std::fs::create_dir_all(&a.out).map_err(|e| Error::io(&a.out, e))?;
    let opts = DiagnoseOptions { range_px: a.range_px, samples: a.samples, ..DiagnoseOptions::default() };
    let mut text = format!(
        "regtrack diagnose {}: template {} at {q0}, current frame {} at {qt}\n\n",
        a.seq_dir.display(),
        seq.name(0),
        seq.name(a.frame)
    );
    // One pair per task (each is independent); the outputs keep the list's order.
    let progress = Progress::new("diagnose", "AM x SSM pairs", specs.len() as u64, a.quiet);
    let reports: Vec<Report> = specs
        .par_iter()
        .map(|spec| {
            let c = &spec.config;
            let pair = Pair::new(&c.appearance_model(), c.ssm, (c.res_x, c.res_y), &f0, &q0, &ft, &qt)?;
            let report = diagnose(&pair, &opts)?;
            write_surfaces(&a.out, &report)?;
            progress.inc(1);
            Ok(report)
        })
        .collect::<Result<_>>()?;
    progress.finish();
    let (mut json, mut flagged) = (Vec::new(), Vec::new());
    for report in &reports {
        writeln!(text, "{report}").expect("a String");
        flagged.extend(report.flagged().map(|ch| format!("{} x {}: {}", report.am, report.ssm, ch.name)));
        json.push(to_json(report));
    }
    write_atomic(a.out.join("report.txt"), text.as_bytes())?;
    let doc = serde_json::json!({
        "sequence": a.seq_dir.display().to_string(),
        "template_frame": seq.name(0),
        "current_frame": seq.name(a.frame),
        "flagged": flagged.len(),
        "reports": json,
    });
    write_atomic(a.out.join("report.json"), serde_json::to_string_pretty(&doc).expect("JSON").as_bytes())?;
    println!(
        "{} AM x SSM pairs diagnosed into {}; {} derivative(s) flagged",
        specs.len(),
        a.out.display(),
        flagged.len()
    );
    for f in &flagged {
        println!("  FLAGGED {f}");
    }
    Ok(())
}
