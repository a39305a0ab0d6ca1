//! A remote run mirrored on this host's bus, inside the tool that reads it (`monitor
//! --connect`, `view --connect`): the tool then attaches to the mirror as to a local run and
//! behaves as it does locally.
//!
//! [`Mirror::start`] opens a Zenoh session to the endpoints, asks which run answers there
//! ([`wire::info_key`]), registers a run of that id here, and takes every stream the run's
//! bridge sends onto this bus through [`Inbound`], exactly as published at the source (its
//! `seq` and publish time). It waits for the tool's readers before the first sample, so the
//! tool gets every sample from the first. A second thread probes the source's clock every
//! second ([`wire::clock_key`]) and watches for silence; [`Mirror::link`] tells both.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::runs::RunRegistration;
use bus::Stream;
use zenoh::Wait;

use crate::inbound::{Inbound, InboundSetup, OwnIds};
use crate::link::Link;
use crate::process::RunAnswer;
use crate::{wire, BridgeError, Endpoints};

/// How long one question for the run's information waits for answers.
const ASK_TIMEOUT: Duration = Duration::from_secs(1);
/// How often the source's clock is probed.
const PROBE_PERIOD: Duration = Duration::from_secs(1);

/// What to mirror.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MirrorOptions {
    /// The endpoints to connect to (a bridge's `--listen`).
    pub connect: Vec<String>,
    /// The run to mirror; `None`: the only one that answers.
    pub run: Option<String>,
    /// Wait for a run to answer instead of refusing after the first question.
    pub wait: bool,
    /// Readers each stream must have here before the first sample goes out (the tool's own).
    pub readers: usize,
    /// Run the mirror's threads, Zenoh's among them, under `SCHED_FIFO` at this priority (1 to
    /// 98), so the tool's own work and the host's other work do not hold back what arrives.
    /// `None`: the normal priority.
    pub realtime: Option<i32>,
}

/// A remote run mirrored here; dropped, it stops and the run's registration goes.
pub struct Mirror {
    answer: RunAnswer,
    link: Arc<Link>,
    stop: Arc<AtomicBool>,
    prober: Option<JoinHandle<()>>,
    inbound: Option<Inbound>,
    session: zenoh::Session,
    /// Taken (the run ends here) once the source's bridge says it ended there.
    _registration: Arc<Mutex<Option<RunRegistration>>>,
}

impl Mirror {
    /// Connects, finds the run, registers it here and starts taking its streams.
    pub fn start(opts: &MirrorOptions) -> Result<Mirror, BridgeError> {
        match opts.realtime {
            None => Self::start_here(opts),
            // From a thread of its own under SCHED_FIFO, whose policy the threads it starts
            // take (Zenoh's runtime, the relay, the clock probe); the caller's stays as it is.
            Some(p) => std::thread::scope(|s| {
                s.spawn(|| {
                    realtime::enter_inherited("mirror", p, false);
                    Self::start_here(opts)
                })
                .join()
                .unwrap_or_else(|_| Err(BridgeError::Bus("the mirror's start failed".into())))
            }),
        }
    }

    fn start_here(opts: &MirrorOptions) -> Result<Mirror, BridgeError> {
        let endpoints = Endpoints {
            listen: Vec::new(),
            connect: opts.connect.clone(),
            scout: false,
        };
        let session = endpoints.open()?;
        let answer = find_run(&session, opts)?;
        let run_id = answer.run_id.clone();
        bus::runs::validate_run_id(&run_id).map_err(|e| BridgeError::Run(e.to_string()))?;
        if bus::run_is_live(&run_id) {
            return Err(BridgeError::MirrorHere(run_id));
        }
        let registration = bus::runs::register_run(&run_id).map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => BridgeError::MirrorHere(run_id.clone()),
            _ => BridgeError::Run(format!("cannot register run {run_id:?} here: {e}")),
        })?;
        let registration = Arc::new(Mutex::new(Some(registration)));
        let link = Arc::new(Link::new(&opts.connect.join(",")));
        let ending = registration.clone();
        let streams: Vec<Stream> = answer
            .out
            .iter()
            .filter_map(|t| Stream::from_topic(t))
            .collect();
        let inbound = Inbound::start(
            &session,
            &run_id,
            InboundSetup {
                run_id: run_id.clone(),
                node_name: "mirror".into(),
                streams,
                link: Some(link.clone()),
                readers: opts.readers,
                own: OwnIds::default(),
                on_end: Some(Box::new(move || {
                    tracing::info!("mirror: the run ended at its host");
                    drop(ending.lock().unwrap_or_else(|p| p.into_inner()).take());
                })),
            },
        )?;
        let stop = Arc::new(AtomicBool::new(false));
        let prober = {
            let (session, link, stop) = (session.clone(), link.clone(), stop.clone());
            let key = wire::clock_key(&run_id);
            std::thread::Builder::new()
                .name("mirror-clock".into())
                .spawn(move || probe_loop(&session, &key, &link, &stop))
                .map_err(|e| BridgeError::Bus(format!("cannot start the clock thread: {e}")))?
        };
        Ok(Mirror {
            answer,
            link,
            stop,
            prober: Some(prober),
            inbound: Some(inbound),
            session,
            _registration: registration,
        })
    }

    /// The run's id, registered here.
    pub fn run_id(&self) -> &str {
        &self.answer.run_id
    }

    /// The run's metadata, as its bridge gave it.
    pub fn metadata(&self) -> &std::collections::BTreeMap<String, String> {
        &self.answer.metadata
    }

    /// The link, for a reader to report.
    pub fn link(&self) -> Arc<Link> {
        self.link.clone()
    }
}

