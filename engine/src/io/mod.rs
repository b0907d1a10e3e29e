//! Files: sequence folders of frames, the MTF ground-truth / corners text format, atomic writes.
mod atomic;
mod ground_truth;
mod output;
mod points;
mod sequence;
pub mod video;
pub mod video_writer;

pub use atomic::write_atomic;
pub use ground_truth::{
    format_corners, parse_corners, parse_corners_numbered, read_corners, read_corners_numbered, write_corners,
    CornerRow, HEADER,
};
pub use output::{check_not_an_input, check_output_dir, check_output_file, same_path, Input};
pub use points::{parse_points, read_points};
pub use sequence::{check_frame_size, image_size, is_image_file, Sequence, IMAGE_EXTENSIONS};

/// Reads a text file (ground truth, points, configs), dropping a leading UTF-8 byte-order mark
/// (Windows editors write one). Errors name the file.
pub fn read_text(path: impl AsRef<std::path::Path>) -> crate::Result<String> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| crate::Error::io(path, e))?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}
