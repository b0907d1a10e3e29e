//! What `regtrack diagnose` writes for one AM × SSM ([`regtrack_core::diagnose`]): its cost
//! surfaces as a chart (MTF's Diagnostics plots: `f` and `∂f/∂p_s` along each parameter around
//! the ground truth) and its report as JSON.
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::{json, Value};

use crate::error::Result;
use crate::plot::{color, save_png, Chart, DrawResult, FAMILY};
use regtrack_core::diagnose::{Check, Quantity, Report, Surface};

/// Panels per row of the chart.
const COLUMNS: usize = 4;
const PANEL: (u32, u32) = (380, 250);

/// The cost surfaces of a report: per parameter, `f` above (spline and bilinear) and `∂f/∂p_s`
/// below (analytic and central differences).
struct Surfaces<'a>(&'a Report);

impl Surfaces<'_> {
    fn columns(&self) -> usize {
        self.0.surfaces.len().clamp(1, COLUMNS)
    }
    fn rows(&self) -> usize {
        2 * self.0.surfaces.len().div_ceil(self.columns())
    }
}

/// The range of `values`, widened where they are (nearly) constant.
fn span<'v>(values: impl Iterator<Item = &'v f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-9 * lo.abs().max(hi.abs()).max(1.0));
    (lo - pad, hi + pad)
}

/// A tick label on an axis spanning `span`: enough decimals to tell ticks apart, scientific
/// notation for very large or small spans, and no `-5.6e-17` for zero.
fn tick(v: f64, span: f64) -> String {
    if v.abs() <= span * 1e-9 {
        return "0".into();
    }
    if !(1e-3..1e5).contains(&span) {
        return format!("{v:.2e}");
    }
    let decimals = (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize;
    format!("{v:.decimals$}")
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x: &[f64],
    series: &[(&str, &[f64])],
    legend: SeriesLabelPosition,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (x0, x1) = span(x.iter());
    let (y0, y1) = span(series.iter().flat_map(|s| s.1.iter()));
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, 15))
        .margin(6)
        .x_label_area_size(28)
        .y_label_area_size(62)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .light_line_style(RGBColor(238, 238, 238))
        .x_labels(5)
        .y_labels(5)
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .x_desc("corner motion (px)")
        .label_style((FAMILY, 11))
        .draw()?;
    // The ground truth.
    chart.draw_series(std::iter::once(PathElement::new(vec![(0.0, y0), (0.0, y1)], BLACK.mix(0.35))))?;
    for (i, (label, ys)) in series.iter().enumerate() {
        let c = color(i);
        let width = if i == 0 { 3 } else { 1 };
        chart
            .draw_series(LineSeries::new(x.iter().copied().zip(ys.iter().copied()), c.stroke_width(width)))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(legend)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.4))
        .label_font((FAMILY, 11))
        .draw()?;
    Ok(())
}

impl Chart for Surfaces<'_> {
    fn size(&self) -> (u32, u32) {
        (PANEL.0 * self.columns() as u32, PANEL.1 * self.rows() as u32 + 36)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let r = self.0;
        root.fill(&WHITE)?;
        let flagged = r.flagged().count();
        let verdict = if !r.checks.is_empty() && flagged == 0 {
            "derivatives ok".to_string()
        } else if flagged > 0 {
            format!("{flagged} derivative(s) FLAGGED")
        } else {
            "no derivatives".to_string()
        };
        let body = root.titled(
            &format!("{} x {}: cost surfaces around the ground truth ({verdict})", r.am, r.ssm),
            (FAMILY, 20),
        )?;
        let cells = body.split_evenly((self.rows(), self.columns()));
        let names = r.ssm.param_names();
        for (s, surface) in r.surfaces.iter().enumerate() {
            let (row, col) = (2 * (s / self.columns()), s % self.columns());
            let name = names.get(s).copied().unwrap_or("p");
            let Surface { offsets_px, f, f_tracker, gradient, gradient_numerical, .. } = surface;
            panel(
                &cells[row * self.columns() + col],
                &format!("f along {name}"),
                offsets_px,
                &[("spline", f), ("bilinear (tracked)", f_tracker)],
                SeriesLabelPosition::LowerMiddle,
            )?;
            if !gradient.is_empty() {
                panel(
                    &cells[(row + 1) * self.columns() + col],
                    &format!("df/d{name}"),
                    offsets_px,
                    &[("analytic", gradient), ("central differences", gradient_numerical)],
                    SeriesLabelPosition::UpperRight,
                )?;
            }
        }
        root.present()?;
        Ok(())
    }
}

/// The file stem of a report's outputs: `AM_SSM` (`ncc+mi` becomes `ncc_mi`).
pub fn stem(r: &Report) -> String {
    format!("{}_{}", r.am.replace('+', "_"), r.ssm)
}

/// Writes `r`'s chart as `DIR/STEM.png` ([`stem`]).
pub fn write_surfaces(dir: &Path, r: &Report) -> Result<()> {
    save_png(&Surfaces(r), dir, &stem(r))
}

fn check_json(c: &Check) -> Value {
    json!({
        "name": c.name,
        "quantity": match c.quantity { Quantity::Gradient => "gradient", Quantity::Hessian => "hessian" },
        "exact": c.exact,
        "error": finite(c.error),
        "tolerance": c.tolerance,
        "cosine": finite(c.cosine),
        "flagged": c.flagged(),
        "analytic": c.analytic.iter().map(|v| finite(*v)).collect::<Vec<_>>(),
        "numerical": c.numerical.iter().map(|v| finite(*v)).collect::<Vec<_>>(),
    })
}

/// A number, or `null` where it is not finite (JSON has no NaN).
fn finite(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The report as JSON: the model pair, `p*`, the corner motion per parameter, each check with
/// its values and verdict, and the surfaces.
pub fn to_json(r: &Report) -> Value {
    json!({
        "am": r.am,
        "ssm": r.ssm.to_string(),
        "parameters": r.ssm.param_names(),
        "optimum": r.optimum,
        "corner_motion_px_per_unit": r.corner_motion,
        "note": r.note,
        "flagged": r.flagged().count(),
        "checks": r.checks.iter().map(check_json).collect::<Vec<_>>(),
        "surfaces": r.surfaces.iter().map(|s| json!({
            "parameter": r.ssm.param_names().get(s.param),
            "offsets": s.offsets,
            "offsets_px": s.offsets_px,
            "f": s.f.iter().map(|v| finite(*v)).collect::<Vec<_>>(),
            "f_tracker": s.f_tracker.iter().map(|v| finite(*v)).collect::<Vec<_>>(),
            "gradient": s.gradient.iter().map(|v| finite(*v)).collect::<Vec<_>>(),
            "gradient_numerical": s.gradient_numerical.iter().map(|v| finite(*v)).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}
