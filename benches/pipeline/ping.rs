//! The floor's processes: bare iceoryx2 in the pipeline's shape, with the bus's service
//! settings and waits (the origin's ping, the relay in the decoupler's place, the drive, and the
//! bare readers in the monitors').

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::common::wall_ns;
use crate::{HOPS, PERIOD, PING_WORDS};

#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("bench/Ping")]
pub(crate) struct Ping {
    pub(crate) seq: u64,
    pub(crate) sent_ns: u64,
    pub(crate) pad: [u64; PING_WORDS - 2],
}

/// Marks the last ping.
pub(crate) const LAST: u64 = u64::MAX;

pub(crate) fn ping_config(prefix: &str) -> Config {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).expect("prefix");
    // The bus's own root (this user's), so the floor leaves no directory of its own behind.
    let root = format!("{}/", bus::bus_root().display());
    config
        .global
        .set_root_path(&iceoryx2::prelude::Path::new(root.as_bytes()).expect("root"));
    config
}

pub(crate) type PingService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Ping, ()>;
pub(crate) type EventService = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

/// The services of stream `k` (`ping/k`), configured as the bus configures its streams: the
/// publish-subscribe service, and the events of its control-path readers and of its observers.
pub(crate) fn ping_services(
    node: &Node<ipc::Service>,
    k: usize,
) -> (PingService, EventService, EventService) {
    let name = format!("ping/{k}");
    let pubsub = node
        .service_builder(&ServiceName::new(&name).expect("name"))
        .publish_subscribe::<Ping>()
        .history_size(bus::HISTORY)
        .subscriber_max_buffer_size(bus::MAX_BUFFER)
        .max_subscribers(bus::MAX_SUBSCRIBERS)
        .max_publishers(bus::MAX_PUBLISHERS)
        .max_nodes(bus::MAX_NODES)
        .enable_safe_overflow(true)
        .open_or_create()
        .expect("ping service");
    let event = |name: &str| {
        node.service_builder(&ServiceName::new(name).expect("name"))
            .event()
            .event_id_max_value(bus::EVENT_ID_MAX)
            .max_listeners(bus::MAX_SUBSCRIBERS)
            .max_notifiers(bus::MAX_PUBLISHERS)
            .max_nodes(bus::MAX_NODES)
            .open_or_create()
            .expect("ping event")
    };
    let control = event(&name);
    let observers = event(&format!("{name}/observers"));
    (pubsub, control, observers)
}

type PingReader = (
    iceoryx2::port::subscriber::Subscriber<ipc::Service, Ping, ()>,
    iceoryx2::port::listener::Listener<ipc::Service>,
);

/// A subscriber of `ping/k` with the bus's reader buffer, and its listener: in the control
/// path's group, or the observers'.
fn ping_reader(node: &Node<ipc::Service>, k: usize, observer: bool) -> PingReader {
    let (p, control, observers) = ping_services(node, k);
    let sub = p
        .subscriber_builder()
        .buffer_size(bus::MAX_BUFFER)
        .create()
        .expect("subscriber");
    let event = if observer { observers } else { control };
    (sub, event.listener_builder().create().expect("listener"))
}

/// A publisher of `ping/k` and its two notifiers, control path first, as the bus publishes.
pub(crate) struct PingWriter {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, Ping, ()>,
    control: iceoryx2::port::notifier::Notifier<ipc::Service>,
    observers: iceoryx2::port::notifier::Notifier<ipc::Service>,
}

pub(crate) fn ping_writer(node: &Node<ipc::Service>, k: usize) -> PingWriter {
    let (p, control, observers) = ping_services(node, k);
    PingWriter {
        publisher: p.publisher_builder().create().expect("publisher"),
        control: control.notifier_builder().create().expect("notifier"),
        observers: observers.notifier_builder().create().expect("notifier"),
    }
}

/// Stamps `ping` now, sends it and wakes the stream's readers; returns the stamp.
pub(crate) fn send_ping(out: &PingWriter, mut ping: Ping) -> u64 {
    ping.sent_ns = wall_ns();
    out.publisher.send_copy(ping).expect("send");
    out.control.notify().expect("notify");
    out.observers.notify().expect("notify");
    ping.sent_ns
}

/// The decoupler's place: one WaitSet on `ping/0` and `ping/2`, each ping forwarded at once on
/// `ping/1` and `ping/3`. Prints the two hops (forward stamp minus incoming stamp, ns) as JSON
/// once the last ping has passed both.
pub(crate) fn relay(prefix: &str) {
    let node = NodeBuilder::new()
        .config(&ping_config(prefix))
        .create::<ipc::Service>()
        .expect("node");
    // Publishers first, as the decoupler opens them before it subscribes.
    let outs = [ping_writer(&node, 1), ping_writer(&node, 3)];
    let ins = [ping_reader(&node, 0, false), ping_reader(&node, 2, false)];
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .expect("waitset");
    let guards: Vec<_> = ins
        .iter()
        .map(|(_, l)| waitset.attach_notification(l).expect("attach"))
        .collect();
    let mut seen = [Seen::default(), Seen::default()];
    while !seen.iter().all(|s| s.done) {
        let r = waitset.wait_and_process_once_with_timeout(
            |id| {
                for (i, g) in guards.iter().enumerate() {
                    if id.has_event_from(g) {
                        let (sub, listener) = &ins[i];
                        let _ = listener.try_wait(|_| {});
                        while let Ok(Some(s)) = sub.receive() {
                            let ping = *s.payload();
                            drop(s);
                            let sent = send_ping(&outs[i], ping);
                            seen[i].add(&ping, sent);
                        }
                    }
                }
                CallbackProgression::Continue
            },
            Duration::from_secs(10),
        );
        check(r, "relay");
    }
    // A publisher that goes away takes its unread samples with it: stay until the readers
    // have surely taken the last ping.
    std::thread::sleep(Duration::from_millis(500));
    let all: Vec<_> = seen.iter().map(Seen::json).collect();
    print_seen(&all);
}

