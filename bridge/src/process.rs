//! The bridge process: a run's streams out to Zenoh, the streams allowed in onto the bus.
//!
//! Out: one observer per stream sent (woken after the control path, so the bridge never delays
//! it), each sample put as it comes on its key ([`wire::stream_key`]) with the bridge header,
//! express (not held back for batching), and dropped, never waited for past
//! [`crate::session::DROP_WAIT_US`], when the link cannot take it.
//! In: [`Inbound`]. It also answers two queries: the run's information ([`wire::info_key`]:
//! its id and metadata, JSON) and its wall clock ([`wire::clock_key`]), from which the far side
//! estimates the clock offset.
//!
//! It reports as `bridge` on `/arm/status`: `running` with a heartbeat every 100 ms, and
//! [`bus::fault::LINK_DOWN`] once every host it was connected to is gone (cleared when one
//! comes back).

use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use bus::{fault, AnyReader, Bus, Stream, Waiter, MAX_BUFFER};
use node::{Context, Ended, Event, Handler, Schedule};
use serde::{Deserialize, Serialize};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::inbound::{InCounts, Inbound, InboundSetup, OwnIds};
use crate::session::one_line;
use crate::{wire, BridgeError, Endpoints};

/// Samples of one stream a wake-up sends at most before it reads the next stream.
const BATCH: usize = 64;
/// How often the bridge checks its link and beats.
const TICK: Duration = Duration::from_millis(100);

/// What a bridge does.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeOptions {
    /// The run to join; `None`: the only active one.
    pub run: Option<String>,
    /// Wait for the run to become active.
    pub wait: bool,
    /// Where it listens and what it connects to.
    pub endpoints: Endpoints,
    /// The streams sent out.
    pub out: Vec<Stream>,
    /// The streams taken in (onto this host's bus, as the source published them).
    pub inbound: Vec<Stream>,
    /// Before subscribing on the bus, wait until a host subscribes to every stream sent out, so
    /// that whatever waits for the bridge's readers sends nothing that host misses.
    pub wait_for_remote: bool,
    /// The run's metadata, answered on the information key (the recording's `run` record on
    /// the far side).
    pub metadata: Vec<(String, String)>,
    /// The bus node name.
    pub node_name: String,
    /// Run every thread of the bridge, Zenoh's own among them, under `SCHED_FIFO` at this
    /// priority (1 to 98): below the control path's, so it never preempts it, and above the
    /// normal priority, so the monitors, a build or the far host's tools on a shared machine do
    /// not hold the link back. `None`: the normal priority.
    pub realtime: Option<i32>,
}

impl Default for BridgeOptions {
    /// Every stream out, nothing in, no endpoint.
    fn default() -> Self {
        BridgeOptions {
            run: None,
            wait: false,
            endpoints: Endpoints::default(),
            out: Stream::ALL.to_vec(),
            inbound: Vec::new(),
            wait_for_remote: false,
            metadata: Vec::new(),
            node_name: bus::Process::Bridge.name().into(),
            realtime: None,
        }
    }
}

impl BridgeOptions {
    /// Checks the options: endpoints, and no stream both ways.
    pub fn check(&self) -> Result<(), BridgeError> {
        self.endpoints.check()?;
        if let Some(s) = self.out.iter().find(|s| self.inbound.contains(s)) {
            return Err(BridgeError::BothWays(*s));
        }
        Ok(())
    }
}

/// What a run's bridge answers on its information key.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunAnswer {
    /// The run's id.
    pub run_id: String,
    /// The run's metadata (`run_id`, `scenario`, `rate_hz`, …).
    pub metadata: BTreeMap<String, String>,
    /// The streams it sends out, by topic.
    pub out: Vec<String>,
}

