//! `cablearm view FILE.mcap`: a recording served with Foxglove's playback controls.
//!
//! The server declares the recording's time range (its first and last log time) and the
//! `time` capability, so the Foxglove app shows its playback bar: play, pause, seek and speed
//! come back as playback control requests, and the server answers each with its playback
//! state. Play starts when the first client connects (with `--start-paused`, at its first
//! Play), and a Play at the end starts again from the beginning.
//!
//! Every recorded sample goes out on its stream's channel at its recorded log time, paced by
//! the log times over the speed; the scene is drawn as live, from the latest estimate at most
//! 30 times a second, logged at that estimate's log time. The planned tip path is the whole
//! recording's (read once ahead), the measured trail runs from the start up to the time shown,
//! after a seek too. A seek while paused shows the arm at the time sought.

use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use analysis::replay::Recorded;
use bus::{Decoded, Stream, WaitOutcome, Waiter};
use foxglove::websocket::{
    Capability, PlaybackCommand, PlaybackControlRequest, PlaybackState, PlaybackStatus,
    ServerListener,
};
use kinematics::Angles;
use nalgebra::Vector3;
use player::clock::PlayClock;
use player::recording::Recording;

use crate::{
    scenario_arg, serve, Drawer, ViewArgs, ViewError, Viewed, BATCH, PATHS_EVERY, PATH_STRIDE,
    SCENE_EVERY, TANK_EVERY,
};

/// How often the loop looks at the controls while it has nothing due.
const POLL: Duration = Duration::from_millis(10);
/// The slowest and fastest playback speeds taken (factors of real time).
const SPEEDS: (f32, f32) = (0.01, 100.0);
/// The client messages queued per client (Foxglove's default is 1024): a fast playback of
/// every stream must not drop what a client is slow to take.
const BACKLOG: usize = 1 << 16;

/// What the recording holds, read once before it is served.
struct Index {
    /// The first and last log time (ns since the epoch).
    range: (u64, u64),
    /// The planned tip path: every [`PATH_STRIDE`]th target's `tip_target` (m).
    planned: Vec<Vector3<f64>>,
    /// The measured tip: every [`PATH_STRIDE`]th estimate's `tip` (m), with its log time.
    trail: Vec<(u64, Vector3<f64>)>,
    /// The last estimate.
    last_estimate: Recorded,
    /// The recorded scenario's text, if the file names one.
    scenario: Option<String>,
}

impl Index {
    fn read(path: &Path) -> Result<Index, ViewError> {
        let mut rec = Recording::open(path, &Stream::ALL, 0, None)?;
        let mut range: Option<(u64, u64)> = None;
        let (mut planned, mut trail) = (Vec::new(), Vec::new());
        let (mut targets, mut estimates) = (0u64, 0u64);
        let mut last_estimate = None;
        while let Some(r) = rec.next_sample()? {
            let (lo, hi) = range.get_or_insert((r.log_time, r.log_time));
            (*lo, *hi) = ((*lo).min(r.log_time), (*hi).max(r.log_time));
            match r.sample {
                Decoded::JointTarget(t) => {
                    if targets.is_multiple_of(PATH_STRIDE) && finite(&t.tip_target) {
                        planned.push(Vector3::from(t.tip_target));
                    }
                    targets += 1;
                }
                Decoded::JointEstimate(e) => {
                    if estimates.is_multiple_of(PATH_STRIDE) && finite(&e.tip) {
                        trail.push((r.log_time, Vector3::from(e.tip)));
                    }
                    estimates += 1;
                    last_estimate = Some(r);
                }
                _ => {}
            }
        }
        for w in rec.warnings() {
            eprintln!("warning: {}: {w}", path.display());
        }
        let (Some(range), Some(last_estimate)) = (range, last_estimate) else {
            return Err(ViewError::NoEstimate(path.display().to_string()));
        };
        let scenario = rec
            .metadata()
            .get("run")
            .and_then(|m| m.get("scenario"))
            .cloned();
        Ok(Index {
            range,
            planned,
            trail,
            last_estimate,
            scenario,
        })
    }

