//! Video files as sequences, decoded by the `ffmpeg` program found at run time (so the default
//! build needs no system library): `ffprobe` reads the size and counts the frames once, and
//! one `ffmpeg` process per pixel format streams raw frames (`-f rawvideo -pix_fmt gray` or
//! `rgb24`) through a pipe. Frames are read in order; asking for an earlier frame starts the
//! decoder again from the beginning. `$REGTRACK_FFMPEG` and `$REGTRACK_FFPROBE` name the
//! programs when they are not `ffmpeg` and `ffprobe` on the `PATH`.
use std::ffi::OsString;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::Mutex;

use crate::error::{Error, Result};
use crate::image::Plane;

/// File extensions opened as videos (case-insensitive).
pub const VIDEO_EXTENSIONS: &[&str] =
    &["mp4", "m4v", "mkv", "avi", "mov", "webm", "mpg", "mpeg", "ts", "y4m", "ogv", "flv", "wmv", "nut"];

/// Whether `path` names a video file by its extension (one of [`VIDEO_EXTENSIONS`]) and is a
/// file.
pub fn is_video_file(path: &Path) -> bool {
    path.extension()
        .and_then(|x| x.to_str())
        .is_some_and(|x| VIDEO_EXTENSIONS.contains(&x.to_ascii_lowercase().as_str()))
        && path.is_file()
}

/// The program `name` (`ffmpeg`, `ffprobe`), or the one `$var` names.
pub(crate) fn program(var: &str, name: &str) -> OsString {
    std::env::var_os(var).unwrap_or_else(|| name.into())
}

/// Runs a video program, or explains that video input needs it.
fn spawn(cmd: &mut Command, path: &Path, what: &OsString) -> Result<Child> {
    cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().map_err(|e| Error::Sequence {
        path: path.to_path_buf(),
        msg: format!(
            "video input needs the ffmpeg and ffprobe programs (running {}: {e}); install them (Debian: apt install ffmpeg) \
             or name them with REGTRACK_FFMPEG and REGTRACK_FFPROBE",
            what.to_string_lossy()
        ),
    })
}

/// A video file read as gray or RGB frames. A clone has decoders of its own (started on its
/// first read), so clones read their frames independently.
#[derive(Debug)]
pub struct Video {
    path: PathBuf,
    width: usize,
    height: usize,
    frames: usize,
    gray: Mutex<Decoder>,
    rgb: Mutex<Decoder>,
}

/// One streaming `ffmpeg` process and where it is in the video.
#[derive(Debug)]
struct Decoder {
    pix_fmt: &'static str,
    channels: usize,
    process: Option<(Child, ChildStdout)>,
    /// The index of the frame the pipe delivers next.
    next: usize,
    /// The last frame read: its index and bytes.
    last: Option<(usize, Vec<u8>)>,
}

impl Drop for Decoder {
    fn drop(&mut self) {
        if let Some((mut c, _)) = self.process.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Clone for Video {
    fn clone(&self) -> Self {
        Self::with_decoders(self.path.clone(), self.width, self.height, self.frames)
    }
}

impl Video {
    /// Opens `path`: its first video stream's size and frame count (ffprobe counts the
    /// packets, without decoding). Errors: the programs are missing, the file has no video
    /// stream, or it has no frames.
    pub fn open(path: &Path) -> Result<Self> {
        let probe = program("REGTRACK_FFPROBE", "ffprobe");
        let mut cmd = Command::new(&probe);
        cmd.args(["-v", "error", "-select_streams", "v:0", "-count_packets"]);
        cmd.args(["-show_entries", "stream=width,height,nb_read_packets", "-of", "csv=p=0"]).arg(path);
        let out = spawn(&mut cmd, path, &probe)?.wait_with_output().map_err(|e| Error::io(path, e))?;
        let bad = |msg: String| Error::Sequence { path: path.to_path_buf(), msg };
        let text = String::from_utf8_lossy(&out.stdout);
        if !out.status.success() {
            return Err(bad(format!("ffprobe cannot read it: {}", String::from_utf8_lossy(&out.stderr).trim())));
        }
        let fields: Vec<usize> = text
            .trim()
            .split(',')
            .map(|f| f.trim().parse())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| bad(format!("no video stream (ffprobe said '{}')", text.trim())))?;
        let [width, height, frames] = fields[..] else {
            return Err(bad(format!("no video stream (ffprobe said '{}')", text.trim())));
        };
        if frames == 0 || width < 2 || height < 2 {
            return Err(bad(format!("{frames} frames of {width}x{height}: nothing to track")));
        }
        Ok(Self::with_decoders(path.to_path_buf(), width, height, frames))
    }

    fn with_decoders(path: PathBuf, width: usize, height: usize, frames: usize) -> Self {
        let decoder = |pix_fmt, channels| Mutex::new(Decoder { pix_fmt, channels, process: None, next: 0, last: None });
        Self { path, width, height, frames, gray: decoder("gray", 1), rgb: decoder("rgb24", 3) }
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames
    }

    /// Always false (an open video has at least one frame).
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// Width and height.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Frame `i` as a gray plane (ffmpeg's `gray` conversion).
    pub fn gray(&self, i: usize) -> Result<Plane> {
        let bytes = self.read(&self.gray, i)?;
        Plane::new(self.width, self.height, bytes.iter().map(|&b| f32::from(b)).collect())
    }

    /// Frame `i` as red, green and blue planes.
    pub fn rgb(&self, i: usize) -> Result<[Plane; 3]> {
        let bytes = self.read(&self.rgb, i)?;
        let plane =
            |c: usize| Plane::new(self.width, self.height, bytes.chunks_exact(3).map(|px| f32::from(px[c])).collect());
        Ok([plane(0)?, plane(1)?, plane(2)?])
    }

    /// The bytes of frame `i` in `decoder`'s format: from the last frame read, the pipe, or a
    /// decoder started again when `i` is behind it.
    fn read(&self, decoder: &Mutex<Decoder>, i: usize) -> Result<Vec<u8>> {
        let mut d = decoder.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((j, bytes)) = &d.last {
            if *j == i {
                return Ok(bytes.clone());
            }
        }
        if i < d.next || d.process.is_none() {
            d.process = None;
            let ffmpeg = program("REGTRACK_FFMPEG", "ffmpeg");
            let mut cmd = Command::new(&ffmpeg);
            cmd.args(["-v", "error", "-nostdin", "-i"]).arg(&self.path);
            cmd.args(["-map", "0:v:0", "-f", "rawvideo", "-pix_fmt", d.pix_fmt, "-"]);
            let mut child = spawn(&mut cmd, &self.path, &ffmpeg)?;
            let out = child.stdout.take().expect("piped stdout");
            // ffmpeg's messages go to a pipe nobody reads: drain it so it never blocks.
            if let Some(mut err) = child.stderr.take() {
                std::thread::spawn(move || std::io::copy(&mut err, &mut std::io::sink()));
            }
            d.process = Some((child, out));
            d.next = 0;
        }
        let mut buf = vec![0u8; self.width * self.height * d.channels];
        while d.next <= i {
            let (_, out) = d.process.as_mut().expect("started above");
            if let Err(e) = out.read_exact(&mut buf) {
                d.process = None;
                return Err(Error::Decode {
                    path: self.path.clone(),
                    msg: format!("frame {} of {} could not be decoded ({e})", d.next + 1, self.frames),
                });
            }
            d.next += 1;
        }
        d.last = Some((i, buf.clone()));
        Ok(buf)
    }

    /// The video file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
