//! Video input: a video made (losslessly, with ffmpeg) from a synthetic PNG sequence is tracked
//! with the same results as its frames by `track` and `track-points`; without ffmpeg, a video
//! input is a clear error; `eval` scores a video dataset (`folder:clip.mkv`) as its frames;
//! `--annotate OUT.mkv` / `OUT.mp4` writes the annotated frames as a video. The ffmpeg tests need the `ffmpeg` program (`.ci/run` installs it);
//! where it is missing they say so and pass, unless `CI` is set.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

mod common;
use common::*;

fn regtrack(args: &[&str], cwd: &Path, env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_regtrack"));
    c.args(args).current_dir(cwd);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run regtrack")
}

fn ok(o: Output) -> String {
    assert!(o.status.success(), "stderr: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).to_string()
}

/// Whether ffmpeg and ffprobe run; without them the test is skipped, except in CI.
fn have_ffmpeg() -> bool {
    let runs = |p: &str| Command::new(p).arg("-version").output().is_ok_and(|o| o.status.success());
    let have = runs("ffmpeg") && runs("ffprobe");
    if !have {
        assert!(std::env::var_os("CI").is_none(), "CI must have ffmpeg and ffprobe (.ci/run installs them)");
        eprintln!("skipped: ffmpeg / ffprobe not found (Debian: apt install ffmpeg)");
    }
    have
}

/// A synthetic PNG sequence and the same frames as a lossless gray video (FFV1 in Matroska).
fn sequence_and_video(dir: &Path) -> (PathBuf, PathBuf) {
    let seq = dir.join("seq");
    let src = format!("{}/../../fixtures/images/gravel.png", env!("CARGO_MANIFEST_DIR"));
    ok(regtrack(&["synth", &src, seq.to_str().unwrap(), "--sigma", "2", "--frames", "12", "--seed", "5"], dir, &[]));
    let video = dir.join("seq.mkv");
    let o = Command::new("ffmpeg")
        .args(["-v", "error", "-framerate", "25", "-i"])
        .arg(seq.join("frame%05d.png"))
        .args(["-c:v", "ffv1", "-pix_fmt", "gray"])
        .arg(&video)
        .output()
        .unwrap();
    assert!(o.status.success(), "ffmpeg: {}", String::from_utf8_lossy(&o.stderr));
    (seq, video)
}

/// The corner columns of a corners file (frame names differ: `frame00001.png` vs `frame00001`).
fn corners(path: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().skip(1).map(|l| l.split_whitespace().skip(1).collect::<Vec<_>>().join(" ")).collect()
}

#[test]
fn a_video_tracks_like_its_frames() {
    if !have_ffmpeg() {
        return;
    }
    let dir = temp("same");
    let (seq, video) = sequence_and_video(&dir);
    let gt = seq.join("groundtruth.txt");
    for config in ["esm/ncc/homography", "lmes"] {
        let mut outs = Vec::new();
        for (input, out) in [(&seq, "frames.txt"), (&video, "video.txt")] {
            let args = [
                "track",
                input.to_str().unwrap(),
                "--gt",
                gt.to_str().unwrap(),
                "--config",
                config,
                "--out",
                out,
                "-q",
            ];
            ok(regtrack(&args, &dir, &[]));
            outs.push(corners(&dir.join(out)));
        }
        assert_eq!(outs[0].len(), 12);
        assert_eq!(outs[0], outs[1], "{config}: the video's corners differ from the frames'");
    }
    // Points: the same tracks, frame names aside.
    let mut tracks = Vec::new();
    for (input, out) in [(&seq, "p1.txt"), (&video, "p2.txt")] {
        let args =
            ["track-points", input.to_str().unwrap(), "--detect", "200", "--redetect", "200", "--out", out, "-q"];
        ok(regtrack(&args, &dir, &[]));
        tracks.push(corners(&dir.join(out)));
    }
    assert!(tracks[0].len() > 12 * 150);
    assert_eq!(tracks[0], tracks[1]);
    // Annotated frames of a video are named frame00001.png, ...
    let ann = dir.join("ann");
    let args = ["track", video.to_str().unwrap(), "--gt", gt.to_str().unwrap(), "--out", "v.txt", "--annotate"];
    ok(regtrack(&[&args[..], &[ann.to_str().unwrap(), "-q"]].concat(), &dir, &[]));
    assert!(ann.join("frame00012.png").is_file());
}

#[test]
fn eval_scores_a_video_like_its_frames() {
    if !have_ffmpeg() {
        return;
    }
    let dir = temp("eval");
    let (seq, video) = sequence_and_video(&dir);
    // No ground truth beside the video yet: a clear error naming where it looked.
    let o = regtrack(
        &["eval", "-t", "esm/ncc", "--dataset", &format!("folder:{}", video.display()), "--out", "r0", "-q"],
        &dir,
        &[],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("no ground truth for the video") && err.contains("seq.txt"), "{err}");
    // The frames' ground truth (rows `frame00001.png`, ...) beside the video as `seq.txt`.
    std::fs::copy(seq.join("groundtruth.txt"), dir.join("seq.txt")).unwrap();
    let mut results = Vec::new();
    for (input, out) in [(&seq, "r1"), (&video, "r2")] {
        let dataset = format!("folder:{}", input.display());
        let args = ["eval", "-t", "esm/ncc/homography", "-t", "iclk/ssd", "-t", "lmes", "--dataset", &dataset];
        ok(regtrack(&[&args[..], &["--out", out, "-q"]].concat(), &dir, &[]));
        results.push(results_without_timing(&dir.join(out)));
    }
    assert_eq!(results[0]["pairs"].as_array().unwrap().len(), 3);
    assert_eq!(results[0], results[1], "the video scores differ from the frames'");
}

/// The frames of a video file as RGB bytes (decoded by the library's own reader).
fn video_frames(path: &Path) -> Vec<Vec<u8>> {
    let v = regtrack::io::video::Video::open(path).unwrap();
    (0..v.len())
        .map(|i| {
            let [r, g, b] = v.rgb(i).unwrap();
            (0..r.data().len()).flat_map(|k| [r.data()[k], g.data()[k], b.data()[k]].map(|x| x as u8)).collect()
        })
        .collect()
}

fn png_frames(dir: &Path, n: usize) -> Vec<Vec<u8>> {
    (1..=n).map(|i| image::open(dir.join(format!("frame{i:05}.png"))).unwrap().to_rgb8().into_raw()).collect()
}

#[test]
fn annotate_writes_a_video_with_the_frames_it_draws() {
    if !have_ffmpeg() {
        return;
    }
    let dir = temp("annotate");
    let (_, video) = sequence_and_video(&dir);
    let gt = dir.join("seq/groundtruth.txt");
    let (v, g) = (video.to_str().unwrap(), gt.to_str().unwrap());
    // Quads: the lossless video holds exactly the PNGs' pixels.
    ok(regtrack(&["track", v, "--gt", g, "--out", "a.txt", "--annotate", "ann", "-q"], &dir, &[]));
    let out =
        ok(regtrack(&["track", v, "--gt", g, "--out", "b.txt", "--annotate", "ann.mkv", "--json", "-q"], &dir, &[]));
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["annotated"]["video"].as_str().map(|p| p.ends_with("ann.mkv")), Some(true), "{out}");
    assert_eq!(j["annotated"]["frames"], 12);
    let (frames, pngs) = (video_frames(&dir.join("ann.mkv")), png_frames(&dir.join("ann"), 12));
    assert_eq!(frames.len(), 12);
    assert!(frames == pngs, "the FFV1 video differs from the PNG frames");
    // Points into H.264: as many frames, close to the PNGs (lossy).
    ok(regtrack(&["track-points", v, "--detect", "100", "--out", "p.txt", "--annotate", "pann", "-q"], &dir, &[]));
    let out = ok(regtrack(
        &["track-points", v, "--detect", "100", "--out", "q.txt", "--annotate", "pts.mp4", "--annotate-fps", "10"],
        &dir,
        &[],
    ));
    assert!(out.contains("annotated video:") && out.contains("12 frames"), "{out}");
    let (frames, pngs) = (video_frames(&dir.join("pts.mp4")), png_frames(&dir.join("pann"), 12));
    assert_eq!(frames.len(), 12);
    for (a, b) in frames.iter().zip(&pngs) {
        let mean = a.iter().zip(b).map(|(x, y)| (*x as f64 - *y as f64).abs()).sum::<f64>() / a.len() as f64;
        assert!(mean < 3.0, "H.264 frame off by {mean} levels on average");
    }
    // No temporary file is left beside the videos.
    let names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
    // A container it does not write, and no ffmpeg: errors before any tracking, naming the fix.
    let o = regtrack(&["track", v, "--gt", g, "--out", "c.txt", "--annotate", "x.avi"], &dir, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains(".mkv") && err.contains("folder takes PNG frames"), "{err}");
    let o = regtrack(
        &["track", v, "--gt", g, "--out", "c.txt", "--annotate", "x.mp4"],
        &dir,
        &[("REGTRACK_FFMPEG", "/nonexistent/ffmpeg")],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("apt install ffmpeg") && err.contains("folder for PNG frames"),
        "{err}"
    );
    assert!(!dir.join("c.txt").exists() && !dir.join("x.mp4").exists(), "nothing is written");
}

#[test]
fn video_errors_are_clear() {
    let dir = temp("errors");
    let fake = dir.join("clip.mp4");
    std::fs::write(&fake, b"not a video").unwrap();
    let args = ["track", fake.to_str().unwrap(), "--init", "1,1,20,1,20,20,1,20", "--out", "x.txt"];
    let o = regtrack(&args, &dir, &[("REGTRACK_FFPROBE", "/nonexistent/ffprobe")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("clip.mp4") && err.contains("needs the ffmpeg and ffprobe programs"), "{err}");
    assert!(err.contains("apt install ffmpeg") && !err.contains("panicked"), "{err}");
    // A file that is neither a folder nor a video.
    let txt = dir.join("notes.txt");
    std::fs::write(&txt, "x").unwrap();
    let o = regtrack(&["track", txt.to_str().unwrap(), "--init", "1,1,20,1,20,20,1,20", "--out", "x.txt"], &dir, &[]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("neither a folder of frames nor a video"));
    if have_ffmpeg() {
        let o = regtrack(&args, &dir, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("clip.mp4") && err.contains("ffprobe cannot read it"), "{err}");
    }
}
