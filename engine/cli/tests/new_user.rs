//! What a new user hits (issue 12), through the real binary: outputs checked before any work,
//! no silent bad data, honest summaries, results folders that stay true, a CLI that explains
//! itself, progress on long work.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::*;

fn regtrack_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_regtrack"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run regtrack")
}

fn regtrack(args: &[&str]) -> Output {
    regtrack_env(args, &[])
}

fn ok(args: &[&str]) -> String {
    let o = regtrack(args);
    assert!(o.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Asserts a clean error with exit code `code` whose message has every needle; returns it.
fn fails(args: &[&str], code: i32, needles: &[&str]) -> String {
    let o = regtrack(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
    assert!(err.starts_with("error: ") && !err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks '{n}': {err}");
    }
    err
}

/// `regtrack synth` of `frames` frames into `dir/name`.
fn synth(dir: &Path, name: &str, frames: &str) -> PathBuf {
    let seq = dir.join(name);
    ok(&["synth", &fixture("chelsea.png"), s(&seq), "--sigma", "2", "--frames", frames, "--seed", "3", "-q"]);
    seq
}

fn frames_in(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "png"))
        .count()
}

/// Replaces the last frame of `seq` by a truncated JPEG of itself (it keeps a `.png` name: the
/// format is read from the content).
fn truncate_frame(seq: &Path, frame: &str) {
    let p = seq.join(frame);
    let img = image::open(&p).unwrap();
    let mut jpeg = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut jpeg), image::ImageFormat::Jpeg).unwrap();
    std::fs::write(&p, &jpeg[..jpeg.len() / 2]).unwrap();
}

