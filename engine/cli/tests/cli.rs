//! The `regtrack` binary on good and bad input: bad input gives `error: …` naming the file
//! (and line), exit code 1 (2 for a usage error: an invalid configuration), and no panic.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::*;

fn regtrack(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_regtrack")).args(args).current_dir(cwd).output().expect("run regtrack")
}

/// A small synthetic sequence made by `regtrack synth`.
fn synth_seq(dir: &Path, frames: &str) -> PathBuf {
    let seq = dir.join("seq");
    let o = regtrack(
        &["synth", &fixture("chelsea.png"), seq.to_str().unwrap(), "--sigma", "2", "--frames", frames, "--seed", "3"],
        dir,
    );
    assert!(o.status.success(), "synth failed: {}", String::from_utf8_lossy(&o.stderr));
    seq
}

/// Asserts a clean failure: exit code 1 (2 for an invalid configuration, a usage error), an
/// `error:` line containing every `needle`, no panic.
fn assert_clean_error(o: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    let code = if err.starts_with("error: invalid configuration: ") { 2 } else { 1 };
    assert_eq!(o.status.code(), Some(code), "exit code; stderr: {err}");
    assert!(err.starts_with("error: "), "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr lacks '{n}': {err}");
    }
}

/// `regtrack track SEQ --gt SEQ/groundtruth.txt --out x.txt EXTRA...`.
fn track_output(dir: &Path, seq: &Path, extra: &[&str]) -> Output {
    let gt = seq.join("groundtruth.txt");
    let mut args = vec!["track", seq.to_str().unwrap(), "--gt", gt.to_str().unwrap(), "--out", "x.txt"];
    args.extend_from_slice(extra);
    regtrack(&args, dir)
}

/// [`track_output`] with `--json`: asserts success and returns the summary.
fn track_json(dir: &Path, seq: &Path, extra: &[&str]) -> serde_json::Value {
    let o = track_output(dir, seq, &[extra, &["--json"]].concat());
    assert!(o.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).expect("one JSON object")
}