/// What a bridge did, printed when it stops.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct BridgeSummary {
    /// The run.
    pub run: String,
    /// Samples sent out, by topic.
    pub sent: BTreeMap<String, u64>,
    /// Samples the bus lost before the bridge read them, by topic (`seq` gaps).
    pub local_gaps: BTreeMap<String, u64>,
    /// Samples published here from the link.
    pub received: u64,
    /// Samples from the link refused.
    pub rejected: u64,
    /// Samples from the link dropped, the bus not taking them fast enough.
    pub dropped: u64,
    /// Times every connected host went away.
    pub link_losses: u64,
}

/// Runs a bridge until SIGINT/SIGTERM.
pub fn run(opts: &BridgeOptions) -> Result<BridgeSummary, BridgeError> {
    opts.check()?;
    let (run_id, _) = bus::runs::attach_to(opts.run.as_deref(), opts.wait, |r| {
        tracing::info!("bridge: waiting for run {r:?}")
    })
    .map_err(|e| BridgeError::Run(bus::one_line(&e)))?;
    // Before the session opens: the threads Zenoh starts then take this thread's policy. The
    // memory is not locked, as the Zenoh runtime's allocations follow the traffic.
    if let Some(p) = opts.realtime {
        realtime::enter_inherited("bridge", p, false);
    }
    let session = opts.endpoints.open()?;
    let setup = node::Setup {
        run_id: run_id.clone(),
        node_name: opts.node_name.clone(),
        reports: Some(bus::Process::Bridge),
        realtime: None,
        cpus_awake: false,
    };
    let made = Made {
        opts: opts.clone(),
        run_id,
        session,
    };
    node::run::<Bridge>(&setup, made)
}

/// What the bridge is made from.
pub struct Made {
    opts: BridgeOptions,
    run_id: String,
    session: zenoh::Session,
}

/// The bridge between wake-ups.
pub struct Bridge {
    run_id: String,
    session: zenoh::Session,
    publishers: Vec<zenoh::pubsub::Publisher<'static>>,
    _queryables: Vec<zenoh::query::Queryable<()>>,
    inbound: Option<Inbound>,
    in_counts: Option<Arc<InCounts>>,
    own: OwnIds,
    sent: Vec<u64>,
    started: Instant,
    /// Whether a host was ever connected.
    ever_connected: bool,
    /// Since when no host is connected, once one was.
    lost_since: Option<Instant>,
    link_losses: u64,
    put_errors: u64,
}

/// The bridge's bus inputs: the streams it sends, each with its observer.
pub struct Inputs(Vec<(Stream, Box<dyn AnyReader>)>);

fn zerr(what: impl Into<String>, e: &(dyn std::error::Error + Send + Sync)) -> BridgeError {
    BridgeError::Zenoh {
        what: what.into(),
        why: one_line(e),
    }
}

fn wall_ns() -> i64 {
    bus::Time::now().as_nanos()
}

impl Handler for Bridge {
    type Config = Made;
    type Inputs = Inputs;
    type Output = BridgeSummary;
    type Error = BridgeError;

