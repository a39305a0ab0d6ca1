//! The player: a recording's samples published back onto a run's bus, in their recorded order
//! (log time, ties in file order) and at their recorded timing (the samples' own publish
//! times, scaled by the rate), as `ros2 bag play` does for a bag.
//!
//! - Into a fresh run by default (`play-<time>-<pid>`, registered so that monitors and
//!   `cablearm topic` find it), or into `--run ID`: a new run of that id, or a live run, on
//!   streams nobody else publishes there (refused otherwise), so a replay never collides with a
//!   live run's own publishers.
//! - `--rate`, `--loop`, `--start-offset` and `--duration` (seconds of the recording's log
//!   time from its first message), `--topics` and `--exclude-topics`, `--start-paused`,
//!   `--wait-for-readers N` (every played stream has N readers before the first sample).
//! - At run time ([`control`]): keys on a terminal (space pauses and resumes, → steps one
//!   sample while paused, ↑/↓ change the rate by 10 %, q quits), or lines on a standard input
//!   that is not a terminal (`pause`, `resume`, `step N`, `rate R`, `seek S`, `quit`, …).
//! - A progress line on a terminal's standard error; at the end a summary
//!   ([`PlaySummary`]): what was published, how often it looped, and how late each sample went
//!   out against its due time.
//!
//! Each sample is published with the player's own `seq` (from 0 per stream) and publish time;
//! everything else is as recorded. The file is read as `analyze` reads it
//! ([`analysis::replay`]): the same errors for what is not MCAP or is corrupt, a damaged file
//! played up to its damage with the same warning, channels that are not cablearm streams
//! skipped and said.

#![warn(missing_docs)]

pub mod clock;
pub mod control;
pub mod recording;

use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use analysis::replay::Recorded;
use analysis::AnalysisError;
use bus::{AnyPublisher, Bus, PerStream, Stream};
use serde::Serialize;

use clock::PlayClock;
use control::{Control, Controls, RATE_STEP};
use recording::Recording;

/// The fastest rate asked for (recorded seconds per second).
pub const MAX_RATE: f64 = 1000.0;
/// The slowest rate ↓ goes down to.
pub const MIN_RATE: f64 = 0.01;
/// The longest the player waits without looking at its controls.
const CONTROL_POLL: Duration = Duration::from_millis(20);
/// How often the progress line is redrawn.
const PROGRESS_EVERY: Duration = Duration::from_millis(250);

/// The `play` command line.
#[derive(Debug, Clone, clap::Args)]
pub struct PlayArgs {
    /// The recording to play.
    #[arg(value_name = "FILE.mcap")]
    pub file: PathBuf,
    /// Publish into this run: a new run of this id, or a live one on streams nobody publishes
    /// there [default: a fresh run, play-<time>-<pid>].
    #[arg(long, value_name = "ID", value_parser = bus::runs::parse_run_id)]
    pub run: Option<String>,
    /// Playback speed: recorded seconds per second of play.
    #[arg(long, value_name = "R", default_value_t = 1.0, value_parser = rate)]
    pub rate: f64,
    /// Start again from the start offset after the end, until stopped.
    #[arg(long = "loop")]
    pub repeat: bool,
    /// Start this many seconds after the recording's first message.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0, value_parser = scenario::parse_offset_s)]
    pub start_offset: f64,
    /// Play only this many seconds of the recording.
    #[arg(long, value_name = "SECONDS", value_parser = scenario::parse_offset_s)]
    pub duration: Option<f64>,
    /// Play only these streams (topics or short names, comma-separated or repeated).
    #[arg(long, value_name = "STREAM", num_args = 1.., value_delimiter = ',', value_parser = stream)]
    pub topics: Vec<Stream>,
    /// Play every stream but these.
    #[arg(long, value_name = "STREAM", num_args = 1.., value_delimiter = ',', value_parser = stream)]
    pub exclude_topics: Vec<Stream>,
    /// Start paused (then step or resume).
    #[arg(long)]
    pub start_paused: bool,
    /// Before the first sample, wait until every played stream has this many readers.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub wait_for_readers: usize,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

fn rate(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(r) if r > 0.0 && r <= MAX_RATE => Ok(r),
        Ok(_) => Err(format!("must be above 0 and at most {MAX_RATE}")),
        Err(e) => Err(e.to_string()),
    }
}

fn stream(s: &str) -> Result<Stream, String> {
    Stream::named(s).ok_or_else(|| {
        format!(
            "no stream {s:?} (streams: {})",
            Stream::ALL.map(|s| s.topic()).join(", ")
        )
    })
}

