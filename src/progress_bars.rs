//! Progress bars on stderr for the command line ([`indicatif`]), drawn only
//! when stderr is a terminal: in pipes, files and tests nothing is printed.
//!
//! [`Bars`] shows the library's [`Progress`] stages, each as a bar (or a
//! spinner where the steps are not known) that appears only once the stage
//! has run for [`DELAY`], so quick stages print nothing. [`bar`] is a
//! plain done/total bar with an ETA, for loops in the front ends (batch
//! rendering).

use crate::progress::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// How long a stage runs before its bar appears.
pub const DELAY: Duration = Duration::from_millis(500);

/// [`DELAY`], or `SURFCAST_PROGRESS_DELAY_MS` where set (tests use 0 to
/// check that pipes stay clean even when every stage would show a bar).
fn delay() -> Duration {
    std::env::var("SURFCAST_PROGRESS_DELAY_MS")
        .ok()
        .and_then(|v| v.parse().ok())
        .map(Duration::from_millis)
        .unwrap_or(DELAY)
}

/// Whether bars are drawn at all: stderr is a terminal (indicatif checks
/// again, and also hides them when `TERM` is unset or dumb).
pub fn enabled() -> bool {
    std::io::stderr().is_terminal()
}

fn target() -> ProgressDrawTarget {
    if enabled() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    }
}

/// A done/total bar with an ETA, on stderr when it is a terminal
/// (hidden otherwise): `let b = bar(n, "rendering"); ... b.inc(1); ...
/// b.finish_and_clear();`.
pub fn bar(total: u64, what: &str) -> ProgressBar {
    let b = ProgressBar::with_draw_target(Some(total), target()).with_style(count_style());
    b.set_message(what.to_string());
    b
}

fn count_style() -> ProgressStyle {
    ProgressStyle::with_template("{msg:>14} [{wide_bar}] {pos}/{len} ETA {eta}")
        .expect("valid template")
        .progress_chars("=> ")
}

fn bytes_style() -> ProgressStyle {
    ProgressStyle::with_template("{msg:>14} [{wide_bar}] {binary_bytes}/{binary_total_bytes} ETA {eta}")
        .expect("valid template")
        .progress_chars("=> ")
}

fn steps_style() -> ProgressStyle {
    ProgressStyle::with_template("{msg:>14} [{wide_bar}] {percent:>3} % ETA {eta}")
        .expect("valid template")
        .progress_chars("=> ")
}

fn spinner_style() -> ProgressStyle {
    ProgressStyle::with_template("{msg:>14} {spinner} {elapsed}").expect("valid template")
}

/// The current stage: its bar, and a number that tells stages apart.
#[derive(Default)]
struct Current {
    bar: Option<ProgressBar>,
    stage: u64,
}

/// The library's progress stages as bars on stderr (see the module docs).
/// With `enabled == false` (e.g. `-q`) it shows nothing.
pub struct Bars {
    current: Arc<Mutex<Current>>,
    enabled: bool,
    delay: Duration,
}

impl Bars {
    /// Bars when stderr is a terminal and `wanted`.
    pub fn new(wanted: bool) -> Self {
        Self { current: Arc::default(), enabled: wanted && enabled(), delay: delay() }
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        self.finish();
    }
}

impl Progress for Bars {
    fn start(&self, what: &str, total: u64) {
        if !self.enabled {
            return;
        }
        let style = match (total, what) {
            (0, _) => spinner_style(),
            (_, "reading") => bytes_style(),
            _ => steps_style(),
        };
        let b = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::hidden()).with_style(style);
        b.set_message(what.to_string());
        let stage = {
            let mut c = self.current.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(old) = c.bar.take() {
                old.finish_and_clear();
            }
            c.bar = Some(b);
            c.stage += 1;
            c.stage
        };
        // Shown after DELAY if the stage is still running then.
        let current = Arc::downgrade(&self.current);
        let delay = self.delay;
        std::thread::spawn(move || {
            std::thread::sleep(delay);
            let Some(current) = current.upgrade() else { return };
            let c = current.lock().unwrap_or_else(|e| e.into_inner());
            if let (Some(b), true) = (&c.bar, c.stage == stage) {
                b.set_draw_target(ProgressDrawTarget::stderr());
                b.enable_steady_tick(Duration::from_millis(100));
            }
        });
    }

    fn advance(&self, n: u64) {
        if !self.enabled {
            return;
        }
        if let Some(b) = &self.current.lock().unwrap_or_else(|e| e.into_inner()).bar {
            b.inc(n);
        }
    }

    fn finish(&self) {
        if !self.enabled {
            return;
        }
        let mut c = self.current.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(b) = c.bar.take() {
            b.finish_and_clear();
        }
    }

    fn warn(&self, line: &str) {
        warn_above(self.current.lock().unwrap_or_else(|e| e.into_inner()).bar.as_ref(), line);
    }
}

/// A warning printed above `bar` where one is drawn (else on stderr).
fn warn_above(bar: Option<&ProgressBar>, line: &str) {
    match bar {
        Some(b) if !b.is_hidden() => b.println(format!("surfcast: warning: {line}")),
        _ => eprintln!("surfcast: warning: {line}"),
    }
}

/// Loading under a [`bar`] of a front end's loop (batch's volumes): no
/// bars of its own, its warnings printed above that bar.
pub struct Under(pub ProgressBar);

impl Progress for Under {
    fn start(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn finish(&self) {}
    fn warn(&self, line: &str) {
        warn_above(Some(&self.0), line);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disabled_bars_keep_no_state() {
        let bars = Bars::new(false);
        bars.start("reading", 100);
        bars.advance(10);
        assert!(bars.current.lock().unwrap().bar.is_none());
        bars.finish();
    }

    #[test]
    fn the_templates_are_valid() {
        // Built only on a terminal otherwise: a bad template would panic there.
        let _ = (count_style(), bytes_style(), steps_style(), spinner_style());
    }

    #[test]
    fn a_helper_bar_counts() {
        let b = bar(3, "rendering");
        b.inc(2);
        assert_eq!(b.position(), 2);
        assert_eq!(b.length(), Some(3));
        b.finish_and_clear();
    }
}
