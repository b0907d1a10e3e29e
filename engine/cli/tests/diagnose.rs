//! `regtrack diagnose` on the coins fixture: a chart and a report for every AM × SSM, no exact
//! derivative flagged; one tracker spec; bad arguments are clear errors that write nothing.
//! (That a wrong derivative is flagged is shown by the library: `diagnose::tests`.)
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use regtrack::{AmKind, SsmKind};

fn coins() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/datasets/folder/coins")
}

fn regtrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_regtrack")).args(args).output().expect("run regtrack")
}

fn temp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("regtrack-diagnose-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn diagnose(out: &Path, extra: &[&str]) -> Output {
    let (seq, gt) = (coins(), coins().join("groundtruth.txt"));
    let mut args =
        vec!["diagnose", seq.to_str().unwrap(), "--gt", gt.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    regtrack(&args)
}

#[test]
fn every_am_and_ssm_gets_a_chart_and_a_report_with_nothing_flagged() {
    let out = temp("all");
    let o = diagnose(&out, &["--samples", "3", "--frame", "3"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let pairs = AmKind::ALL.len() * SsmKind::ALL.len();
    assert!(stdout.contains(&format!("{pairs} AM x SSM pairs diagnosed")), "{stdout}");
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(json["flagged"], 0, "{stdout}");
    assert_eq!(json["current_frame"], "frame00004.jpg");
    let reports = json["reports"].as_array().unwrap();
    assert_eq!(reports.len(), pairs);
    let text = std::fs::read_to_string(out.join("report.txt")).unwrap();
    for am in AmKind::ALL {
        for ssm in SsmKind::ALL {
            let r = reports.iter().find(|r| r["am"] == am.name() && r["ssm"] == ssm.to_string()).expect("a report");
            let checks = r["checks"].as_array().unwrap();
            let surfaces = r["surfaces"].as_array().unwrap();
            assert_eq!(surfaces.len(), ssm.dof(), "{am} x {ssm}");
            assert!(surfaces.iter().all(|s| s["f"].as_array().unwrap().len() == 3));
            if am == AmKind::Sad {
                assert!(checks.is_empty() && r["note"].as_str().unwrap().contains("no derivatives"));
            } else {
                assert_eq!(checks.len(), 6, "{am} x {ssm}");
                // The exact checks held; on these real frames the gradients are large enough to
                // mean something.
                for c in checks.iter().filter(|c| c["exact"] == true) {
                    assert!(c["error"].as_f64().unwrap() <= c["tolerance"].as_f64().unwrap(), "{am} x {ssm}: {c}");
                    assert!(c["analytic"].as_array().unwrap().iter().any(|v| v.as_f64().unwrap().abs() > 1e-9));
                }
            }
            assert!(text.contains(&format!("{} x {ssm} (p* =", am.name())), "{am} x {ssm} in report.txt");
            let png = out.join(format!("{}_{ssm}.png", am.name()));
            let img = image::open(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
            assert!(img.width() >= 380 && img.height() >= 500, "{}", png.display());
        }
    }
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn one_tracker_spec_with_its_constants() {
    let out = temp("spec");
    let o = diagnose(&out, &["--tracker", "iclk/ccre/similitude,res=30,bins=8", "--samples", "5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let r = &json["reports"][0];
    assert_eq!((r["am"].as_str(), r["ssm"].as_str()), (Some("ccre"), Some("similitude")));
    assert_eq!(r["parameters"], serde_json::json!(["tx", "ty", "a", "b"]));
    assert!(out.join("ccre_similitude.png").is_file());
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 3, "the chart, report.txt and report.json");
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn bad_arguments_are_clear_errors_that_write_nothing() {
    let out = temp("bad");
    let seq = coins();
    let cases: [(Vec<&str>, &str); 7] = [
        (vec!["--tracker", "fclk/ssd/homography,rgb"], "rgb"),
        (vec!["--tracker", "fclk/ssd/homography,ilm=gb"], "ilm"),
        (vec!["--frame", "40"], "--frame 40"),
        (vec!["--am", "nope"], "nope"),
        (vec!["--range-px", "-1"], "--range-px"),
        (vec!["--samples", "1"], "--samples"),
        (vec!["--tracker", "fclk/ssd/homography,res=1"], "sampling grid 1x1"),
    ];
    for (extra, want) in cases {
        let o = diagnose(&out, &extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{extra:?}: {err}");
        assert!(!out.join("report.json").exists(), "{extra:?} wrote a report");
    }
    // Never over an input: a ground truth that is the report's name in the output folder.
    let gt_dir = temp("gt");
    std::fs::create_dir_all(&gt_dir).unwrap();
    let gt = gt_dir.join("report.txt");
    std::fs::copy(seq.join("groundtruth.txt"), &gt).unwrap();
    let before = std::fs::read(&gt).unwrap();
    let o = regtrack(&[
        "diagnose",
        seq.to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
        "--out",
        gt_dir.to_str().unwrap(),
        "--tracker",
        "fclk/ssd/translation",
        "--samples",
        "2",
    ]);
    assert!(
        !o.status.success() && String::from_utf8_lossy(&o.stderr).contains("ground truth"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(std::fs::read(&gt).unwrap(), before);
    std::fs::remove_dir_all(&gt_dir).unwrap();
    // Never into the sequence folder.
    let o = diagnose(&seq, &[]);
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("sequence folder"));
    assert!(!seq.join("report.json").exists());
}
