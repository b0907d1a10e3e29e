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