    fn start(made: Made, bus: &Bus, _realtime: bool) -> Result<(Bridge, Inputs), BridgeError> {
        let Made {
            opts,
            run_id,
            session,
        } = made;
        for &s in &opts.inbound {
            let ports = bus.ports(s)?;
            if !ports.publishers.is_empty() {
                return Err(BridgeError::PublishedHere {
                    stream: s,
                    by: ports.publishers.join(", "),
                });
            }
        }
        let mut publishers = Vec::new();
        for &s in &opts.out {
            let key = wire::stream_key(&run_id, s);
            let p = session
                .declare_publisher(key.clone())
                .congestion_control(CongestionControl::Drop)
                // Sent at once: batched, a sample of a busy stream waited up to Zenoh's 1 ms
                // batching limit (p99 1.2 ms against 0.2 ms express, 2-core host).
                .express(true)
                .wait()
                .map_err(|e| zerr(format!("publisher {key}"), &*e))?;
            publishers.push(p);
        }
        let answer = RunAnswer {
            run_id: run_id.clone(),
            metadata: {
                let mut m = BTreeMap::from([("run_id".to_string(), run_id.clone())]);
                m.extend(opts.metadata.iter().cloned());
                m
            },
            out: opts.out.iter().map(|s| s.topic().to_string()).collect(),
        };
        let info = serde_json::to_vec(&answer).unwrap_or_default();
        let info_key = wire::info_key(&run_id);
        let clock_key = wire::clock_key(&run_id);
        let mut queryables = Vec::new();
        {
            let key = info_key.clone();
            queryables.push(
                session
                    .declare_queryable(&info_key)
                    .callback(move |q| {
                        let _ = q.reply(&key, info.clone()).wait();
                    })
                    .wait()
                    .map_err(|e| zerr(format!("queryable {info_key}"), &*e))?,
            );
            let key = clock_key.clone();
            queryables.push(
                session
                    .declare_queryable(&clock_key)
                    .callback(move |q| {
                        let _ = q.reply(&key, wall_ns().to_le_bytes().to_vec()).wait();
                    })
                    .wait()
                    .map_err(|e| zerr(format!("queryable {clock_key}"), &*e))?,
            );
        }
        let own = OwnIds::default();
        let inbound = match opts.inbound.is_empty() {
            true => None,
            false => Some(Inbound::start(
                &session,
                &run_id,
                InboundSetup {
                    run_id: run_id.clone(),
                    node_name: format!("{}-in", opts.node_name),
                    streams: opts.inbound.clone(),
                    link: None,
                    readers: 0,
                    own: own.clone(),
                    on_end: None,
                },
            )?),
        };
        // The far host first: the bridge's readers then say that a host hears what they read,
        // so a publisher that waits for its readers (the launcher, `play --wait-for-readers`)
        // sends nothing the far host misses. `running` is reported once this returns.
        if opts.wait_for_remote {
            wait_for_remote(bus, &publishers, &run_id)?;
        }
        let inputs = opts
            .out
            .iter()
            .map(|&s| Ok((s, bus.observe(s, MAX_BUFFER)?)))
            .collect::<Result<Vec<_>, BridgeError>>()?;
        let in_counts = inbound.as_ref().map(|i| i.counts.clone());
        let bridge = Bridge {
            run_id,
            session,
            publishers,
            _queryables: queryables,
            inbound,
            in_counts,
            own,
            sent: vec![0; opts.out.len()],
            started: Instant::now(),
            ever_connected: false,
            lost_since: None,
            link_losses: 0,
            put_errors: 0,
        };
        Ok((bridge, Inputs(inputs)))
    }

    fn schedule(&self) -> Schedule {
        Schedule::Events
    }

    fn watch<'a>(&self, inputs: &'a Inputs, waiter: &mut Waiter<'a>) {
        for (_, r) in &inputs.0 {
            waiter.watch(r.as_ref());
        }
        waiter.set_interval(TICK);
    }

    fn process(
        &mut self,
        inputs: &Inputs,
        event: Event,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, BridgeError> {
        match event {
            Event::Data(i) => while self.send(inputs, i) == BATCH {},
            Event::Tick | Event::Due | Event::Missed(_) => {
                for i in 0..inputs.0.len() {
                    self.send(inputs, i);
                }
                self.tick(ctx)?;
            }
        }
        Ok(ControlFlow::Continue(()))
    }

    fn finish(
        &mut self,
        inputs: &Inputs,
        ended: Result<Ended, BridgeError>,
        _ctx: &mut Context,
    ) -> Result<BridgeSummary, BridgeError> {
        ended?;
        for i in 0..inputs.0.len() {
            while self.send(inputs, i) == BATCH {}
        }
        if let Some(inbound) = self.inbound.take() {
            inbound.stop()?;
        }
        // The run ends here: a far mirror ends its copy once it has everything before this.
        let end = wire::end_key(&self.run_id);
        if let Err(e) = self.session.put(&end, Vec::<u8>::new()).wait() {
            tracing::warn!(
                "bridge: cannot tell other hosts the run ended: {}",
                one_line(&*e)
            );
        }
        let _ = self.session.close().wait();
        let counts = self.in_counts.as_deref();
        let get = |f: fn(&InCounts) -> &std::sync::atomic::AtomicU64| {
            counts.map_or(0, |c| f(c).load(Ordering::Relaxed))
        };
        Ok(BridgeSummary {
            run: self.run_id.clone(),
            sent: inputs
                .0
                .iter()
                .zip(&self.sent)
                .map(|((s, _), n)| (s.topic().to_string(), *n))
                .collect(),
            local_gaps: inputs
                .0
                .iter()
                .map(|(s, r)| (s.topic().to_string(), r.gaps()))
                .collect(),
            received: get(|c| &c.published),
            rejected: get(|c| &c.rejected),
            dropped: get(|c| &c.dropped),
            link_losses: self.link_losses,
        })
    }

    fn final_stamp_ns(&self) -> u64 {
        self.stamp_ns()
    }
}

