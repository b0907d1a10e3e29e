//! Progress of long work on stderr: a bar with ETA when stderr is a terminal, otherwise a plain
//! line at most every few seconds (for logs and batch schedulers), and nothing when quiet.
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How often the plain-line mode prints.
pub const LINE_INTERVAL: Duration = Duration::from_secs(5);

/// A progress report of `total` units of work (frames, sequences, ...).
pub struct Progress {
    label: String,
    unit: &'static str,
    total: u64,
    done: AtomicU64,
    mode: Mode,
    started: Instant,
}

enum Mode {
    Quiet,
    Bar(ProgressBar),
    Lines { last: Mutex<Instant>, interval: Duration },
}

impl Progress {
    /// A report labelled `label` (e.g. "track"), counting `unit`s (e.g. "frames"); silent when
    /// `quiet`. `REGTRACK_PROGRESS_INTERVAL` (seconds) overrides the plain-line interval.
    pub fn new(label: impl Into<String>, unit: &'static str, total: u64, quiet: bool) -> Self {
        let label = label.into();
        let mode = if quiet {
            Mode::Quiet
        } else if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
            let template = format!("{{msg}} [{{bar:40}}] {{pos}}/{{len}} {unit}, ETA {{eta}}");
            bar.set_style(ProgressStyle::with_template(&template).expect("valid template").progress_chars("=> "));
            bar.set_message(label.clone());
            Mode::Bar(bar)
        } else {
            let interval = std::env::var("REGTRACK_PROGRESS_INTERVAL")
                .ok()
                .and_then(|s| s.parse::<f64>().ok())
                .filter(|s| s.is_finite() && *s >= 0.0)
                .map_or(LINE_INTERVAL, Duration::from_secs_f64);
            Mode::Lines { last: Mutex::new(Instant::now()), interval }
        };
        Self { label, unit, total, done: AtomicU64::new(0), mode, started: Instant::now() }
    }

    /// Whether anything is shown.
    pub fn is_quiet(&self) -> bool {
        matches!(self.mode, Mode::Quiet)
    }

    /// Counts `n` more units done.
    pub fn inc(&self, n: u64) {
        let done = self.done.fetch_add(n, Ordering::Relaxed) + n;
        match &self.mode {
            Mode::Quiet => {}
            Mode::Bar(b) => b.inc(n),
            Mode::Lines { last, interval } => {
                let mut last = last.lock().unwrap_or_else(|e| e.into_inner());
                if last.elapsed() >= *interval && done < self.total {
                    *last = Instant::now();
                    eprintln!("{}", self.line(done));
                }
            }
        }
    }

    /// A message above the bar, or on its own line.
    pub fn println(&self, msg: &str) {
        match &self.mode {
            Mode::Quiet => {}
            Mode::Bar(b) => b.println(msg),
            Mode::Lines { .. } => eprintln!("{msg}"),
        }
    }

    fn line(&self, done: u64) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let pct = if self.total > 0 { 100.0 * done as f64 / self.total as f64 } else { 100.0 };
        let eta = if done > 0 { elapsed / done as f64 * self.total.saturating_sub(done) as f64 } else { 0.0 };
        format!(
            "{}: {done}/{} {} ({pct:.0} %), {elapsed:.0} s elapsed, ETA {eta:.0} s",
            self.label, self.total, self.unit
        )
    }

    /// Ends the report (clears the bar).
    pub fn finish(&self) {
        if let Mode::Bar(b) = &self.mode {
            b.finish_and_clear();
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_report_done_total_and_eta() {
        let p = Progress::new("synth", "frames", 10, false);
        p.done.store(4, Ordering::Relaxed);
        let l = p.line(4);
        assert!(l.starts_with("synth: 4/10 frames (40 %)") && l.contains("ETA"), "{l}");
        let q = Progress::new("x", "frames", 3, true);
        assert!(q.is_quiet());
        q.inc(3);
    }
}
