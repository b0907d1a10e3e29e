//! `--annotate OUT` of `track` and `track-points`: every frame of the sequence with what the
//! tracker did drawn on it, so a user sees the result: a PNG per frame in the folder `OUT`, or
//! one video when `OUT` has a video extension (`.mp4`, `.mkv`, ...; written by ffmpeg,
//! `io::video_writer`). Colours as in the demo's preview: the tracker red, the ground truth
//! green; a frame the tracker lost gets a red border; new points (initial or re-detected) are
//! blue, lost points yellow.
use std::collections::HashSet;
use std::path::{Path, PathBuf};

use glam::DVec2;
use image::RgbImage;
use regtrack::draw::{draw_border, draw_cross, draw_quad, to_rgb, write_png};
use regtrack::io::video::VIDEO_EXTENSIONS;
use regtrack::io::video_writer::VideoWriter;
use regtrack::io::{check_output_dir, check_output_file, CornerRow, Input, Sequence};
use regtrack::{Error, Quad, Result};

/// The tracker's colour.
const TRACKER: [u8; 3] = [255, 0, 0];
/// The ground truth's colour.
const TRUTH: [u8; 3] = [0, 220, 0];
/// Points that start in the frame (initial or re-detected).
const NEW: [u8; 3] = [60, 120, 255];
/// Points lost in the frame, at their last position.
const LOST: [u8; 3] = [255, 220, 0];

/// What a point is in one frame of `track-points`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointMark {
    /// Tracked into the frame.
    Tracked,
    /// Added in the frame (`initial`, `detected`).
    New,
    /// Lost in the frame.
    Lost,
}

/// Where the annotated frames go, checked before any frame is read: a folder of PNGs (made if
/// missing) or a video file.
pub struct Annotation {
    path: PathBuf,
    video: bool,
    fps: f64,
}

/// What was written.
pub struct Annotated {
    /// The folder or the video.
    pub path: PathBuf,
    /// Frames written.
    pub frames: usize,
    /// Whether `path` is a video.
    pub video: bool,
}

/// The frames on their way out.
enum Sink {
    Folder { unique_stems: bool },
    Video(VideoWriter),
}

impl Annotation {
    /// Checks `path` as the output: not one of `inputs` nor the sequence folder (so the frames
    /// never mix with the input); a folder that is writable or creatable, or, with a video
    /// extension, a video file (a supported container and ffmpeg present) at `fps` frames per
    /// second.
    pub fn new(path: &Path, fps: f64, seq: &Sequence, inputs: &[Input<'_>]) -> Result<Self> {
        let mut all = inputs.to_vec();
        all.push(Input { what: "the sequence folder", path: seq.dir() });
        let ext = path.extension().and_then(|x| x.to_str()).map(str::to_ascii_lowercase);
        let video = ext.is_some_and(|x| VIDEO_EXTENSIONS.contains(&x.as_str()));
        if video {
            check_output_file(path, &all)?;
            VideoWriter::check(path)?;
            if !(fps.is_finite() && fps > 0.0) {
                return Err(Error::Config(format!("--annotate-fps {fps}: a positive frame rate")));
            }
        } else {
            check_output_dir(path, &all)?;
        }
        Ok(Self { path: path.to_path_buf(), video, fps })
    }

    fn sink(&self, seq: &Sequence) -> Result<Sink> {
        if self.video {
            let (w, h) = seq.first_size()?;
            Ok(Sink::Video(VideoWriter::create(&self.path, w, h, self.fps)?))
        } else {
            std::fs::create_dir_all(&self.path).map_err(|e| Error::io(&self.path, e))?;
            Ok(Sink::Folder { unique_stems: Self::unique_stems(seq) })
        }
    }

    fn emit(&self, sink: &mut Sink, seq: &Sequence, i: usize, img: &RgbImage) -> Result<()> {
        match sink {
            Sink::Folder { unique_stems } => write_png(&self.path(seq, i, *unique_stems), img),
            Sink::Video(v) => v.write_rgb(img.as_raw()),
        }
    }

    fn done(&self, sink: Sink, frames: usize) -> Result<Annotated> {
        let frames = match sink {
            Sink::Folder { .. } => frames,
            Sink::Video(v) => v.finish()?,
        };
        Ok(Annotated { path: self.path.clone(), frames, video: self.video })
    }

    /// The file of frame `i`: its name's stem with `.png` (its whole name when two frames share
    /// a stem).
    fn path(&self, seq: &Sequence, i: usize, unique_stems: bool) -> PathBuf {
        let name = seq.name(i);
        let stem = Path::new(&name).file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or(name.clone());
        self.path.join(if unique_stems { stem } else { name } + ".png")
    }

    fn unique_stems(seq: &Sequence) -> bool {
        let mut seen = HashSet::new();
        (0..seq.len()).all(|i| seen.insert(Path::new(&seq.name(i)).file_stem().map(|s| s.to_os_string())))
    }

    /// Writes every frame with the tracker's quad (`rows`) and the ground truth. A frame that
    /// cannot be read (skipped by `--skip-bad-frames`) is left out.
    pub fn quads(&self, seq: &Sequence, rows: &[CornerRow], gt: Option<&[Quad]>) -> Result<Annotated> {
        let mut sink = self.sink(seq)?;
        let mut written = 0;
        for (i, row) in rows.iter().enumerate() {
            let Ok(frame) = seq.load(i) else { continue };
            let mut img = to_rgb(&frame);
            if let Some(g) = gt.and_then(|g| g.get(i)) {
                draw_quad(&mut img, g, TRUTH);
            }
            match &row.corners {
                Some(q) => draw_quad(&mut img, q, TRACKER),
                None => draw_border(&mut img, 3, TRACKER),
            }
            self.emit(&mut sink, seq, i, &img)?;
            written += 1;
        }
        self.done(sink, written)
    }

    /// Writes every frame with its points (`marks[i]` for frame `i`).
    pub fn points(&self, seq: &Sequence, marks: &[Vec<(DVec2, PointMark)>]) -> Result<Annotated> {
        let mut sink = self.sink(seq)?;
        for (i, frame_marks) in marks.iter().enumerate() {
            let mut img = to_rgb(&seq.load(i)?);
            for &(p, m) in frame_marks {
                let color = match m {
                    PointMark::Tracked => TRACKER,
                    PointMark::New => NEW,
                    PointMark::Lost => LOST,
                };
                draw_cross(&mut img, p, 3.0, color);
            }
            self.emit(&mut sink, seq, i, &img)?;
        }
        self.done(sink, marks.len())
    }
}

/// The annotated output in the JSON summary: `{"folder": ..., "frames": n}` or
/// `{"video": ..., "frames": n}`.
pub fn add_annotated(j: &mut serde_json::Value, annotated: Option<&Annotated>) {
    if let Some(a) = annotated {
        let key = if a.video { "video" } else { "folder" };
        j["annotated"] = serde_json::json!({key: a.path.display().to_string(), "frames": a.frames});
    }
}

/// The annotated output's line of the text summary.
pub fn print_annotated(annotated: Option<&Annotated>) {
    if let Some(a) = annotated {
        if a.video {
            println!("annotated video:      {} frames in {}", a.frames, a.path.display());
        } else {
            println!("annotated frames:     {} PNGs in {}", a.frames, a.path.display());
        }
    }
}