#[test]
fn synth_then_track_with_ground_truth_and_json_summary() {
    let dir = temp("track");
    let seq = synth_seq(&dir, "8");
    let gt = seq.join("groundtruth.txt");
    let out = dir.join("corners.txt");
    let o = regtrack(
        &[
            "track",
            seq.to_str().unwrap(),
            "--gt",
            gt.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--reset-to-init",
            "--json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let j: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    assert_eq!(j["frames"], 8);
    assert!(j["mean_alignment_error_px"].as_f64().unwrap() < 0.1, "{j}");
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0);
    assert!(j["update_fps"].as_f64().unwrap() > 0.0);
    let rows = regtrack::io::read_corners(&out, true).unwrap();
    assert_eq!(rows.len(), 8);
    assert_eq!(rows[3].frame, "frame00004.png");
}

#[test]
fn track_with_init_corners_and_no_ground_truth() {
    let dir = temp("init");
    let seq = synth_seq(&dir, "3");
    let out = dir.join("c.txt");
    let o = regtrack(
        &[
            "track",
            seq.to_str().unwrap(),
            "--init",
            "113,75,338,75,338,225,113,225",
            "--ssm",
            "translation",
            "--out",
            out.to_str().unwrap(),
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("update-only speed"));
}

#[test]
fn demo_runs_without_arguments() {
    let dir = temp("demo");
    let o = regtrack(&["demo", "--frames", "12"], &dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("mean alignment error") && s.contains("success rate @ 2 px") && s.contains("frames/s"), "{s}");
    for f in ["corners.txt", "groundtruth.txt", "preview.png"] {
        assert!(dir.join("regtrack-demo").join(f).is_file(), "{f} missing");
    }
}

#[test]
fn missing_sequence_folder() {
    let dir = temp("missing");
    let o = regtrack(&["track", "no_such_dir", "--init", "1,1,20,1,20,20,1,20", "--out", "x.txt"], &dir);
    assert_clean_error(&o, &["no_such_dir"]);
}

#[test]
fn unreadable_frame() {
    let dir = temp("corrupt");
    let seq = synth_seq(&dir, "3");
    std::fs::write(seq.join("frame00002.png"), b"not an image at all").unwrap();
    let gt = seq.join("groundtruth.txt");
    let o = regtrack(&["track", seq.to_str().unwrap(), "--gt", gt.to_str().unwrap(), "--out", "x.txt"], &dir);
    assert_clean_error(&o, &["frame00002.png", "decode"]);
    assert!(!dir.join("x.txt").exists(), "no partial output");
}

#[test]
fn ground_truth_with_wrong_column_count() {
    let dir = temp("gtcols");
    let seq = synth_seq(&dir, "3");
    let gt = dir.join("bad_gt.txt");
    std::fs::write(
        &gt,
        "frame ulx uly urx ury lrx lry llx lly\nframe00001.png 1 2 3 4 5 6 7 8\nframe00002.png 1 2 3 4 5 6 7\n",
    )
    .unwrap();
    let o = regtrack(&["track", seq.to_str().unwrap(), "--gt", gt.to_str().unwrap(), "--out", "x.txt"], &dir);
    assert_clean_error(&o, &["bad_gt.txt:3", "expected 9 columns"]);
}

#[test]
fn ground_truth_with_non_numeric_value() {
    let dir = temp("gtnum");
    let seq = synth_seq(&dir, "3");
    let gt = dir.join("bad_gt.txt");
    std::fs::write(&gt, "frame ulx uly urx ury lrx lry llx lly\nframe00001.png 1 2 3 4 5 six 7 8\n").unwrap();
    let o = regtrack(&["track", seq.to_str().unwrap(), "--gt", gt.to_str().unwrap(), "--out", "x.txt"], &dir);
    assert_clean_error(&o, &["bad_gt.txt:2", "'six' is not a number"]);
}

#[test]
fn degenerate_initial_quads() {
    let dir = temp("degen");
    let seq = synth_seq(&dir, "2");
    for (quad, why) in
        [("100,100,200,100,300,100,100,200", "collinear"), ("100,100,200,200,200,100,100,200", "self-intersecting")]
    {
        let o = regtrack(&["track", seq.to_str().unwrap(), "--init", quad, "--out", "x.txt"], &dir);
        assert_clean_error(&o, &["frame00001.png", "degenerate quad", why]);
    }
}

#[test]
fn initial_quad_outside_the_image() {
    let dir = temp("outside");
    let seq = synth_seq(&dir, "2");
    let o =
        regtrack(&["track", seq.to_str().unwrap(), "--init", "-10,5,100,5,100,100,-10,100", "--out", "x.txt"], &dir);
    assert_clean_error(&o, &["frame00001.png", "not inside the 451x300 image"]);
}

#[test]
fn malformed_init_argument_is_a_usage_error() {
    let dir = temp("usage");
    let o = regtrack(&["track", ".", "--init", "1,2,3", "--out", "x.txt"], &dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected 8 comma-separated numbers"));
}

#[test]
fn every_ssm_is_selectable_on_the_command_line() {
    let dir = temp("ssms");
    let seq = synth_seq(&dir, "3");
    for ssm in ["translation", "isometry", "similitude", "affine", "homography", "sl3", "cbh", "ist", "ast"] {
        let j = track_json(&dir, &seq, &["--ssm", ssm]);
        assert_eq!(j["config"]["ssm"], ssm);
    }
    let o = track_output(&dir, &seq, &["--ssm", "spline"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("possible values: translation, isometry"));
}

#[test]
fn synth_low_dof_motion() {
    let dir = temp("motion");
    let seq = dir.join("seq");
    let o = regtrack(
        &["synth", &fixture("coins.png"), seq.to_str().unwrap(), "--motion", "similitude", "--frames", "3"],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("similitude motion"));
    let rows = regtrack::io::read_corners(seq.join("groundtruth.txt"), false).unwrap();
    // A similitude keeps the box a square-cornered rectangle up to rotation: equal diagonals.
    let q = rows[2].corners.unwrap().0;
    assert!((q[0].distance(q[2]) - q[1].distance(q[3])).abs() < 1e-4);
}

#[test]
fn synth_random_walk_accumulates_its_steps_and_is_tracked_continuously() {
    let dir = temp("walk");
    let seq = dir.join("seq");
    let o = regtrack(
        &["synth", &fixture("coffee.png"), seq.to_str().unwrap(), "--walk", "--sigma", "2", "--frames", "30"],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("homography random walk"));
    let gt: Vec<_> = regtrack::io::read_corners(seq.join("groundtruth.txt"), false)
        .unwrap()
        .into_iter()
        .map(|r| r.corners.unwrap())
        .collect();
    // Steps of about 1.25 sigma per corner, while the distance from the start grows like a
    // random walk's (about 1.25 sigma sqrt(k)); without --walk both are about one step.
    let step = gt.windows(2).map(|w| w[1].alignment_error(&w[0])).sum::<f64>() / 29.0;
    let far = gt[20..].iter().map(|q| q.alignment_error(&gt[0])).sum::<f64>() / 10.0;
    assert!(step < 4.0 && far > 2.0 * step, "mean step {step} px, mean distance from the start {far} px");
    let j = track_json(&dir, &seq, &["--sm", "esm"]);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "{j}");
}

#[test]
fn search_methods_on_the_command_line() {
    let dir = temp("sms");
    let seq = synth_seq(&dir, "3");
    for sm in ["falk", "ialk", "fclk", "iclk", "esm"] {
        for extra in [&[][..], &["--lm"][..], &["--am", "riu"][..], &["--hessian", "initial"][..]] {
            let mut args = vec!["--sm", sm];
            args.extend_from_slice(extra);
            let j = track_json(&dir, &seq, &args);
            assert_eq!(j["config"]["sm"], sm);
            assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "{sm} {extra:?}");
        }
    }
    let j = track_json(&dir, &seq, &["--sm", "esm", "--am", "ngf", "--lm", "--ngf-eta", "10"]);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "esm ngf");
    let j = track_json(&dir, &seq, &["--sm", "esm", "--ilm", "gb"]);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "esm ssd+gb");
    assert_clean_error(
        &track_output(&dir, &seq, &["--sm", "esm", "--ilm", "gb", "--hessian", "current"]),
        &["--ilm gb runs with iclk"],
    );
    // The std Hessian, and the second-order term, which only goes with it.
    for sm in ["iclk", "fclk"] {
        let j = track_json(&dir, &seq, &["--sm", sm, "--hessian", "std"]);
        assert_eq!(
            (j["config"]["hessian"].as_str(), j["config"]["second_order"].as_bool()),
            (Some("std"), Some(false))
        );
        assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "{sm} std");
        let j = track_json(&dir, &seq, &["--sm", sm, "--hessian", "std", "--second-order"]);
        assert_eq!(j["config"]["second_order"], true);
    }
    assert_clean_error(&track_output(&dir, &seq, &["--second-order"]), &["needs the std Hessian"]);
    assert_clean_error(&track_output(&dir, &seq, &["--hessian", "std", "--ilm", "gb"]), &["std Hessian runs without"]);
    let j = track_json(&dir, &seq, &["--sm", "fclk", "--ilm", "rbf"]);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "fclk ssd+rbf");
    let j = track_json(&dir, &seq, &["--hessian", "current", "--ilm", "gb"]);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "iclk ssd+gb, current Hessian");
    let j = track_json(&dir, &seq, &["--sm", "esm"]);
    assert_eq!(j["config"]["hessian"], "mean");
    let j = track_json(&dir, &seq, &["--sm", "esm", "--hessian", "sum"]);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "esm, the thesis's sum of self Hessians");
    assert_clean_error(&track_output(&dir, &seq, &["--sm", "fclk", "--hessian", "mean"]), &["is ESM's"]);
}

