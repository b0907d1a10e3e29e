//! Results of an evaluation: one JSON file per (tracker, sequence) pair, written atomically
//! when the pair is finished (so an interrupted run loses only the pairs in progress), and the
//! tables made from them: `results.csv` (a row per pair) and `results.json` (the pairs'
//! figures plus, per dataset and tracker, the pooled success-rate curve, its area, the success
//! rate at `t_p`, against σ for a synthetic benchmark, the failures and the update time).
//!
//! Layout of a results folder: `run.json` (the plan: trackers × sequences, and the shard),
//! `pairs/DATASET/SEQUENCE/TRACKER.json`, `results.csv`, `results.json`, `report/`.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::dataset::ProtocolKind;
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::metrics::{curve_area, curve_thresholds, success_curve, FAILED_ERROR};

/// Update-time statistics of a pair, milliseconds per update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Updates timed.
    pub updates: usize,
    /// Mean update time, ms.
    pub mean_ms: f64,
    /// Standard deviation of the update time, ms.
    pub std_ms: f64,
}

impl Timing {
    /// From the sum and the sum of squares of `n` times (ms).
    pub fn from_sums(n: usize, sum: f64, sum_sq: f64) -> Self {
        if n == 0 {
            return Self::default();
        }
        let mean = sum / n as f64;
        Self { updates: n, mean_ms: mean, std_ms: (sum_sq / n as f64 - mean * mean).max(0.0).sqrt() }
    }

    /// `(n, sum, sum of squares)`, to pool several.
    pub fn sums(&self) -> (usize, f64, f64) {
        let n = self.updates as f64;
        (self.updates, n * self.mean_ms, n * (self.std_ms * self.std_ms + self.mean_ms * self.mean_ms))
    }

    /// Pools several.
    pub fn pool<'a>(all: impl IntoIterator<Item = &'a Timing>) -> Self {
        let (mut n, mut s, mut q) = (0, 0.0, 0.0);
        for t in all {
            let (a, b, c) = t.sums();
            (n, s, q) = (n + a, s + b, q + c);
        }
        Self::from_sums(n, s, q)
    }
}

/// What one tracker scored on one sequence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairResult {
    /// The tracker's canonical spec.
    pub tracker: String,
    /// The dataset.
    pub dataset: String,
    /// The sequence.
    pub sequence: String,
    /// The synthetic warp σ, px.
    pub sigma: Option<f64>,
    /// The protocol.
    pub protocol: ProtocolKind,
    /// Frames in the sequence.
    pub frames: usize,
    /// `E_AL` of every frame of the success-rate runs (all subsequences pooled, or every
    /// reset-to-init frame), [`FAILED_ERROR`] for failed frames.
    pub errors: Vec<f64>,
    /// Failures: of the re-initialisation test, or reset-to-init frames with `E_AL > 20` px.
    pub failures: usize,
    /// Frames the re-initialisation test scored (0 for reset-to-init).
    pub reinit_frames: usize,
    /// Times the tracker could not be initialised on the ground truth (a textureless, degenerate
    /// or out-of-image region): runs that never started, whose frames all score as failed, or
    /// re-initialisations moved to a later frame. Not 0 means the scores say little of the
    /// tracker's accuracy on this sequence.
    #[serde(default)]
    pub not_initialised: usize,
    /// Update time.
    pub timing: Timing,
}

impl PairResult {
    /// Success rate at `tp` (`E_AL ≤ tp`, as on the curve).
    pub fn success_rate(&self, tp: f64) -> f64 {
        rate(&self.errors, tp)
    }

    /// Mean `E_AL` of the frames not marked failed.
    pub fn mean_error(&self) -> Option<f64> {
        let ok: Vec<f64> = self.errors.iter().copied().filter(|&e| e < FAILED_ERROR).collect();
        (!ok.is_empty()).then(|| ok.iter().sum::<f64>() / ok.len() as f64)
    }
}

