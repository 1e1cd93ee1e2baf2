//! Progress on stderr: an indicatif bar per stage on a terminal, plain periodic lines otherwise,
//! nothing with `--quiet`. One type serves the farm (through [`crate::farm::Progress`]) and the
//! inspect commands.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// One stage's bar or lines.
struct StageBar {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
    done: AtomicUsize,
    start: Instant,
    label: String,
    quiet: bool,
}

impl StageBar {
    fn new(label: &str, total: usize, quiet: bool) -> Self {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{prefix:>10} [{bar:40}] {pos}/{len} {per_sec} eta {eta} {msg}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            b.set_prefix(label.to_string());
            b
        });
        Self {
            bar,
            total,
            done: AtomicUsize::new(0),
            start: Instant::now(),
            label: label.into(),
            quiet,
        }
    }

    /// One item done; `failed` items of the stage have failed so far.
    fn tick_failed(&self, failed: usize) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(b) = &self.bar {
            b.inc(1);
        } else if !self.quiet {
            let step = (self.total / 10).max(1);
            if n.is_multiple_of(step) || n == self.total {
                let s = self.start.elapsed().as_secs_f64();
                let rate = n as f64 / s.max(1e-9);
                let eta = (self.total - n.min(self.total)) as f64 / rate.max(1e-9);
                eprintln!(
                    "{}: {n}/{} ({rate:.1}/s, {s:.1} s, eta {eta:.0} s, {failed} failed)",
                    self.label, self.total
                );
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Progress of a run's stages, one at a time.
pub(super) struct Progress {
    quiet: bool,
    state: std::sync::Mutex<Option<StageBar>>,
    failed: AtomicUsize,
}

impl Progress {
    /// Progress that prints nothing when `quiet`.
    pub(super) fn new(quiet: bool) -> Self {
        Self {
            quiet,
            state: std::sync::Mutex::new(None),
            failed: AtomicUsize::new(0),
        }
    }
}

impl crate::farm::Progress for Progress {
    fn start(&self, stage: &str, total: u64) {
        self.failed.store(0, Ordering::Relaxed);
        if let Ok(mut s) = self.state.lock() {
            *s = Some(StageBar::new(stage, total as usize, self.quiet));
        }
    }
    fn tick(&self, failed: bool) {
        if failed {
            self.failed.fetch_add(1, Ordering::Relaxed);
        }
        if let Ok(s) = self.state.lock()
            && let Some(p) = s.as_ref()
        {
            p.tick_failed(self.failed.load(Ordering::Relaxed));
            if failed && let Some(b) = &p.bar {
                b.set_message(format!("{} failed", self.failed.load(Ordering::Relaxed)));
            }
        }
    }
    fn finish(&self) {
        if let Ok(mut s) = self.state.lock()
            && let Some(p) = s.take()
        {
            p.finish();
            if !self.quiet {
                let secs = p.start.elapsed().as_secs_f64();
                let n = p.done.load(Ordering::Relaxed);
                eprintln!(
                    "{}: {n} done in {secs:.1} s ({:.2}/s), {} failed",
                    p.label,
                    n as f64 / secs.max(1e-9),
                    self.failed.load(Ordering::Relaxed)
                );
            }
        }
    }
}
