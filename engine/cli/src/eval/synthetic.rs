//! The synthetic benchmark of thesis §8.1.1 (`evaluation.md` §1.4), written as a dataset in
//! the MTF layout so that it is evaluated like any other:
//! `OUT/synthetic-SET/IMAGE_sSIGMA/frame%05d.jpg`, `OUT/synthetic-SET/IMAGE_sSIGMA.txt` and a
//! `benchmark.json` manifest (which also tells the loader to score it with the reset-to-init
//! protocol at `t_p = 2` px against σ).
//!
//! The sets: `clean` (the geometric warp), `noise` (+ Gaussian pixel noise σ 10),
//! `illumination` (+ noise and the RBF illumination change on the object), `occlusion` (+ a
//! textured occluder sliding over 20-40 % of the object), all JPEG-compressed
//! at quality 25 as in the thesis's scripts; and the low-DOF sets `translation`, `isometry`,
//! `similitude`, `affine` (that kind of warp, with noise and illumination, Fig. 9.26). Each
//! source image gives one sequence per σ; every frame after the first is an independent warp
//! of the original box ([`crate::synth`]). Generation is seeded (the same arguments give the
//! same files) and resumable: a sequence whose ground truth exists is not made again.
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::image::{load_gray, Plane};
use crate::io::{write_atomic, write_corners, CornerRow};
use crate::ssm::SsmKind;
use crate::synth::{default_box, Degradation, FrameStream, Occluder};

/// The JPEG quality of every synthetic frame (thesis §8.1.1).
pub const JPEG_QUALITY: u8 = 25;

/// Which synthetic set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SyntheticSet {
    /// Homography warps only.
    Clean,
    /// Homography warps and pixel noise σ 10.
    Noise,
    /// Homography warps, pixel noise and the RBF illumination change.
    Illumination,
    /// Homography warps and a textured occluder sliding over the object, covering 20-40 % of
    /// it ([`Occluder`](crate::synth::Occluder)).
    Occlusion,
    /// Warps of a lower-DOF kind (translation, isometry, similitude, affine) with noise and
    /// illumination change.
    LowDof(SsmKind),
}

impl SyntheticSet {
    /// The kind of warp.
    pub fn motion(self) -> SsmKind {
        match self {
            SyntheticSet::LowDof(k) => k,
            _ => SsmKind::Homography,
        }
    }

    /// The degradations after the warp (JPEG excluded: it is applied when the frame is saved).
    pub fn degradation(self) -> Degradation {
        let full = Degradation { jpeg_quality: None, ..Degradation::thesis_illumination() };
        match self {
            SyntheticSet::Clean => Degradation::default(),
            SyntheticSet::Occlusion => Degradation { occluder: Some(Occluder::default()), ..Default::default() },
            SyntheticSet::Noise => Degradation { illumination: None, ..full },
            SyntheticSet::Illumination | SyntheticSet::LowDof(_) => full,
        }
    }
}

impl fmt::Display for SyntheticSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SyntheticSet::Clean => f.write_str("clean"),
            SyntheticSet::Noise => f.write_str("noise"),
            SyntheticSet::Illumination => f.write_str("illumination"),
            SyntheticSet::Occlusion => f.write_str("occlusion"),
            SyntheticSet::LowDof(k) => write!(f, "{k}"),
        }
    }
}

impl FromStr for SyntheticSet {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        Ok(match s.to_ascii_lowercase().as_str() {
            "clean" => SyntheticSet::Clean,
            "noise" => SyntheticSet::Noise,
            "illumination" | "rbf" => SyntheticSet::Illumination,
            "occlusion" => SyntheticSet::Occlusion,
            "translation" => SyntheticSet::LowDof(SsmKind::Translation),
            "isometry" => SyntheticSet::LowDof(SsmKind::Isometry),
            "similitude" => SyntheticSet::LowDof(SsmKind::Similitude),
            "affine" => SyntheticSet::LowDof(SsmKind::Affine),
            _ => {
                return Err(format!(
                    "unknown synthetic set '{s}' (expected clean, noise, illumination, occlusion, translation, isometry, similitude or affine)"
                ))
            }
        })
    }
}

/// What to generate.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchmarkSpec {
    /// The set.
    pub set: SyntheticSet,
    /// Source images (the thesis used 25).
    pub images: Vec<PathBuf>,
    /// Warp σ values, px (the thesis: 1..=10).
    pub sigmas: Vec<f64>,
    /// Frames per sequence, the unwarped first frame included (the thesis: 400).
    pub frames: usize,
    /// Seed of everything random.
    pub seed: u64,
}

/// One sequence of the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestSequence {
    /// Sequence name (`IMAGE_sSIGMA`).
    pub name: String,
    /// The source image's file name.
    pub image: String,
    /// Warp σ, px.
    pub sigma: f64,
}