/// Why the player could not play; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum PlayError {
    /// The recording cannot be opened.
    #[error("cannot read {}", path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The recording cannot be read (as `analyze` would say).
    #[error("{}: {}", path.display(), analysis::one_line(source))]
    Read {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: AnalysisError,
    },
    /// Nothing of what was chosen is in the recording.
    #[error("{}: no sample of {} to play{}", path.display(), streams, match offset { Some(o) => format!(" from {o} s on"), None => String::new() })]
    Nothing {
        /// The file.
        path: PathBuf,
        /// The streams chosen.
        streams: String,
        /// The start offset, if not 0 (s).
        offset: Option<f64>,
    },
    /// Every stream was excluded.
    #[error("--exclude-topics leaves no stream to play")]
    NoStream,
    /// The live run named already has publishers on streams to be played.
    #[error("run {run:?} already publishes {}: play into a fresh run, or --exclude-topics them", taken.join(", "))]
    Collision {
        /// The run.
        run: String,
        /// `topic (publishers)` for each stream taken.
        taken: Vec<String>,
    },
    /// The run could not be registered.
    #[error("cannot register run {run}")]
    Register {
        /// The run.
        run: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] bus::BusError),
}

impl PlayError {
    /// Whether the user's input is at fault (exit code 2).
    pub fn is_input(&self) -> bool {
        match self {
            PlayError::Open { .. }
            | PlayError::Nothing { .. }
            | PlayError::NoStream
            | PlayError::Collision { .. }
            | PlayError::Register { .. } => true,
            PlayError::Read { source, .. } => source.is_input(),
            PlayError::Bus(e) => matches!(e, bus::BusError::NotOwner { .. }),
        }
    }
}

/// How late samples went out against their due time (µs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Lateness {
    /// Samples measured (those sent on the clock: not steps).
    pub samples: usize,
    /// Median (µs).
    pub p50: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// Largest (µs).
    pub max: f64,
}

/// How a play ended, and what it did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaySummary {
    /// The recording.
    pub file: PathBuf,
    /// The run played into.
    pub run: String,
    /// Samples published, in all.
    pub published: u64,
    /// Samples published, by topic.
    pub by_topic: BTreeMap<String, u64>,
    /// Times play started again from the start offset (`--loop`).
    pub loops: u64,
    /// Wall time from the first sample to the end (s).
    pub elapsed_s: f64,
    /// The rate at the end.
    pub rate: f64,
    /// `end` (the recording or its duration), `quit` or `signal`.
    pub ended: &'static str,
    /// How late the samples sent on the clock went out (`null` for none).
    pub lateness_us: Option<Lateness>,
    /// What was said about the file (damage, skipped channels), as `analyze` says it.
    pub warnings: Vec<String>,
}

impl PlaySummary {
    /// The summary as text, a few lines.
    pub fn text(&self) -> String {
        let mut s = format!(
            "played {} samples of {} into run {} in {:.3} s ({}; rate {:.3}{})",
            self.published,
            self.file.display(),
            self.run,
            self.elapsed_s,
            self.ended,
            self.rate,
            match self.loops {
                0 => String::new(),
                n => format!(", {n} loops"),
            }
        );
        for (topic, n) in &self.by_topic {
            s.push_str(&format!("\n  {topic:<22}{n:>9}"));
        }
        if let Some(l) = self.lateness_us {
            s.push_str(&format!(
                "\n  late against the recorded timing: p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs ({} samples)",
                l.p50, l.p99, l.max, l.samples
            ));
        }
        s
    }
}

/// Prints the summary on standard output (text, or JSON), and its warnings on standard error.
pub fn print(summary: &PlaySummary, json: bool) {
    for w in &summary.warnings {
        eprintln!("warning: {}: {w}", summary.file.display());
    }
    match json {
        true => println!(
            "{}",
            serde_json::to_string(summary).expect("a summary serialises")
        ),
        false => println!("{}", summary.text()),
    }
}

/// The streams to play: `--topics` (all when empty) less `--exclude-topics`, in pipeline order.
fn chosen(args: &PlayArgs) -> Result<Vec<Stream>, PlayError> {
    let streams: Vec<Stream> = Stream::ALL
        .into_iter()
        .filter(|s| args.topics.is_empty() || args.topics.contains(s))
        .filter(|s| !args.exclude_topics.contains(s))
        .collect();
    match streams.is_empty() {
        true => Err(PlayError::NoStream),
        false => Ok(streams),
    }
}

/// The run to play into, and its registration if the player made it.
fn join(args: &PlayArgs) -> Result<(String, Option<bus::runs::RunRegistration>, bool), PlayError> {
    let id = match &args.run {
        Some(r) if bus::run_is_live(r) => return Ok((r.clone(), None, true)),
        Some(r) => r.clone(),
        None => {
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            format!("play-{secs}-{}", std::process::id())
        }
    };
    let reg = bus::runs::register_run(&id).map_err(|source| PlayError::Register {
        run: id.clone(),
        source,
    })?;
    Ok((id, Some(reg), false))
}