impl Bridge {
    fn stamp_ns(&self) -> u64 {
        u64::try_from(self.started.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    /// Sends at most [`BATCH`] samples of input `i`; returns how many it read.
    fn send(&mut self, inputs: &Inputs, i: usize) -> usize {
        let Some((_, reader)) = inputs.0.get(i) else {
            return 0;
        };
        let mut n = 0;
        while n < BATCH {
            let Some((sample, origin)) = reader.try_recv_with_origin() else {
                break;
            };
            n += 1;
            // What came in from the link goes no further back.
            let relayed = self.inbound.is_some()
                && self
                    .own
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .contains(&origin);
            if relayed {
                continue;
            }
            let bytes = wire::encode(&sample, wire::fold_origin(origin), wall_ns());
            match self.publishers[i].put(bytes).wait() {
                Ok(()) => self.sent[i] += 1,
                Err(e) => {
                    self.put_errors += 1;
                    if self.put_errors == 1 {
                        tracing::warn!(
                            "bridge: cannot send {}: {}",
                            sample.stream(),
                            one_line(&*e)
                        );
                    }
                }
            }
        }
        n
    }

    /// Once a tick: the hosts connected, the link's fault, the heartbeat.
    fn tick(&mut self, ctx: &mut Context) -> Result<(), BridgeError> {
        let stamp = self.stamp_ns();
        let peers = self.session.info().peers_zid().wait().count();
        if peers > 0 {
            self.ever_connected = true;
            if self.lost_since.take().is_some() {
                tracing::info!("bridge: a host is connected again");
                ctx.fault(stamp, fault::NONE, peers as u32, 0.0)?;
            }
        } else if self.ever_connected {
            let since = *self.lost_since.get_or_insert_with(|| {
                self.link_losses += 1;
                tracing::warn!("bridge: no host is connected any more");
                Instant::now()
            });
            ctx.fault(stamp, fault::LINK_DOWN, 0, since.elapsed().as_secs_f64())?;
        }
        if let Some(i) = &self.inbound {
            if i.ended() {
                return Err(BridgeError::Bus("the inbound thread ended".into()));
            }
        }
        ctx.beat_due(stamp)?;
        Ok(())
    }
}

/// Waits until some host subscribes to every key of `publishers`, or SIGINT/SIGTERM.
fn wait_for_remote(
    bus: &Bus,
    publishers: &[zenoh::pubsub::Publisher<'static>],
    run_id: &str,
) -> Result<(), BridgeError> {
    let mut said = false;
    loop {
        let mut all = true;
        for p in publishers {
            let matching = p
                .matching_status()
                .wait()
                .map_err(|e| zerr("matching status", &*e))?
                .matching();
            all &= matching;
        }
        if all {
            return Ok(());
        }
        if !said {
            tracing::info!("bridge: run {run_id:?} waits for a host to subscribe");
            said = true;
        }
        if !bus.sleep(Duration::from_millis(20)) {
            return Err(BridgeError::Stopped);
        }
    }
}