/// `--sm nn` and `--sm pf` with their options become the one-layer stochastic spec, and the
/// gradient-descent options are refused with them (and theirs without them).
#[test]
fn stochastic_search_methods_on_the_command_line() {
    let dir = temp("stochastic");
    let seq = synth_seq(&dir, "3");
    let j =
        track_json(&dir, &seq, &["--sm", "nn", "--samples", "300", "--index", "kdt", "--checks", "20", "--seed", "2"]);
    assert_eq!(j["spec"], "nn/ssd/homography,samples=300,index=kdt,checks=20,seed=2");
    let j = track_json(&dir, &seq, &["--sm", "pf", "--am", "sad", "--particles", "100", "--sampler", "nhom3"]);
    assert_eq!(j["spec"], "pf/sad/homography,particles=100,sampler=nhom3");
    let j = track_json(&dir, &seq, &["--config", "nnic"]);
    assert_eq!(j["spec"], "nn/ssd/homography + iclk/ssd/homography,lm");
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "nnic: {j}");
    assert_clean_error(&track_output(&dir, &seq, &["--sm", "nn", "--lm"]), &["--lm is not an option of --sm nn"]);
    assert_clean_error(
        &track_output(&dir, &seq, &["--sm", "pf", "--index", "kdt"]),
        &["--index is not an option of --sm pf"],
    );
    assert_clean_error(&track_output(&dir, &seq, &["--samples", "30"]), &["--samples is an option of the stochastic"]);
    assert_clean_error(&track_output(&dir, &seq, &["--sm", "nn", "--sampler", "nsl31"]), &["--sm nn", "not for NN"]);
}