/// Prints what a ping process saw of each hop and what it cost the processors, as JSON.
fn print_seen(hops: &[serde_json::Value]) {
    let sched = crate::cpu::Sched::own().json();
    println!("{}", serde_json::json!({ "hops": hops, "sched": sched }));
}

/// The drives' place: reads `ping/1` without being woken by it, on the drives' clock locked to
/// the default shift after it (`driver_sim::clock::StepClock`), and sends `ping/2` at every
/// step. Prints the age of each fresh ping at its step's send (ns) as JSON after the last one.
pub(crate) fn drive(prefix: &str) {
    let node = NodeBuilder::new()
        .config(&ping_config(prefix))
        .create::<ipc::Service>()
        .expect("node");
    let out = ping_writer(&node, 2);
    let (sub, listener) = ping_reader(&node, 1, false);
    bus::tight_timer_slack();
    let dt = PERIOD.as_secs_f64();
    let shift = scenario::DriveConfig::default().sync_shift_ms * 1e-3;
    let mut clock = driver_sim::clock::StepClock::new(0.0, dt, shift);
    let started = Instant::now();
    let mut seen = Seen::default();
    let mut step = 0u64;
    let mut ping = Ping {
        seq: 0,
        sent_ns: 0,
        pad: [0; PING_WORDS - 2],
    };
    while !seen.done {
        let due = started + Duration::from_secs_f64(clock.next_step());
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            node.wait(wait).expect("drive sleep");
            continue;
        }
        let now = started.elapsed().as_secs_f64();
        let wall = wall_ns();
        let _ = listener.try_wait(|_| {});
        let mut fresh = None;
        while let Ok(Some(s)) = sub.receive() {
            let p = *s.payload();
            if p.seq == LAST {
                seen.done = true;
            } else {
                fresh = Some(p);
            }
        }
        let age = fresh.map(|p| (wall as i64 - p.sent_ns as i64) as f64 * 1e-9);
        for i in 0..clock.stepped(now, age) {
            ping.seq = step;
            let sent = send_ping(&out, ping);
            if let Some(p) = fresh.filter(|_| i == 0) {
                seen.lat.push(sent as i64 - p.sent_ns as i64);
            }
            step += 1;
        }
    }
    ping.seq = LAST;
    send_ping(&out, ping);
    std::thread::sleep(Duration::from_millis(500));
    print_seen(&[seen.json()]);
}

/// A bare reader of every stream, as a monitor reads every stream: one WaitSet over the four
/// listeners; prints each stream's latencies and gaps as JSON when the last ping has passed all.
pub(crate) fn watcher(prefix: &str) {
    let node = NodeBuilder::new()
        .config(&ping_config(prefix))
        .create::<ipc::Service>()
        .expect("node");
    let ports: Vec<_> = (0..HOPS).map(|k| ping_reader(&node, k, true)).collect();
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .expect("waitset");
    let guards: Vec<_> = ports
        .iter()
        .map(|(_, l)| waitset.attach_notification(l).expect("attach"))
        .collect();
    let mut seen: Vec<Seen> = (0..HOPS).map(|_| Seen::default()).collect();
    // In the recorder's place: raised only while late, as the recorder is.
    let mut raise = std::env::var("CABLEARM_PING_WHEN_LATE")
        .ok()
        .and_then(|p| p.parse().ok())
        .map(|p| ::realtime::RaiseWhenLate::new("ping watch", p).0);
    while !seen.iter().all(|s| s.done) {
        let r = waitset.wait_and_process_once_with_timeout(
            |id| {
                for (k, g) in guards.iter().enumerate() {
                    if id.has_event_from(g) {
                        let (sub, listener) = &ports[k];
                        let _ = listener.try_wait(|_| {});
                        while let Ok(Some(s)) = sub.receive() {
                            let now = wall_ns();
                            let age = now.saturating_sub(s.payload().sent_ns);
                            seen[k].add(s.payload(), now);
                            if let Some(r) = raise.as_mut() {
                                let age = Duration::from_nanos(age);
                                if age >= ::realtime::LATE && s.payload().seq != LAST {
                                    r.arrived(age, Instant::now());
                                }
                            }
                        }
                    }
                }
                CallbackProgression::Continue
            },
            Duration::from_secs(10),
        );
        check(r, "watcher");
        if let Some(r) = raise.as_mut() {
            r.awake(Instant::now());
        }
    }
    let all: Vec<_> = seen.iter().map(Seen::json).collect();
    print_seen(&all);
}

fn check(r: Result<WaitSetRunResult, impl std::fmt::Debug>, who: &str) {
    match r {
        Ok(WaitSetRunResult::AllEventsHandled) | Ok(WaitSetRunResult::Interrupt) => {}
        other => panic!("{who}: wait ended: {other:?}"),
    }
}

/// What one reader saw of one hop.
#[derive(Default)]
struct Seen {
    lat: Vec<i64>,
    gaps: u64,
    next: Option<u64>,
    done: bool,
}

impl Seen {
    fn add(&mut self, ping: &Ping, now: u64) {
        if ping.seq == LAST {
            self.done = true;
            return;
        }
        self.lat.push(now as i64 - ping.sent_ns as i64);
        self.gaps += ping.seq.saturating_sub(self.next.unwrap_or(ping.seq));
        self.next = Some(ping.seq + 1);
    }

    fn json(&self) -> serde_json::Value {
        serde_json::json!({ "gaps": self.gaps, "lat_ns": self.lat })
    }
}
