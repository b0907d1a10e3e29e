//! The error type of every fallible regtrack operation.
use std::path::PathBuf;

/// Everything that can go wrong, each with enough context to name the culprit (file, line).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// An image file exists but could not be decoded.
    #[error("{}: cannot decode image: {msg}", path.display())]
    Decode {
        /// The image file.
        path: PathBuf,
        /// What the decoder said.
        msg: String,
    },
    /// A text file (ground truth, corners) is malformed.
    #[error("{}:{line}: {msg}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with that line.
        msg: String,
    },
    /// An output location cannot be written, or names one of the command's inputs.
    #[error("{}: {msg}", path.display())]
    Output {
        /// The output file or folder.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A frame of a sequence differs in size from the sequence's first frame.
    #[error("{}: the frame is {width}x{height}, the sequence's first frame is {first_width}x{first_height}", path.display())]
    FrameSize {
        /// The frame file.
        path: PathBuf,
        /// Its width.
        width: usize,
        /// Its height.
        height: usize,
        /// The first frame's width.
        first_width: usize,
        /// The first frame's height.
        first_height: usize,
    },
    /// A sequence folder is unusable (no frames, too few ground-truth rows, ...).
    #[error("{}: {msg}", path.display())]
    Sequence {
        /// The folder or file.
        path: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// A quadrilateral is collinear, self-intersecting, concave, tiny or not finite.
    #[error("degenerate quad {quad}: {reason}")]
    DegenerateQuad {
        /// The corners, formatted.
        quad: String,
        /// Why it is rejected.
        reason: String,
    },
    /// Point correspondences do not determine a warp (too few, coincident or collinear,
    /// non-finite).
    #[error("degenerate points: {0}")]
    DegeneratePoints(String),
    /// The initial quad is not entirely inside the image.
    #[error("quad {quad} is not inside the {width}x{height} image (corners must lie in [0, {}] x [0, {}])", width - 1, height - 1)]
    QuadOutsideImage {
        /// The corners, formatted.
        quad: String,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// The template has no usable texture: zero variance or a singular Hessian.
    #[error("textureless patch: {0}")]
    Textureless(String),
    /// An image plane is unusable (wrong size, non-finite pixels).
    #[error("invalid image: {0}")]
    InvalidImage(String),
    /// A configuration value is out of range or a combination is not supported.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// An argument of a call is out of range (a point off the frame, a negative distance).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// An operation needs an initialised tracker.
    #[error("the tracker has not been initialised")]
    NotInitialized,
    /// A tracker id does not name a live tracker of this batch.
    #[error("unknown tracker id {0} (removed, or of another batch)")]
    UnknownTracker(crate::batch::TrackerId),
    /// A point id does not name a live point of this point tracker.
    #[error("unknown point id {0} (lost, removed, or of another tracker)")]
    UnknownPoint(u64),
    /// A patch id does not name a patch of this patch tracker.
    #[error("unknown patch id {0} (removed, or of another tracker)")]
    UnknownPatch(u64),
}

/// What an [`Error`] is about, coarser than its variant: the one classification the bindings turn
/// into status codes (the C ABI) and exception classes (Python).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// A configuration or tracker spec is invalid.
    Config,
    /// An image or frame is unusable: too small, non-finite pixels, another size, an image file
    /// that does not decode.
    Image,
    /// A call's argument is out of range: a point off the frame, a degenerate or outside quad,
    /// correspondences that determine no warp.
    Argument,
    /// The call needs a frame (an initialised tracker) first.
    NoFrame,
    /// An id names no live tracker, point or patch.
    UnknownId,
    /// The template has no texture to track.
    Textureless,
    /// A file or folder: it cannot be read or written, a text file is malformed, a sequence is
    /// unusable, an output names an input.
    File,
}

/// `Result` with [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Whether this error concerns one frame's file only (it does not decode, or it has another
    /// size than the first frame): what `--skip-bad-frames` turns into a per-frame failure.
    pub fn is_bad_frame(&self) -> bool {
        matches!(self, Error::Decode { .. } | Error::FrameSize { .. })
    }

    /// The kind of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Config(_) => ErrorKind::Config,
            Error::InvalidImage(_) | Error::Decode { .. } | Error::FrameSize { .. } => ErrorKind::Image,
            Error::InvalidArgument(_)
            | Error::DegenerateQuad { .. }
            | Error::DegeneratePoints(_)
            | Error::QuadOutsideImage { .. } => ErrorKind::Argument,
            Error::NotInitialized => ErrorKind::NoFrame,
            Error::UnknownTracker(_) | Error::UnknownPoint(_) | Error::UnknownPatch(_) => ErrorKind::UnknownId,
            Error::Textureless(_) => ErrorKind::Textureless,
            Error::Io { .. } | Error::Parse { .. } | Error::Output { .. } | Error::Sequence { .. } => ErrorKind::File,
        }
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }
}