#[test]
fn appearance_models_on_the_command_line() {
    let dir = temp("ams");
    let seq = synth_seq(&dir, "3");
    for am in ["ssd", "ncc", "zncc", "ssim", "spss", "riu"] {
        let j = track_json(&dir, &seq, &["--am", am]);
        assert_eq!(j["config"]["am"], am);
        assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "{am}");
    }
    for am in ["ssd", "ncc", "ngf"] {
        let j = track_json(&dir, &seq, &["--am", am, "--lm"]);
        assert_eq!(j["config"]["lm"], true);
        assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "{am} --lm");
    }
    let j = track_json(&dir, &seq, &["--am", "ngf", "--lm", "--ngf-eta", "10"]);
    assert_eq!(j["config"]["ngf_eta"], 10.0);
    let j = track_json(&dir, &seq, &["--am", "ngf", "--lm", "--ngf-eta", "0.5x"]);
    assert_eq!(j["config"]["ngf_eta"], "0.5x");
    let j = track_json(&dir, &seq, &["--am", "ngf", "--lm"]);
    assert_eq!(j["config"]["ngf_eta"], "1x");
    assert_clean_error(&track_output(&dir, &seq, &["--am", "ngf", "--lm", "--ngf-eta", "0"]), &["eta > 0"]);
    // NGF without LM damping diverges: a clear error that names the fix.
    assert_clean_error(&track_output(&dir, &seq, &["--am", "ngf"]), &["ngf diverges", "--lm"]);
    // SAD has no derivatives: a clear configuration error, not a panic.
    assert_clean_error(&track_output(&dir, &seq, &["--am", "sad"]), &["sad has no derivatives", "iclk"]);
    // Sums of models: `--am A+B`, options reaching every term that reads them.
    let j = track_json(&dir, &seq, &["--am", "ssd+ncc"]);
    assert_eq!(j["config"]["am"], "ssd+ncc");
    assert_eq!(j["spec"], "iclk/ssd+ncc/homography");
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "ssd+ncc");
    let j = track_json(&dir, &seq, &["--sm", "esm", "--am", "ncc+mi", "--bins", "12"]);
    assert_eq!(j["config"]["am_terms"][1]["bins"], 12);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "ncc+mi");
    assert_clean_error(
        &track_output(&dir, &seq, &["--am", "ssd+ngf", "--lm"]),
        &["a sum of models takes", "ngf is not one"],
    );
    let o = track_output(&dir, &seq, &["--am", "ssd+nc"]);
    assert_eq!(o.status.code(), Some(2), "a usage error");
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown appearance model 'nc'"));
    assert_clean_error(&track_output(&dir, &seq, &["--am", "ssd+ncc", "--c1", "3"]), &["ssd+ncc does not use it"]);
}

#[test]
fn synth_harder_sets() {
    let dir = temp("harder");
    let seq = dir.join("seq");
    let args = ["--noise", "10", "--illumination", "--jpeg-quality", "25", "--frames", "3"];
    let o = regtrack(&[&["synth", &fixture("gravel.png"), seq.to_str().unwrap()][..], &args[..]].concat(), &dir);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_dir(&seq).unwrap().count(), 4, "3 frames + groundtruth.txt");
    let o = regtrack(&["synth", &fixture("gravel.png"), "seq2", "--jpeg-quality", "0"], &dir);
    assert_clean_error(&o, &["JPEG quality 0"]);
}

#[test]
fn illumination_models_on_the_command_line() {
    let dir = temp("ilm");
    let seq = synth_seq(&dir, "3");
    for ilm in ["gb", "pgb", "rbf"] {
        let j = track_json(&dir, &seq, &["--ilm", ilm]);
        assert_eq!(j["config"]["ilm"], ilm);
        assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "{ilm}");
    }
    assert_clean_error(&track_output(&dir, &seq, &["--am", "ncc", "--ilm", "gb"]), &["combines with ssd only"]);
}

