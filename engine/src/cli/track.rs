//! `regtrack track SEQ_DIR --out CORNERS.txt [--gt GT.txt | --init x1,y1,...]`.
use std::path::PathBuf;

use clap::Args;
use regtrack::image::Smoothing;
use regtrack::io::{read_corners, write_corners, Sequence};
use regtrack::{AmKind, Error, Frame, IlmKind, Quad, Result, SmKind, SsmKind, Tracker, TrackerConfig};

use super::run::{track_frames, Protocol, Pyramidal};
use regtrack::pyramidal::{FramePyramid, PyramidalBatch};

#[derive(Args, Debug)]
pub struct TrackArgs {
    /// Folder of frames (frame00001.jpg, ...; any common image format, natural order).
    pub seq_dir: PathBuf,
    /// Search method.
    #[arg(long, default_value = "iclk")]
    pub sm: SmKind,
    /// Appearance model.
    #[arg(long, default_value = "ssd")]
    pub am: AmKind,
    /// SSIM/SPSS constant C1 (default (0.01*255)^2 = 6.5025).
    #[arg(long, allow_negative_numbers = true)]
    pub c1: Option<f64>,
    /// SSIM constant C2 (default (0.03*255)^2 = 58.5225).
    #[arg(long, allow_negative_numbers = true)]
    pub c2: Option<f64>,
    /// RIU offset C (default 1).
    #[arg(long, allow_negative_numbers = true)]
    pub riu_c: Option<f64>,
    /// NGF constant η (default 100, the thesis's; 10 tracks better on 8-bit images, see RESULTS.md).
    #[arg(long, allow_negative_numbers = true)]
    pub ngf_eta: Option<f64>,
    /// Track on the three colour channels (concatenated), not the gray image.
    #[arg(long)]
    pub rgb: bool,
    /// Illumination model optimised with the warp (gb, pgb, rbf; with ssd).
    #[arg(long)]
    pub ilm: Option<IlmKind>,
    /// State-space model.
    #[arg(long, default_value = "homography")]
    pub ssm: SsmKind,
    /// Hessian: initial, current or sum (of the self Hessians; default: the method's own,
    /// initial for iclk, sum for esm, current otherwise), or std (at the actual pair).
    #[arg(long)]
    pub hessian: Option<regtrack::HessianKind>,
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
    /// Output corners file (MTF format), written atomically.
    #[arg(long)]
    pub out: PathBuf,
    /// Sampling resolution per axis (sets --res-x and --res-y).
    #[arg(long)]
    pub res: Option<usize>,
    /// Sampling points per row.
    #[arg(long, default_value_t = 50)]
    pub res_x: usize,
    /// Sampling points per column.
    #[arg(long, default_value_t = 50)]
    pub res_y: usize,
    /// Maximum iterations per frame.
    #[arg(long, default_value_t = 30)]
    pub max_iters: u32,
    /// Convergence threshold: L2 norm of the corner change, pixels.
    #[arg(long, default_value_t = 1e-4)]
    pub epsilon: f64,
    /// Start every frame from the initial region (the thesis's synthetic-sequence protocol).
    #[arg(long)]
    pub reset_to_init: bool,
    /// Track coarse to fine over a Gaussian pyramid of this many levels (gray only).
    #[arg(long)]
    pub pyramid: Option<usize>,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// The tracker as a spec (SM/AM[/SSM][,options], e.g. esm/ncc/homography,lm,res=40) or a
    /// TOML file with one tracker, as `regtrack eval` takes them; replaces the tracker options.
    #[arg(long, conflicts_with_all = [
        "sm", "am", "ssm", "c1", "c2", "riu_c", "ngf_eta", "rgb", "ilm", "hessian", "second_order", "lm",
        "res", "res_x", "res_y", "max_iters", "epsilon", "pyramid",
    ])]
    pub config: Option<String>,
}

