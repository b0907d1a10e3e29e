//! A sequence: a folder of image files (`frame00001.jpg`, ... any common format) in natural
//! order, or a video file ([`super::video`], decoded by ffmpeg at run time).
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::video::{is_video_file, Video, VIDEO_EXTENSIONS};

use crate::error::{Error, Result};
use crate::image::{load_gray, load_rgb, Plane};

/// File extensions read as frames (case-insensitive).
pub const IMAGE_EXTENSIONS: &[&str] = &["jpg", "jpeg", "png", "bmp", "pgm", "ppm", "pnm", "tif", "tiff"];

/// Whether `path` names an image file by its extension (one of [`IMAGE_EXTENSIONS`],
/// case-insensitive) and is a file.
pub fn is_image_file(path: &Path) -> bool {
    path.extension()
        .and_then(|x| x.to_str())
        .is_some_and(|x| IMAGE_EXTENSIONS.contains(&x.to_ascii_lowercase().as_str()))
        && path.is_file()
}

/// The frames of a sequence folder or a video file. Every frame must have the size of the
/// first one.
#[derive(Clone, Debug)]
pub struct Sequence {
    dir: PathBuf,
    /// Each frame's file (the video file for every frame of a video).
    frames: Vec<PathBuf>,
    first_size: OnceLock<(usize, usize)>,
    /// A clone gets decoders of its own.
    video: Option<Video>,
}

/// The `(width, height)` of an image file, read from its header.
pub fn image_size(p: &Path) -> Result<(usize, usize)> {
    let reader = image::ImageReader::open(p).and_then(|r| r.with_guessed_format()).map_err(|e| Error::io(p, e))?;
    let (w, h) = reader.into_dimensions().map_err(|e| Error::Decode { path: p.to_path_buf(), msg: e.to_string() })?;
    Ok((w as usize, h as usize))
}

/// Checks that `plane`, decoded from `path`, has the size `first` of the sequence's first
/// frame.
pub fn check_frame_size(path: &Path, plane: &Plane, first: (usize, usize)) -> Result<()> {
    if (plane.width(), plane.height()) == first {
        return Ok(());
    }
    Err(Error::FrameSize {
        path: path.to_path_buf(),
        width: plane.width(),
        height: plane.height(),
        first_width: first.0,
        first_height: first.1,
    })
}

/// Natural-order key: digit runs compare by value (`frame2` < `frame10`).
fn natural_key(name: &str) -> Vec<(String, u128)> {
    let mut key = Vec::new();
    let mut text = String::new();
    let mut num: Option<u128> = None;
    for ch in name.chars() {
        if let Some(d) = ch.to_digit(10) {
            num = Some(num.unwrap_or(0).saturating_mul(10).saturating_add(d as u128));
        } else {
            if let Some(n) = num.take() {
                key.push((std::mem::take(&mut text), n));
            }
            text.push(ch);
        }
    }
    key.push((text, num.unwrap_or(0)));
    key
}

