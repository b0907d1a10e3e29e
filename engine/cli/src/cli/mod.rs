//! Command-line front end. Errors are printed as `error: …` (naming the file and line where
//! there is one). Exit codes: 0 success; 1 bad input or a failed run (files, frames, ground
//! truth, output locations); 2 a usage error (unknown or malformed options, values out of range,
//! combinations that do not work), from clap or from the configuration checks.
mod annotate;
mod demo;
mod diagnose_cmd;
mod eval_cmd;
mod run;
mod synth_cmd;
mod track;
mod track_points;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Registration-based visual tracking (MTF search methods x appearance models x state-space models).
#[derive(Parser, Debug)]
#[command(name = "regtrack", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Track a synthetic sequence made from an embedded image; needs no files or downloads.
    Demo(demo::DemoArgs),
    /// Track a sequence (a folder of frames or a video file), initialised from ground truth or
    /// from --init.
    Track(Box<track::TrackArgs>),
    /// Make a synthetic sequence: random homographies of an image (thesis §8.1.1).
    Synth(synth_cmd::SynthArgs),
    /// Track points through a sequence with the `klt` preset (pyramidal translation ICLK).
    TrackPoints(track_points::TrackPointsArgs),
    /// Evaluate trackers on datasets and synthetic benchmarks (thesis Ch. 8): success-rate
    /// curves, failures, update times; resumable, shardable (`eval merge`), with plots
    /// (`eval report`).
    Eval(Box<eval_cmd::EvalArgs>),
    /// Diagnose appearance models x state-space models on a frame pair: cost surfaces around
    /// the ground truth and every analytic gradient and Hessian against central differences.
    Diagnose(Box<diagnose_cmd::DiagnoseArgs>),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = regtrack::simd::init() {
        eprintln!("error: {e}");
        return ExitCode::from(exit_code(&e));
    }
    let result = match cli.command {
        Command::Demo(a) => demo::run(a),
        Command::Track(a) => track::run(*a),
        Command::Synth(a) => synth_cmd::run(a),
        Command::TrackPoints(a) => track_points::run(a),
        Command::Eval(a) => eval_cmd::run_cmd(*a),
        Command::Diagnose(a) => diagnose_cmd::run(*a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// Parses `x1,y1,x2,y2,x3,y3,x4,y4` (UL, UR, LR, LL).
pub(crate) fn parse_quad(s: &str) -> Result<regtrack::Quad, String> {
    let v: Vec<&str> = s.split(',').map(str::trim).collect();
    if v.len() != 8 {
        return Err(format!("expected 8 comma-separated numbers (UL, UR, LR, LL corners), got {}", v.len()));
    }
    let mut out = [0.0f64; 8];
    for (i, t) in v.iter().enumerate() {
        let x: f64 = t.parse().map_err(|_| format!("'{t}' is not a number"))?;
        if !x.is_finite() {
            return Err(format!("'{t}' is not finite"));
        }
        out[i] = x;
    }
    Ok(regtrack::Quad::from_flat(out))
}

/// 2 for usage errors (a configuration out of range or not supported), 1 for everything else.
fn exit_code(e: &regtrack::Error) -> u8 {
    match e {
        regtrack::Error::Config(_) => 2,
        _ => 1,
    }
}

/// A parser of one of `names` (case-insensitive), so that `--help` lists them.
pub(crate) fn names_parser(names: &[&'static str]) -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(names.iter().map(|n| clap::builder::PossibleValue::new(*n)))
}

/// `--am`'s values: an appearance model's name or a sum of two, `ssd+ncc` (`spec::parse_am`;
/// checked further with the configuration).
pub(crate) fn am_name_parser(s: &str) -> std::result::Result<String, String> {
    regtrack::spec::parse_am(s).map(|_| s.split('+').map(str::trim).collect::<Vec<_>>().join("+"))
}

/// The frames of `seq` as inputs an output must not overwrite.
pub(crate) fn sequence_inputs(seq: &regtrack::io::Sequence) -> Vec<regtrack::io::Input<'_>> {
    (0..seq.len()).map(|i| regtrack::io::Input { what: "a frame of the sequence", path: seq.path(i) }).collect()
}