#[test]
fn appearance_model_constants_on_the_command_line() {
    let dir = temp("amparams");
    let seq = synth_seq(&dir, "3");
    let j = track_json(&dir, &seq, &["--am", "ssim", "--c1", "10"]);
    assert_eq!(j["config"]["am_params"]["c1"], 10.0);
    assert!((j["config"]["am_params"]["c2"].as_f64().unwrap() - 58.5225).abs() < 1e-9, "the thesis C2 is kept");
    assert_clean_error(
        &track_output(&dir, &seq, &["--am", "ssim", "--c2", "-1"]),
        &["invalid appearance-model constants"],
    );
}

#[test]
fn rgb_tracking_on_the_command_line() {
    let dir = temp("rgbcli");
    let seq = synth_seq(&dir, "3");
    let j = track_json(&dir, &seq, &["--rgb", "--am", "ncc"]);
    assert_eq!(j["config"]["rgb"], true);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0);
}

#[test]
fn track_points_on_the_command_line() {
    let dir = temp("points");
    let seq = synth_seq(&dir, "4");
    let out = dir.join("tracks.txt");
    let o = regtrack(
        &[
            "track-points",
            seq.to_str().unwrap(),
            "--detect",
            "200",
            "--fb-threshold",
            "1",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap();
    let n = j["points"].as_u64().unwrap();
    assert!(n >= 150, "{n} corners detected");
    assert!(j["alive_at_end"].as_u64().unwrap() as f64 > 0.5 * n as f64, "{j}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().next(), Some("frame point x y status"));
    assert!(text.lines().count() as u64 > 3 * n, "one line per point and frame while tracked");
    // The same points from a file.
    let pts = dir.join("pts.txt");
    std::fs::write(&pts, "# x y\n120.5 80.25\n200 150\n").unwrap();
    let o = regtrack(
        &["track-points", seq.to_str().unwrap(), "--points", pts.to_str().unwrap(), "--out", out.to_str().unwrap()],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Bad input: clear errors naming the problem.
    std::fs::write(&pts, "1 2\nfoo 3\n").unwrap();
    let args =
        ["track-points", seq.to_str().unwrap(), "--points", pts.to_str().unwrap(), "--out", out.to_str().unwrap()];
    assert_clean_error(&regtrack(&args, &dir), &["pts.txt:2:", "foo 3"]);
    assert_clean_error(
        &regtrack(&["track-points", seq.to_str().unwrap(), "--out", out.to_str().unwrap()], &dir),
        &["--detect"],
    );
    let args =
        ["track-points", seq.to_str().unwrap(), "--detect", "10", "--window", "20", "--out", out.to_str().unwrap()];
    assert_clean_error(&regtrack(&args, &dir), &["window = 20"]);
    let args = [
        "track-points",
        seq.to_str().unwrap(),
        "--detect",
        "10",
        "--min-correlation",
        "1.5",
        "--out",
        out.to_str().unwrap(),
    ];
    assert_clean_error(&regtrack(&args, &dir), &["min_correlation = 1.5", "[-1, 1]"]);
    // The check's setting is reported, and off with --no-correlation-check.
    let args = ["track-points", seq.to_str().unwrap(), "--detect", "50", "--out", out.to_str().unwrap(), "--json"];
    let j = |extra: &[&str]| -> serde_json::Value {
        let o = regtrack(&[&args[..], extra].concat(), &dir);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap()
    };
    assert_eq!(j(&[])["config"]["min_correlation"], 0.5);
    assert!(j(&["--no-correlation-check"])["config"]["min_correlation"].is_null());
    assert_eq!(j(&["--min-correlation", "0.8"])["config"]["min_correlation"], 0.8);
}

#[test]
fn pyramidal_tracking_on_the_command_line() {
    let dir = temp("pyramid");
    let seq = synth_seq(&dir, "4");
    let j = track_json(&dir, &seq, &["--pyramid", "3", "--sm", "fclk"]);
    assert_eq!(j["pyramid_levels"], 3);
    assert_eq!(j["success_rate_2px"].as_f64().unwrap(), 1.0, "{j}");
    assert_clean_error(&track_output(&dir, &seq, &["--pyramid", "0"]), &["'pyramid': needs at least 1 level"]);
    assert_clean_error(&track_output(&dir, &seq, &["--pyramid", "2", "--rgb"]), &["a pyramid tracks gray frames"]);
}

#[test]
fn track_takes_the_same_tracker_specs_as_eval() {
    let dir = temp("config");
    let seq = synth_seq(&dir, "5");
    // A short spec gives the same configuration and result as the flags it stands for.
    let by_spec = track_json(&dir, &seq, &["--config", "esm/ncc/affine,lm,res=40", "--reset-to-init"]);
    let by_flags = track_json(
        &dir,
        &seq,
        &["--sm", "esm", "--am", "ncc", "--ssm", "affine", "--lm", "--res", "40", "--reset-to-init"],
    );
    assert_eq!(by_spec["config"], by_flags["config"]);
    assert_eq!(by_spec["mean_alignment_error_px"], by_flags["mean_alignment_error_px"]);
    assert_eq!(by_spec["config"]["res_x"], 40);
    // And a TOML file; a spec with a pyramid runs coarse to fine.
    let toml = dir.join("t.toml");
    std::fs::write(&toml, "sm = \"iclk\"\nam = \"ssd\"\npyramid = 2\n").unwrap();
    let j = track_json(&dir, &seq, &["--config", toml.to_str().unwrap()]);
    assert_eq!((j["config"]["sm"].as_str(), j["pyramid_levels"].as_u64()), (Some("iclk"), Some(2)));
    // --config replaces the tracker flags, so both together are a usage error.
    let o = track_output(&dir, &seq, &["--config", "esm/ncc", "--sm", "iclk"]);
    assert_eq!(o.status.code(), Some(2));
    assert_clean_error(&track_output(&dir, &seq, &["--config", "esm/nope"]), &["unknown appearance model 'nope'"]);
}

#[test]
fn simd_path_is_reported_and_forced_by_regtrack_simd() {
    let dir = temp("simd");
    let seq = synth_seq(&dir, "3");
    let gt = seq.join("groundtruth.txt");
    let run = |path: &str, args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_regtrack"))
            .args(args)
            .env("REGTRACK_SIMD", path)
            .current_dir(&dir)
            .output()
            .expect("run regtrack")
    };
    let track = ["track", seq.to_str().unwrap(), "--gt", gt.to_str().unwrap(), "--out", "x.txt", "--json"];
    let points = ["track-points", seq.to_str().unwrap(), "--detect", "50", "--out", "p.txt", "--json"];
    let json = |o: &Output| -> serde_json::Value {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).unwrap()
    };
    // With no override the fastest supported path runs.
    let best = regtrack::simd::Isa::detect().name();
    assert_eq!(json(&run("", &track))["simd"], best);
    for isa in regtrack::simd::Isa::supported() {
        let name = isa.name();
        let t = json(&run(name, &track));
        assert_eq!(t["simd"], name, "{t}");
        let p = json(&run(name, &points));
        assert_eq!(p["simd"], name, "{p}");
        let demo = run(name, &["demo", "--frames", "10", "--out", dir.join(format!("demo-{name}")).to_str().unwrap()]);
        assert!(String::from_utf8_lossy(&demo.stdout).contains(&format!("SIMD path: {name}")), "{demo:?}");
    }
    // A name that is not a path: a usage error naming the variable and the paths.
    let o = run("avx9", &track);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.starts_with("error: invalid configuration: REGTRACK_SIMD=\"avx9\" is not a SIMD path"), "{err}");
    assert!(err.contains("scalar, sse2") && !err.contains("panicked"), "{err}");
    // A path this CPU lacks (only testable on such a CPU; `isa::tests` covers the logic on any).
    for isa in regtrack::simd::Isa::ALL.into_iter().filter(|i| !i.is_supported()) {
        let o = run(isa.name(), &track);
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("does not support"));
    }
}

