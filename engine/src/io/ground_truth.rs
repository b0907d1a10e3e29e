//! The MTF corners text format (thesis §8.2; MTF's `writeCorners`), used for ground truth and
//! for tracker output:
//!
//! ```text
//! frame ulx uly urx ury lrx lry llx lly
//! frame00001.jpg  x_ul y_ul  x_ur y_ur  x_lr y_lr  x_ll y_ll
//! frame00002.jpg  tracker_failed
//! ```
//! Corners are in the order UL, UR, LR, LL. A tracker-output row may instead say
//! `tracker_failed` (MTF's marker for a frame where the tracker lost the object).
use std::fmt::Write as _;
use std::path::Path;

use super::write_atomic;
use crate::error::{Error, Result};
use crate::geometry::Quad;

/// The header line.
pub const HEADER: &str = "frame ulx uly urx ury lrx lry llx lly";
const FAILED: &str = "tracker_failed";
const COLUMNS: [&str; 8] = ["ulx", "uly", "urx", "ury", "lrx", "lry", "llx", "lly"];

/// One row: a frame name and its corners (`None`: the tracker failed on that frame).
#[derive(Clone, Debug, PartialEq)]
pub struct CornerRow {
    /// Frame file name, e.g. `frame00001.jpg`.
    pub frame: String,
    /// The corners, or `None` for a `tracker_failed` row.
    pub corners: Option<Quad>,
}

/// Reads a corners file. With `allow_failed = false` (ground truth) every row must have 8
/// finite numbers. Errors name the file and the line.
pub fn read_corners(path: impl AsRef<Path>, allow_failed: bool) -> Result<Vec<CornerRow>> {
    let path = path.as_ref();
    let text = crate::io::read_text(path)?;
    parse_corners(&text, allow_failed).map_err(|(line, msg)| Error::Parse { path: path.into(), line, msg })
}

/// Parses the text of a corners file; an error is `(1-based line, message)`.
pub fn parse_corners(text: &str, allow_failed: bool) -> std::result::Result<Vec<CornerRow>, (usize, String)> {
    Ok(parse_corners_numbered(text, allow_failed)?.into_iter().map(|(_, r)| r).collect())
}

/// Reads a corners file as [`read_corners`] does, keeping each row's 1-based line number.
pub fn read_corners_numbered(path: impl AsRef<Path>, allow_failed: bool) -> Result<Vec<(usize, CornerRow)>> {
    let path = path.as_ref();
    let text = crate::io::read_text(path)?;
    parse_corners_numbered(&text, allow_failed).map_err(|(line, msg)| Error::Parse { path: path.into(), line, msg })
}

/// [`parse_corners`], keeping each row's 1-based line number.
pub fn parse_corners_numbered(
    text: &str,
    allow_failed: bool,
) -> std::result::Result<Vec<(usize, CornerRow)>, (usize, String)> {
    // A UTF-8 byte-order mark (Windows editors write one) is not part of the first line.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut rows = Vec::new();
    let mut seen_data = false;
    for (i, line) in text.lines().enumerate() {
        let lineno = i + 1;
        let t: Vec<&str> = line.split_whitespace().collect();
        if t.is_empty() {
            continue;
        }
        if !seen_data && rows.is_empty() && t[0] == "frame" {
            if t.len() != 9 || t[1..] != COLUMNS {
                return Err((lineno, format!("malformed header: expected '{HEADER}'")));
            }
            seen_data = true;
            continue;
        }
        seen_data = true;
        if allow_failed && t.len() == 2 && t[1] == FAILED {
            rows.push((lineno, CornerRow { frame: t[0].to_string(), corners: None }));
            continue;
        }
        if t.len() != 9 {
            return Err((
                lineno,
                format!("expected 9 columns (frame name and 8 corner coordinates), found {}", t.len()),
            ));
        }
        let mut v = [0.0f64; 8];
        for (c, tok) in t[1..].iter().enumerate() {
            let x: f64 = tok
                .parse()
                .map_err(|_| (lineno, format!("column {} ({}): '{tok}' is not a number", c + 2, COLUMNS[c])))?;
            if !x.is_finite() {
                return Err((lineno, format!("column {} ({}): '{tok}' is not finite", c + 2, COLUMNS[c])));
            }
            v[c] = x;
        }
        rows.push((lineno, CornerRow { frame: t[0].to_string(), corners: Some(Quad::from_flat(v)) }));
    }
    Ok(rows)
}

/// Formats rows in the MTF layout (`%15.6f` per coordinate).
pub fn format_corners(rows: &[CornerRow]) -> String {
    let mut s = String::from(HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.frame);
        match &r.corners {
            Some(q) => q.to_flat().iter().for_each(|v| write!(s, " {v:15.6}").expect("write to String")),
            None => write!(s, " {FAILED}").expect("write to String"),
        }
        s.push('\n');
    }
    s
}

/// Writes rows atomically.
pub fn write_corners(path: impl AsRef<Path>, rows: &[CornerRow]) -> Result<()> {
    write_atomic(path, format_corners(rows).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let rows = vec![
            CornerRow { frame: "frame00001.jpg".into(), corners: Some(Quad::from_rect(1.5, 2.25, 100.0, 50.125)) },
            CornerRow { frame: "frame00002.jpg".into(), corners: None },
        ];
        let text = format_corners(&rows);
        assert!(text.starts_with(HEADER));
        assert_eq!(parse_corners(&text, true).unwrap(), rows);
        assert_eq!(parse_corners(&text, false).unwrap_err().0, 3);
        assert_eq!(parse_corners(&format!("\u{feff}{text}"), true).unwrap(), rows, "a byte-order mark is skipped");
    }

    #[test]
    fn errors_name_the_line_and_column() {
        let e = parse_corners("frame ulx uly urx ury lrx lry llx lly\nf1 1 2 3 4 5 6 7 8\nf2 1 2 3 4 5 6 7\n", false)
            .unwrap_err();
        assert_eq!(e.0, 3);
        assert!(e.1.contains("expected 9 columns") && e.1.contains("found 8"), "{}", e.1);
        let e = parse_corners("f1 1 2 3 4 abc 6 7 8\n", false).unwrap_err();
        assert_eq!(e.0, 1);
        assert!(e.1.contains("'abc' is not a number") && e.1.contains("lrx"), "{}", e.1);
        let e = parse_corners("f1 1 2 3 4 5 6 7 NaN\n", false).unwrap_err();
        assert!(e.1.contains("not finite"), "{}", e.1);
        let e = parse_corners("frame a b\n", false).unwrap_err();
        assert!(e.1.contains("malformed header"), "{}", e.1);
    }
}
