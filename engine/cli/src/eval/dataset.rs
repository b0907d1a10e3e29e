//! Dataset loaders with strict validation (`evaluation.md` §1.2). Three layouts:
//!
//! * **MTF** (`mtf:ROOT/DATASET`): `ROOT/DATASET/SEQ/frame%05d.jpg` and `ROOT/DATASET/SEQ.txt`
//!   in the MTF corners format, one row per frame, naming the frames in order. The datasets of
//!   the thesis (TMT, UCSB, LinTrack, PAMI) come this way. A folder that also holds a
//!   `benchmark.json` is a synthetic benchmark made by [`super::synthetic`] and is scored with
//!   the reset-to-init protocol.
//! * **POT** (`pot:ROOT`): `ROOT/annotation/SEQ_gt_points.txt` (or `annotation/annotation/`),
//!   one row of 8 numbers `x1 y1 … x4 y4` (UL, UR, LR, LL) per frame; an all-zero row, or a
//!   non-zero entry of the optional `SEQ_flag.txt`, marks a frame without ground truth. The
//!   frames are in `ROOT/SEQ/` or `ROOT/Vxx/SEQ/` (POT-210's folders per object).
//! * **Folder** (`folder:SEQ_DIR`): one folder of frames with `groundtruth.txt` in the MTF
//!   format beside them (what `regtrack synth` writes), or a video file (`folder:clip.mp4`,
//!   decoded by ffmpeg, `regtrack_core::io::video`) with its ground truth in `clip.txt` beside
//!   it (or `groundtruth.txt` in its folder); the rows name the frames `frame00001`, ... (any
//!   extension: the rows of the frames the video was made from fit).
//!
//! Every malformed file is an error naming the file and line: a row with the wrong number of
//! values or a non-numeric value, a row for a frame that is not there, too few or too many
//! rows, an empty file.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::geometry::Quad;
use crate::io::{read_corners_numbered, Sequence};

/// How a sequence is scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProtocolKind {
    /// Real data: the success-rate runs from 10 evenly spaced starting frames, and the
    /// re-initialisation test from frame 0.
    Subsequences,
    /// Synthetic data: every frame from the initial box.
    ResetToInit,
}

/// A sequence to evaluate on.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalSequence {
    /// The dataset's name (its folder name).
    pub dataset: String,
    /// The sequence's name, unique within its dataset.
    pub name: String,
    /// The frame files, in order (for a video, the video file once per frame).
    pub frames: Vec<PathBuf>,
    /// The video file the frames are decoded from; `None` for image files.
    pub video: Option<PathBuf>,
    /// Ground truth per frame (`None`: not annotated).
    pub ground_truth: Vec<Option<Quad>>,
    /// The synthetic benchmark's warp σ, px.
    pub sigma: Option<f64>,
    /// How it is scored.
    pub protocol: ProtocolKind,
}

/// The dataset layouts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// `ROOT/DATASET/SEQ/frame%05d.jpg` + `ROOT/DATASET/SEQ.txt`.
    Mtf,
    /// POT-210 / POT-280.
    Pot,
    /// One folder of frames with `groundtruth.txt`.
    Folder,
}

/// Parses a `LAYOUT:PATH` argument (`mtf:`, `synthetic:` (an MTF-layout benchmark), `pot:`,
/// `folder:`).
pub fn parse_dataset_arg(arg: &str) -> Result<(Layout, PathBuf)> {
    let (layout, path) = arg.split_once(':').ok_or_else(|| {
        Error::Config(format!("dataset '{arg}': expected LAYOUT:PATH with LAYOUT one of mtf, synthetic, pot, folder"))
    })?;
    let layout = match layout.to_ascii_lowercase().as_str() {
        "mtf" | "synthetic" => Layout::Mtf,
        "pot" => Layout::Pot,
        "folder" => Layout::Folder,
        other => {
            return Err(Error::Config(format!(
                "dataset '{arg}': unknown layout '{other}' (expected mtf, synthetic, pot or folder)"
            )))
        }
    };
    Ok((layout, PathBuf::from(path)))
}

/// Loads and validates every sequence of a dataset.
pub fn load_dataset(layout: Layout, path: &Path) -> Result<Vec<EvalSequence>> {
    let seqs = match layout {
        Layout::Mtf => load_mtf(path)?,
        Layout::Pot => load_pot(path)?,
        Layout::Folder => vec![load_folder(path)?],
    };
    if seqs.is_empty() {
        return Err(Error::Sequence { path: path.into(), msg: "no sequences found in this dataset".into() });
    }
    Ok(seqs)
}

