//! `regtrack eval` end to end: the synthetic benchmark run for ICLK/FCLK/ESM × SSD/NCC, killed
//! midway and resumed; shards merged; the dataset layouts; bad input.
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::*;

fn regtrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_regtrack")).args(args).output().expect("run regtrack")
}

fn ok(args: &[&str]) -> String {
    let o = regtrack(args);
    assert!(o.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `results.csv` without the two timing columns (the only figures that differ between runs).
fn csv_without_timing(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("results.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplitn(3, ',').nth(2).unwrap_or(l).to_string())
        .collect()
}

fn pair_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.join("pairs")];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else { continue };
        for e in rd {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

const TRACKERS: [&str; 6] = ["iclk/ssd", "fclk/ssd", "esm/ssd", "iclk/ncc", "fclk/ncc", "esm/ncc"];

fn eval_args<'a>(data: &'a Path, out: &'a Path) -> Vec<&'a str> {
    let mut a = vec!["eval", "--synthetic", "clean", "--images", IMAGES.get().unwrap(), "--count", "5"];
    a.extend(["--sigmas", "1-10", "--frames", "50", "--data", s(data), "--out", s(out), "--threads", "2"]);
    for t in TRACKERS {
        a.extend(["--tracker", t]);
    }
    a
}

static IMAGES: std::sync::OnceLock<String> = std::sync::OnceLock::new();

#[test]
fn synthetic_benchmark_killed_midway_resumes_to_the_same_results() {
    IMAGES.get_or_init(|| fixtures().join("images").to_str().unwrap().to_string());
    let dir = temp("kill");
    let data = dir.join("data");
    // The uninterrupted run (it also makes the benchmark: 5 images × σ 1..10 × 50 frames).
    let whole = dir.join("whole");
    let out = ok(&eval_args(&data, &whole));
    assert!(out.contains("evaluated 300 pairs (6 trackers x 50 sequences; 0 resumed)"), "{out}");
    for f in ["results.csv", "results.json", "run.json", "report/summary.md"] {
        assert!(whole.join(f).is_file(), "{f} missing");
    }
    for stem in ["sr_curve", "sr_vs_sigma", "failures"] {
        for ext in ["png", "svg"] {
            let p = whole.join(format!("report/{stem}_synthetic-clean.{ext}"));
            assert!(std::fs::metadata(&p).map(|m| m.len() > 1000).unwrap_or(false), "{} missing or empty", p.display());
        }
    }
    assert_eq!(csv_without_timing(&whole).len(), 1 + 300, "the header and one row per pair, no comment line");
    let summary = std::fs::read_to_string(whole.join("report/summary.md")).unwrap();
    assert!(summary.contains("`esm/ncc/homography`") && summary.contains("σ=10"), "{summary}");

    // The same run, killed once some pairs are written, then restarted.
    let killed = dir.join("killed");
    let mut child = Command::new(env!("CARGO_BIN_EXE_regtrack"))
        .args(eval_args(&data, &killed))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        let n = pair_files(&killed).iter().filter(|p| p.extension().is_some_and(|x| x == "json")).count();
        if n >= 60 {
            break;
        }
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be killed ({n} pairs)");
        assert!(t0.elapsed() < Duration::from_secs(120), "no progress");
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be killed");
    child.kill().unwrap();
    child.wait().unwrap();
    let done_at_kill = pair_files(&killed).iter().filter(|p| p.extension().is_some_and(|x| x == "json")).count();
    assert!((60..300).contains(&done_at_kill), "{done_at_kill} pairs at the kill");
    assert!(!killed.join("results.csv").exists(), "the killed run had finished");
    let out = ok(&eval_args(&data, &killed));
    let resumed: usize = out.split("; ").nth(1).and_then(|t| t.split(' ').next()).and_then(|n| n.parse().ok()).unwrap();
    assert!(
        resumed >= done_at_kill && resumed < 300,
        "resumed {resumed} of 300 ({done_at_kill} written at the kill): {out}"
    );
    eprintln!("killed with {done_at_kill} of 300 pairs written; the restart resumed {resumed}");
    assert_eq!(csv_without_timing(&killed), csv_without_timing(&whole));
    assert_eq!(results_without_timing(&killed), results_without_timing(&whole));
    // No temporary or partial file is left.
    let files = pair_files(&killed);
    assert_eq!(files.len(), 300);
    assert!(files.iter().all(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.')));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn three_shards_merged_equal_the_unsharded_run() {
    let dir = temp("shards");
    let images = fixtures().join("images");
    let data = dir.join("data");
    ok(&["eval", "synth", "noise", "--images", s(&images), "--count", "2", "--sigmas", "2,6", "--frames", "8"]
        .into_iter()
        .chain(["--out", s(&data), "--quiet"])
        .collect::<Vec<_>>());
    let datasets = [
        format!("synthetic:{}", data.join("synthetic-noise").display()),
        format!("mtf:{}", fixtures().join("datasets/mtf/Sample").display()),
        format!("pot:{}", fixtures().join("datasets/pot").display()),
        format!("folder:{}", fixtures().join("datasets/folder/coins").display()),
    ];
    let trackers = dir.join("trackers.toml");
    std::fs::write(
        &trackers,
        "[[tracker]]\nsm = \"iclk\"\nam = \"ssd\"\n\n[[tracker]]\nsm = \"esm\"\nam = \"ncc\"\nlm = true\n",
    )
    .unwrap();
    let run = |out: &Path, shard: Option<&str>| {
        let mut a = vec!["eval", "--tracker", s(&trackers), "--tracker", "fclk/zncc/affine", "--out", s(out), "-q"];
        for d in &datasets {
            a.extend(["--dataset", d.as_str()]);
        }
        if let Some(k) = shard {
            a.extend(["--shard", k, "--no-report"]);
        }
        ok(&a)
    };
    let whole = dir.join("whole");
    let out = run(&whole, None);
    assert!(out.contains("evaluated 21 pairs (3 trackers x 7 sequences"), "{out}");
    let shards: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("shard{k}"))).collect();
    let mut sizes = Vec::new();
    for (k, d) in shards.iter().enumerate() {
        let out = run(d, Some(&format!("{}/3", k + 1)));
        sizes.push(pair_files(d).len());
        assert!(out.contains(&format!("shard {}/3", k + 1)), "{out}");
    }
    assert_eq!(sizes, vec![7, 7, 7]);
    // Merging only two shards is refused: pairs are missing.
    let merged = dir.join("merged");
    let o = regtrack(&["eval", "merge", s(&merged), s(&shards[0]), s(&shards[1])]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("7 pairs of the plan are in none of the shards"));
    let out = ok(&["eval", "merge", s(&merged), s(&shards[0]), s(&shards[1]), s(&shards[2])]);
    assert!(out.contains("merged 21 pairs from 3 shards"), "{out}");
    assert_eq!(csv_without_timing(&merged), csv_without_timing(&whole));
    assert_eq!(results_without_timing(&merged), results_without_timing(&whole));
    assert!(merged.join("report/sr_vs_sigma_synthetic-noise.png").is_file());
    assert!(merged.join("report/sr_curve_Sample.svg").is_file());
    // A report can be redrawn at another threshold.
    let out = ok(&["eval", "report", s(&merged), "--tp", "4"]);
    assert!(out.contains("summary.md"), "{out}");
    assert!(std::fs::read_to_string(merged.join("report/summary.md")).unwrap().contains("SR@4"));
    // ... and for some trackers only, into another folder.
    let sub = dir.join("sub");
    ok(&["eval", "report", s(&merged), "-t", "fclk/zncc/affine", "-t", "iclk/ssd", "--out", s(&sub)]);
    let md = std::fs::read_to_string(sub.join("summary.md")).unwrap();
    assert!(md.contains("`iclk/ssd/homography`") && !md.contains("esm/ncc"), "{md}");
    assert!(md.find("fclk/zncc/affine").unwrap() < md.find("iclk/ssd/homography").unwrap(), "{md}");
    let o = regtrack(&["eval", "report", s(&merged), "-t", "esm/ssd"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("no results for tracker 'esm/ssd/homography'"));
    // One sequence on two threads: its trackers are split between them; the same results.
    let (one, two) = (dir.join("one"), dir.join("two"));
    for (out, threads) in [(&one, "1"), (&two, "2")] {
        let t = s(&trackers);
        ok(&[
            "eval",
            "-t",
            t,
            "-t",
            "fclk/zncc/affine",
            "-d",
            &datasets[3],
            "--out",
            s(out),
            "-q",
            "--threads",
            threads,
        ]);
    }
    assert_eq!(csv_without_timing(&one), csv_without_timing(&two));
    assert_eq!(csv_without_timing(&one)[2..], csv_without_timing(&whole)[2 + 18..]);
    // A shard of a different plan does not merge.
    let other = dir.join("other");
    ok(&["eval", "-t", "iclk/ssd", "-d", &datasets[1], "--out", s(&other), "-q", "--no-report"]);
    let o = regtrack(&["eval", "merge", s(&dir.join("m2")), s(&shards[0]), s(&other)]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("different plan"), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_gives_clean_errors() {
    let dir = temp("bad");
    let sample = fixtures().join("datasets/mtf/Sample");
    let copy = dir.join("Sample");
    std::fs::create_dir_all(copy.join("coins")).unwrap();
    for e in std::fs::read_dir(sample.join("coins")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, copy.join("coins").join(p.file_name().unwrap())).unwrap();
    }
    let gt = std::fs::read_to_string(sample.join("coins.txt")).unwrap();
    std::fs::write(copy.join("coins.txt"), gt.replacen("frame00003.jpg", "frame00003.jpg 1.0", 1)).unwrap();
    let ds = format!("mtf:{}", copy.display());
    let out = dir.join("out");
    for (args, needle) in [
        (vec!["eval", "-t", "iclk/ssd", "-d", ds.as_str(), "--out", s(&out)], "coins.txt:4: expected 9 columns"),
        (vec!["eval", "-t", "iclk/bogus", "-d", ds.as_str(), "--out", s(&out)], "unknown appearance model"),
        (vec!["eval", "-t", "iclk/ssd", "-d", "vot:/nope", "--out", s(&out)], "unknown layout 'vot'"),
        (vec!["eval", "-t", "iclk/ssd", "--out", s(&out)], "--dataset"),
        (vec!["eval", "-t", "missing.toml", "-d", ds.as_str(), "--out", s(&out)], "missing.toml"),
        (vec!["eval", "report", s(&dir)], "not a results folder"),
    ] {
        let o = regtrack(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        // Usage errors (an invalid configuration) exit with 2, bad input with 1.
        let code = if err.starts_with("error: invalid configuration: ") { 2 } else { 1 };
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.starts_with("error: ") && err.contains(needle) && !err.contains("panicked"), "{args:?}: {err}");
    }
    let bad_toml = dir.join("bad.toml");
    std::fs::write(&bad_toml, "[[tracker]]\nsm = \"iclk\"\nam = \"ssd\"\nres = 0\n").unwrap();
    let o = regtrack(&["eval", "-t", s(&bad_toml), "-d", &ds, "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml:1:") && err.contains("at least 2"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Composites in `eval`: on the occlusion set with the reset-to-init protocol, every frame's
/// error is that of a composite started on the first frame and its ground truth and updated
/// on that frame alone (the grid tracks from the first frame, not from the previous one), and
/// the canonical spec names the results.
#[test]
fn composites_run_in_eval_from_the_initial_frame_every_frame() {
    use regtrack::composite::{CompositeBatch, FrameSet};
    use regtrack::eval::dataset::{load_dataset, Layout};
    let dir = temp("composites");
    let (data, out) = (dir.join("data"), dir.join("out"));
    let coins = fixtures().join("images/coins.png");
    ok(&[
        "eval",
        "-q",
        "--no-report",
        "--synthetic",
        "occlusion",
        "--images",
        s(&coins),
        "--sigmas",
        "4",
        "--frames",
        "6",
        "--data",
        s(&data),
        "--out",
        s(&out),
        "--threads",
        "1",
        "--tracker",
        "lmes",
        "--tracker",
        "grid,est=lmeds",
    ]);
    let pairs = regtrack::eval::results::load_pairs(&out).unwrap();
    let mut names: Vec<&str> = pairs.iter().map(|p| p.tracker.as_str()).collect();
    names.sort_unstable();
    assert_eq!(names, ["grid/homography,est=lms", "lmes"]);
    let seqs = load_dataset(Layout::Mtf, &data.join("synthetic-occlusion")).unwrap();
    let load = |p: &Path| FrameSet::new(regtrack::image::load_gray(p).unwrap());
    for p in &pairs {
        let seq = seqs.iter().find(|q| q.name == p.sequence).unwrap();
        let first = load(&seq.frames[0]);
        let gt0 = seq.ground_truth[0].unwrap();
        let expected: Vec<f64> = (1..seq.frames.len())
            .map(|f| {
                let mut b = CompositeBatch::new(p.tracker.parse().unwrap()).unwrap();
                let id = b.add(&first, &gt0).unwrap();
                b.update(&load(&seq.frames[f])).unwrap();
                let r = b.result(id).unwrap();
                assert!(r.status.is_ok(), "{} frame {f}: {:?}", p.tracker, r.status);
                r.corners.alignment_error(&seq.ground_truth[f].unwrap())
            })
            .collect();
        let got = &p.errors[p.errors.len() - expected.len()..];
        for (f, (a, b)) in got.iter().zip(&expected).enumerate() {
            assert!((a - b).abs() < 1e-9, "{} frame {}: eval {a} px, library {b} px", p.tracker, f + 1);
        }
    }
}

/// The stochastic cascades run in `eval` (NNIC with its index built once and reset in place,
/// PFFC restarted every frame) with the errors of the library's `CompositeTracker` driven the
/// same way, and their presets name the results as the cascades they stand for.
#[test]
fn stochastic_cascades_run_in_eval_as_in_the_library() {
    use regtrack::composite::{CompositeTracker, FrameSet};
    use regtrack::eval::dataset::{load_dataset, Layout};
    let dir = temp("stochastic");
    let (data, out) = (dir.join("data"), dir.join("out"));
    let coins = fixtures().join("images/coins.png");
    let (data_s, out_s, coins_s) = (s(&data).to_string(), s(&out).to_string(), s(&coins).to_string());
    ok(&[
        "eval",
        "-q",
        "--no-report",
        "--synthetic",
        "clean",
        "--images",
        &coins_s,
        "--sigmas",
        "6",
        "--frames",
        "5",
        "--data",
        &data_s,
        "--out",
        &out_s,
        "--threads",
        "1",
        "--tracker",
        "nnic",
        "--tracker",
        "pffc",
    ]);
    let pairs = regtrack::eval::results::load_pairs(&out).unwrap();
    let mut names: Vec<&str> = pairs.iter().map(|p| p.tracker.as_str()).collect();
    names.sort_unstable();
    assert_eq!(names, ["nn/ssd/homography + iclk/ssd/homography,lm", "pf/ssd/homography + fclk/ssd/homography,lm"]);
    let seqs = load_dataset(Layout::Mtf, &data.join("synthetic-clean")).unwrap();
    let load = |p: &Path| FrameSet::new(regtrack::image::load_gray(p).unwrap());
    for p in &pairs {
        let seq = seqs.iter().find(|q| q.name == p.sequence).unwrap();
        let mut t = CompositeTracker::new(p.tracker.parse().unwrap()).unwrap();
        t.start(&load(&seq.frames[0]), &seq.ground_truth[0].unwrap()).unwrap();
        let expected: Vec<f64> = (1..seq.frames.len())
            .map(|f| {
                t.reset().unwrap();
                let r = t.update(&load(&seq.frames[f])).unwrap();
                r.corners.alignment_error(&seq.ground_truth[f].unwrap())
            })
            .collect();
        let got = &p.errors[p.errors.len() - expected.len()..];
        for (f, (a, b)) in got.iter().zip(&expected).enumerate() {
            assert!((a - b).abs() < 1e-9, "{} frame {}: eval {a} px, library {b} px", p.tracker, f + 1);
        }
        assert!(expected.iter().all(|e| *e < 2.0), "{}: {expected:?}", p.tracker);
    }
}