#[test]
fn outputs_are_checked_before_any_frame_is_read() {
    let dir = temp("out");
    let seq = synth(&dir, "seq", "4");
    let gt = seq.join("groundtruth.txt");
    let gt_before = std::fs::read(&gt).unwrap();
    // The last frame is broken: an output checked only after tracking would report it instead.
    truncate_frame(&seq, "frame00004.png");
    let run = |out: &str, needles: &[&str]| fails(&["track", s(&seq), "--gt", s(&gt), "--out", out], 1, needles);
    let e = run("/proc/regtrack-corners.txt", &["/proc/regtrack-corners.txt", "cannot write"]);
    assert!(!e.contains("frame00004"), "{e}");
    run(s(&dir.join("missing/c.txt")), &["does not exist"]);
    run(s(&dir), &["is a folder"]);
    run(s(&gt), &["the ground truth", "refusing to overwrite"]);
    run(s(&seq.join("frame00002.png")), &["a frame of the sequence"]);
    assert_eq!(std::fs::read(&gt).unwrap(), gt_before, "the ground truth is untouched");
    // track-points: the points file, and an unwritable place.
    let pts = dir.join("pts.txt");
    std::fs::write(&pts, "100 100\n").unwrap();
    fails(&["track-points", s(&seq), "--points", s(&pts), "--out", s(&pts)], 1, &["the points file"]);
    fails(&["track-points", s(&seq), "--detect", "5", "--out", "/proc/regtrack-tracks.txt"], 1, &["cannot write"]);
    fails(&["demo", "--out", "/proc/regtrack-demo"], 1, &["cannot write"]);
    fails(&["synth", &fixture("chelsea.png"), "/proc/regtrack-seq"], 1, &["cannot write"]);
    // eval: before any synthetic data is made.
    let data = dir.join("data");
    let e = fails(
        &["eval", "-t", "iclk/ssd", "--synthetic", "clean", "--images", &fixture("chelsea.png"), "--frames", "3"]
            .into_iter()
            .chain(["--sigmas", "1", "--data", s(&data), "--out", "/proc/regtrack-results"])
            .collect::<Vec<_>>(),
        1,
        &["cannot write"],
    );
    assert!(!data.exists(), "no data made before the output check: {e}");
    let folder = format!("folder:{}", s(&seq));
    fails(&["eval", "-t", "iclk/ssd", "-d", &folder, "--out", s(&seq)], 1, &["a dataset", "refusing"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn synth_refuses_a_folder_with_frames_or_replaces_it_whole() {
    let dir = temp("synthforce");
    let seq = synth(&dir, "seq", "6");
    assert_eq!(frames_in(&seq), 6);
    std::fs::write(seq.join("notes.md"), "mine").unwrap();
    fails(&["synth", &fixture("chelsea.png"), s(&seq), "--frames", "3"], 1, &["already holds a sequence", "--force"]);
    assert_eq!(frames_in(&seq), 6, "nothing was touched");
    ok(&["synth", &fixture("chelsea.png"), s(&seq), "--frames", "3", "--force", "-q"]);
    assert_eq!(frames_in(&seq), 3, "the old frames are gone, not left beside the new ground truth");
    let gt = std::fs::read_to_string(seq.join("groundtruth.txt")).unwrap();
    assert_eq!(gt.lines().count(), 1 + 3);
    assert_eq!(std::fs::read_to_string(seq.join("notes.md")).unwrap(), "mine", "other files stay");
    // The folder of the source image is never cleared.
    let src_dir = dir.join("src");
    std::fs::create_dir_all(&src_dir).unwrap();
    let src = src_dir.join("image.png");
    std::fs::copy(fixture("chelsea.png"), &src).unwrap();
    fails(&["synth", s(&src), s(&src_dir), "--force"], 1, &["holds the source image"]);
    assert!(src.is_file());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_frames_are_errors_naming_the_file_or_lost_frames_when_asked() {
    let dir = temp("badframes");
    let seq = synth(&dir, "seq", "5");
    let gt = seq.join("groundtruth.txt");
    truncate_frame(&seq, "frame00003.png");
    let out = dir.join("c.txt");
    let base = ["track", s(&seq), "--gt", s(&gt), "--out", s(&out)];
    fails(&base, 1, &["frame00003.png", "truncated JPEG"]);
    assert!(!out.exists());
    // Opt in: the frame is lost, the others tracked; the summary counts it honestly.
    let o = ok(&[&base[..], &["--skip-bad-frames", "--json"]].concat());
    let j: serde_json::Value = serde_json::from_str(o.trim()).unwrap();
    assert_eq!((j["lost_frames"].as_u64(), j["unreadable_frames"].as_u64()), (Some(1), Some(1)), "{j}");
    let all = j["mean_alignment_error_px"].as_f64().unwrap();
    let not_lost = j["mean_alignment_error_not_lost_px"].as_f64().unwrap();
    assert!(all >= 1000.0 / 4.0, "the lost frame counts 1000 px over the 4 tracked frames: {all}");
    assert!(not_lost < 0.5, "{not_lost}");
    assert!(std::fs::read_to_string(&out).unwrap().contains("frame00003.png tracker_failed"));
    let text = ok(&[&base[..], &["--skip-bad-frames", "-q"]].concat());
    assert!(text.contains("lost frames:          1") && text.contains("over the 3 frames not lost"), "{text}");
    // A frame of another size.
    let seq2 = synth(&dir, "seq2", "4");
    let small = image::open(seq2.join("frame00002.png")).unwrap().crop_imm(0, 0, 100, 80);
    small.save(seq2.join("frame00004.png")).unwrap();
    let gt2 = seq2.join("groundtruth.txt");
    fails(&["track", s(&seq2), "--gt", s(&gt2), "--out", s(&out)], 1, &["frame00004.png", "100x80", "first frame"]);
    fails(&["track-points", s(&seq2), "--detect", "20", "--out", s(&out)], 1, &["frame00004.png", "100x80"]);
    let folder = format!("folder:{}", s(&seq2));
    fails(
        &["eval", "-t", "iclk/ssd", "-d", &folder, "--out", s(&dir.join("r")), "-q"],
        1,
        &["frame00004.png", "100x80"],
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_cli_explains_itself() {
    let dir = temp("cli");
    let seq = synth(&dir, "seq", "3");
    let gt = seq.join("groundtruth.txt");
    let help = ok(&["track", "--help"]);
    for needle in [
        "possible values: falk, ialk, fclk, iclk, esm",
        "ssd, sad, zncc, ncc, ssim, spss, riu, ngf",
        "translation, isometry, similitude, affine, homography, sl3, cbh, ist, ast",
        "initial, current, sum, mean, std",
        "tracker_failed",
    ] {
        assert!(help.contains(needle), "track --help lacks '{needle}'");
    }
    let help = ok(&["track-points", "--help"]);
    for w in ["converged", "max_iterations", "left_image", "flat", "non_finite", "diverged", "forward_backward"] {
        assert!(help.contains(w), "track-points --help lacks '{w}'");
    }
    let out = dir.join("c.txt");
    let track = |extra: &[&str]| -> Vec<String> {
        ["track", s(&seq), "--gt", s(&gt), "--out", s(&out)].iter().chain(extra).map(|x| x.to_string()).collect()
    };
    let usage = |extra: &[&str], needles: &[&str]| {
        let a = track(extra);
        fails(&a.iter().map(String::as_str).collect::<Vec<_>>(), 2, needles)
    };
    // Negative values reach the range checks; messages carry no debug structs or long numbers.
    let e = usage(&["--epsilon", "-1"], &["epsilon = -1", "positive"]);
    assert!(!e.contains("--"), "no clap advice: {e}");
    let e = usage(&["--am", "ssim", "--c2", "-1"], &["c2 = -1"]);
    assert!(!e.contains("AmParams") && !e.contains("6.502500000000001"), "{e}");
    usage(&["--res", "-3"], &["negative"]);
    for (args, needle) in [
        (vec!["track-points", s(&seq), "--detect", "5", "--window", "-3", "--out", s(&out)], "--window -3"),
        (vec!["track-points", s(&seq), "--detect", "5", "--epsilon", "-1", "--out", s(&out)], "epsilon"),
        (vec!["eval", "-t", "iclk/ssd", "-d", "folder:x", "--tp", "-1", "--out", s(&out)], "--tp -1"),
        (vec!["eval", "-t", "iclk/ssd", "-d", "folder:x", "--threads", "-2", "--out", s(&out)], "--threads -2"),
        (vec!["demo", "--frames", "-5", "--out", s(&out)], "--frames -5"),
    ] {
        let e = fails(&args, 2, &[needle]);
        assert!(!e.contains("tip:"), "no clap advice: {e}");
    }
    // One rule for res against res-x / res-y, here as in specs and TOML.
    let o = regtrack(&track(&["--res", "40", "--res-x", "30"]).iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(2));
    usage(&["--config", "iclk/ssd,res=40,res-y=30"], &["not both"]);
    // Options that do nothing for the chosen tracker.
    usage(&["--c1", "3"], &["c1 is a constant of ssim and spss; ssd does not use it"]);
    usage(&["--am", "ncc", "--ngf-eta", "10"], &["ngf-eta is a constant of ngf; ncc does not use it"]);
    fails(
        &["eval", "-t", "iclk/ssd", "-d", &format!("folder:{}", s(&seq)), "--images", "x", "--out", "r"],
        2,
        &["--images", "--synthetic"],
    );
    // Zero counts are refused like synth --frames 0; sl3 / cbh motion is refused, not faked.
    fails(&["demo", "--frames", "0", "--out", s(&dir.join("d"))], 2, &["at least 2 frames"]);
    fails(&["synth", &fixture("chelsea.png"), s(&dir.join("z")), "--frames", "0"], 2, &["at least one frame"]);
    fails(&["track-points", s(&seq), "--detect", "0", "--out", s(&out)], 2, &["--detect 0"]);
    let o = regtrack(&["synth", &fixture("chelsea.png"), s(&dir.join("z")), "--motion", "sl3"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!dir.join("z").exists());
    // A UTF-8 byte-order mark in the ground truth, a points file and a TOML file.
    let bom = |p: &Path| {
        let t = std::fs::read(p).unwrap();
        std::fs::write(p, [&[0xEF, 0xBB, 0xBF][..], &t].concat()).unwrap();
    };
    bom(&gt);
    ok(&track(&["-q"]).iter().map(String::as_str).collect::<Vec<_>>());
    let pts = dir.join("pts.txt");
    std::fs::write(&pts, "\u{feff}150 120\n200 150\n").unwrap();
    ok(&["track-points", s(&seq), "--points", s(&pts), "--out", s(&out), "-q"]);
    let toml = dir.join("t.toml");
    std::fs::write(&toml, "\u{feff}sm = \"esm\"\nam = \"ncc\"\n").unwrap();
    ok(&track(&["--config", s(&toml), "-q"]).iter().map(String::as_str).collect::<Vec<_>>());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn long_work_shows_progress_lines_when_stderr_is_not_a_terminal() {
    let dir = temp("progress");
    let seq = dir.join("seq");
    let env = [("REGTRACK_PROGRESS_INTERVAL", "0")];
    let o = regtrack_env(&["synth", &fixture("chelsea.png"), s(&seq), "--frames", "4"], &env);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.contains("synth: 2/4 frames"), "{err}");
    let gt = seq.join("groundtruth.txt");
    let o = regtrack_env(&["track", s(&seq), "--gt", s(&gt), "--out", s(&dir.join("c.txt"))], &env);
    assert!(String::from_utf8_lossy(&o.stderr).contains("track: 1/3 frames"));
    let o = regtrack_env(&["track-points", s(&seq), "--detect", "10", "--out", s(&dir.join("p.txt"))], &env);
    assert!(String::from_utf8_lossy(&o.stderr).contains("track-points: 1/3 frames"));
    let images = format!("{},{}", fixture("chelsea.png"), fixture("coins.png"));
    let mut args = vec!["eval", "-t", "iclk/ssd", "--synthetic", "clean", "--sigmas", "1,2", "--frames", "3"];
    let imgs: Vec<&str> = images.split(',').collect();
    for i in &imgs {
        args.extend(["--images", i]);
    }
    let out = dir.join("r");
    args.extend(["--out", s(&out), "--no-report"]);
    let o = regtrack_env(&args, &env);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("synthetic-clean: 1/4 sequences"), "data generation reports progress: {err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn point_tracking_keeps_n_points_alive_by_redetecting() {
    let dir = temp("redetect");
    let seq = synth(&dir, "seq", "5");
    let out = dir.join("p.txt");
    // A strict forward-backward check loses points every frame.
    let base = ["track-points", s(&seq), "--detect", "60", "--fb-threshold", "0.002", "--out", s(&out), "--json"];
    let j: serde_json::Value = serde_json::from_str(ok(&base).trim()).unwrap();
    assert!(j["lost"].as_u64().unwrap() > 0 && j["alive_at_end"].as_u64().unwrap() < 60, "{j}");
    let j: serde_json::Value = serde_json::from_str(ok(&[&base[..], &["--redetect", "60"]].concat()).trim()).unwrap();
    assert_eq!(j["alive_at_end"].as_u64(), Some(60), "{j}");
    assert!(j["detected"].as_u64().unwrap() > 0, "{j}");
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.lines().any(|l| l.ends_with(" detected")));
    std::fs::remove_dir_all(&dir).ok();
}

/// A folder dataset of flat frames: no tracker can be initialised on it.
fn textureless_dataset(dir: &Path) -> PathBuf {
    let seq = dir.join("flat");
    std::fs::create_dir_all(&seq).unwrap();
    let mut gt = String::from("frame ulx uly urx ury lrx lry llx lly\n");
    for i in 1..=4 {
        image::GrayImage::from_pixel(80, 60, image::Luma([128])).save(seq.join(format!("frame{i:05}.png"))).unwrap();
        gt.push_str(&format!("frame{i:05}.png 20 15 60 15 60 45 20 45\n"));
    }
    std::fs::write(seq.join("groundtruth.txt"), gt).unwrap();
    seq
}

#[test]
fn eval_results_folders_stay_true() {
    let dir = temp("evalfolders");
    let seq = synth(&dir, "seq", "4");
    let flat = textureless_dataset(&dir);
    let (d1, d2) = (format!("folder:{}", s(&seq)), format!("folder:{}", s(&flat)));
    let out = dir.join("r");
    ok(&["eval", "-t", "iclk/ssd", "-t", "esm/ssd", "-d", &d1, "-d", &d2, "--out", s(&out), "-q"]);
    // The textureless sequence is reported as such, not as a silent miss.
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert_eq!(header[0], "tracker", "a plain CSV: the header comes first");
    let col = header.iter().position(|h| *h == "not_initialised").expect("a not_initialised column");
    let flat_rows: Vec<&str> = csv.lines().filter(|l| l.contains(",flat,")).collect();
    assert_eq!(flat_rows.len(), 2);
    assert!(flat_rows.iter().all(|r| r.split(',').nth(col).unwrap().parse::<usize>().unwrap() > 0), "{csv}");
    let summary = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(summary.contains("could not be initialised") && summary.contains("on `flat`"), "{summary}");
    // Another plan into the same folder is refused; --force clears the old results first.
    let e = fails(&["eval", "-t", "iclk/ssd", "-d", &d1, "--out", s(&out), "-q"], 1, &["another plan", "--force"]);
    assert!(e.contains("trackers 2 vs 1"), "{e}");
    ok(&["eval", "-t", "iclk/ssd", "-d", &d1, "--out", s(&out), "-q", "--force"]);
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    let summary = std::fs::read_to_string(out.join("report/summary.md")).unwrap();
    assert!(!summary.contains("esm/ssd") && !summary.contains("flat"), "the old pairs are gone: {summary}");
    // The same plan resumes.
    let o = ok(&["eval", "-t", "iclk/ssd", "-d", &d1, "--out", s(&out), "-q"]);
    assert!(o.contains("1 resumed"), "{o}");
    // More shards than pairs: the empty shard is a valid, empty results folder that merge takes.
    let shards: Vec<PathBuf> = (1..=3).map(|k| dir.join(format!("shard{k}"))).collect();
    for (k, sh) in shards.iter().enumerate() {
        let o = ok(&["eval", "-t", "iclk/ssd", "-t", "esm/ssd", "-d", &d1, "--shard", &format!("{}/3", k + 1)]
            .into_iter()
            .chain(["--out", s(sh), "-q"])
            .collect::<Vec<_>>());
        if k == 0 {
            assert!(o.contains("no pairs"), "{o}");
            assert_eq!(std::fs::read_to_string(sh.join("results.csv")).unwrap().lines().count(), 1);
        }
    }
    let merged = dir.join("merged");
    let o = ok(&["eval", "merge", s(&merged), s(&shards[0]), s(&shards[1]), s(&shards[2])]);
    assert!(o.contains("merged 2 pairs"), "{o}");
    fails(&["eval", "merge", s(&shards[1]), s(&shards[1]), s(&shards[2])], 1, &["a shard"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_shard_makes_only_the_synthetic_sequences_its_pairs_need() {
    let dir = temp("shardsynth");
    let data = dir.join("data");
    let mut args = vec!["eval", "-t", "iclk/ssd", "--synthetic", "clean", "--images"];
    let img = fixture("chelsea.png");
    args.extend([img.as_str(), "--sigmas", "1-4", "--frames", "3", "--data", s(&data), "-q", "--no-report"]);
    let out = dir.join("shard1");
    let a: Vec<&str> = args.iter().copied().chain(["--shard", "1/4", "--out", s(&out)]).collect();
    ok(&a);
    let made: Vec<String> = std::fs::read_dir(data.join("synthetic-clean"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".txt"))
        .collect();
    assert_eq!(made, vec!["chelsea_s01.txt".to_string()], "one of the four sequences");
    // The other shards make the rest; merged, the run is whole.
    let mut shards = vec![out];
    for k in 2..=4 {
        let o = dir.join(format!("shard{k}"));
        let shard = format!("{k}/4");
        let a: Vec<&str> = args.iter().copied().chain(["--shard", shard.as_str(), "--out", s(&o)]).collect();
        ok(&a);
        shards.push(o);
    }
    let merged = dir.join("merged");
    let mut m = vec!["eval".to_string(), "merge".into(), s(&merged).into(), "--no-report".into()];
    m.extend(shards.iter().map(|p| s(p).to_string()));
    let o = ok(&m.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.contains("merged 4 pairs"), "{o}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `(x, y, text)` of the `<text>` elements of an SVG with the given anchor.
fn svg_texts(svg: &str, anchor: &str) -> Vec<(i64, i64, String)> {
    let attr = |el: &str, name: &str| -> i64 {
        let k = el.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
        el[k..].split('"').next().unwrap().parse::<f64>().unwrap() as i64
    };
    svg.split("<text")
        .skip(1)
        .filter(|t| t.contains(&format!("text-anchor=\"{anchor}\"")))
        .map(|t| {
            let (head, rest) = t.split_once('>').unwrap();
            (attr(head, "x"), attr(head, "y"), rest.split("</text>").next().unwrap().trim().to_string())
        })
        .collect()
}

#[test]
fn failure_bars_have_integer_ticks_and_no_empty_row() {
    let dir = temp("bars");
    let seq = synth(&dir, "seq", "4");
    let out = dir.join("r");
    let d = format!("folder:{}", s(&seq));
    ok(&["eval", "-t", "iclk/ssd", "-t", "esm/ssd", "-t", "fclk/ncc", "-d", &d, "--out", s(&out), "-q"]);
    let svg = std::fs::read_to_string(out.join("report/failures_seq.svg")).unwrap();
    // The x-axis labels: the middle-anchored texts on the most common baseline.
    let middle = svg_texts(&svg, "middle");
    let axis_y = middle.iter().map(|t| t.1).max_by_key(|y| middle.iter().filter(|t| t.1 == *y).count()).unwrap();
    let ticks: Vec<&str> = middle.iter().filter(|t| t.1 == axis_y).map(|t| t.2.as_str()).collect();
    assert!(ticks.len() >= 2, "{ticks:?}");
    for (i, t) in ticks.iter().enumerate() {
        assert!(t.parse::<u64>().is_ok(), "integer ticks: {ticks:?}");
        assert!(!ticks[..i].contains(t), "no repeated tick: {ticks:?}");
    }
    // One row per tracker: the bars tile the plot height, the top row included.
    let rects: Vec<(i64, i64)> = svg
        .split("<rect")
        .skip(1)
        .filter(|r| !r.contains("#FFFFFF"))
        .map(|r| {
            let num = |n: &str| {
                let k = r.find(&format!(" {n}=\"")).unwrap() + n.len() + 3;
                r[k..].split('"').next().unwrap().parse::<i64>().unwrap()
            };
            (num("y"), num("y") + num("height"))
        })
        .collect();
    assert_eq!(rects.len(), 3);
    let labels = svg_texts(&svg, "end");
    assert_eq!(labels.len(), 3, "one label per tracker: {labels:?}");
    let (top, bottom) = (rects.iter().map(|r| r.0).min().unwrap(), rects.iter().map(|r| r.1).max().unwrap());
    let row = (bottom - top) as f64 / 3.0;
    for l in &labels {
        let k = ((l.1 - top) as f64 / row).floor() as i64;
        assert!((0..3).contains(&k), "label {l:?} outside the rows {top}..{bottom}");
    }
    // The plot area (the y axis line) ends where the top bar does: no empty row above it.
    let axis_top = svg
        .split("points=\"")
        .skip(1)
        .filter_map(|p| {
            let pts: Vec<(i64, i64)> = p
                .split('"')
                .next()?
                .split_whitespace()
                .filter_map(|xy| {
                    let (x, y) = xy.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect();
            (pts.len() == 2 && pts[0].0 == pts[1].0 && (pts[0].1 - pts[1].1).abs() > 20).then(|| pts[0].1.min(pts[1].1))
        })
        .min()
        .unwrap();
    assert!((axis_top - top).abs() <= 1, "the top row is a bar's: axis top {axis_top}, top bar {top}");
    std::fs::remove_dir_all(&dir).ok();
}