/// `benchmark.json`: what a synthetic dataset folder holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BenchmarkManifest {
    /// The set's name.
    pub set: String,
    /// Frames per sequence.
    pub frames: usize,
    /// Seed.
    pub seed: u64,
    /// JPEG quality of the frames.
    pub jpeg_quality: u8,
    /// The sequences.
    pub sequences: Vec<ManifestSequence>,
}

/// Reads `dir/benchmark.json` if there is one.
pub fn read_manifest(dir: &Path) -> Result<Option<BenchmarkManifest>> {
    let p = dir.join("benchmark.json");
    if !p.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    serde_json::from_str(&text).map(Some).map_err(|e| Error::Parse {
        path: p,
        line: e.line(),
        msg: format!("malformed benchmark manifest: {e}"),
    })
}

fn sigma_label(s: f64) -> String {
    if s.fract() == 0.0 {
        format!("{:02}", s as u64)
    } else {
        format!("{s}").replace('.', "p")
    }
}

/// SplitMix64: the seed of sequence `(image, sigma)` from the benchmark's seed.
fn mix(seed: u64, a: u64, b: u64) -> u64 {
    let mut z = seed ^ a.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ b.wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl BenchmarkSpec {
    /// The manifest of this benchmark.
    pub fn manifest(&self) -> Result<BenchmarkManifest> {
        if self.images.is_empty() {
            return Err(Error::Config("the synthetic benchmark needs at least one source image".into()));
        }
        if self.sigmas.is_empty() || self.sigmas.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
            return Err(Error::Config(format!("sigmas {:?}: need at least one, all non-negative", self.sigmas)));
        }
        if self.frames < 2 {
            return Err(Error::Config("a synthetic sequence needs at least 2 frames".into()));
        }
        let mut sequences = Vec::new();
        for img in &self.images {
            let stem = img.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            for &sigma in &self.sigmas {
                let name = format!("{stem}_s{}", sigma_label(sigma));
                if sequences.iter().any(|s: &ManifestSequence| s.name == name) {
                    return Err(Error::Config(format!(
                        "two sequences would be called '{name}': repeated image or sigma"
                    )));
                }
                let image = img.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                sequences.push(ManifestSequence { name, image, sigma });
            }
        }
        Ok(BenchmarkManifest {
            set: self.set.to_string(),
            frames: self.frames,
            seed: self.seed,
            jpeg_quality: JPEG_QUALITY,
            sequences,
        })
    }

    /// The dataset folder under `out`.
    pub fn dataset_dir(&self, out: &Path) -> PathBuf {
        out.join(self.dataset_name())
    }

    /// The dataset's name, its folder's (`synthetic-SET`), as the loaders and results name it.
    pub fn dataset_name(&self) -> String {
        format!("synthetic-{}", self.set)
    }
}

/// Writes the benchmark under `out` (see the module doc) and returns its dataset folder.
/// Sequences already complete are kept; `progress` is called once per sequence written.
pub fn generate_benchmark(spec: &BenchmarkSpec, out: &Path, progress: &(dyn Fn() + Sync)) -> Result<PathBuf> {
    generate_benchmark_subset(spec, out, &|_| true, progress)
}

/// [`generate_benchmark`] for the sequences whose names `wanted` accepts (those a shard's
/// pairs need); the manifest lists them all.
pub fn generate_benchmark_subset(
    spec: &BenchmarkSpec,
    out: &Path,
    wanted: &(dyn Fn(&str) -> bool + Sync),
    progress: &(dyn Fn() + Sync),
) -> Result<PathBuf> {
    let manifest = spec.manifest()?;
    let dir = spec.dataset_dir(out);
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    match read_manifest(&dir)? {
        Some(old) if old != manifest => {
            return Err(Error::Config(format!(
                "{} holds a different benchmark (set, images, sigmas, frames or seed differ); use another folder",
                dir.display()
            )))
        }
        Some(_) => {}
        None => {
            let json = serde_json::to_string_pretty(&manifest).expect("manifest serialises");
            write_atomic(dir.join("benchmark.json"), json.as_bytes())?;
        }
    }
    let jobs: Vec<(usize, usize)> = (0..spec.images.len())
        .flat_map(|i| (0..spec.sigmas.len()).map(move |s| (i, s)))
        .filter(|&(i, s)| wanted(&manifest.sequences[i * spec.sigmas.len() + s].name))
        .collect();
    jobs.par_iter().with_max_len(1).try_for_each(|&(i, s)| -> Result<()> {
        let entry = &manifest.sequences[i * spec.sigmas.len() + s];
        let gt_path = dir.join(format!("{}.txt", entry.name));
        if gt_path.is_file() {
            progress();
            return Ok(());
        }
        let src = load_gray(&spec.images[i])?;
        let object = default_box(src.width(), src.height());
        let seed = mix(spec.seed, i as u64, s as u64);
        let degradation = spec.set.degradation();
        let frames =
            FrameStream::new(&src, &object, spec.set.motion(), entry.sigma, spec.frames, seed, Some(&degradation))?;
        let seq_dir = dir.join(&entry.name);
        std::fs::create_dir_all(&seq_dir).map_err(|e| Error::io(&seq_dir, e))?;
        let mut rows = Vec::with_capacity(spec.frames);
        // One frame at a time: written as soon as it is made.
        for (k, f) in frames.enumerate() {
            let f = f?;
            let name = format!("frame{:05}.jpg", k + 1);
            write_atomic(seq_dir.join(&name), &encode_jpeg(&f.frame, JPEG_QUALITY, &seq_dir.join(&name))?)?;
            rows.push(CornerRow { frame: name, corners: Some(f.ground_truth) });
        }
        // The ground truth last: its presence marks the sequence complete.
        write_corners(&gt_path, &rows)?;
        progress();
        Ok(())
    })?;
    Ok(dir)
}

