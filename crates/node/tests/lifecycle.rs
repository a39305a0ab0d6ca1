//! The harness on runs of its own: what a node reports and when, its phases in order, the
//! handler's result and its errors.

use bus::{
    fault, wait_any, Bus, BusError, JointTarget, Listens, Process, ProcessState, Publisher, Status,
    Stream, Subscriber, Waiter, MAX_BUFFER,
};
use node::{Context, Ended, Event, Handler, Schedule, Setup};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Bound on any wait that should succeed: only there to fail instead of hanging.
const PATIENCE: Duration = Duration::from_secs(30);

#[derive(Debug, PartialEq)]
enum TestError {
    Bus(String),
    Asked,
}

impl From<BusError> for TestError {
    fn from(e: BusError) -> TestError {
        TestError::Bus(node::one_line(&e))
    }
}

/// What the test node does: `ticks` targets 1 ms apart on its clock, then an event phase of
/// `idle` intervals, then nothing; with `fail_at`, an error at that tick instead.
struct Config {
    ticks: u64,
    idle: u32,
    fail_at: Option<u64>,
    /// Set by the reader once it has seen everything: the node's ports wait for it, so nothing
    /// unread goes away with them.
    release: Arc<AtomicBool>,
}

struct Ticker {
    config: Config,
    targets: Publisher<JointTarget>,
    started: Instant,
    sent: u64,
    ticks: u32,
    calls: Vec<&'static str>,
    phase: u8,
}

