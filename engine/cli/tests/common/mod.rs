//! Helpers shared by the command-line tests (each test file includes this module).
#![allow(dead_code)]
use std::path::{Path, PathBuf};

/// A fresh, empty directory for the test `tag` of this test binary and process.
pub fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regtrack-{}-{tag}-{}", env!("CARGO_CRATE_NAME"), std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The repository's `fixtures` folder.
pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures")
}

/// The path of the fixture image `name`.
pub fn fixture(name: &str) -> String {
    format!("{}/images/{name}", fixtures().display())
}

/// A path as an argument.
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `results.json` in `dir` without its timing objects (the only figures that differ between
/// runs).
pub fn results_without_timing(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("results.json")).unwrap()).unwrap();
    for key in ["pairs", "aggregates"] {
        for p in v[key].as_array_mut().unwrap() {
            p.as_object_mut().unwrap().remove("timing");
        }
    }
    v
}
