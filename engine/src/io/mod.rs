//! Files: sequence folders of frames, the MTF ground-truth / corners text format, atomic writes.
mod atomic;
mod ground_truth;
mod sequence;

pub use atomic::write_atomic;
pub use ground_truth::{
    format_corners, parse_corners, parse_corners_numbered, read_corners, read_corners_numbered, write_corners,
    CornerRow, HEADER,
};
pub use sequence::{is_image_file, Sequence, IMAGE_EXTENSIONS};
