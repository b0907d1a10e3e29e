//! `include/regtrack.h` is what cbindgen makes of the code today: regenerate it and compare
//! (`REGTRACK_BLESS=1 cargo test -p regtrack-capi --test header` writes it instead).
use std::path::Path;

#[test]
fn committed_header_matches_the_code() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    // cbindgen follows lib.rs's `mod` declarations into the other files.
    let builder = cbindgen::Builder::new().with_config(config).with_src(dir.join("src/lib.rs"));
    let mut generated = Vec::new();
    builder.generate().expect("cbindgen parses the crate").write(&mut generated);
    let generated = String::from_utf8(generated).unwrap();
    let path = dir.join("include/regtrack.h");
    if std::env::var_os("REGTRACK_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "include/regtrack.h differs from the code: run `REGTRACK_BLESS=1 cargo test -p regtrack-capi --test header` and commit it"
    );
}

/// `regtrack_status_name` names every code of the header's `regtrack_status` with the header's
/// own spelling (C has no reflection, so the names are a table; this keeps it true).
#[test]
fn every_status_code_has_its_header_name() {
    let header = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("include/regtrack.h")).unwrap();
    let start = header.find("typedef enum regtrack_status {").expect("the status enum");
    let body = &header[start..start + header[start..].find("} regtrack_status;").unwrap()];
    let codes: Vec<(String, i32)> = body
        .lines()
        .filter_map(|l| l.trim().trim_end_matches(',').split_once(" = "))
        .map(|(name, v)| (name.to_string(), v.parse().unwrap()))
        .collect();
    assert!(codes.len() >= 11, "{codes:?}");
    for (name, code) in &codes {
        let got = unsafe { std::ffi::CStr::from_ptr(regtrack_c::regtrack_status_name(*code)) };
        assert_eq!(got.to_str().unwrap(), name, "code {code}");
    }
    let past = codes.iter().map(|c| c.1).max().unwrap() + 1;
    let unknown = unsafe { std::ffi::CStr::from_ptr(regtrack_c::regtrack_status_name(past)) };
    assert_eq!(unknown.to_str().unwrap(), "REGTRACK_UNKNOWN_STATUS");
}