impl Sequence {
    /// Lists the image files of the folder `dir`, or opens `dir` as a video file (by its
    /// extension, [`VIDEO_EXTENSIONS`]). Errors: unreadable folder, no image files, a file that
    /// is no video, a video that ffmpeg cannot read or is not installed for.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        if is_video_file(&dir) {
            let video = Video::open(&dir)?;
            let first_size = OnceLock::from(video.size());
            return Ok(Self { frames: vec![dir.clone(); video.len()], dir, first_size, video: Some(video) });
        }
        if dir.is_file() {
            return Err(Error::Sequence {
                path: dir,
                msg: format!("is a file, neither a folder of frames nor a video ({})", VIDEO_EXTENSIONS.join(", ")),
            });
        }
        let entries = std::fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))?;
        let mut frames = Vec::new();
        for e in entries {
            let p = e.map_err(|e| Error::io(&dir, e))?.path();
            if is_image_file(&p) {
                frames.push(p);
            }
        }
        if frames.is_empty() {
            return Err(Error::Sequence {
                path: dir,
                msg: format!("no image files ({}) in this folder", IMAGE_EXTENSIONS.join(", ")),
            });
        }
        frames.sort_by_cached_key(|p| {
            natural_key(&p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default())
        });
        Ok(Self { dir, frames, first_size: OnceLock::new(), video: None })
    }

    /// The frames `frames`, in this order (a dataset's listing; the folder is the first one's).
    /// Errors when there is none.
    pub fn from_frames(frames: Vec<PathBuf>) -> Result<Self> {
        let Some(first) = frames.first() else {
            return Err(Error::Sequence { path: PathBuf::new(), msg: "a sequence without frames".into() });
        };
        let dir = first.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(Self { dir, frames, first_size: OnceLock::new(), video: None })
    }

    /// The folder, or the video file.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }
    /// Always false (an open sequence has at least one frame).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
    /// Path of frame `i` (0-based; a video's frames are all the video file).
    pub fn path(&self, i: usize) -> &Path {
        &self.frames[i]
    }
    /// File name of frame `i`; `frame00001`, ... for a video's frames.
    pub fn name(&self, i: usize) -> String {
        if self.video.is_some() {
            assert!(i < self.frames.len(), "frame {i} of {}", self.frames.len());
            return format!("frame{:05}", i + 1);
        }
        self.frames[i].file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }
    /// Whether the sequence is a video file.
    pub fn is_video(&self) -> bool {
        self.video.is_some()
    }
    /// The size of the first frame (read from its header once).
    pub fn first_size(&self) -> Result<(usize, usize)> {
        if let Some(s) = self.first_size.get() {
            return Ok(*s);
        }
        let size = image_size(&self.frames[0])?;
        Ok(*self.first_size.get_or_init(|| size))
    }

    /// Loads frame `i` as a grayscale plane. Errors name the file: it cannot be read, does not
    /// decode completely, or differs in size from the first frame ([`Error::FrameSize`]).
    ///
    /// # Panics
    /// If `i >= len()`.
    pub fn load(&self, i: usize) -> Result<Plane> {
        if let Some(v) = &self.video {
            assert!(i < self.frames.len(), "frame {i} of {}", self.frames.len());
            return v.gray(i);
        }
        let p = load_gray(&self.frames[i])?;
        check_frame_size(&self.frames[i], &p, self.first_size()?)?;
        Ok(p)
    }

    /// Loads frame `i` as three colour planes, with the checks of [`Sequence::load`].
    ///
    /// # Panics
    /// If `i >= len()`.
    pub fn load_rgb(&self, i: usize) -> Result<[Plane; 3]> {
        if let Some(v) = &self.video {
            assert!(i < self.frames.len(), "frame {i} of {}", self.frames.len());
            return v.rgb(i);
        }
        let p = load_rgb(&self.frames[i])?;
        check_frame_size(&self.frames[i], &p[0], self.first_size()?)?;
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order() {
        let mut v = vec!["frame10.png", "frame2.png", "frame1.png", "a.png"];
        v.sort_by_key(|s| natural_key(s));
        assert_eq!(v, ["a.png", "frame1.png", "frame2.png", "frame10.png"]);
    }

    #[test]
    fn empty_and_missing_folders_are_errors() {
        let dir = std::env::temp_dir().join(format!("regtrack-seq-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("notes.txt"), "x").unwrap();
        assert!(Sequence::open(&dir).unwrap_err().to_string().contains("no image files"));
        assert!(Sequence::open(dir.join("nope")).unwrap_err().to_string().contains("nope"));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_listed_sequence_keeps_its_order_and_checks_sizes() {
        let dir = std::env::temp_dir().join(format!("regtrack-seq-list-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, w: u32| {
            let p = dir.join(name);
            image::GrayImage::from_fn(w, 6, |x, y| image::Luma([(x * 20 + y) as u8])).save(&p).unwrap();
            p
        };
        let frames = vec![write("b.png", 8), write("a.png", 8), write("c.png", 9)];
        let seq = Sequence::from_frames(frames.clone()).unwrap();
        assert_eq!((seq.len(), seq.path(0), seq.dir()), (3, frames[0].as_path(), dir.as_path()));
        assert_eq!(seq.load(1).unwrap().at(3, 2), 62.0);
        assert!(matches!(seq.load(2), Err(Error::FrameSize { width: 9, first_width: 8, .. })));
        assert!(Sequence::from_frames(Vec::new()).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
