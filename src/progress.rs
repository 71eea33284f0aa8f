//! Progress of long work (reading, normals, the skip structure, the smooth
//! field), reported through the [`Progress`] trait so the library stays
//! free of terminal concerns: the command line draws bars on stderr
//! (`progress_bars`), the viewer polls a [`Counter`], tests pass [`Silent`].
//!
//! Work reports in coarse steps (a slice, a megabyte), never per voxel.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::Mutex;

/// Where long work reports how far it has come. Stages follow one another;
/// `advance` may be called from several threads at once.
pub trait Progress: Sync {
    /// A new stage, `what` (e.g. "reading"), of `total` steps; 0 when the
    /// number of steps is not known (a spinner).
    fn start(&self, what: &str, total: u64);
    /// `n` more steps of the current stage are done.
    fn advance(&self, n: u64);
    /// The current stage is over.
    fn finish(&self);
    /// A warning for the user, one line naming its file: on stderr, where
    /// a front end drawing bars prints it above them (so that a redrawn
    /// bar does not clear it).
    fn warn(&self, line: &str) {
        eprintln!("surfcast: warning: {line}");
    }
}

/// Reports nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Progress for Silent {
    fn start(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn finish(&self) {}
}

/// Counts steps for a front end that polls (the viewer's progress bar).
#[derive(Debug, Default)]
pub struct Counter {
    done: AtomicU64,
    total: AtomicU64,
    what: Mutex<String>,
}

impl Counter {
    /// Fraction of the current stage done, 0..=1 (0 while the total is not
    /// known).
    pub fn fraction(&self) -> f32 {
        let total = self.total.load(Relaxed);
        if total == 0 {
            0.0
        } else {
            (self.done.load(Relaxed) as f32 / total as f32).min(1.0)
        }
    }

    /// The current stage's name ("" before the first).
    pub fn what(&self) -> String {
        self.what.lock().map(|w| w.clone()).unwrap_or_default()
    }

    /// Steps done and the total of the current stage.
    pub fn counts(&self) -> (u64, u64) {
        (self.done.load(Relaxed), self.total.load(Relaxed))
    }
}

impl Progress for Counter {
    fn start(&self, what: &str, total: u64) {
        if let Ok(mut w) = self.what.lock() {
            *w = what.to_string();
        }
        self.done.store(0, Relaxed);
        self.total.store(total, Relaxed);
    }
    fn advance(&self, n: u64) {
        self.done.fetch_add(n, Relaxed);
    }
    fn finish(&self) {
        self.done.store(self.total.load(Relaxed), Relaxed);
    }
}

/// Runs `work` as one stage of `progress` with an unknown number of steps.
pub fn stage<T>(progress: &dyn Progress, what: &str, work: impl FnOnce() -> T) -> T {
    progress.start(what, 0);
    let out = work();
    progress.finish();
    out
}

/// A reader that reports the bytes read through it to a [`Progress`], for
/// reading files: wrap the file (under any decompressor) so the steps are
/// the file's bytes. Reads are cut to [`CountingReader::CHUNK`] bytes, so
/// one large read (`read_to_end`) still reports as it goes.
pub struct CountingReader<'a, R> {
    inner: R,
    progress: &'a dyn Progress,
}

impl<'a, R> CountingReader<'a, R> {
    /// The most one read asks of the inner reader.
    pub const CHUNK: usize = 4 << 20;

    pub fn new(inner: R, progress: &'a dyn Progress) -> Self {
        Self { inner, progress }
    }
}

impl<R: std::io::Read> std::io::Read for CountingReader<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let cap = buf.len().min(Self::CHUNK);
        let n = self.inner.read(&mut buf[..cap])?;
        self.progress.advance(n as u64);
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    #[test]
    fn the_counting_reader_counts_every_byte() {
        let data = vec![7u8; 10_000];
        let counter = Counter::default();
        counter.start("reading", data.len() as u64);
        let mut out = Vec::new();
        CountingReader::new(&data[..], &counter).read_to_end(&mut out).unwrap();
        assert_eq!(out, data);
        assert_eq!(counter.counts(), (10_000, 10_000));
        assert_eq!(counter.fraction(), 1.0);
        assert_eq!(counter.what(), "reading");
    }

    #[test]
    fn a_new_stage_starts_from_zero() {
        let counter = Counter::default();
        counter.start("a", 4);
        counter.advance(3);
        assert_eq!(counter.fraction(), 0.75);
        counter.start("b", 0);
        assert_eq!(counter.fraction(), 0.0);
        assert_eq!(counter.what(), "b");
    }
}
