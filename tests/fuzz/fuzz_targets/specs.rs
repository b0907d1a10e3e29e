//! The tracker-spec grammar (template trackers, composites, presets), the `klt` point-tracker
//! string and TOML tracker files: any text parses or is refused with a message; what parses
//! prints canonically and parses back to the same tracker.
#![no_main]
use libfuzzer_sys::fuzz_target;
use regtrack::points::KltConfig;
use regtrack::spec::parse_toml;
use regtrack::Spec;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if text.len() > 4096 {
        return;
    }
    if let Ok(spec) = text.parse::<Spec>() {
        let printed = spec.to_string();
        let again: Spec =
            printed.parse().unwrap_or_else(|e| panic!("{text:?} prints as {printed:?}, which fails: {e}"));
        assert_eq!(again, spec, "{text:?} -> {printed:?}");
        assert_eq!(again.to_string(), printed);
        let _ = spec.validate();
    }
    if let Ok(k) = text.parse::<KltConfig>() {
        let printed = k.to_string();
        assert_eq!(printed.parse::<KltConfig>().ok(), Some(k), "{text:?} -> {printed:?}");
    }
    match parse_toml(text) {
        Ok(specs) => {
            for s in specs {
                let printed = s.to_string();
                assert_eq!(printed.parse::<Spec>().ok().as_ref(), Some(&s), "TOML {text:?} -> {printed:?}");
            }
        }
        Err((line, msg)) => assert!(line >= 1 && !msg.is_empty()),
    }
});