/// Plays the recording (see the crate docs) until its end, `quit` or SIGINT/SIGTERM.
pub fn run(args: &PlayArgs) -> Result<PlaySummary, PlayError> {
    let streams = chosen(args)?;
    let from_ns = (args.start_offset * 1e9).round() as u64;
    let until_ns = args.duration.map(|d| from_ns + (d * 1e9).round() as u64);
    // Read before anything is opened: a file that cannot be played is refused first.
    let mut source = Recording::open(&args.file, &streams, from_ns, until_ns)?;
    let Some(first) = source.next_sample()? else {
        for w in source.warnings() {
            eprintln!("warning: {}: {w}", args.file.display());
        }
        return Err(PlayError::Nothing {
            path: args.file.clone(),
            streams: streams
                .iter()
                .map(|s| s.topic())
                .collect::<Vec<_>>()
                .join(", "),
            offset: (from_ns > 0).then_some(args.start_offset),
        });
    };
    let (run, _registration, joined) = join(args)?;
    let bus = Bus::open(&run, "player")?;
    if joined {
        let mut taken = Vec::new();
        for &s in &streams {
            let publishers = bus.ports(s)?.publishers;
            if !publishers.is_empty() {
                taken.push(format!("{} ({})", s.topic(), publishers.join(", ")));
            }
        }
        if !taken.is_empty() {
            return Err(PlayError::Collision { run, taken });
        }
    }
    let mut publishers: PerStream<Option<Box<dyn AnyPublisher>>> = PerStream::from_fn(|_| None);
    for &s in &streams {
        publishers[s] = Some(bus.publisher_any(s)?);
    }
    eprintln!(
        "play: {} into run {run} (attach: cablearm monitor --run {run})",
        args.file.display()
    );
    let mut player = Player {
        args,
        bus: &bus,
        controls: Controls::start(),
        clock: PlayClock::new(args.rate),
        paused: args.start_paused,
        steps: 0,
        quit: false,
        start: Instant::now(),
        late_ns: Vec::new(),
        last_due: i64::MIN,
        by_topic: BTreeMap::new(),
        published: 0,
        position_ns: 0,
        first_log: first.log_time,
        progress: std::io::stderr().is_terminal().then(Instant::now),
    };
    if !player.wait_for_readers(&publishers, &streams) {
        return Ok(player.summary(&run, &source, 0, "signal"));
    }
    bus::tight_timer_slack();
    player.start = Instant::now();
    let mut pending = Some(first);
    let mut loops = 0;
    let ended = loop {
        if let Some(c) = player.controls.next(Duration::ZERO) {
            player.apply(c, &mut source, &mut pending)?;
        }
        if player.quit {
            break "quit";
        }
        if bus.stop_requested() {
            break "signal";
        }
        if player.paused && player.steps == 0 {
            if let Some(c) = player.controls.next(CONTROL_POLL) {
                player.apply(c, &mut source, &mut pending)?;
            }
            player.draw_progress(false);
            continue;
        }
        let rec = match pending.take() {
            Some(r) => r,
            None => match source.next_sample()? {
                Some(r) => r,
                None if args.repeat => {
                    source.restart(from_ns)?;
                    loops += 1;
                    player.clock.unanchor();
                    player.last_due = i64::MIN;
                    match source.next_sample()? {
                        Some(r) => r,
                        None => break "end",
                    }
                }
                None => break "end",
            },
        };
        let recorded = rec.sample.publish_time().as_nanos();
        let stepping = player.steps > 0;
        if !stepping {
            let now = player.now_ns();
            // Never before the sample logged before it, whatever its own publish time says
            // (a reader's first sample is an older one, handed over on subscribing).
            let due = player.clock.due(now, recorded).max(player.last_due);
            if due > now {
                pending = Some(rec);
                let wait = Duration::from_nanos((due - now) as u64).min(CONTROL_POLL);
                if let Some(c) = player.controls.next(wait) {
                    player.apply(c, &mut source, &mut pending)?;
                }
                continue;
            }
            player.late_ns.push(now - due);
            player.last_due = due;
        }
        let s = rec.sample.stream();
        if let Some(p) = publishers[s].as_mut() {
            p.send_any(&rec.sample)?;
        }
        player.published += 1;
        *player.by_topic.entry(s.topic().to_string()).or_default() += 1;
        player.position_ns = rec.log_time.saturating_sub(player.first_log);
        if stepping {
            player.steps -= 1;
            player.clock.unanchor();
            player.last_due = i64::MIN;
        }
        player.draw_progress(false);
    };
    player.draw_progress(true);
    Ok(player.summary(&run, &source, loops, ended))
}