    /// The measured trail up to log time `t`.
    fn trail_until(&self, t: u64) -> Vec<Vector3<f64>> {
        let n = self.trail.partition_point(|(at, _)| *at <= t);
        self.trail[..n].iter().map(|(_, p)| *p).collect()
    }
}

/// The file's name without its directories (the whole path if it has none).
fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into(),
    )
}

fn finite(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Where playback stands, shared between the server's listener and the playing loop.
#[derive(Debug)]
struct Playback {
    status: PlaybackStatus,
    speed: f32,
    /// The log time shown (ns since the epoch).
    current: u64,
    /// A seek asked for and not yet made (ns since the epoch).
    seek: Option<u64>,
    /// Whether status or speed changed since the loop last looked.
    changed: bool,
    /// Whether the loop should broadcast the state (a change no request answered).
    announce: bool,
    /// Whether the first client has started play.
    started: bool,
}

/// Answers Foxglove's playback control requests.
struct Listener {
    state: Arc<Mutex<Playback>>,
    range: (u64, u64),
    play_on_connect: bool,
}

fn lock(state: &Mutex<Playback>) -> MutexGuard<'_, Playback> {
    state.lock().unwrap_or_else(|p| p.into_inner())
}

impl Playback {
    fn state(&self, did_seek: bool) -> PlaybackState {
        PlaybackState {
            status: self.status,
            current_time: self.current,
            playback_speed: self.speed,
            did_seek,
            request_id: None,
        }
    }
}

impl ServerListener for Listener {
    fn on_playback_control_request(&self, r: PlaybackControlRequest) -> Option<PlaybackState> {
        let mut p = lock(&self.state);
        let (start, end) = self.range;
        let mut seek = r.seek_time.map(|t| t.clamp(start, end));
        if r.playback_command == PlaybackCommand::Play
            && seek.is_none()
            && p.status == PlaybackStatus::Ended
        {
            // Play at the end: from the beginning again.
            seek = Some(start);
        }
        if let Some(t) = seek {
            p.seek = Some(t);
            p.current = t;
        }
        if r.playback_speed.is_finite() && r.playback_speed > 0.0 {
            p.speed = r.playback_speed.clamp(SPEEDS.0, SPEEDS.1);
        }
        p.status = match r.playback_command {
            PlaybackCommand::Play => PlaybackStatus::Playing,
            PlaybackCommand::Pause => PlaybackStatus::Paused,
        };
        p.started = true;
        p.changed = true;
        tracing::debug!(?r, "playback request");
        Some(p.state(seek.is_some()))
    }

    fn on_client_connect(&self) {
        let mut p = lock(&self.state);
        if self.play_on_connect && !p.started {
            p.started = true;
            p.status = PlaybackStatus::Playing;
            p.changed = true;
            p.announce = true;
        }
    }
}

