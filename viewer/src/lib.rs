//! `cablearm view`: a run in 3D for Foxglove, over its WebSocket protocol
//! (`ws://127.0.0.1:8765` by default; in the Foxglove app: Open connection).
//!
//! Live, it attaches to a run as an observer of every stream (as a monitor does: it never
//! delays the control path) and serves, on a server thread of its own:
//!
//! - `/view/frames` (`foxglove.FrameTransforms`): the 20 disk frames and the tip frame of each
//!   estimate drawn, from `world`, stamped with the estimate's publish time;
//! - `/view/arm` (`foxglove.SceneUpdate`): the body as capsules of the body radius;
//! - `/view/tank`: the tank's shell and the rims of its walls and openings (once a second);
//! - `/view/paths`: the planned tip path (the targets' `tip_target`) and the measured tip's
//!   trail (the estimates' `tip`);
//! - `/view/clearance`: a marker on the tank at the body's nearest point, green from 20 mm,
//!   amber from 5 mm, red below, with the clearance in its metadata;
//! - every bus stream as it is (`/arm/…`, ros2msg schema, CDR bytes), so Foxglove's plot and
//!   raw-message panels read them too.
//!
//! The scene is drawn from the latest estimate at most 30 times a second; the raw streams go
//! out sample by sample, to subscribed clients only. The robot and the tank are the
//! `--scenario`'s (the built-in one by default), as the run's processes read them.
//!
//! From a file (`cablearm view FILE.mcap`, [`file`]), it serves the recording with Foxglove's
//! playback controls (play, pause, seek, speed): the same scene, drawn from the recorded
//! estimates and targets, and the recorded streams, each message at its recorded log time.

#![warn(missing_docs)]

pub mod file;
pub mod scene;
pub mod snapshot;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus::{Bus, Decoded, PerStream, Stream, WaitOutcome, Waiter};
use foxglove::messages::{FrameTransforms, SceneUpdate};
use foxglove::{Channel, ChannelBuilder, PartialMetadata, RawChannel, Schema};
use kinematics::Angles;
use nalgebra::Vector3;

/// The topics of the drawn scene, as the layout in `docs/foxglove-layout.json` names them.
pub const SCENE_TOPICS: [&str; 5] = [
    "/view/frames",
    "/view/arm",
    "/view/tank",
    "/view/paths",
    "/view/clearance",
];

/// How often the scene is drawn, at most.
const SCENE_EVERY: Duration = Duration::from_millis(33);
/// How long samples are gathered before they are sent on, at most.
const BATCH: Duration = Duration::from_millis(10);
/// How often the tip paths are sent, at most (they change slowly, and are long).
const PATHS_EVERY: Duration = Duration::from_millis(200);
/// How often the tank is sent again (for clients that connect later).
const TANK_EVERY: Duration = Duration::from_secs(1);
/// Points kept of each tip path (the oldest dropped).
const PATH_POINTS: usize = 4000;
/// One path point per this many samples (at 1 kHz: every 10 ms).
const PATH_STRIDE: u64 = 10;

/// The `view` command line.
#[derive(Debug, Clone, clap::Args)]
pub struct ViewArgs {
    /// A recording to serve with Foxglove's playback controls, instead of a live run.
    #[arg(value_name = "FILE.mcap", conflicts_with_all = ["run", "wait"])]
    pub file: Option<PathBuf>,
    /// The run to attach to (the only active one when absent).
    #[arg(long, value_name = "ID", value_parser = bus::runs::parse_run_id)]
    pub run: Option<String>,
    /// Serve a run on another host, through its bridge (repeatable: the endpoints of one
    /// bridge), e.g. tcp/10.0.0.1:7447; drawn with that run's scenario unless --scenario.
    #[arg(long, value_name = "tcp/HOST:PORT", conflicts_with = "file")]
    pub connect: Vec<String>,
    /// Wait for the run (or, with no --run, for one to become active) instead of refusing.
    #[arg(long)]
    pub wait: bool,
    /// The address the server listens on.
    #[arg(long, value_name = "HOST", default_value = "127.0.0.1")]
    pub bind: String,
    /// The port the server listens on (0: any free one, printed at the start).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// The scenario whose robot and tank are drawn (live: the built-in one when absent; from a
    /// file: the one it was recorded with).
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
    /// End after this many seconds.
    #[arg(long, value_name = "SECONDS", value_parser = scenario::parse_duration_s)]
    pub duration: Option<f64>,
    /// From a file: wait for a client's Play instead of playing when the first client connects.
    #[arg(long, requires = "file")]
    pub start_paused: bool,
    /// From a file: draw the scene as a PNG to this file, and end (nothing is served).
    #[arg(long, value_name = "OUT.png", requires = "file")]
    pub snapshot: Option<PathBuf>,
    /// With --snapshot: the time drawn, in seconds after the recording's first message (the
    /// first estimate from then on; the last estimate when absent).
    #[arg(long, value_name = "SECONDS", requires = "snapshot", value_parser = scenario::parse_offset_s)]
    pub at: Option<f64>,
    /// With --snapshot: the image's size in pixels.
    #[arg(long, value_name = "WxH", default_value = "1280x720", value_parser = parse_size)]
    pub size: (u32, u32),
}

