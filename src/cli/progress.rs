//! Progress reporting of `staa render`: an indicatif bar on a terminal, flushed
//! `PROGRESS: NN%` lines on stderr otherwise (what render-farm managers parse),
//! nothing with `--quiet`.
//!
//! The percentage is over the whole job: frame `k` of `n` (0-based) with `d` of `t`
//! tiles done is `floor(100 (k + d / t) / n)`. Each value is printed once, in
//! increasing order, even though tiles finish on several threads in any order.
//! It touches only stderr.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;

enum Mode {
    Bar(indicatif::ProgressBar),
    Lines,
    Off,
}

pub(crate) struct Progress {
    mode: Mode,
    frames: usize,
    /// The last percentage printed (`-1`: none yet).
    last: Mutex<i64>,
}

/// The integer percentage of the job (see the module documentation).
pub(crate) fn percent(frame_index: usize, frames: usize, done: usize, total: usize) -> i64 {
    let frames = frames.max(1) as u128;
    let total = total.max(1) as u128;
    let done = done.min(total as usize) as u128;
    // 100 (k t + d) / (n t) in integers: exact, no rounding up to 100 early.
    ((100 * (frame_index as u128 * total + done)) / (frames * total)).min(100) as i64
}

impl Progress {
    /// `frames`: frames the job will render.
    pub(crate) fn new(quiet: bool, frames: usize) -> Self {
        let mode = if quiet {
            Mode::Off
        } else if std::io::stderr().is_terminal() {
            let bar = indicatif::ProgressBar::new(1);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} tiles{msg}, ETA {eta}",
            ) {
                bar.set_style(style);
            }
            Mode::Bar(bar)
        } else {
            Mode::Lines
        };
        Progress { mode, frames, last: Mutex::new(-1) }
    }

    /// Called before frame `frame_index` (0-based position in the job) starts.
    pub(crate) fn start_frame(&self, frame_index: usize, frame: Option<u32>) {
        if let Mode::Bar(bar) = &self.mode {
            bar.set_position(0);
            if let Some(f) = frame {
                bar.set_message(format!(" of frame {f} ({}/{})", frame_index + 1, self.frames));
            }
        }
        self.update(frame_index, 0, 1);
    }

    /// Reports `done` of `total` tiles of the frame at `frame_index`. Safe to call
    /// from several threads, in any order.
    pub(crate) fn update(&self, frame_index: usize, done: usize, total: usize) {
        let pct = percent(frame_index, self.frames, done, total);
        let mut last = self.last.lock().unwrap_or_else(|p| p.into_inner());
        match &self.mode {
            Mode::Off => {}
            Mode::Bar(bar) => {
                bar.set_length(total as u64);
                if done as u64 > bar.position() {
                    bar.set_position(done as u64);
                }
            }
            Mode::Lines => {
                if pct > *last {
                    let mut err = std::io::stderr().lock();
                    let _ = writeln!(err, "PROGRESS: {pct}%");
                    let _ = err.flush();
                }
            }
        }
        *last = (*last).max(pct);
    }

    /// Prints a line on stderr without breaking the bar.
    pub(crate) fn message(&self, line: &str) {
        match &self.mode {
            Mode::Bar(bar) => bar.suspend(|| super::note(line)),
            _ => super::note(line),
        }
    }

    /// Marks the whole job done (prints `PROGRESS: 100%` if it was not yet).
    pub(crate) fn finish(&self) {
        self.update(self.frames, 1, 1);
        self.clear();
    }

    /// Removes the bar (before a message is printed, or on failure).
    pub(crate) fn clear(&self) {
        if let Mode::Bar(bar) = &self.mode {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percent_is_over_the_job_and_exact() {
        assert_eq!(percent(0, 1, 0, 64), 0);
        assert_eq!(percent(0, 1, 37, 64), 57);
        assert_eq!(percent(0, 1, 63, 64), 98);
        assert_eq!(percent(0, 1, 64, 64), 100);
        assert_eq!(percent(0, 3, 3, 3), 33);
        assert_eq!(percent(1, 3, 0, 3), 33);
        assert_eq!(percent(2, 3, 3, 3), 100);
        assert_eq!(percent(1, 2, 1, 2), 75);
        // 199 of 200 tiles is not 100 %.
        assert_eq!(percent(0, 1, 199, 200), 99);
        assert_eq!(percent(5, 4, 1, 1), 100);
        // Monotone over a job.
        let mut last = -1;
        for k in 0..7 {
            for d in 0..=13 {
                let p = percent(k, 7, d, 13);
                assert!(p >= last);
                last = p;
            }
        }
    }
}
