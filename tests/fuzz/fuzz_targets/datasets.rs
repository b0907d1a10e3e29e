//! The dataset loaders' file-level validation (`regtrack eval -d mtf:|synthetic:|pot:|folder:`):
//! the input builds a small tree of folders, frames and text files under a scratch folder, and
//! `load_dataset` must either accept it (then every sequence has one ground-truth row per frame)
//! or refuse it with an error that says something, never panic. The text files' contents come
//! from the input, so the parsers the loaders call run too; the names come from the layouts'
//! own vocabulary, so the fuzzer reaches the checks between files (a ground truth without its
//! folder, frames of another size, a manifest that lists other sequences, ...). No video
//! names: those would start ffprobe.
#![no_main]
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use regtrack::eval::dataset::{load_dataset, Layout};
use regtrack::Plane;

const NAMES: [&str; 18] = [
    "Sample",
    "coins",
    "coins.txt",
    "n_frames.txt",
    "frame00001.png",
    "frame00002.png",
    "groundtruth.txt",
    "V01",
    "V01_1",
    "annotation",
    "V01_1_gt_points.txt",
    "V01_1_flag.txt",
    "0001.jpg",
    "0002.png",
    "benchmark.json",
    "list.txt",
    "seq",
    "seq.txt",
];

/// File contents to write: an 8 × 8 PNG, a 9 × 8 PNG, bytes that are no image, nothing.
fn images() -> &'static [Vec<u8>; 4] {
    static IMAGES: OnceLock<[Vec<u8>; 4]> = OnceLock::new();
    IMAGES.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("regtrack-fuzz-png-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let png = |w: usize| {
            let p = Plane::from_fn(w, 8, |x, y| ((x * 37 + y * 91) % 251) as f32);
            let name = regtrack::synth::write_frame(&dir, 0, &p).unwrap();
            std::fs::read(dir.join(name)).unwrap()
        };
        let (a, b) = (png(8), png(9));
        std::fs::remove_dir_all(&dir).ok();
        [a, b, b"\x89PNG\r\n\x1a\nnot really".to_vec(), Vec::new()]
    })
}

fn scratch() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| std::env::temp_dir().join(format!("regtrack-fuzz-datasets-{}", std::process::id())))
}

/// Builds the tree the input describes under `root`: entries of a path (1-3 names) and a kind
/// (a folder, one of the `images`, or a text file of the next bytes).
fn build(root: &Path, data: &[u8]) {
    let mut b = data.iter().copied();
    while let (Some(head), Some(kind)) = (b.next(), b.next()) {
        let depth = 1 + usize::from(head % 3);
        let mut path = root.to_path_buf();
        for _ in 0..depth {
            path.push(NAMES[usize::from(b.next().unwrap_or(0)) % NAMES.len()]);
        }
        let _ = std::fs::create_dir_all(path.parent().unwrap());
        match kind % 6 {
            0 => {
                let _ = std::fs::create_dir_all(&path);
            }
            k @ 1..=4 => {
                let _ = std::fs::write(&path, &images()[usize::from(k - 1)]);
            }
            _ => {
                let len = usize::from(b.next().unwrap_or(0));
                let text: Vec<u8> = b.by_ref().take(len).collect();
                let _ = std::fs::write(&path, text);
            }
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else { return };
    let root = scratch();
    let _ = std::fs::remove_dir_all(root);
    std::fs::create_dir_all(root).unwrap();
    build(root, rest);
    let layout = [Layout::Mtf, Layout::Pot, Layout::Folder][usize::from(which % 3)];
    // The folder layout reads one sequence folder: the root's first name, or the root.
    let path = match layout {
        Layout::Folder if which % 2 == 0 => root.join(NAMES[usize::from(which / 6) % NAMES.len()]),
        _ => root.clone(),
    };
    match load_dataset(layout, &path) {
        Ok(seqs) => {
            for s in &seqs {
                assert_eq!(s.ground_truth.len(), s.frames.len(), "{}/{}", s.dataset, s.name);
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
