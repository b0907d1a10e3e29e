//! Reports of a results folder (`regtrack eval report DIR`), as in thesis Ch. 9: per dataset,
//! the success-rate curves over `t_p ∈ [0, 20]` with their areas in the legend (Figs. 9.1-9.2),
//! for a synthetic benchmark the success rate at `t_p` against σ (Figs. 9.3-9.17), and the
//! failures as bars; PNG and SVG each ([`crate::plot`]), and `summary.md`, a markdown table of
//! the same figures.
use std::fmt::Write as _;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::plot::{color, save, Chart, DrawResult, FAMILY};

use super::results::{aggregate, load_pairs, Aggregate};
use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::metrics::curve_thresholds;

struct Lines<'a> {
    title: String,
    x_desc: &'a str,
    y_desc: &'a str,
    x_range: (f64, f64),
    series: Vec<(String, Vec<(f64, f64)>)>,
    points: bool,
}

impl Chart for Lines<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 600)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(self.x_range.0..self.x_range.1, 0f64..1.02f64)?;
        chart
            .configure_mesh()
            .light_line_style(RGBColor(238, 238, 238))
            .x_desc(self.x_desc)
            .y_desc(self.y_desc)
            .label_style((FAMILY, 14))
            .draw()?;
        for (i, (label, pts)) in self.series.iter().enumerate() {
            let c = color(i);
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(2)));
            if self.points {
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FAMILY, 14))
            .draw()?;
        root.present()?;
        Ok(())
    }
}

struct Bars {
    title: String,
    bars: Vec<(String, f64)>,
}

impl Chart for Bars {
    fn size(&self) -> (u32, u32) {
        (900, 120 + 34 * self.bars.len() as u32)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let n = self.bars.len();
        // Counts on an integer axis (no repeated "0 0 1 1" ticks), with room for the value
        // labels; one row per bar (rows 0..=n-1, none left empty).
        let top = (self.bars.iter().map(|b| b.1).fold(0.0, f64::max) * 1.15).ceil().max(1.0) as u32;
        let longest = self.bars.iter().map(|b| b.0.len()).max().unwrap_or(4) as u32;
        let labels: Vec<String> = self.bars.iter().map(|b| b.0.clone()).collect();
        let rows = n.max(1) as i32;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FAMILY, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size((longest * 8 + 20).min(420))
            .build_cartesian_2d(0u32..top, (0..rows - 1).into_segmented())?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .y_labels(n.max(1))
            .x_labels((top as usize + 1).min(11))
            .y_label_formatter(&|y| match y {
                // Row k (from the bottom) is bar n - 1 - k.
                SegmentValue::CenterOf(k) if (*k as usize) < n => labels[n - 1 - *k as usize].clone(),
                _ => String::new(),
            })
            .x_desc("failures")
            .label_style((FAMILY, 14))
            .draw()?;
        for (i, (_, v)) in self.bars.iter().enumerate() {
            let k = (n - 1 - i) as i32;
            let v = v.round() as u32;
            let bar = Rectangle::new([(0, SegmentValue::Exact(k)), (v, SegmentValue::Exact(k + 1))], color(i).filled());
            chart.draw_series(std::iter::once(bar))?;
            let label =
                EmptyElement::at((v, SegmentValue::CenterOf(k))) + Text::new(format!("{v}"), (6, -7), (FAMILY, 14));
            chart.draw_series(std::iter::once(label))?;
        }
        root.present()?;
        Ok(())
    }
}

fn file_stem(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

/// Which results a report shows and where it goes.
#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    /// Only these trackers (canonical specs), in this order; empty: all.
    pub trackers: Vec<String>,
    /// The output folder; `None`: `DIR/report`.
    pub out: Option<std::path::PathBuf>,
}