/// Composite specs in `track --config`: presets, grids, cascades and parallel trackers track
/// the sequence (the summary names the canonical spec); a TOML file holds one as `spec`; bad
/// composite specs are usage errors that say why.
#[test]
fn composite_trackers_on_the_command_line() {
    let dir = temp("composites");
    let seq = synth_seq(&dir, "6");
    for (spec, canonical) in [
        ("lmes", "lmes"),
        ("rklt,spi", "rklt,spi"),
        ("grid,est=lmeds,grid=8x8", "grid/homography,est=lms,grid=8x8"),
        ("iclk/ssd,pyramid=3 + esm/ncc", "iclk/ssd/homography,pyramid=3 + esm/ncc/homography"),
        ("(iclk/ssd | fclk/ssd),combine=median", "(iclk/ssd/homography | fclk/ssd/homography),combine=median"),
    ] {
        let j = track_json(&dir, &seq, &["--config", spec]);
        assert_eq!(j["spec"], canonical, "{spec}");
        assert_eq!(j["lost_frames"], 0, "{spec}: {j}");
        assert!(j["success_rate_2px"].as_f64().unwrap() >= 0.99, "{spec}: {j}");
    }
    std::fs::write(dir.join("t.toml"), "[[tracker]]\nspec = \"lmes,reject=10\"\n").unwrap();
    let j = track_json(&dir, &seq, &["--config", dir.join("t.toml").to_str().unwrap()]);
    assert_eq!(j["spec"], "lmes,reject=10");
    for (spec, needle) in [
        ("lmes,bogus", "unknown option 'bogus'"),
        ("grid + ", "empty layer"),
        ("(grid + iclk/ssd", "without its ')'"),
        ("lmes + iclk/ssd,rgb", "gray frames"),
        ("grid,patch=24", "odd"),
    ] {
        assert_clean_error(&track_output(&dir, &seq, &["--config", spec]), &[needle]);
    }
}

