//! Points files (`regtrack track-points --points FILE`): one `x y` pair of finite numbers per
//! line, image coordinates; `#` starts a comment, blank lines are skipped.
use std::path::Path;

use glam::DVec2;

use crate::error::{Error, Result};

/// Parses the text of a points file; an error is `(1-based line, message)`.
pub fn parse_points(text: &str) -> std::result::Result<Vec<DVec2>, (usize, String)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let v: Vec<&str> = line.split_whitespace().collect();
        if v.len() != 2 {
            return Err((i + 1, format!("expected 2 numbers 'x y', found {}", v.len())));
        }
        let num = |t: &str| t.parse::<f64>().ok().filter(|x| x.is_finite());
        match (num(v[0]), num(v[1])) {
            (Some(x), Some(y)) => out.push(DVec2::new(x, y)),
            _ => return Err((i + 1, format!("'{line}' is not two finite numbers"))),
        }
    }
    if out.is_empty() {
        return Err((1, "no points in the file".into()));
    }
    Ok(out)
}

/// Reads a points file ([`parse_points`]); errors name the file and the line.
pub fn read_points(path: impl AsRef<Path>) -> Result<Vec<DVec2>> {
    let path = path.as_ref();
    let text = crate::io::read_text(path)?;
    parse_points(&text).map_err(|(line, msg)| Error::Parse { path: path.into(), line, msg })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_comments_and_errors() {
        let p = parse_points("\u{feff}# corners\n1 2\n\n3.5 -4 # after\n").unwrap();
        assert_eq!(p, [DVec2::new(1.0, 2.0), DVec2::new(3.5, -4.0)]);
        for (text, line, what) in [
            ("1 2\n3\n", 2, "found 1"),
            ("1 2 3\n", 1, "found 3"),
            ("1 nan\n", 1, "not two finite"),
            ("inf 2\n", 1, "not two finite"),
            ("# nothing\n\n", 1, "no points"),
        ] {
            let (l, m) = parse_points(text).unwrap_err();
            assert!(l == line && m.contains(what), "{text:?}: {l} {m}");
        }
    }
}