/// Writes the report of the results folder `dir` (default `DIR/report/`): the plots of every
/// dataset and `summary.md`; returns the files' stems written.
pub fn write_report(dir: &Path, tp: f64, opts: &ReportOptions) -> Result<Vec<String>> {
    let mut pairs = load_pairs(dir)?;
    // Only the pairs of the run's plan: a results folder shows what its run.json says.
    let manifest: Option<super::runner::RunManifest> =
        std::fs::read_to_string(dir.join("run.json")).ok().and_then(|t| serde_json::from_str(&t).ok());
    if let Some(m) = &manifest {
        pairs.retain(|p| {
            m.trackers.contains(&p.tracker) && m.sequences.iter().any(|(d, s)| (d, s) == (&p.dataset, &p.sequence))
        });
    }
    if !opts.trackers.is_empty() {
        if let Some(t) = opts.trackers.iter().find(|t| !pairs.iter().any(|p| &p.tracker == *t)) {
            return Err(Error::Config(format!("no results for tracker '{t}' in {}", dir.display())));
        }
        pairs.retain(|p| opts.trackers.contains(&p.tracker));
    }
    if pairs.is_empty() {
        return Err(Error::Sequence { path: dir.into(), msg: "no results to report".into() });
    }
    let mut aggs = aggregate(&pairs, tp);
    // Trackers in the order the run listed them, where there is a run manifest.
    if let Some(m) = &manifest {
        let order = if opts.trackers.is_empty() { &m.trackers } else { &opts.trackers };
        let rank = |t: &str| order.iter().position(|x| x == t).unwrap_or(usize::MAX);
        aggs.sort_by(|a, b| a.dataset.cmp(&b.dataset).then(rank(&a.tracker).cmp(&rank(&b.tracker))));
    }
    let out = opts.out.clone().unwrap_or_else(|| dir.join("report"));
    std::fs::create_dir_all(&out).map_err(|e| Error::io(&out, e))?;
    let mut datasets: Vec<&str> = aggs.iter().map(|a| a.dataset.as_str()).collect();
    datasets.dedup();
    let t = curve_thresholds();
    let mut written = Vec::new();
    let mut md = String::from("# Evaluation summary\n\n");
    writeln!(
        md,
        "Success rate (SR) at t_p = {tp} px; AUC = area under the SR curve over t_p in [1, 20] (thesis legends, max ≈ 19); \
         failures: re-initialisation test (real data) or frames with E_AL > 20 px (synthetic, reset to the initial box each frame); \
         not initialised: times the tracker could not be initialised on the ground truth (a textureless, degenerate or out-of-image region; \
         those runs score every frame as failed); update time per frame, mean ± std.\n"
    )
    .expect("write to String");
    for d in datasets {
        let mine: Vec<&Aggregate> = aggs.iter().filter(|a| a.dataset == d).collect();
        let stem = file_stem(d);
        let curve = Lines {
            title: format!("{d}: success rate"),
            x_desc: "threshold t_p (px)",
            y_desc: "success rate",
            x_range: (0.0, 20.0),
            series: mine
                .iter()
                .map(|a| {
                    (format!("{}: {:.3}", a.tracker, a.auc), t.iter().copied().zip(a.curve.iter().copied()).collect())
                })
                .collect(),
            points: false,
        };
        save(&curve, &out, &format!("sr_curve_{stem}"))?;
        written.push(format!("sr_curve_{stem}"));
        let synthetic = mine.iter().any(|a| !a.sr_vs_sigma.is_empty());
        if synthetic {
            let lo = mine.iter().flat_map(|a| a.sr_vs_sigma.iter().map(|p| p.0)).fold(f64::INFINITY, f64::min);
            let hi = mine.iter().flat_map(|a| a.sr_vs_sigma.iter().map(|p| p.0)).fold(f64::NEG_INFINITY, f64::max);
            let pad = ((hi - lo) * 0.03).max(0.25);
            let mean_sr = |a: &Aggregate| a.sr_vs_sigma.iter().map(|p| p.1).sum::<f64>() / a.sr_vs_sigma.len() as f64;
            let sigma = Lines {
                title: format!("{d}: success rate at t_p = {tp} px against sigma"),
                x_desc: "sigma (px)",
                y_desc: "success rate",
                x_range: (lo - pad, hi + pad),
                series: mine
                    .iter()
                    .map(|a| (format!("{}: {:.3}", a.tracker, mean_sr(a)), a.sr_vs_sigma.clone()))
                    .collect(),
                points: true,
            };
            save(&sigma, &out, &format!("sr_vs_sigma_{stem}"))?;
            written.push(format!("sr_vs_sigma_{stem}"));
        }
        let bars = Bars {
            title: format!("{d}: failures"),
            bars: mine.iter().map(|a| (a.tracker.clone(), a.failures as f64)).collect(),
        };
        save(&bars, &out, &format!("failures_{stem}"))?;
        written.push(format!("failures_{stem}"));

        writeln!(md, "## {d}\n").expect("write to String");
        writeln!(
            md,
            "| tracker | sequences | frames | SR@{tp} | AUC | failures | not initialised | update ms (mean ± std) |"
        )
        .expect("w");
        writeln!(md, "|---|---:|---:|---:|---:|---:|---:|---:|").expect("w");
        for a in &mine {
            writeln!(
                md,
                "| `{}` | {} | {} | {:.3} | {:.3} | {} | {} | {:.3} ± {:.3} |",
                a.tracker,
                a.sequences,
                a.frames,
                a.success_rate,
                a.auc,
                a.failures,
                a.not_initialised,
                a.timing.mean_ms,
                a.timing.std_ms
            )
            .expect("w");
        }
        let refused: Vec<&super::results::PairResult> =
            pairs.iter().filter(|p| p.dataset == d && p.not_initialised > 0).collect();
        if !refused.is_empty() {
            writeln!(md, "\n**The tracker could not be initialised** (its frames there score as failed):\n")
                .expect("w");
            for p in refused {
                writeln!(md, "- `{}` on `{}`: {} time(s)", p.tracker, p.sequence, p.not_initialised).expect("w");
            }
        }
        if synthetic {
            let sigmas: Vec<f64> = mine[0].sr_vs_sigma.iter().map(|p| p.0).collect();
            writeln!(md, "\nSR@{tp} against sigma:\n").expect("w");
            let head: Vec<String> = sigmas.iter().map(|s| format!("σ={s}")).collect();
            writeln!(md, "| tracker | {} |", head.join(" | ")).expect("w");
            writeln!(md, "|---|{}", "---:|".repeat(sigmas.len())).expect("w");
            for a in &mine {
                let v: Vec<String> = a.sr_vs_sigma.iter().map(|p| format!("{:.3}", p.1)).collect();
                writeln!(md, "| `{}` | {} |", a.tracker, v.join(" | ")).expect("w");
            }
        }
        writeln!(
            md,
            "\nPlots: `sr_curve_{stem}`, {}`failures_{stem}` (.png, .svg).\n",
            if synthetic { format!("`sr_vs_sigma_{stem}`, ") } else { String::new() }
        )
        .expect("w");
    }
    write_atomic(out.join("summary.md"), md.as_bytes())?;
    Ok(written)
}
