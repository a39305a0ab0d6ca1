//! Attaching to a run as an observer of one stream, and the loop that hands its samples on.

use std::ops::ControlFlow;
use std::time::{Duration, Instant};

use bus::{AnyReader, Bus, Decoded, Stream, Time, WaitOutcome, Waiter};

use crate::TopicError;

/// Which run to attach to, and for how long.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Attach {
    /// The run to attach to (the only active one when absent).
    #[arg(long, value_name = "ID", value_parser = bus::runs::parse_run_id)]
    pub run: Option<String>,
    /// Wait for the run (or, with no --run, for one to become active) instead of refusing.
    #[arg(long)]
    pub wait: bool,
    /// End after this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = scenario::parse_duration_s)]
    pub duration: Option<f64>,
}

/// What the observing loop hands to its caller.
// One lives on the stack per sample; boxing the sample would allocate per sample.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Event {
    /// Attached to the run (named) at this wall-clock time, before any sample.
    Attached(String, Time),
    /// A sample, with the wall-clock time this reader took it.
    Sample(Decoded, Time),
    /// A second has passed since the previous one (or since attaching): the samples taken and
    /// lost so far.
    Second {
        /// Samples taken since attaching.
        received: u64,
        /// Samples lost since attaching (gaps in `seq`).
        gaps: u64,
    },
}

/// Why the observing loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum End {
    /// SIGINT or SIGTERM.
    Signal,
    /// `--duration` passed.
    Duration,
    /// The run is no longer active.
    RunEnded,
    /// The caller had what it wanted (a count, `--once`, a closed pipe).
    Done,
}

/// How the observing loop went.
pub(crate) struct Observed {
    pub(crate) end: End,
    /// Samples taken.
    pub(crate) received: u64,
    /// Samples lost: gaps in `seq`, from a publisher restarting or this reader falling behind.
    pub(crate) gaps: u64,
}

/// How often a run is checked to still be active.
const LIVE_CHECK: Duration = Duration::from_millis(250);

/// Attaches to the run `attach` names (or the only active one) as an observer of `stream`,
/// under the node name `node`, and hands `on` each sample as it comes and a [`Event::Second`]
/// once a second, until `on` breaks, the duration passes, SIGINT/SIGTERM arrives or the run
/// ends. [`Event::Attached`] comes first.
pub(crate) fn observe(
    attach: &Attach,
    stream: Stream,
    node: &str,
    mut on: impl FnMut(Event) -> Result<ControlFlow<()>, TopicError>,
) -> Result<Observed, TopicError> {
    let waiting = |run: &str| tracing::info!("waiting for run {run:?}");
    let (run, _) = bus::runs::attach_to(attach.run.as_deref(), attach.wait, waiting)?;
    // A run its launcher registered ends with its registration; one started by hand, by
    // signal (its nodes cannot be told from other observers').
    let registered = bus::runs::active_runs().contains(&run);
    let bus = Bus::open(&run, node)?;
    let reader = bus.observe(stream, bus::MAX_BUFFER)?;
    let mut waiter = Waiter::new()?;
    waiter.watch(reader.as_ref());
    if let ControlFlow::Break(()) = on(Event::Attached(run.clone(), Time::now()))? {
        return Ok(Observed {
            end: End::Done,
            received: 0,
            gaps: 0,
        });
    }
    let start = Instant::now();
    let until = attach.duration.map(|d| start + Duration::from_secs_f64(d));
    let mut second = start + Duration::from_secs(1);
    let mut live_check = start + LIVE_CHECK;
    let end = loop {
        if let ControlFlow::Break(()) = drain(reader.as_ref(), &mut on)? {
            break End::Done;
        }
        let now = Instant::now();
        if until.is_some_and(|u| now >= u) {
            break End::Duration;
        }
        if now >= second {
            let counts = Event::Second {
                received: reader.received(),
                gaps: reader.gaps(),
            };
            if let ControlFlow::Break(()) = on(counts)? {
                break End::Done;
            }
            second += Duration::from_secs(1);
            if second <= now {
                second = now + Duration::from_secs(1);
            }
        }
        if now >= live_check {
            if registered && !bus::runs::active_runs().contains(&run) {
                break End::RunEnded;
            }
            live_check = now + LIVE_CHECK;
        }
        let next = [Some(second), Some(live_check), until]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(second);
        match waiter.wait(next.saturating_duration_since(now))? {
            WaitOutcome::Signal => break End::Signal,
            WaitOutcome::Woke(_) | WaitOutcome::Timeout => {}
        }
    };
    Ok(Observed {
        end,
        received: reader.received(),
        gaps: reader.gaps(),
    })
}

/// Hands every sample waiting in `reader` to `on`.
fn drain(
    reader: &dyn AnyReader,
    on: &mut impl FnMut(Event) -> Result<ControlFlow<()>, TopicError>,
) -> Result<ControlFlow<()>, TopicError> {
    while let Some(sample) = reader.try_recv_any() {
        if let ControlFlow::Break(()) = on(Event::Sample(sample, Time::now()))? {
            return Ok(ControlFlow::Break(()));
        }
    }
    Ok(ControlFlow::Continue(()))
}

/// The line said on standard error when a tool ends: what it took and why it ended.
pub(crate) fn ending(tool: &str, stream: Stream, o: &Observed) -> String {
    let why = match o.end {
        End::Signal => "stopped by signal",
        End::Duration => "its duration passed",
        End::RunEnded => "the run ended",
        End::Done => "done",
    };
    let samples = match o.received {
        1 => "sample",
        _ => "samples",
    };
    format!(
        "topic {tool} {stream}: {} {samples}, {} lost; {why}",
        o.received, o.gaps
    )
}