fn rate(errors: &[f64], tp: f64) -> f64 {
    if errors.is_empty() {
        0.0
    } else {
        errors.iter().filter(|&&e| e <= tp).count() as f64 / errors.len() as f64
    }
}

/// The file name a tracker's results get (its canonical spec with `/` as `_`).
pub fn tracker_file_name(tracker: &str) -> String {
    format!("{}.json", tracker.replace('/', "_"))
}

/// Where a pair's result lives in a results folder.
pub fn pair_path(dir: &Path, dataset: &str, sequence: &str, tracker: &str) -> PathBuf {
    dir.join("pairs").join(dataset).join(sequence).join(tracker_file_name(tracker))
}

/// Writes a pair's result atomically.
pub fn write_pair(dir: &Path, r: &PairResult) -> Result<()> {
    let p = pair_path(dir, &r.dataset, &r.sequence, &r.tracker);
    let parent = p.parent().expect("pair paths have a folder");
    std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    write_atomic(&p, serde_json::to_string(r).expect("results serialise").as_bytes())
}

/// Reads a pair's result if it is there and is the pair asked for (`None` otherwise, so that
/// it is run again).
pub fn read_pair(dir: &Path, dataset: &str, sequence: &str, tracker: &str) -> Option<PairResult> {
    let text = std::fs::read_to_string(pair_path(dir, dataset, sequence, tracker)).ok()?;
    let r: PairResult = serde_json::from_str(&text).ok()?;
    (r.tracker == tracker && r.dataset == dataset && r.sequence == sequence).then_some(r)
}

/// Every file below `dir` (recursively), with its file name; nothing when `dir` does not exist.
pub(crate) fn files_under(dir: &Path) -> Result<Vec<(PathBuf, String)>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        if !d.is_dir() {
            continue;
        }
        for e in std::fs::read_dir(&d).map_err(|e| Error::io(&d, e))? {
            let p = e.map_err(|e| Error::io(&d, e))?.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
                out.push((p, name));
            }
        }
    }
    Ok(out)
}

/// Every pair result under `dir/pairs` (temporary files of an interrupted write are skipped),
/// sorted by dataset, sequence and tracker.
pub fn load_pairs(dir: &Path) -> Result<Vec<PairResult>> {
    let root = dir.join("pairs");
    if !root.is_dir() {
        return Err(Error::Sequence { path: dir.into(), msg: "no pairs/ folder: not a results folder".into() });
    }
    let mut out = Vec::new();
    for (p, name) in files_under(&root)? {
        if name.ends_with(".json") && !name.starts_with('.') {
            let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
            let r: PairResult = serde_json::from_str(&text).map_err(|e| Error::Parse {
                path: p.clone(),
                line: e.line(),
                msg: format!("malformed pair result: {e}"),
            })?;
            out.push(r);
        }
    }
    out.sort_by(|a, b| (&a.dataset, &a.sequence, &a.tracker).cmp(&(&b.dataset, &b.sequence, &b.tracker)));
    Ok(out)
}

/// One tracker on one dataset, all its sequences pooled (frame-weighted).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Aggregate {
    /// Dataset.
    pub dataset: String,
    /// Tracker.
    pub tracker: String,
    /// Sequences pooled.
    pub sequences: usize,
    /// Frames scored.
    pub frames: usize,
    /// Success rate at `t_p`.
    pub success_rate: f64,
    /// The success-rate curve at [`curve_thresholds`].
    pub curve: Vec<f64>,
    /// Its area ([`curve_area`]).
    pub auc: f64,
    /// Failures, summed.
    pub failures: usize,
    /// Initialisations refused, summed ([`PairResult::not_initialised`]).
    pub not_initialised: usize,
    /// `(σ, success rate at t_p)` for a synthetic benchmark.
    pub sr_vs_sigma: Vec<(f64, f64)>,
    /// Pooled update time.
    pub timing: Timing,
}