fn folder_name(p: &Path) -> String {
    let p = p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "dataset".into())
}

fn parse_err(path: &Path, line: usize, msg: impl Into<String>) -> Error {
    Error::Parse { path: path.into(), line, msg: msg.into() }
}

/// Reads an MTF-format ground-truth file for the frames of `seq` and checks that its rows name
/// those frames, in order, one each.
pub fn read_mtf_ground_truth(gt: &Path, seq: &Sequence) -> Result<Vec<Option<Quad>>> {
    let rows = read_corners_numbered(gt, false)?;
    if rows.is_empty() {
        return Err(parse_err(gt, 1, "empty ground truth: no rows"));
    }
    for (i, (line, row)) in rows.iter().enumerate() {
        if i >= seq.len() {
            return Err(parse_err(
                gt,
                *line,
                format!("row for '{}', but {} has only {} frames", row.frame, seq.dir().display(), seq.len()),
            ));
        }
        let name = seq.name(i);
        // A video's frames are `frame00001`, ...: a row may name them with an extension.
        let same =
            row.frame == name || (seq.is_video() && Path::new(&row.frame).file_stem().is_some_and(|s| *s == *name));
        if !same {
            let msg = if seq.dir().join(&row.frame).is_file() {
                format!("row {} is for '{}', expected '{name}' (rows follow the frames in order)", i + 1, row.frame)
            } else {
                format!("missing frame: '{}' is not in {}", row.frame, seq.dir().display())
            };
            return Err(parse_err(gt, *line, msg));
        }
    }
    if rows.len() < seq.len() {
        let last = rows.last().map_or(1, |(l, _)| l + 1);
        return Err(parse_err(
            gt,
            last,
            format!(
                "{} ground-truth rows for {} frames: '{}' and later frames have none",
                rows.len(),
                seq.len(),
                seq.name(rows.len())
            ),
        ));
    }
    Ok(rows.into_iter().map(|(_, r)| r.corners).collect())
}

fn frame_paths(seq: &Sequence) -> Vec<PathBuf> {
    (0..seq.len()).map(|i| seq.path(i).to_path_buf()).collect()
}

/// The sequences of a synthetic benchmark folder `root` (see [`super::synthetic`]) in the
/// order [`load_dataset`] gives them, with only those `wanted` loaded: the others (not made,
/// because no pair of this shard needs them) have no frames and are never evaluated.
pub fn load_synthetic_subset(
    root: &Path,
    manifest: &super::synthetic::BenchmarkManifest,
    wanted: &dyn Fn(&str) -> bool,
) -> Result<Vec<EvalSequence>> {
    let dataset = folder_name(root);
    let mut entries: Vec<&super::synthetic::ManifestSequence> = manifest.sequences.iter().collect();
    entries.sort_by(|a, b| a.name.cmp(&b.name));
    entries
        .into_iter()
        .map(|e| {
            let (frames, ground_truth) = if wanted(&e.name) {
                let seq = Sequence::open(root.join(&e.name))?;
                (frame_paths(&seq), read_mtf_ground_truth(&root.join(format!("{}.txt", e.name)), &seq)?)
            } else {
                (Vec::new(), Vec::new())
            };
            Ok(EvalSequence {
                dataset: dataset.clone(),
                name: e.name.clone(),
                frames,
                video: None,
                ground_truth,
                sigma: Some(e.sigma),
                protocol: ProtocolKind::ResetToInit,
            })
        })
        .collect()
}

