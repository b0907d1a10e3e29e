//! Output locations checked before any work starts: a command that would fail to write its
//! result, or would overwrite one of its own inputs, says so before it reads the first frame.
//!
//! Writability is probed by creating (and removing) a file in the folder, which is the only
//! test that also holds for root, read-only mounts and full quota; permission bits alone are not.
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// An input of a command, named as the error message names it (`"the ground truth"`).
#[derive(Clone, Copy, Debug)]
pub struct Input<'a> {
    /// What the input is, for the message.
    pub what: &'a str,
    /// Its path.
    pub path: &'a Path,
}

/// Whether `a` and `b` name the same existing file or folder (symbolic links and `..`
/// resolved).
pub fn same_path(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

fn refuse(path: &Path, msg: impl Into<String>) -> Error {
    Error::Output { path: path.to_path_buf(), msg: msg.into() }
}

/// Creates and removes a probe file in `dir`; the error says why the folder cannot be written.
fn probe_writable(dir: &Path, target: &Path) -> Result<()> {
    let probe = dir.join(format!(".regtrack-probe.{}", std::process::id()));
    match std::fs::OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(refuse(target, format!("cannot write into the folder {}: {e}", dir.display()))),
    }
}

/// The folder a relative or absolute file path lands in (`.` for a bare file name).
fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks that the file `out` can be written: its folder exists, is a folder and can be
/// written into; `out` itself is not a folder and is none of `inputs`.
pub fn check_output_file(out: &Path, inputs: &[Input<'_>]) -> Result<()> {
    if out.as_os_str().is_empty() {
        return Err(refuse(out, "the output path is empty"));
    }
    if out.is_dir() {
        return Err(refuse(out, "is a folder; the output is a file (give a file name)"));
    }
    if out.file_name().is_none() {
        return Err(refuse(out, "does not name a file"));
    }
    let dir = parent_of(out);
    if !dir.exists() {
        return Err(refuse(out, format!("the folder {} does not exist", dir.display())));
    }
    if !dir.is_dir() {
        return Err(refuse(out, format!("{} is not a folder", dir.display())));
    }
    check_not_an_input(out, inputs)?;
    probe_writable(&dir, out)
}

/// Checks that the folder `out` can be made and written into: when it exists it is a folder
/// that can be written into, otherwise its nearest existing ancestor is; it is none of
/// `inputs`.
pub fn check_output_dir(out: &Path, inputs: &[Input<'_>]) -> Result<()> {
    if out.as_os_str().is_empty() {
        return Err(refuse(out, "the output path is empty"));
    }
    check_not_an_input(out, inputs)?;
    let mut dir = out.to_path_buf();
    loop {
        if dir.exists() {
            if !dir.is_dir() {
                return Err(refuse(out, format!("{} exists and is not a folder", dir.display())));
            }
            return probe_writable(&dir, out);
        }
        dir = parent_of(&dir);
    }
}

/// Refuses `out` when it names one of `inputs`.
pub fn check_not_an_input(out: &Path, inputs: &[Input<'_>]) -> Result<()> {
    match inputs.iter().find(|i| same_path(out, i.path)) {
        Some(i) => Err(refuse(
            out,
            format!("is {} ({}), an input of this command; refusing to overwrite it", i.what, i.path.display()),
        )),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_inputs_and_unwritable_places_are_refused() {
        let dir = std::env::temp_dir().join(format!("regtrack-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let gt = dir.join("gt.txt");
        std::fs::write(&gt, "x").unwrap();
        let inputs = [Input { what: "the ground truth", path: &gt }];
        check_output_file(&dir.join("out.txt"), &inputs).unwrap();
        let e = check_output_file(&gt, &inputs).unwrap_err().to_string();
        assert!(e.contains("the ground truth") && e.contains("refusing"), "{e}");
        // The same file by another spelling.
        let e = check_output_file(&dir.join("../").join(dir.file_name().unwrap()).join("gt.txt"), &inputs);
        assert!(e.is_err());
        assert!(check_output_file(&dir, &[]).unwrap_err().to_string().contains("is a folder"));
        assert!(check_output_file(&dir.join("missing/out.txt"), &[])
            .unwrap_err()
            .to_string()
            .contains("does not exist"));
        assert!(check_output_file(&gt.join("out.txt"), &[]).unwrap_err().to_string().contains("not a folder"));
        // /proc cannot be written into, not even by root.
        if Path::new("/proc/self").exists() {
            let e = check_output_file(Path::new("/proc/regtrack-out.txt"), &[]).unwrap_err().to_string();
            assert!(e.contains("cannot write"), "{e}");
            assert!(check_output_dir(Path::new("/proc/regtrack/a/b"), &[]).is_err());
        }
        check_output_dir(&dir.join("new/deeper"), &[]).unwrap();
        assert!(check_output_dir(&gt.join("sub"), &[]).unwrap_err().to_string().contains("not a folder"));
        assert!(!dir.join("new").exists(), "checking creates nothing");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1, "no probe file is left");
        std::fs::remove_dir_all(&dir).ok();
    }
}