/// Counts the pixels of `img` that are exactly `color`.
fn count_color(path: &Path, color: [u8; 3]) -> usize {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8();
    img.pixels().filter(|p| p.0 == color).count()
}

#[test]
fn annotate_writes_every_frame_with_what_the_tracker_did() {
    let dir = temp("annotate");
    let seq = synth_seq(&dir, "4");
    let ann = dir.join("ann");
    let j = track_json(&dir, &seq, &["--annotate", ann.to_str().unwrap()]);
    assert_eq!(j["annotated"]["frames"], 4, "{j}");
    // The tracker's quad (red, drawn last) is on every frame, at least its outline (the
    // synthetic object is about 100 px on a side); the ground truth (green) shows where the two
    // differ by a pixel, not on the first frame, where they are the same quad.
    let png = |i: usize| ann.join(format!("frame{i:05}.png"));
    for i in 1..=4 {
        assert!(count_color(&png(i), [255, 0, 0]) > 100, "{}", png(i).display());
    }
    assert_eq!(count_color(&png(1), [0, 220, 0]), 0);
    assert!((2..=4).map(|i| count_color(&png(i), [0, 220, 0])).sum::<usize>() > 0);
    let init = "--init=".to_string()
        + &std::fs::read_to_string(seq.join("groundtruth.txt"))
            .unwrap()
            .lines()
            .nth(1)
            .unwrap()
            .split_whitespace()
            .skip(1)
            .collect::<Vec<_>>()
            .join(",");
    let bare = dir.join("bare");
    let o = regtrack(
        &["track", seq.to_str().unwrap(), &init, "--out", "y.txt", "--annotate", bare.to_str().unwrap()],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        (1..=4).map(|i| count_color(&bare.join(format!("frame{i:05}.png")), [0, 220, 0])).sum::<usize>(),
        0,
        "no truth, no green"
    );
    // Points: new ones blue in the first frame, tracked ones red afterwards.
    let pann = dir.join("pann");
    let o = regtrack(
        &[
            "track-points",
            seq.to_str().unwrap(),
            "--detect",
            "50",
            "--out",
            "p.txt",
            "--annotate",
            pann.to_str().unwrap(),
        ],
        &dir,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("4 PNGs in"));
    assert!(count_color(&pann.join("frame00001.png"), [60, 120, 255]) >= 50 * 7);
    assert_eq!(count_color(&pann.join("frame00001.png"), [255, 0, 0]), 0);
    assert!(count_color(&pann.join("frame00004.png"), [255, 0, 0]) >= 25 * 7);
    // Never into the sequence folder, never onto an input.
    let o = track_output(&dir, &seq, &["--annotate", seq.to_str().unwrap()]);
    assert_clean_error(&o, &["the sequence folder", "refusing"]);
    let gt = seq.join("groundtruth.txt");
    let o = track_output(&dir, &seq, &["--annotate", gt.to_str().unwrap()]);
    assert_clean_error(&o, &["ground truth"]);
}
