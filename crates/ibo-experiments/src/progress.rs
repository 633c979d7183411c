//! The progress of `ibo experiment` on stderr: runs done, episodes per second and the time left.
//!
//! On a terminal it is an indicatif bar; otherwise (a log file, CI) a plain line every ten
//! seconds.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::time::{Duration, Instant};

/// Progress of one `ibo experiment` invocation.
pub struct Progress {
    enabled: bool,
    terminal: bool,
    total_runs: usize,
    runs_done: usize,
    episodes_left: usize,
    episodes_done: usize,
    start: Instant,
    last_draw: Option<Instant>,
    bar: Option<ProgressBar>,
}

impl Progress {
    /// `total_runs` in the experiment, `runs_done` already finished, `episodes_left` to run
    /// in this invocation; `enabled = false` draws nothing.
    pub fn new(total_runs: usize, runs_done: usize, episodes_left: usize, enabled: bool) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = (enabled && terminal).then(|| {
            let bar = ProgressBar::with_draw_target(
                Some(total_runs as u64),
                ProgressDrawTarget::stderr(),
            );
            if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} runs  {msg}") {
                bar.set_style(style);
            }
            bar.set_position(runs_done as u64);
            bar
        });
        Self {
            bar,
            enabled,
            terminal,
            total_runs,
            runs_done,
            episodes_left,
            episodes_done: 0,
            start: Instant::now(),
            last_draw: None,
        }
    }

    /// One more episode finished.
    pub fn episode_done(&mut self) {
        self.episodes_done += 1;
    }

    /// One more run finished.
    pub fn run_done(&mut self) {
        self.runs_done += 1;
    }

    /// `140.2 episodes/s  3m 05s left`.
    fn rate_and_time_left(&self) -> String {
        let elapsed = self.start.elapsed().as_secs_f64();
        let rate = if elapsed > 0.0 { self.episodes_done as f64 / elapsed } else { 0.0 };
        let remaining = self.episodes_left.saturating_sub(self.episodes_done);
        let left = if rate > 0.0 && self.episodes_done > 0 {
            format_duration(remaining as f64 / rate)
        } else {
            "--".into()
        };
        format!("{rate:.1} episodes/s  {left} left")
    }

    /// The line printed when stderr is not a terminal:
    /// `[#####.....] 12/325 runs  140.2 episodes/s  3m 05s left`.
    pub fn line(&self) -> String {
        let width = 30;
        let fraction =
            if self.total_runs == 0 { 1.0 } else { self.runs_done as f64 / self.total_runs as f64 };
        let filled = ((fraction * width as f64).round() as usize).min(width);
        format!(
            "[{}{}] {}/{} runs  {}",
            "#".repeat(filled),
            ".".repeat(width - filled),
            self.runs_done,
            self.total_runs,
            self.rate_and_time_left()
        )
    }

    /// Redraws if due (or always with `force`).
    pub fn draw(&mut self, force: bool) {
        if !self.enabled {
            return;
        }
        let interval =
            if self.terminal { Duration::from_millis(200) } else { Duration::from_secs(10) };
        if !force && self.last_draw.is_some_and(|t| t.elapsed() < interval) {
            return;
        }
        self.last_draw = Some(Instant::now());
        if let Some(bar) = &self.bar {
            bar.set_position(self.runs_done as u64);
            bar.set_message(self.rate_and_time_left());
            return;
        }
        let mut err = std::io::stderr().lock();
        let _ = writeln!(err, "{}", self.line());
        let _ = err.flush();
    }

    /// Removes the bar (on a terminal).
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// `"1h 02m"`, `"3m 05s"` or `"12s"`.
pub fn format_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h {:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m {:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_durations() {
        let p = Progress::new(10, 5, 100, false);
        let line = p.line();
        assert!(line.starts_with("[###############...............] 5/10 runs"), "{line}");
        assert!(line.ends_with("-- left"), "{line}");
        assert_eq!(format_duration(3725.0), "1h 02m");
        assert_eq!(format_duration(185.0), "3m 05s");
        assert_eq!(format_duration(12.4), "12s");
    }
}
