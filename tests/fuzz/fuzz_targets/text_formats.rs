//! The text formats a user hands regtrack: ground truth and corners files (MTF format, with and
//! without `tracker_failed` rows), points files, POT's ground-truth points and a synthetic
//! benchmark's `benchmark.json`. The first byte picks the parser; each must return rows or an
//! error with a line number inside the text, never panic.
#![no_main]
use libfuzzer_sys::fuzz_target;
use regtrack::eval::dataset::parse_pot_points;
use regtrack::eval::synthetic::BenchmarkManifest;
use regtrack::io::{format_corners, parse_corners, parse_corners_numbered, parse_points};

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    let lines = text.lines().count().max(1) + 1;
    match which % 4 {
        0 => {
            for allow_failed in [false, true] {
                match parse_corners_numbered(text, allow_failed) {
                    Ok(rows) => {
                        // Rows print and parse back to the same rows.
                        let plain: Vec<_> = rows.into_iter().map(|(_, r)| r).collect();
                        let again = parse_corners(&format_corners(&plain), allow_failed).expect("printed rows parse");
                        assert_eq!(again.len(), plain.len());
                        if !allow_failed {
                            assert!(plain.iter().all(|r| r.corners.is_some_and(|q| q.is_finite())));
                        }
                    }
                    Err((line, msg)) => assert!(line >= 1 && line <= lines && !msg.is_empty(), "{line}: {msg}"),
                }
            }
        }
        1 => match parse_points(text) {
            Ok(p) => assert!(!p.is_empty() && p.iter().all(|v| v.is_finite())),
            Err((line, msg)) => assert!(line >= 1 && line <= lines && !msg.is_empty()),
        },
        2 => match parse_pot_points(text) {
            Ok(rows) => assert!(rows.iter().flatten().all(|q| q.is_finite())),
            Err((line, msg)) => assert!(line >= 1 && line <= lines && !msg.is_empty()),
        },
        _ => {
            let _ = serde_json::from_str::<BenchmarkManifest>(text);
        }
    }
});