fn encode_jpeg(frame: &Plane, quality: u8, path: &Path) -> Result<Vec<u8>> {
    let bytes: Vec<u8> = frame.data().iter().map(|v| v.round().clamp(0.0, 255.0) as u8).collect();
    let img = image::GrayImage::from_raw(frame.width() as u32, frame.height() as u32, bytes).expect("size matches");
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, quality)
        .encode_image(&img)
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_names_round_trip_and_sets_degrade_as_the_thesis_says() {
        for s in ["clean", "noise", "illumination", "translation", "isometry", "similitude", "affine"] {
            assert_eq!(s.parse::<SyntheticSet>().unwrap().to_string(), s);
        }
        assert!("fog".parse::<SyntheticSet>().is_err());
        assert_eq!(SyntheticSet::Clean.degradation(), Degradation::default());
        assert_eq!(SyntheticSet::Noise.degradation().noise_sigma, 10.0);
        assert!(SyntheticSet::Noise.degradation().illumination.is_none());
        let a = SyntheticSet::LowDof(SsmKind::Affine);
        assert!(a.degradation().illumination.is_some() && a.motion() == SsmKind::Affine);
        assert_eq!(sigma_label(3.0), "03");
        assert_eq!(sigma_label(2.5), "2p5");
    }

    #[test]
    fn generation_is_seeded_and_resumable() {
        let base = std::env::temp_dir().join(format!("regtrack-bench-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let image = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/images/coins.png");
        let spec = BenchmarkSpec {
            set: SyntheticSet::Illumination,
            images: vec![image],
            sigmas: vec![2.0, 5.0],
            frames: 3,
            seed: 11,
        };
        let read_all = |dir: &Path| -> Vec<(String, Vec<u8>)> {
            let mut v = Vec::new();
            for seq in ["coins_s02", "coins_s05"] {
                for f in 1..=3 {
                    let name = format!("{seq}/frame{f:05}.jpg");
                    v.push((name.clone(), std::fs::read(dir.join(&name)).unwrap()));
                }
                let gt = format!("{seq}.txt");
                v.push((gt.clone(), std::fs::read(dir.join(&gt)).unwrap()));
            }
            v
        };
        let a = generate_benchmark(&spec, &base.join("a"), &|| {}).unwrap();
        let b = generate_benchmark(&spec, &base.join("b"), &|| {}).unwrap();
        assert_eq!(a.file_name().unwrap(), "synthetic-illumination");
        let files = read_all(&a);
        assert_eq!(files, read_all(&b), "the same spec gives the same files");
        assert_ne!(files[1].1, files[5].1, "frames differ");
        // An unfinished sequence (no ground truth yet) is made again, identically.
        std::fs::remove_file(a.join("coins_s05.txt")).unwrap();
        std::fs::remove_file(a.join("coins_s05/frame00003.jpg")).unwrap();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        generate_benchmark(&spec, &base.join("a"), &|| {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(calls.into_inner(), 2);
        assert_eq!(read_all(&a), files);
        // Another seed is another benchmark, refused in the same folder.
        let other = BenchmarkSpec { seed: 12, ..spec.clone() };
        assert!(generate_benchmark(&other, &base.join("a"), &|| {})
            .unwrap_err()
            .to_string()
            .contains("different benchmark"));
        // It loads as a reset-to-init dataset with its sigmas.
        let seqs = super::super::dataset::load_dataset(super::super::dataset::Layout::Mtf, &a).unwrap();
        assert_eq!(seqs.iter().map(|s| s.sigma).collect::<Vec<_>>(), vec![Some(2.0), Some(5.0)]);
        assert!(seqs.iter().all(|s| s.protocol == super::super::dataset::ProtocolKind::ResetToInit));
        std::fs::remove_dir_all(&base).ok();
    }
}