impl Drop for Ticker {
    fn drop(&mut self) {
        let since = Instant::now();
        while !self.config.release.load(Ordering::SeqCst) && since.elapsed() < PATIENCE {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Handler for Ticker {
    type Config = Config;
    type Inputs = ();
    type Output = Vec<&'static str>;
    type Error = TestError;

    fn start(config: Config, bus: &Bus, realtime: bool) -> Result<(Self, ()), TestError> {
        assert!(!realtime, "no real time was asked for");
        let t = Ticker {
            config,
            targets: bus.publisher(Stream::JointTarget)?,
            started: Instant::now(),
            sent: 0,
            ticks: 0,
            calls: vec!["start"],
            phase: 0,
        };
        Ok((t, ()))
    }

    fn begin(&mut self, _: &(), _: &mut Context) -> Result<(), TestError> {
        self.calls.push("begin");
        self.started = Instant::now();
        Ok(())
    }

    fn schedule(&self) -> Schedule {
        match self.phase {
            0 => Schedule::Clock,
            1 => Schedule::Events,
            _ => Schedule::Done,
        }
    }

    fn watch<'a>(&self, _: &'a (), waiter: &mut Waiter<'a>) {
        waiter.set_interval(Duration::from_millis(5));
    }

    fn due(&self) -> Instant {
        self.started + Duration::from_millis(self.sent)
    }

    fn process(
        &mut self,
        _: &(),
        event: Event,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, TestError> {
        match (self.phase, event) {
            (0, Event::Due) => {
                if self.config.fail_at == Some(self.sent) {
                    return Err(TestError::Asked);
                }
                let stamp_ns = self.sent * 1_000_000;
                self.targets.publish(|s| s.stamp_ns = stamp_ns)?;
                ctx.beat_due(stamp_ns)?;
                self.sent += 1;
                if self.sent == self.config.ticks {
                    self.calls.push("sent");
                    self.phase = 1;
                    return Ok(ControlFlow::Break(()));
                }
            }
            (1, Event::Tick) => {
                self.ticks += 1;
                if self.ticks == self.config.idle {
                    self.calls.push("idled");
                    self.phase = 2;
                    return Ok(ControlFlow::Break(()));
                }
            }
            other => panic!("woken by {other:?}"),
        }
        Ok(ControlFlow::Continue(()))
    }

    fn finish(
        &mut self,
        _: &(),
        ended: Result<Ended, TestError>,
        _: &mut Context,
    ) -> Result<Vec<&'static str>, TestError> {
        self.calls.push("finish");
        ended.map(|_| std::mem::take(&mut self.calls))
    }

    fn final_stamp_ns(&self) -> u64 {
        self.sent * 1_000_000
    }
}

/// Runs the test node on run `run` (reporting as `reports`) in a thread while this one reads
/// its statuses and targets until `done` says it has all; then lets the node end.
fn run_node(
    run: &str,
    reports: Option<Process>,
    config: Config,
    done: impl Fn(&[Status], &[JointTarget]) -> bool,
) -> (
    Result<Vec<&'static str>, TestError>,
    Vec<Status>,
    Vec<JointTarget>,
) {
    let reader = Bus::open(run, "reader").unwrap();
    let statuses: Subscriber<Status> = reader
        .subscriber_with_buffer(Stream::Status, MAX_BUFFER)
        .unwrap();
    let targets: Subscriber<JointTarget> = reader
        .subscriber_with_buffer(Stream::JointTarget, MAX_BUFFER)
        .unwrap();
    let release = config.release.clone();
    let setup = Setup {
        reports,
        ..Setup::new(Process::Planner, run)
    };
    let node = std::thread::spawn(move || node::run::<Ticker>(&setup, config));
    let (mut got_s, mut got_t) = (Vec::new(), Vec::new());
    let since = Instant::now();
    while !done(&got_s, &got_t) && since.elapsed() < PATIENCE {
        let subs: [&dyn Listens; 2] = [&statuses, &targets];
        wait_any(&subs, Duration::from_millis(50)).unwrap();
        got_s.extend(std::iter::from_fn(|| statuses.try_recv()));
        got_t.extend(std::iter::from_fn(|| targets.try_recv()));
    }
    release.store(true, Ordering::SeqCst);
    let result = node.join().unwrap();
    (result, got_s, got_t)
}

fn config(ticks: u64, fail_at: Option<u64>) -> Config {
    Config {
        ticks,
        idle: 3,
        fail_at,
        release: Arc::new(AtomicBool::new(false)),
    }
}

fn last_state(s: &[Status]) -> Option<u32> {
    s.last().map(|s| s.state)
}

#[test]
fn a_node_reports_its_life_beats_with_mission_time_and_runs_its_phases_in_order() {
    let run = format!("t{}-life", std::process::id());
    let (result, statuses, targets) =
        run_node(&run, Some(Process::Planner), config(250, None), |s, _| {
            last_state(s) == Some(ProcessState::Stopped.code())
        });
    assert_eq!(
        result.unwrap(),
        ["start", "begin", "sent", "idled", "finish"]
    );
    // Starting and running at 0, a beat every 100 ms of the targets' stamps, stopped at the
    // handler's final stamp.
    let got: Vec<(u32, u64, u64)> = statuses
        .iter()
        .map(|s| (s.state, s.stamp_ns, s.heartbeat))
        .collect();
    let (running, stopped) = (ProcessState::Running.code(), ProcessState::Stopped.code());
    assert_eq!(
        got,
        [
            (ProcessState::Starting.code(), 0, 0),
            (running, 0, 1),
            (running, 100_000_000, 2),
            (running, 200_000_000, 3),
            (stopped, 250_000_000, 4),
        ]
    );
    assert!(statuses
        .iter()
        .all(|s| s.process == Process::Planner.code()));
    // The clock phase kept its deadlines, 1 ms apart.
    assert_eq!(targets.len(), 250);
    assert!(targets
        .iter()
        .enumerate()
        .all(|(k, t)| t.stamp_ns == k as u64 * 1_000_000));
    let span = targets[249].publish_time.as_nanos() - targets[0].publish_time.as_nanos();
    assert!(span >= 240_000_000, "249 periods took {span} ns");
}

#[test]
fn a_handlers_error_is_reported_as_a_fault_and_returned() {
    let run = format!("t{}-fault", std::process::id());
    let (result, statuses, targets) = run_node(
        &run,
        Some(Process::DriverSim),
        config(250, Some(3)),
        |s, _| last_state(s) == Some(ProcessState::Fault.code()),
    );
    assert_eq!(result, Err(TestError::Asked));
    assert_eq!(targets.len(), 3);
    let last = statuses.last().unwrap();
    assert_eq!(statuses.len(), 3, "starting, running, fault: {statuses:?}");
    assert_eq!(last.process, Process::DriverSim.code());
    assert_eq!(last.state, ProcessState::Fault.code());
    assert_eq!(last.fault, fault::INTERNAL);
    assert_eq!(last.stamp_ns, 3_000_000);
}

#[test]
fn a_node_that_does_not_report_sends_no_status() {
    let run = format!("t{}-quiet", std::process::id());
    let (result, statuses, targets) = run_node(&run, None, config(20, None), |_, t| t.len() == 20);
    assert!(result.is_ok());
    assert_eq!(targets.len(), 20);
    assert!(statuses.is_empty(), "{statuses:?}");
}
