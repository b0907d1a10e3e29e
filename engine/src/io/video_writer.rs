//! Video files written through the `ffmpeg` program found at run time (as [`super::video`]
//! reads them, so the build needs no system library): raw RGB frames go down a pipe, ffmpeg
//! encodes them into a temporary file beside the target, and [`VideoWriter::finish`] renames
//! it into place, so a video is either complete or absent. The container follows the
//! extension: `.mkv` / `.nut` hold lossless FFV1, `.mp4` / `.mov` / `.m4v` H.264 (libx264,
//! `yuv420p`, CRF 18, odd sizes padded by one pixel).
use std::ffi::OsString;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::thread::JoinHandle;

use super::video::program;
use crate::error::{Error, Result};

/// Extensions a video can be written with (case-insensitive).
pub const WRITE_EXTENSIONS: &[&str] = &["mkv", "nut", "mp4", "mov", "m4v"];

/// A video being written, frame by frame.
#[derive(Debug)]
pub struct VideoWriter {
    path: PathBuf,
    tmp: PathBuf,
    width: usize,
    height: usize,
    frames: usize,
    child: Option<Child>,
    stdin: Option<ChildStdin>,
    /// ffmpeg's messages, read by a thread so that the pipe never blocks.
    stderr: Option<JoinHandle<String>>,
}

/// The muxer and codec arguments for `path`'s extension.
fn format_of(path: &Path) -> Result<(&'static str, &'static [&'static str])> {
    let ext = path.extension().and_then(|x| x.to_str()).map(str::to_ascii_lowercase).unwrap_or_default();
    const FFV1: &[&str] = &["-c:v", "ffv1", "-pix_fmt", "bgr0"];
    const H264: &[&str] = &[
        "-vf",
        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        "-crf",
        "18",
        "-preset",
        "fast",
    ];
    Ok(match ext.as_str() {
        "mkv" => ("matroska", FFV1),
        "nut" => ("nut", FFV1),
        "mp4" | "m4v" => ("mp4", H264),
        "mov" => ("mov", H264),
        _ => {
            return Err(Error::Output {
                path: path.to_path_buf(),
                msg: format!(
                    "a video is written as one of .{} (a folder takes PNG frames)",
                    WRITE_EXTENSIONS.join(", .")
                ),
            })
        }
    })
}

impl VideoWriter {
    /// Checks, before any work, that a video can be written to `path`: its extension is one
    /// of [`WRITE_EXTENSIONS`] and ffmpeg runs.
    pub fn check(path: &Path) -> Result<()> {
        format_of(path)?;
        let ffmpeg = program("REGTRACK_FFMPEG", "ffmpeg");
        let runs = Command::new(&ffmpeg)
            .arg("-version")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        if runs {
            Ok(())
        } else {
            Err(Error::Output { path: path.to_path_buf(), msg: missing_ffmpeg(&ffmpeg, "it does not run") })
        }
    }

    /// Starts a `width` × `height` video at `fps` frames per second into `path` (written when
    /// [`Self::finish`] succeeds). Errors: an extension not in [`WRITE_EXTENSIONS`], a size
    /// below 2 × 2, a frame rate that is not positive, ffmpeg missing (the error says how to
    /// get it; `$REGTRACK_FFMPEG` names another program).
    pub fn create(path: &Path, width: usize, height: usize, fps: f64) -> Result<Self> {
        let (muxer, codec) = format_of(path)?;
        let bad = |msg: String| Error::Output { path: path.to_path_buf(), msg };
        if width < 2 || height < 2 {
            return Err(bad(format!("frames of {width}x{height}: a video needs at least 2x2")));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(bad(format!("{fps} frames per second")));
        }
        let name = path.file_name().ok_or_else(|| bad("not a file path".into()))?;
        let mut tmp_name = OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".{}.tmp", std::process::id()));
        let tmp = path.with_file_name(tmp_name);
        let ffmpeg = program("REGTRACK_FFMPEG", "ffmpeg");
        let mut cmd = Command::new(&ffmpeg);
        cmd.args(["-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &format!("{width}x{height}")]);
        cmd.args(["-r", &format!("{fps}"), "-i", "-"]).args(codec).args(["-f", muxer]).arg(&tmp);
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| bad(missing_ffmpeg(&ffmpeg, &e.to_string())))?;
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().map(|mut err| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = err.read_to_string(&mut s);
                s
            })
        });
        Ok(Self { path: path.to_path_buf(), tmp, width, height, frames: 0, child: Some(child), stdin, stderr })
    }

    /// Width and height.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Appends a frame: `width × height` RGB pixels, row by row (`3 · width · height` bytes).
    pub fn write_rgb(&mut self, rgb: &[u8]) -> Result<()> {
        if rgb.len() != 3 * self.width * self.height {
            return Err(Error::InvalidImage(format!(
                "a frame of {} bytes for a {}x{} RGB video ({} expected)",
                rgb.len(),
                self.width,
                self.height,
                3 * self.width * self.height
            )));
        }
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(Error::Output {
                path: self.path.clone(),
                msg: "the video was abandoned after an error".into(),
            });
        };
        if let Err(e) = stdin.write_all(rgb) {
            // ffmpeg stopped: its messages say why.
            return Err(self.failed(&format!("writing frame {}: {e}", self.frames + 1)));
        }
        self.frames += 1;
        Ok(())
    }

    /// Closes the video: waits for ffmpeg and moves the file into place; returns the number
    /// of frames written. On failure no file is left behind.
    pub fn finish(mut self) -> Result<usize> {
        drop(self.stdin.take());
        let status = self.child.take().expect("running").wait().map_err(|e| Error::io(&self.path, e))?;
        let messages = self.stderr.take().and_then(|t| t.join().ok()).unwrap_or_default();
        if !status.success() {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(Error::Output {
                path: self.path.clone(),
                msg: format!("ffmpeg failed ({status}): {}", messages.trim()),
            });
        }
        std::fs::rename(&self.tmp, &self.path).map_err(|e| {
            let _ = std::fs::remove_file(&self.tmp);
            Error::io(&self.path, e)
        })?;
        Ok(self.frames)
    }

    /// Stops ffmpeg after a failed write and turns its messages into the error.
    fn failed(&mut self, what: &str) -> Error {
        drop(self.stdin.take());
        if let Some(mut c) = self.child.take() {
            let _ = c.wait();
        }
        let messages = self.stderr.take().and_then(|t| t.join().ok()).unwrap_or_default();
        let _ = std::fs::remove_file(&self.tmp);
        Error::Output { path: self.path.clone(), msg: format!("ffmpeg stopped, {what}: {}", messages.trim()) }
    }
}

/// The message of a missing ffmpeg.
fn missing_ffmpeg(ffmpeg: &OsString, why: &str) -> String {
    format!(
        "writing a video needs the ffmpeg program (running {}: {why}); install it (Debian: apt install ffmpeg), \
         name it with REGTRACK_FFMPEG, or give a folder for PNG frames",
        ffmpeg.to_string_lossy()
    )
}

impl Drop for VideoWriter {
    /// An unfinished video (an error on the way) is abandoned: ffmpeg is stopped and the
    /// temporary file removed.
    fn drop(&mut self) {
        drop(self.stdin.take());
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}