/// An image size, `WxH` in pixels.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?} is not WIDTHxHEIGHT in pixels, as 1280x720");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    Ok((w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?))
}

/// Why the viewer could not run; each message is one line.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// No run could be attached to.
    #[error(transparent)]
    Attach(#[from] bus::runs::AttachError),
    /// The scenario cannot be read or is invalid.
    #[error("--scenario: {0}")]
    Scenario(#[from] scenario::ScenarioError),
    /// The server could not start (e.g. the port is taken).
    #[error("cannot serve on {host}:{port}: {why}")]
    Serve {
        /// The address.
        host: String,
        /// The port.
        port: u16,
        /// Why.
        why: String,
    },
    /// A channel could not be made.
    #[error("cannot make the channel {topic}: {why}")]
    Channel {
        /// The topic.
        topic: String,
        /// Why.
        why: String,
    },
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    /// The recording cannot be read (as `analyze` would say).
    #[error(transparent)]
    Recording(#[from] player::PlayError),
    /// The recording holds no estimate to draw.
    #[error("{0}: no sample of /arm/joint_estimate to draw")]
    NoEstimate(String),
    /// `--at` is past the recording's last estimate.
    #[error("--at {at} s: the recording's last estimate is at {last:.3} s")]
    At {
        /// The time asked for (s).
        at: f64,
        /// The last estimate's time (s after the first message).
        last: f64,
    },
    /// The still could not be made.
    #[error(transparent)]
    Snapshot(#[from] snapshot::SnapshotError),
    /// The still could not be written.
    #[error("cannot write {path}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

impl ViewError {
    /// Whether the user's input is at fault (exit code 2).
    pub fn is_input(&self) -> bool {
        match self {
            ViewError::Attach(_)
            | ViewError::Scenario(_)
            | ViewError::Serve { .. }
            | ViewError::NoEstimate(_)
            | ViewError::At { .. } => true,
            ViewError::Recording(e) => e.is_input(),
            ViewError::Snapshot(e) => matches!(e, snapshot::SnapshotError::Size(..)),
            ViewError::Channel { .. } | ViewError::Bus(_) | ViewError::Write { .. } => false,
        }
    }
}

/// The viewer's channels, and what it has drawn on them.
struct Drawer {
    frames: Channel<FrameTransforms>,
    arm: Channel<SceneUpdate>,
    tank: Channel<SceneUpdate>,
    paths: Channel<SceneUpdate>,
    clearance: Channel<SceneUpdate>,
    raw: PerStream<Arc<RawChannel>>,
    sc: scenario::Scenario,
    scenes: u64,
}

/// Logs `msg` on `ch` at log time `at` (ns since the epoch), or now when `None`.
fn log<T: foxglove::Encode>(ch: &Channel<T>, msg: &T, at: Option<u64>) {
    match at {
        Some(t) => ch.log_with_meta(msg, PartialMetadata::with_log_time(t)),
        None => ch.log(msg),
    }
}

impl Drawer {
    fn new(sc: scenario::Scenario) -> Result<Drawer, ViewError> {
        let mut raw = Vec::new();
        for s in Stream::ALL {
            let schema = Schema::new(
                s.schema_name(),
                bus::SCHEMA_ENCODING,
                s.schema_text().as_bytes().to_vec(),
            );
            let ch = ChannelBuilder::new(s.topic())
                .message_encoding(bus::MESSAGE_ENCODING)
                .schema(schema)
                .build_raw()
                .map_err(|e| ViewError::Channel {
                    topic: s.topic().into(),
                    why: e.to_string(),
                })?;
            raw.push(ch);
        }
        let mut raw = raw.into_iter();
        Ok(Drawer {
            frames: ChannelBuilder::new(SCENE_TOPICS[0]).build(),
            arm: ChannelBuilder::new(SCENE_TOPICS[1]).build(),
            tank: ChannelBuilder::new(SCENE_TOPICS[2]).build(),
            paths: ChannelBuilder::new(SCENE_TOPICS[3]).build(),
            clearance: ChannelBuilder::new(SCENE_TOPICS[4]).build(),
            raw: PerStream::from_fn(|_| raw.next().expect("a channel per stream")),
            sc,
            scenes: 0,
        })
    }

    /// A bus sample as it is (its CDR payload), to the clients subscribed to its stream only.
    fn raw(&self, d: &Decoded, log_time: u64) {
        let raw = &self.raw[d.stream()];
        if raw.has_sinks() {
            let mut payload = Vec::with_capacity(bus::CDR_HEADER.len() + d.bytes().len());
            payload.extend_from_slice(&bus::CDR_HEADER);
            payload.extend_from_slice(d.bytes());
            raw.log_with_meta(&payload, PartialMetadata::with_log_time(log_time));
        }
    }

    /// The tank.
    fn tank(&self, at: Option<u64>) {
        log(
            &self.tank,
            &scene::update(vec![scene::tank(&self.sc.tank)]),
            at,
        );
    }

    /// The arm at pose `q` (estimated at `stamp_ns`): its frames, body and clearance. Nothing
    /// for a pose that is not finite.
    fn pose(&mut self, q: &Angles, stamp_ns: i64, at: Option<u64>) {
        if !q.iter().all(|v| v.is_finite()) {
            return;
        }
        let robot = &self.sc.robot;
        log(&self.frames, &scene::frames(robot, q, stamp_ns), at);
        let body = scene::update(vec![scene::arm(robot, q, stamp_ns)]);
        log(&self.arm, &body, at);
        if let Some(c) = scene::clearance(robot, &self.sc.tank, q, stamp_ns) {
            log(&self.clearance, &scene::update(vec![c]), at);
        }
        self.scenes += 1;
    }

    /// The planned tip path and the measured trail (m).
    fn paths(
        &self,
        planned: &[Vector3<f64>],
        trail: &[Vector3<f64>],
        stamp_ns: i64,
        at: Option<u64>,
    ) {
        let update = scene::update(vec![
            scene::path("planned", planned, scene::planned(), stamp_ns),
            scene::path("measured", trail, scene::measured(), stamp_ns),
        ]);
        log(&self.paths, &update, at);
    }
}

/// What the viewer did, for its last line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Viewed {
    /// Samples taken from the bus or the file.
    pub samples: u64,
    /// Scenes drawn.
    pub scenes: u64,
}

/// A tip path: every [`PATH_STRIDE`]th point, the latest [`PATH_POINTS`].
#[derive(Default)]
struct Path {
    points: std::collections::VecDeque<Vector3<f64>>,
    seen: u64,
}

impl Path {
    fn push(&mut self, p: [f64; 3]) {
        if self.seen.is_multiple_of(PATH_STRIDE) && p.iter().all(|v| v.is_finite()) {
            if self.points.len() == PATH_POINTS {
                self.points.pop_front();
            }
            self.points.push_back(Vector3::from(p));
        }
        self.seen += 1;
    }

    fn points(&self) -> Vec<Vector3<f64>> {
        self.points.iter().copied().collect()
    }
}

/// The scenario of `--scenario`, or `None` when it is not given.
fn scenario_arg(args: &ViewArgs) -> Result<Option<scenario::Scenario>, ViewError> {
    let Some(path) = &args.scenario else {
        return Ok(None);
    };
    let text = scenario::read_text_file(path)
        .map_err(|e| scenario::ScenarioError(format!("cannot read {}: {e}", path.display())))?;
    Ok(Some(scenario::Scenario::from_toml_str(&text)?))
}

/// The port a viewer's first line on standard error names (`view: ws://HOST:PORT serves …`),
/// for scripts and tests that start it with `--port 0`.
pub fn port_in_banner(line: &str) -> Option<u16> {
    let rest = line.strip_prefix("view: ws://")?;
    let addr = rest.split_whitespace().next()?;
    addr.rsplit_once(':')?.1.parse().ok()
}

/// Starts the server on `--bind`/`--port`.
fn serve(
    args: &ViewArgs,
    server: foxglove::WebSocketServer,
) -> Result<foxglove::WebSocketServerHandle, ViewError> {
    server
        .bind(args.bind.clone(), args.port)
        .start_blocking()
        .map_err(|e| ViewError::Serve {
            host: args.bind.clone(),
            port: args.port,
            why: e.to_string(),
        })
}

/// Serves a live run, or with a file its recording (see the crate docs), until SIGINT/SIGTERM,
/// the duration, or the end of a launched run.
pub fn run(args: &ViewArgs) -> Result<Viewed, ViewError> {
    match &args.file {
        Some(path) => file::run(args, path),
        None => live(args),
    }
}

/// Serves the run live.
fn live(args: &ViewArgs) -> Result<Viewed, ViewError> {
    let sc = scenario_arg(args)?.unwrap_or_default();
    let waiting = |run: &str| tracing::info!("waiting for run {run:?}");
    let (run, _) = bus::runs::attach_to(args.run.as_deref(), args.wait, waiting)?;
    live_on(args, &run, sc)
}

/// Serves live the run `run` mirrored on this host from another one (`view --connect`), drawn
/// with the scenario `remote` its host gave unless `--scenario` names one.
pub fn run_mirrored(
    args: &ViewArgs,
    run: &str,
    remote: Option<scenario::Scenario>,
) -> Result<Viewed, ViewError> {
    let sc = match scenario_arg(args)? {
        Some(sc) => sc,
        None => remote.unwrap_or_default(),
    };
    live_on(args, run, sc)
}

/// Serves run `run` live, drawn with scenario `sc`, until a signal, `--duration` or the run's
/// end.
fn live_on(args: &ViewArgs, run: &str, sc: scenario::Scenario) -> Result<Viewed, ViewError> {
    let run = run.to_string();
    let registered = bus::runs::active_runs().contains(&run);
    let mut drawer = Drawer::new(sc)?;
    let server = serve(
        args,
        foxglove::WebSocketServer::new().name(format!("cablearm run {run}")),
    )?;
    eprintln!(
        "view: ws://{}:{} serves run {run} (Foxglove: Open connection)",
        args.bind,
        server.port()
    );
    let bus = Bus::open(&run, "viewer")?;
    let readers = bus.observe_all(bus::MAX_BUFFER)?;
    let mut waiter = Waiter::new()?;
    for s in Stream::ALL {
        waiter.watch(readers[s].as_ref());
    }
    let start = Instant::now();
    let until = args
        .duration
        .map(|d| start + Duration::from_secs_f64(d.max(0.0)));
    let (mut latest, mut drawn): (Option<(Angles, i64)>, bool) = (None, true);
    let (mut planned, mut trail) = (Path::default(), Path::default());
    let mut samples = 0u64;
    let (mut next_scene, mut next_paths, mut next_tank, mut live_check) =
        (start, start, start, start);
    loop {
        for s in Stream::ALL {
            while let Some(d) = readers[s].try_recv_any() {
                samples += 1;
                let publish_ns = d.publish_time().as_nanos();
                drawer.raw(&d, publish_ns.max(0) as u64);
                match d {
                    Decoded::JointEstimate(e) => {
                        latest = Some((Angles::from_column_slice(&e.q), publish_ns));
                        drawn = false;
                        trail.push(e.tip);
                    }
                    Decoded::JointTarget(t) => planned.push(t.tip_target),
                    _ => {}
                }
            }
        }
        let now = Instant::now();
        if until.is_some_and(|u| now >= u) {
            break;
        }
        if now >= next_tank {
            drawer.tank(None);
            next_tank = now + TANK_EVERY;
        }
        if now >= next_scene && !drawn {
            if let Some((q, at)) = &latest {
                drawer.pose(q, *at, None);
                if now >= next_paths {
                    drawer.paths(&planned.points(), &trail.points(), *at, None);
                    next_paths = now + PATHS_EVERY;
                }
            }
            drawn = true;
            next_scene = now + SCENE_EVERY;
        }
        if now >= live_check {
            if registered && !bus::runs::active_runs().contains(&run) {
                break;
            }
            live_check = now + Duration::from_millis(250);
        }
        let wake = [Some(next_scene), Some(next_tank), Some(live_check), until]
            .into_iter()
            .flatten()
            .filter(|t| *t > now)
            .min()
            .unwrap_or(now + SCENE_EVERY);
        // Samples are gathered for a batch, not taken one by one: nothing drawn needs them
        // sooner, and a wake-up per sample would cost more than all the rest (the readers'
        // buffers hold 128 ms). The wait then takes the notifications and any signal.
        std::thread::sleep(BATCH.min(wake.saturating_duration_since(now)));
        match waiter.wait(Duration::ZERO)? {
            WaitOutcome::Signal => break,
            WaitOutcome::Woke(_) | WaitOutcome::Timeout => {}
        }
    }
    server.stop().wait_blocking();
    Ok(Viewed {
        samples,
        scenes: drawer.scenes,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_banner_names_the_port() {
        assert_eq!(
            super::port_in_banner("view: ws://127.0.0.1:43501 serves run r1 (…)"),
            Some(43501)
        );
        assert_eq!(
            super::port_in_banner("view: ws://[::1]:9000 serves x"),
            Some(9000)
        );
        assert_eq!(super::port_in_banner("warning: x"), None);
    }
}
