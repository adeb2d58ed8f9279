//! A job's progress on stderr: a bar with winds/s and ETA on a terminal, a plain line
//! every few seconds otherwise (the logs of batch jobs).

use std::io::IsTerminal;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

use crate::batch::job;

/// Seconds between the plain lines.
const LINE_EVERY_S: f64 = 5.0;

/// Progress of a job over an ensemble of `total` winds; a resumed job names the partial
/// it goes on from.
pub struct Progress<'a> {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    resumed_from: &'a Path,
    /// When the blocks began to run: the rate counts from there.
    start: Mutex<Instant>,
    last_line: Mutex<Instant>,
}

impl Progress<'_> {
    /// Progress over `total` winds, resumed from the partial at `resumed_from` if at all.
    pub fn new(total: u64, resumed_from: &Path) -> Progress<'_> {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} winds  {per_sec}  ETA {eta}")
                    .expect("valid template"),
            );
            bar
        });
        Progress { bar, total, resumed_from, start: Mutex::new(Instant::now()), last_line: Mutex::new(Instant::now()) }
    }
}

impl job::Progress for Progress<'_> {
    fn begin(&self, done: usize, blocks: usize) {
        if done > 0 {
            eprintln!("resuming from {}: {done} of {blocks} blocks done", self.resumed_from.display());
        }
        *self.start.lock().expect("progress lock") = Instant::now();
        *self.last_line.lock().expect("progress lock") = Instant::now();
    }

    fn advanced(&self, done: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            return;
        }
        let mut last = self.last_line.lock().expect("progress lock");
        if last.elapsed().as_secs_f64() >= LINE_EVERY_S || done == self.total {
            *last = Instant::now();
            let t = self.start.lock().expect("progress lock").elapsed().as_secs_f64();
            let rate = done as f64 / t.max(1e-9);
            let eta = (self.total - done) as f64 / rate.max(1e-9);
            eprintln!("run: {done}/{} winds, {rate:.0} winds/s, ETA {eta:.0} s", self.total);
        }
    }

    fn finished(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
