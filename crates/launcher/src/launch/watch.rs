//! The third phase: the run watched until it ends, its mission time on a progress bar.

use super::prepare::Prepared;
use super::schedule::{all_realtime, scheduling_line, SCHEDULING_SETTLES};
use super::start::ProcessSet;
use super::Error;
use crate::Ending;
use bus::{JointEstimate, Stream, Subscriber};
use indicatif::{ProgressBar, ProgressStyle};
use std::time::{Duration, Instant};

impl ProcessSet {
    /// Says what runs, then watches the set until a child ends or a stop is asked for, showing
    /// the mission time the estimates have reached. Returns what ended it, when the watch began,
    /// and the estimates' reader.
    pub fn watch(
        &mut self,
        run: &Prepared,
    ) -> Result<(Ending, Instant, Subscriber<JointEstimate>), Error> {
        let what = match &run.replay {
            Some(file) => format!("replay of {}", file.display()),
            None => "mission".into(),
        };
        eprintln!(
            "cablearm: run {}, {} {what} of {:.0} s at {:.0} Hz, recording to {}",
            run.id,
            if run.lockstep {
                "lockstep"
            } else {
                "real-time"
            },
            run.duration,
            run.rate_hz,
            run.record.display()
        );
        eprintln!(
            "  attach another monitor: cablearm monitor --run {}",
            run.id
        );
        let progress = progress_bar(run.duration);
        let estimates = self
            .bus
            .observer_with_buffer::<JointEstimate>(Stream::JointEstimate, 1)?;
        let started = Instant::now();
        // Said once every process runs as it asked, or after a few seconds (the planner asks only
        // once it has checked the mission).
        let mut scheduling_told = run.lockstep;
        let ending = loop {
            match self.sup.watch(&self.stop, Some(Duration::from_millis(100))) {
                Ending::TimedOut => {
                    while let Some(e) = estimates.try_recv() {
                        progress.set_position(e.stamp_ns / 1_000_000);
                    }
                    if !scheduling_told {
                        let all = all_realtime(&self.sup, run);
                        if all || !run.realtime || started.elapsed() > SCHEDULING_SETTLES {
                            scheduling_told = true;
                            let line = scheduling_line(&self.sup, run);
                            progress.suspend(|| eprintln!("{line}"));
                        }
                    }
                }
                other => break other,
            }
        };
        progress.finish_and_clear();
        if !scheduling_told {
            eprintln!("{}", scheduling_line(&self.sup, run));
        }
        Ok((ending, started, estimates))
    }
}

/// A bar over the mission's `duration` (s), counted in milliseconds of mission time.
fn progress_bar(duration: f64) -> ProgressBar {
    let progress = ProgressBar::new((duration * 1e3) as u64);
    progress.set_style(
        ProgressStyle::with_template(
            "  {bar:40} {pos:>6}/{len} ms mission time  {elapsed_precise}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    progress
}