/// Pools `pairs` per (dataset, tracker), in the order trackers first appear.
pub fn aggregate(pairs: &[PairResult], tp: f64) -> Vec<Aggregate> {
    let mut order: Vec<(String, String)> = Vec::new();
    let mut groups: BTreeMap<(String, String), Vec<&PairResult>> = BTreeMap::new();
    for p in pairs {
        let key = (p.dataset.clone(), p.tracker.clone());
        if !groups.contains_key(&key) {
            order.push(key.clone());
        }
        groups.entry(key).or_default().push(p);
    }
    order.sort_by(|a, b| a.0.cmp(&b.0));
    order
        .into_iter()
        .map(|key| {
            let g = &groups[&key];
            let errors: Vec<f64> = g.iter().flat_map(|p| p.errors.iter().copied()).collect();
            let curve = success_curve(&errors);
            let mut by_sigma: BTreeMap<u64, (f64, Vec<f64>)> = BTreeMap::new();
            for p in g.iter().filter(|p| p.sigma.is_some()) {
                let s = p.sigma.expect("filtered");
                by_sigma.entry(s.to_bits()).or_insert((s, vec![])).1.extend(&p.errors);
            }
            let mut sr_vs_sigma: Vec<(f64, f64)> = by_sigma.into_values().map(|(s, e)| (s, rate(&e, tp))).collect();
            sr_vs_sigma.sort_by(|a, b| a.0.total_cmp(&b.0));
            Aggregate {
                dataset: key.0.clone(),
                tracker: key.1.clone(),
                sequences: g.len(),
                frames: errors.len(),
                success_rate: rate(&errors, tp),
                curve: curve.to_vec(),
                auc: curve_area(&curve),
                failures: g.iter().map(|p| p.failures).sum(),
                not_initialised: g.iter().map(|p| p.not_initialised).sum(),
                sr_vs_sigma,
                timing: Timing::pool(g.iter().map(|p| &p.timing)),
            }
        })
        .collect()
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The CSV header of `results.csv`; the timing columns come last.
pub const CSV_HEADER: &str = "tracker,dataset,sequence,sigma,protocol,frames,scored_frames,success_rate_tp,auc,mean_error_px,failures,not_initialised,updates,mean_update_ms,std_update_ms";

/// `results.csv`: one row per pair.
pub fn format_csv(pairs: &[PairResult], tp: f64) -> String {
    // No comment line: a plain CSV reader must load it; t_p is in run.json and results.json.
    let _ = tp;
    let mut s = format!("{CSV_HEADER}\n");
    for p in pairs {
        let auc = curve_area(&success_curve(&p.errors));
        writeln!(
            s,
            "{},{},{},{},{},{},{},{:.6},{:.6},{},{},{},{},{:.6},{:.6}",
            csv_field(&p.tracker),
            csv_field(&p.dataset),
            csv_field(&p.sequence),
            p.sigma.map(|v| v.to_string()).unwrap_or_default(),
            serde_json::to_value(p.protocol).expect("serialises").as_str().unwrap_or_default(),
            p.frames,
            p.errors.len(),
            p.success_rate(tp),
            auc,
            p.mean_error().map(|e| format!("{e:.6}")).unwrap_or_default(),
            p.failures,
            p.not_initialised,
            p.timing.updates,
            p.timing.mean_ms,
            p.timing.std_ms,
        )
        .expect("write to String");
    }
    s
}

/// `results.json`: the thresholds, the per-pair figures and the aggregates.
pub fn format_json(pairs: &[PairResult], tp: f64) -> String {
    let rows: Vec<serde_json::Value> = pairs
        .iter()
        .map(|p| {
            serde_json::json!({
                "tracker": p.tracker, "dataset": p.dataset, "sequence": p.sequence, "sigma": p.sigma,
                "protocol": p.protocol, "frames": p.frames, "scored_frames": p.errors.len(),
                "success_rate_tp": p.success_rate(tp), "auc": curve_area(&success_curve(&p.errors)),
                "mean_error_px": p.mean_error(), "failures": p.failures, "not_initialised": p.not_initialised, "reinit_frames": p.reinit_frames,
                "timing": p.timing,
            })
        })
        .collect();
    let doc = serde_json::json!({
        "tp": tp,
        "thresholds": curve_thresholds().to_vec(),
        "pairs": rows,
        "aggregates": aggregate(pairs, tp),
    });
    serde_json::to_string_pretty(&doc).expect("serialises")
}

/// Writes `results.csv` and `results.json` of `pairs` into `dir`, atomically.
pub fn write_tables(dir: &Path, pairs: &[PairResult], tp: f64) -> Result<()> {
    write_atomic(dir.join("results.csv"), format_csv(pairs, tp).as_bytes())?;
    write_atomic(dir.join("results.json"), format_json(pairs, tp).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(tracker: &str, seq: &str, sigma: Option<f64>, errors: Vec<f64>, failures: usize) -> PairResult {
        PairResult {
            tracker: tracker.into(),
            dataset: "d".into(),
            sequence: seq.into(),
            sigma,
            protocol: ProtocolKind::ResetToInit,
            frames: errors.len() + 1,
            errors,
            failures,
            reinit_frames: 0,
            not_initialised: 0,
            timing: Timing::from_sums(2, 3.0, 5.0),
        }
    }

    #[test]
    fn aggregates_pool_frames_and_timings() {
        let pairs = vec![
            pair("a/b/c", "s1", Some(1.0), vec![0.5, 1.5, 3.0, FAILED_ERROR], 1),
            pair("a/b/c", "s2", Some(2.0), vec![2.0, 2.5], 0),
            pair("x/y/z,lm", "s1", Some(1.0), vec![0.1], 0),
        ];
        let a = aggregate(&pairs, 2.0);
        assert_eq!(a.len(), 2);
        assert_eq!((a[0].tracker.as_str(), a[0].frames, a[0].failures), ("a/b/c", 6, 1));
        assert!((a[0].success_rate - 3.0 / 6.0).abs() < 1e-12);
        assert_eq!(a[0].sr_vs_sigma, vec![(1.0, 0.5), (2.0, 0.5)]);
        // Timing: two pairs of 2 updates of 1 and 2 ms: mean 1.5, std 0.5.
        assert_eq!(a[0].timing.updates, 4);
        assert!((a[0].timing.mean_ms - 1.5).abs() < 1e-12 && (a[0].timing.std_ms - 0.5).abs() < 1e-12);
        let csv = format_csv(&pairs, 2.0);
        assert!(csv.lines().nth(3).unwrap().starts_with("\"x/y/z,lm\",d,s1,1,reset-to-init,2,1,1.000000,"), "{csv}");
        assert!(csv.starts_with(CSV_HEADER), "no comment line before the header: {csv}");
        assert_eq!(pairs[0].mean_error(), Some(5.0 / 3.0));
    }

    #[test]
    fn pairs_round_trip_through_files() {
        let dir = std::env::temp_dir().join(format!("regtrack-results-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let p = pair("esm/ncc/homography,lm", "camera_s01", Some(1.0), vec![0.25, 1e3], 1);
        write_pair(&dir, &p).unwrap();
        // A temporary file of an interrupted write is ignored.
        let tmp = pair_path(&dir, "d", "camera_s01", "x").with_file_name(".x.json.1.tmp");
        std::fs::write(&tmp, "{trunc").unwrap();
        assert_eq!(load_pairs(&dir).unwrap(), vec![p.clone()]);
        assert_eq!(read_pair(&dir, "d", "camera_s01", &p.tracker), Some(p.clone()));
        assert_eq!(read_pair(&dir, "d", "camera_s02", &p.tracker), None);
        std::fs::remove_dir_all(&dir).ok();
    }
}