fn load_mtf(root: &Path) -> Result<Vec<EvalSequence>> {
    let dataset = folder_name(root);
    let manifest = super::synthetic::read_manifest(root)?;
    let entries = std::fs::read_dir(root).map_err(|e| Error::io(root, e))?;
    let mut names = Vec::new();
    for e in entries {
        let p = e.map_err(|e| Error::io(root, e))?.path();
        // A sequence is a `SEQ.txt` with a `SEQ/` folder beside it (MTF also keeps
        // `n_frames.txt` and the like in the dataset folder).
        if p.extension().is_some_and(|x| x == "txt") && p.with_extension("").is_dir() {
            names.push(p.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        }
    }
    names.sort();
    let sigmas: BTreeMap<String, f64> =
        manifest.as_ref().map(|m| m.sequences.iter().map(|s| (s.name.clone(), s.sigma)).collect()).unwrap_or_default();
    let mut out = Vec::with_capacity(names.len());
    for name in names {
        let seq = Sequence::open(root.join(&name))?;
        let gt = read_mtf_ground_truth(&root.join(format!("{name}.txt")), &seq)?;
        let sigma = sigmas.get(&name).copied();
        if manifest.is_some() && sigma.is_none() {
            return Err(Error::Sequence {
                path: root.join("benchmark.json"),
                msg: format!("sequence '{name}' is not in the benchmark's manifest"),
            });
        }
        out.push(EvalSequence {
            dataset: dataset.clone(),
            name,
            frames: frame_paths(&seq),
            video: None,
            ground_truth: gt,
            sigma,
            protocol: if manifest.is_some() { ProtocolKind::ResetToInit } else { ProtocolKind::Subsequences },
        });
    }
    if let Some(m) = &manifest {
        if out.len() != m.sequences.len() {
            return Err(Error::Sequence {
                path: root.join("benchmark.json"),
                msg: format!(
                    "the manifest lists {} sequences, the folder holds {} (an unfinished generation? run it again)",
                    m.sequences.len(),
                    out.len()
                ),
            });
        }
    }
    Ok(out)
}

fn load_folder(dir: &Path) -> Result<EvalSequence> {
    let seq = Sequence::open(dir)?;
    let (gt_path, name) = if seq.is_video() {
        let beside = dir.with_extension("txt");
        let folder = dir.parent().unwrap_or(Path::new(".")).join("groundtruth.txt");
        let gt = [beside.clone(), folder.clone()].into_iter().find(|p| p.is_file()).ok_or_else(|| Error::Sequence {
            path: dir.to_path_buf(),
            msg: format!("no ground truth for the video (looked for {} and {})", beside.display(), folder.display()),
        })?;
        (gt, dir.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "video".into()))
    } else {
        (dir.join("groundtruth.txt"), folder_name(dir))
    };
    let gt = read_mtf_ground_truth(&gt_path, &seq)?;
    Ok(EvalSequence {
        dataset: name.clone(),
        name,
        frames: frame_paths(&seq),
        video: seq.is_video().then(|| dir.to_path_buf()),
        ground_truth: gt,
        sigma: None,
        protocol: ProtocolKind::Subsequences,
    })
}

/// Parses POT's `SEQ_gt_points.txt`: one row of 8 numbers per frame, all zeros for a frame
/// without ground truth. An error is `(1-based line, message)`.
pub fn parse_pot_points(text: &str) -> std::result::Result<Vec<Option<Quad>>, (usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t: Vec<&str> = line.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()).collect();
        if t.is_empty() {
            continue;
        }
        if t.len() != 8 {
            return Err((i + 1, format!("expected 8 values (x1 y1 x2 y2 x3 y3 x4 y4), found {}", t.len())));
        }
        let mut v = [0.0; 8];
        for (k, tok) in t.iter().enumerate() {
            let x: f64 = tok.parse().map_err(|_| (i + 1, format!("value {}: '{tok}' is not a number", k + 1)))?;
            if !x.is_finite() {
                return Err((i + 1, format!("value {}: '{tok}' is not finite", k + 1)));
            }
            v[k] = x;
        }
        out.push((v != [0.0; 8]).then(|| Quad::from_flat(v)));
    }
    if out.is_empty() {
        return Err((1, "empty ground truth: no rows".into()));
    }
    Ok(out)
}