impl Drop for Mirror {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.prober.take() {
            let _ = t.join();
        }
        if let Some(i) = self.inbound.take() {
            if let Err(e) = i.stop() {
                tracing::warn!("mirror: {e}");
            }
        }
        let _ = self.session.close().wait();
    }
}

/// Asks who answers on the run information keys until the run wanted does (or, without
/// `wait`, once).
fn find_run(session: &zenoh::Session, opts: &MirrorOptions) -> Result<RunAnswer, BridgeError> {
    let selector = wire::info_key(opts.run.as_deref().unwrap_or("*"));
    let mut said = false;
    loop {
        let replies = session
            .get(&selector)
            .timeout(ASK_TIMEOUT)
            .wait()
            .map_err(|e| BridgeError::Zenoh {
                what: format!("get {selector}"),
                why: crate::session::one_line(&*e),
            })?;
        let mut runs: Vec<RunAnswer> = Vec::new();
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else { continue };
            match serde_json::from_slice::<RunAnswer>(&sample.payload().to_bytes()) {
                Ok(a) if !runs.iter().any(|r| r.run_id == a.run_id) => runs.push(a),
                Ok(_) => {}
                Err(e) => tracing::debug!("mirror: an answer that is not a run's: {e}"),
            }
        }
        match runs.len() {
            1 => return Ok(runs.remove(0)),
            0 if opts.wait => {
                if !said {
                    tracing::info!("mirror: waiting for a run at {}", opts.connect.join(", "));
                    said = true;
                }
                if bus::stop_requested() {
                    return Err(BridgeError::Stopped);
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            0 => return Err(BridgeError::NoRemoteRun(opts.connect.join(", "))),
            _ => {
                return Err(BridgeError::SeveralRemoteRuns(
                    runs.into_iter().map(|r| r.run_id).collect(),
                ))
            }
        }
    }
}

/// Probes the source's clock every [`PROBE_PERIOD`] (the first few quicker) and checks the
/// link for silence every 100 ms, until stopped.
fn probe_loop(session: &zenoh::Session, key: &str, link: &Link, stop: &AtomicBool) {
    let mut next = Instant::now();
    let mut probes = 0u32;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        link.check(now);
        if now >= next {
            probes += 1;
            next = now
                + match probes {
                    0..=4 => PROBE_PERIOD / 10,
                    _ => PROBE_PERIOD,
                };
            probe(session, key, link);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// One clock probe: the source's wall clock asked, the answer timed on this one.
fn probe(session: &zenoh::Session, key: &str, link: &Link) {
    let t0 = bus::Time::now().as_nanos();
    let Ok(replies) = session.get(key).timeout(ASK_TIMEOUT).wait() else {
        return;
    };
    while let Ok(reply) = replies.recv() {
        let t2 = bus::Time::now().as_nanos();
        let Ok(sample) = reply.result() else { continue };
        let bytes = sample.payload().to_bytes();
        if let Ok(b) = <[u8; 8]>::try_from(&bytes[..]) {
            link.clock_probe(t0, i64::from_le_bytes(b), t2);
            link.heard(Instant::now(), false);
        }
    }
}
