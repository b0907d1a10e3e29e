//! Video input: a video made (losslessly, with ffmpeg) from a synthetic PNG sequence is tracked
//! with the same results as its frames by `track` and `track-points`; without ffmpeg, a video
//! input is a clear error. The ffmpeg tests need the `ffmpeg` program (`.ci/run` installs it);
//! where it is missing they say so and pass, unless `CI` is set.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regtrack-video-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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