/// Serves the recording at `path` (see the module docs) until SIGINT/SIGTERM or the duration.
pub(crate) fn run(args: &ViewArgs, path: &Path) -> Result<Viewed, ViewError> {
    let index = Index::read(path)?;
    let sc = match (scenario_arg(args)?, &index.scenario) {
        (Some(sc), _) => sc,
        (None, Some(text)) => scenario::Scenario::from_toml_str(text).map_err(|e| {
            scenario::ScenarioError(format!("{}: its recorded scenario: {e}", path.display()))
        })?,
        (None, None) => {
            tracing::warn!(
                "{} names no scenario: drawing the built-in one",
                path.display()
            );
            scenario::Scenario::default()
        }
    };
    if let Some(out) = &args.snapshot {
        return snapshot(args, path, out, &index, sc);
    }
    let (start, end) = index.range;
    let state = Arc::new(Mutex::new(Playback {
        status: PlaybackStatus::Paused,
        speed: 1.0,
        current: start,
        seek: None,
        changed: false,
        announce: false,
        started: false,
    }));
    let mut drawer = Drawer::new(sc)?;
    let server = serve(
        args,
        foxglove::WebSocketServer::new()
            .name(format!("cablearm recording {}", file_name(path)))
            .capabilities([Capability::Time])
            .playback_time_range(start, end)
            .message_backlog_size(BACKLOG)
            .listener(Arc::new(Listener {
                state: state.clone(),
                range: index.range,
                play_on_connect: !args.start_paused,
            })),
    )?;
    eprintln!(
        "view: ws://{}:{} serves {} ({:.3} s; Foxglove: Open connection)",
        args.bind,
        server.port(),
        path.display(),
        (end - start) as f64 * 1e-9
    );
    let mut waiter = Waiter::new()?;
    waiter.set_interval(POLL);
    let mut rec = Recording::open(path, &Stream::ALL, 0, None)?;
    let t0 = Instant::now();
    let wall = || t0.elapsed().as_nanos() as i64;
    let until = args
        .duration
        .map(|d| t0 + Duration::from_secs_f64(d.max(0.0)));
    let mut clock = PlayClock::new(1.0);
    let mut pending: Option<Recorded> = None;
    let (mut playing, mut samples, mut shown) = (false, 0u64, start);
    // The latest estimate read, its log time, and whether it has been drawn.
    let mut latest: Option<(Angles, i64, u64)> = None;
    let mut drawn = true;
    let (mut next_scene, mut next_paths, mut next_tank) = (t0, t0, t0);
    let emit = |r: &Recorded, latest: &mut Option<(Angles, i64, u64)>, drawer: &Drawer| {
        drawer.raw(&r.sample, r.log_time);
        if let Decoded::JointEstimate(e) = &r.sample {
            let q = Angles::from_column_slice(&e.q);
            *latest = Some((q, r.sample.publish_time().as_nanos(), r.log_time));
        }
    };
    loop {
        let (mut show_now, mut ended) = (false, false);
        {
            let mut p = lock(&state);
            if p.changed {
                p.changed = false;
                if let Some(t) = p.seek.take() {
                    rec.restart(t - start)?;
                    pending = None;
                    latest = None;
                    shown = t;
                    show_now = true;
                }
                if p.status == PlaybackStatus::Playing && !playing {
                    clock = PlayClock::new(p.speed as f64);
                } else if (p.speed as f64 - clock.rate()).abs() > f64::EPSILON {
                    clock.set_rate(wall(), p.speed as f64);
                }
                if show_now {
                    clock.unanchor();
                }
                playing = p.status == PlaybackStatus::Playing;
                if p.announce {
                    p.announce = false;
                    server.broadcast_playback_state(p.state(false));
                }
            }
        }
        if show_now && !playing {
            // Paused after a seek: show the arm at the time sought.
            while let Some(r) = pending
                .take()
                .map_or_else(|| rec.next_sample(), |r| Ok(Some(r)))?
            {
                samples += 1;
                emit(&r, &mut latest, &drawer);
                if matches!(r.sample, Decoded::JointEstimate(_)) {
                    break;
                }
            }
            drawn = false;
        }
        if playing {
            let now = wall();
            loop {
                let r = match pending.take() {
                    Some(r) => r,
                    None => match rec.next_sample()? {
                        Some(r) => r,
                        None => {
                            playing = false;
                            ended = true;
                            shown = end;
                            break;
                        }
                    },
                };
                // Sent in batches, up to a batch ahead of its time (see `BATCH`).
                if clock.due(now, r.log_time as i64) > now + BATCH.as_nanos() as i64 {
                    pending = Some(r);
                    break;
                }
                samples += 1;
                emit(&r, &mut latest, &drawer);
                shown = shown.max(r.log_time);
                drawn = false;
            }
        }
        let now = Instant::now();
        if until.is_some_and(|u| now >= u) {
            break;
        }
        if now >= next_tank {
            drawer.tank(Some(shown));
            next_tank = now + TANK_EVERY;
        }
        // The last pose is drawn before the end is announced.
        let show_now = show_now || ended;
        if (now >= next_scene || show_now) && !drawn {
            if let Some((q, stamp, at)) = &latest {
                drawer.pose(q, *stamp, Some(*at));
                if now >= next_paths || show_now {
                    drawer.paths(&index.planned, &index.trail_until(*at), *stamp, Some(*at));
                    next_paths = now + PATHS_EVERY;
                }
            }
            lock(&state).current = shown;
            server.broadcast_time(shown);
            drawn = true;
            next_scene = now + SCENE_EVERY;
        }
        if ended {
            let mut p = lock(&state);
            p.status = PlaybackStatus::Ended;
            p.current = end;
            server.broadcast_time(end);
            server.broadcast_playback_state(p.state(false));
        }
        let due = pending
            .as_ref()
            .filter(|_| playing)
            .map(|r| clock.due(wall(), r.log_time as i64) - wall())
            .map(|ns| Duration::from_nanos(ns.max(0) as u64));
        let scene = (!drawn).then(|| next_scene.saturating_duration_since(now));
        let wait = [Some(POLL), due, scene]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(POLL);
        match waiter.wait(wait)? {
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

/// Draws the scene at `--at` (the last estimate when absent) to `out` as a PNG.
fn snapshot(
    args: &ViewArgs,
    path: &Path,
    out: &Path,
    index: &Index,
    sc: scenario::Scenario,
) -> Result<Viewed, ViewError> {
    let since_start = |log_time: u64| log_time.saturating_sub(index.range.0) as f64 * 1e-9;
    let r = match args.at {
        None => index.last_estimate,
        Some(at) => {
            let from = (at * 1e9).round() as u64;
            let mut rec = Recording::open(path, &[Stream::JointEstimate], from, None)?;
            rec.next_sample()?.ok_or(ViewError::At {
                at,
                last: since_start(index.last_estimate.log_time),
            })?
        }
    };
    let Decoded::JointEstimate(e) = r.sample else {
        unreachable!("only estimates are read")
    };
    let q = Angles::from_column_slice(&e.q);
    let stamp = r.sample.publish_time().as_nanos();
    let mut entities = vec![
        crate::scene::tank(&sc.tank),
        crate::scene::path("planned", &index.planned, crate::scene::planned(), stamp),
        crate::scene::path(
            "measured",
            &index.trail_until(r.log_time),
            crate::scene::measured(),
            stamp,
        ),
        crate::scene::arm(&sc.robot, &q, stamp),
    ];
    let mut text = vec![format!(
        "{} at {:.3} s (mission time {:.3} s)",
        file_name(path),
        since_start(r.log_time),
        r.sample.stamp_ns() as f64 * 1e-9
    )];
    text.push(format!(
        "tip ({:.1}, {:.1}, {:.1}) mm",
        e.tip[0] * 1e3,
        e.tip[1] * 1e3,
        e.tip[2] * 1e3
    ));
    if let Some(c) = crate::scene::clearance(&sc.robot, &sc.tank, &q, stamp) {
        let mm = c.metadata.first().map_or("?".into(), |m| m.value.clone());
        text.push(format!("clearance {mm} mm at the marker"));
        entities.push(c);
    }
    text.push("blue: planned tip path   red: measured tip".into());
    let cam = crate::snapshot::Camera::for_scene(&sc.tank, args.size);
    let png = crate::snapshot::render(&entities, &sc.tank, &cam, &text)?;
    std::fs::write(out, png).map_err(|source| ViewError::Write {
        path: out.display().to_string(),
        source,
    })?;
    eprintln!("view: {} ({})", out.display(), text[0]);
    Ok(Viewed {
        samples: 1,
        scenes: 1,
    })
}
