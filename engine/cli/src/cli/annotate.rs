//! `--annotate DIR` of `track` and `track-points`: every frame of the sequence as a PNG with
//! what the tracker did drawn on it, so a user sees the result. Colours as in the demo's
//! preview: the tracker red, the ground truth green; a frame the tracker lost gets a red
//! border; new points (initial or re-detected) are blue, lost points yellow.
use std::collections::HashSet;
use std::path::{Path, PathBuf};

use glam::DVec2;
use regtrack::draw::{draw_border, draw_cross, draw_quad, to_rgb, write_png};
use regtrack::io::{check_output_dir, CornerRow, Input, Sequence};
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

/// Where the annotated frames go: a folder (made if missing), checked before any frame is read.
pub struct Annotation {
    dir: PathBuf,
}

impl Annotation {
    /// Checks `dir` as an output folder: not one of `inputs` (the sequence folder is one, so the
    /// frames never mix with the input), writable or creatable.
    pub fn new(dir: &Path, seq: &Sequence, inputs: &[Input<'_>]) -> Result<Self> {
        let mut all = inputs.to_vec();
        all.push(Input { what: "the sequence folder", path: seq.dir() });
        check_output_dir(dir, &all)?;
        Ok(Self { dir: dir.to_path_buf() })
    }

    /// The file of frame `i`: its name's stem with `.png` (its whole name when two frames share
    /// a stem).
    fn path(&self, seq: &Sequence, i: usize, unique_stems: bool) -> PathBuf {
        let name = seq.name(i);
        let stem = Path::new(&name).file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or(name.clone());
        self.dir.join(if unique_stems { stem } else { name } + ".png")
    }

    fn unique_stems(seq: &Sequence) -> bool {
        let mut seen = HashSet::new();
        (0..seq.len()).all(|i| seen.insert(Path::new(&seq.name(i)).file_stem().map(|s| s.to_os_string())))
    }

    fn create(&self) -> Result<()> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, e))
    }

    /// Writes every frame with the tracker's quad (`rows`) and the ground truth; returns the
    /// number written (a frame that cannot be read, skipped by `--skip-bad-frames`, is left out).
    pub fn quads(&self, seq: &Sequence, rows: &[CornerRow], gt: Option<&[Quad]>) -> Result<usize> {
        self.create()?;
        let unique = Self::unique_stems(seq);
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
            write_png(&self.path(seq, i, unique), &img)?;
            written += 1;
        }
        Ok(written)
    }

    /// Writes every frame with its points (`marks[i]` for frame `i`); returns the number written.
    pub fn points(&self, seq: &Sequence, marks: &[Vec<(DVec2, PointMark)>]) -> Result<usize> {
        self.create()?;
        let unique = Self::unique_stems(seq);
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
            write_png(&self.path(seq, i, unique), &img)?;
        }
        Ok(marks.len())
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

/// The annotated frames' folder and count in the JSON summary.
pub fn add_annotated(j: &mut serde_json::Value, annotated: Option<(&Path, usize)>) {
    if let Some((dir, n)) = annotated {
        j["annotated"] = serde_json::json!({"folder": dir.display().to_string(), "frames": n});
    }
}

/// The annotated frames' line of the text summary.
pub fn print_annotated(annotated: Option<(&Path, usize)>) {
    if let Some((dir, n)) = annotated {
        println!("annotated frames:     {n} PNGs in {}", dir.display());
    }
}