pub fn run(a: TrackArgs) -> Result<()> {
    let seq = Sequence::open(&a.seq_dir)?;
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
    let (res_x, res_y) = a.res.map_or((a.res_x, a.res_y), |r| (r, r));
    let mut cfg = TrackerConfig {
        sm: a.sm,
        am: a.am,
        ilm: a.ilm,
        rgb: a.rgb,
        am_params: {
            let t = regtrack::config::AmParams::thesis(a.am);
            let p = regtrack::config::AmParams {
                c1: a.c1.unwrap_or(t.c1),
                c2: a.c2.unwrap_or(t.c2),
                riu_c: a.riu_c.unwrap_or(t.riu_c),
                ngf_eta: a.ngf_eta.unwrap_or(t.ngf_eta),
                ..t
            };
            (p != t).then_some(p)
        },
        ssm: a.ssm,
        hessian: a.hessian,
        second_order: a.second_order,
        lm: a.lm,
        res_x,
        res_y,
        max_iters: a.max_iters,
        epsilon: a.epsilon,
        ..Default::default()
    };
    let mut pyramid = a.pyramid;
    if let Some(c) = &a.config {
        let mut specs = regtrack::TrackerSpec::parse_arg(c)?;
        if specs.len() != 1 {
            return Err(Error::Config(format!("--config {c}: holds {} trackers; track takes one", specs.len())));
        }
        let spec = specs.remove(0);
        (cfg, pyramid) = (spec.config, spec.pyramid);
    }
    let smoothing = Smoothing::default();
    let init_error = |e: Error| match e {
        Error::DegenerateQuad { .. } | Error::QuadOutsideImage { .. } | Error::Textureless(_) => {
            Error::Sequence { path: seq.path(0).to_path_buf(), msg: format!("cannot initialise the tracker: {e}") }
        }
        e => e,
    };
    let protocol = if a.reset_to_init { Protocol::ResetToInit } else { Protocol::Continuous };
    let names = |i: usize| seq.name(i);
    if let Some(levels) = pyramid {
        if cfg.rgb {
            return Err(Error::Config("--pyramid tracks gray frames; drop --rgb".into()));
        }
        let load = |i: usize| -> Result<FramePyramid> { Ok(FramePyramid::new(&seq.load(i)?, levels, &smoothing)) };
        let mut batch = PyramidalBatch::new(cfg.clone(), levels)?;
        let id = batch.add(&load(0)?, &init).map_err(init_error)?;
        let mut tracker = Pyramidal { batch, id };
        let mut load = load;
        let (rows, summary) = track_frames(&mut tracker, seq.len(), &names, &mut load, &init, gt.as_deref(), protocol)?;
        write_corners(&a.out, &rows)?;
        return report(&a, &cfg, pyramid, summary);
    }
    let rgb = cfg.rgb;
    let mut tracker = Tracker::new(cfg)?;
    let load_frame = |i: usize| -> Result<Frame> {
        if rgb {
            Frame::new_rgb(&seq.load_rgb(i)?, Some(&smoothing))
        } else {
            Ok(Frame::new(&seq.load(i)?, Some(&smoothing)))
        }
    };
    let first = load_frame(0)?;
    tracker.initialize(&first, &init).map_err(init_error)?;
    let mut load = |i: usize| load_frame(i);
    let (rows, summary) = track_frames(&mut tracker, seq.len(), &names, &mut load, &init, gt.as_deref(), protocol)?;
    write_corners(&a.out, &rows)?;
    report(&a, tracker.config(), pyramid, summary)
}

/// Prints the summary (text or JSON) with the configuration the tracker actually runs.
fn report(a: &TrackArgs, c: &TrackerConfig, pyramid: Option<usize>, summary: super::run::Summary) -> Result<()> {
    if a.json {
        let mut j = summary.json();
        j["output"] = serde_json::json!(a.out.display().to_string());
        j["pyramid_levels"] = serde_json::json!(pyramid.unwrap_or(1));
        j["config"] = serde_json::json!({"sm": c.sm.name(), "am": c.am.name(), "am_params": {"c1": c.appearance_model().params.c1, "c2": c.appearance_model().params.c2, "riu_c": c.appearance_model().params.riu_c}, "ilm": c.ilm.map(|i| i.name()), "rgb": c.rgb, "ssm": c.ssm.name(), "hessian": c.hessian_kind().name(), "second_order": c.second_order, "lm": c.lm, "ngf_eta": c.appearance_model().params.ngf_eta, "res_x": c.res_x, "res_y": c.res_y, "max_iters": c.max_iters, "epsilon": c.epsilon});
        j["simd"] = serde_json::json!(regtrack_kernels::simd_backend());
        println!("{j}");
    } else {
        println!("tracked {} with {}+{}+{} -> {}", a.seq_dir.display(), c.sm, c.am, c.ssm, a.out.display());
        summary.print();
    }
    Ok(())
}