fn load_pot(root: &Path) -> Result<Vec<EvalSequence>> {
    let dataset = folder_name(root);
    let ann = [root.join("annotation").join("annotation"), root.join("annotation")]
        .into_iter()
        .find(|p| p.is_dir())
        .ok_or_else(|| Error::Sequence { path: root.into(), msg: "no annotation/ folder (POT layout)".into() })?;
    let entries = std::fs::read_dir(&ann).map_err(|e| Error::io(&ann, e))?;
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    for e in entries {
        let p = e.map_err(|e| Error::io(&ann, e))?.path();
        let fname = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if let Some(seq) = fname.strip_suffix("_gt_points.txt") {
            files.push((seq.to_string(), p));
        }
    }
    files.sort();
    let mut out = Vec::with_capacity(files.len());
    for (name, gt_path) in files {
        let group = name.split('_').next().unwrap_or(&name).to_string();
        let dir =
            [root.join(&name), root.join(&group).join(&name)].into_iter().find(|p| p.is_dir()).ok_or_else(|| {
                Error::Sequence {
                    path: gt_path.clone(),
                    msg: format!("no frames folder for '{name}' (looked for {name}/ and {group}/{name}/)"),
                }
            })?;
        let seq = Sequence::open(&dir)?;
        let text = crate::io::read_text(&gt_path)?;
        let mut gt = parse_pot_points(&text).map_err(|(l, m)| parse_err(&gt_path, l, m))?;
        let data_lines: Vec<usize> =
            text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()).map(|(i, _)| i + 1).collect();
        if gt.len() != seq.len() {
            let line =
                if gt.len() > seq.len() { data_lines[seq.len()] } else { data_lines.last().map_or(1, |l| l + 1) };
            return Err(parse_err(
                &gt_path,
                line,
                format!("{} ground-truth rows for {} frames in {}", gt.len(), seq.len(), dir.display()),
            ));
        }
        let flag_path = ann.join(format!("{name}_flag.txt"));
        if flag_path.is_file() {
            let text = crate::io::read_text(&flag_path)?;
            let mut n = 0;
            for (i, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
                let flag: i64 = line
                    .trim()
                    .parse()
                    .map_err(|_| parse_err(&flag_path, i + 1, format!("'{}' is not an integer flag", line.trim())))?;
                if n >= gt.len() {
                    return Err(parse_err(&flag_path, i + 1, format!("more flags than the {} frames", gt.len())));
                }
                if flag != 0 {
                    gt[n] = None;
                }
                n += 1;
            }
            if n != gt.len() {
                return Err(parse_err(
                    &flag_path,
                    text.lines().count() + 1,
                    format!("{n} flags for {} frames", gt.len()),
                ));
            }
        }
        out.push(EvalSequence {
            dataset: dataset.clone(),
            name,
            frames: frame_paths(&seq),
            video: None,
            ground_truth: gt,
            sigma: None,
            protocol: ProtocolKind::Subsequences,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fixtures() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/datasets")
    }

    /// A fresh copy of a fixture folder (so that a test can break it).
    fn copy_of(rel: &str, tag: &str) -> PathBuf {
        let dst = std::env::temp_dir().join(format!("regtrack-ds-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dst);
        let mut stack = vec![(fixtures().join(rel), dst.clone())];
        while let Some((s, d)) = stack.pop() {
            std::fs::create_dir_all(&d).unwrap();
            for e in std::fs::read_dir(&s).unwrap() {
                let p = e.unwrap().path();
                let t = d.join(p.file_name().unwrap());
                if p.is_dir() {
                    stack.push((p, t));
                } else {
                    std::fs::copy(&p, &t).unwrap();
                }
            }
        }
        dst
    }

    fn error_of(layout: Layout, dir: &Path) -> (PathBuf, usize, String) {
        match load_dataset(layout, dir).unwrap_err() {
            Error::Parse { path, line, msg } => (path, line, msg),
            e => panic!("expected a file:line error, got {e}"),
        }
    }

    #[test]
    fn the_fixture_of_each_layout_loads() {
        let m = load_dataset(Layout::Mtf, &fixtures().join("mtf/Sample")).unwrap();
        assert_eq!(m.len(), 1, "n_frames.txt is not a sequence");
        assert_eq!((m[0].dataset.as_str(), m[0].name.as_str(), m[0].frames.len()), ("Sample", "coins", 6));
        assert!(m[0].ground_truth.iter().all(Option::is_some));
        assert_eq!(m[0].protocol, ProtocolKind::Subsequences);
        let f = load_dataset(Layout::Folder, &fixtures().join("folder/coins")).unwrap();
        assert_eq!((f[0].name.as_str(), f[0].ground_truth.clone()), ("coins", m[0].ground_truth.clone()));
        let p = load_dataset(Layout::Pot, &fixtures().join("pot")).unwrap();
        assert_eq!((p[0].name.as_str(), p[0].frames.len()), ("V01_1", 6));
        // Frame 4 is an all-zero row, frame 6 is flagged; the rest equal the MTF sample's.
        let annotated: Vec<bool> = p[0].ground_truth.iter().map(Option::is_some).collect();
        assert_eq!(annotated, [true, true, true, false, true, false]);
        assert!((p[0].ground_truth[1].unwrap().alignment_error(&m[0].ground_truth[1].unwrap())) < 1e-5);
        assert_eq!(parse_dataset_arg("pot:/x").unwrap(), (Layout::Pot, PathBuf::from("/x")));
        assert!(parse_dataset_arg("/x").is_err() && parse_dataset_arg("vot:/x").is_err());
    }

    #[test]
    fn malformed_mtf_ground_truth_is_rejected_with_file_and_line() {
        let dir = copy_of("mtf/Sample", "mtf");
        let gt = dir.join("coins.txt");
        let good = std::fs::read_to_string(&gt).unwrap();
        let lines: Vec<&str> = good.lines().collect();
        let mut tokens: Vec<&str> = lines[2].split_whitespace().collect();
        tokens[3] = "abc";
        let non_numeric = tokens.join(" ");
        let cases: Vec<(String, usize, &str)> = vec![
            // Wrong count: a row short, a row too many.
            (lines[..6].join("\n"), 7, "5 ground-truth rows for 6 frames"),
            (format!("{good}frame00007.jpg 1 2 3 4 5 6 7 8\n"), 8, "only 6 frames"),
            // A row with 7 coordinates, a non-numeric value.
            (good.replacen(lines[3], &lines[3][..lines[3].rfind(' ').unwrap()], 1), 4, "expected 9 columns"),
            (good.replacen(lines[2], &non_numeric, 1), 3, "'abc' is not a number"),
            // Rows out of order, an empty file.
            (good.replacen("frame00002.jpg", "frame00003.jpg", 1), 3, "expected 'frame00002.jpg'"),
            (String::new(), 1, "empty ground truth"),
        ];
        for (text, line, needle) in cases {
            std::fs::write(&gt, &text).unwrap();
            let (path, l, msg) = error_of(Layout::Mtf, &dir);
            assert_eq!((path.as_path(), l), (gt.as_path(), line), "{needle}: {msg}");
            assert!(msg.contains(needle), "expected '{needle}' in: {msg}");
        }
        // A missing frame: the row names a file that is not there.
        std::fs::write(&gt, &good).unwrap();
        std::fs::remove_file(dir.join("coins/frame00003.jpg")).unwrap();
        let (_, l, msg) = error_of(Layout::Mtf, &dir);
        assert_eq!(l, 4, "{msg}");
        assert!(msg.contains("missing frame") && msg.contains("frame00003.jpg"), "{msg}");
        // The error prints as file:line: message.
        let shown = load_dataset(Layout::Mtf, &dir).unwrap_err().to_string();
        assert!(shown.starts_with(&format!("{}:4: ", gt.display())), "{shown}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn malformed_pot_ground_truth_is_rejected_with_file_and_line() {
        let dir = copy_of("pot", "pot");
        let gt = dir.join("annotation/V01_1_gt_points.txt");
        let flags = dir.join("annotation/V01_1_flag.txt");
        let good = std::fs::read_to_string(&gt).unwrap();
        let lines: Vec<&str> = good.lines().collect();
        for (file, text, line, needle) in [
            (&gt, lines[..5].join("\n"), 6, "5 ground-truth rows for 6 frames"),
            (&gt, format!("{good}1 2 3 4 5 6 7 8\n"), 7, "7 ground-truth rows"),
            (&gt, good.replacen(lines[1], "1 2 3 4 5 6 7", 1), 2, "expected 8 values"),
            (&gt, good.replacen(lines[2], "1 2 3 4 5 six 7 8", 1), 3, "'six' is not a number"),
            (&gt, "\n\n".to_string(), 1, "empty ground truth"),
            (&flags, "0\n0\nx\n0\n0\n0\n".to_string(), 3, "not an integer flag"),
            (&flags, "0\n0\n0\n".to_string(), 4, "3 flags for 6 frames"),
        ] {
            let keep = std::fs::read_to_string(file).unwrap();
            std::fs::write(file, &text).unwrap();
            let (path, l, msg) = error_of(Layout::Pot, &dir);
            assert_eq!((path.as_path(), l), (file.as_path(), line), "{needle}: {msg}");
            assert!(msg.contains(needle), "expected '{needle}' in: {msg}");
            std::fs::write(file, keep).unwrap();
        }
        load_dataset(Layout::Pot, &dir).unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }
}