/// The state of a play.
struct Player<'a> {
    args: &'a PlayArgs,
    bus: &'a Bus,
    controls: Controls,
    clock: PlayClock,
    paused: bool,
    /// Samples still to send at once (steps while paused).
    steps: u64,
    quit: bool,
    start: Instant,
    late_ns: Vec<i64>,
    /// When the last sample sent on the clock was due (ns; `i64::MIN` after a re-anchoring).
    last_due: i64,
    by_topic: BTreeMap<String, u64>,
    published: u64,
    /// Where play stands: the last sample's log time after the first message (ns).
    position_ns: u64,
    first_log: u64,
    /// When the progress line was last drawn (a terminal only).
    progress: Option<Instant>,
}

impl Player<'_> {
    fn now_ns(&self) -> i64 {
        self.start.elapsed().as_nanos() as i64
    }

    fn apply(
        &mut self,
        c: Control,
        source: &mut Recording,
        pending: &mut Option<Recorded>,
    ) -> Result<(), PlayError> {
        let now = self.now_ns();
        match c {
            Control::Pause => self.pause(true),
            Control::Resume => self.pause(false),
            Control::Toggle => self.pause(!self.paused),
            Control::Step(n) if self.paused => self.steps += n,
            Control::Step(_) => eprintln!("play: step pauses first (space, or `pause`)"),
            Control::Rate(r) => self.clock.set_rate(now, r),
            Control::Faster => self
                .clock
                .set_rate(now, (self.clock.rate() * RATE_STEP).min(MAX_RATE)),
            Control::Slower => self
                .clock
                .set_rate(now, (self.clock.rate() / RATE_STEP).max(MIN_RATE)),
            Control::Seek(s) => {
                source.restart((s * 1e9).round() as u64)?;
                *pending = None;
                self.steps = 0;
                self.last_due = i64::MIN;
                self.clock.unanchor();
            }
            Control::Quit => self.quit = true,
        }
        self.draw_progress(true);
        Ok(())
    }

    fn pause(&mut self, paused: bool) {
        self.paused = paused;
        self.steps = 0;
        self.last_due = i64::MIN;
        // From where it stands: the next sample is due when play goes on.
        self.clock.unanchor();
    }

    /// Waits until every played stream has `--wait-for-readers` readers; false on a signal.
    fn wait_for_readers(
        &self,
        publishers: &PerStream<Option<Box<dyn AnyPublisher>>>,
        streams: &[Stream],
    ) -> bool {
        let n = self.args.wait_for_readers;
        let short = || {
            streams
                .iter()
                .filter(|s| publishers[**s].as_ref().is_some_and(|p| p.readers() < n))
                .map(|s| s.topic())
                .collect::<Vec<_>>()
        };
        let mut said = false;
        loop {
            let waiting = short();
            if waiting.is_empty() {
                return true;
            }
            if !said {
                eprintln!("play: waiting for {n} readers on {}", waiting.join(", "));
                said = true;
            }
            if !self.bus.sleep(Duration::from_millis(10)) {
                return false;
            }
        }
    }

    fn draw_progress(&mut self, now: bool) {
        let Some(last) = self.progress else { return };
        if !now && last.elapsed() < PROGRESS_EVERY {
            return;
        }
        self.progress = Some(Instant::now());
        let state = match self.paused {
            true => "paused ",
            false => "playing",
        };
        let mut err = std::io::stderr().lock();
        let _ = write!(
            err,
            "\r\x1b[K[{state}] {:.3} s  rate {:.2}  published {}{}",
            self.position_ns as f64 * 1e-9,
            self.clock.rate(),
            self.published,
            match self.controls.keys() {
                true => "   space pause · → step · ↑/↓ rate · q quit",
                false => "",
            }
        );
        let _ = err.flush();
    }

    fn summary(
        &mut self,
        run: &str,
        source: &Recording,
        loops: u64,
        ended: &'static str,
    ) -> PlaySummary {
        if self.progress.is_some() {
            eprintln!();
        }
        let mut late: Vec<f64> = self.late_ns.iter().map(|&n| n as f64 * 1e-3).collect();
        late.sort_by(f64::total_cmp);
        let rank =
            |p: f64| late[((p * late.len() as f64).ceil() as usize).clamp(1, late.len()) - 1];
        PlaySummary {
            file: self.args.file.clone(),
            run: run.to_string(),
            published: self.published,
            by_topic: std::mem::take(&mut self.by_topic),
            loops,
            elapsed_s: self.start.elapsed().as_secs_f64(),
            rate: self.clock.rate(),
            ended,
            lateness_us: (!late.is_empty()).then(|| Lateness {
                samples: late.len(),
                p50: rank(0.5),
                p99: rank(0.99),
                max: late[late.len() - 1],
            }),
            warnings: source.warnings(),
        }
    }
}
