//! The second phase: the launcher's node on the run's bus, then the process set in the
//! topology's order, each process once every one before it reads what it reads.

use super::prepare::Prepared;
use super::Error;
use crate::{Ending, StopSignal, Supervisor};
use bus::topology::{readers_before, Role, TOPOLOGY};
use bus::{Bus, PerStream, Process, ProcessState, RecorderReport, Status, Stream, Subscriber};
use std::time::{Duration, Instant};

/// How long the processes may take to open their streams before the launch is called failed.
const READY_TIMEOUT: Duration = Duration::from_secs(30);

/// The running process set and the launcher's own node on its bus.
pub(super) struct ProcessSet {
    /// The children. Declared first so that, dropped, they are stopped before the bus closes.
    pub sup: Supervisor,
    /// Raised by SIGINT or SIGTERM to the launcher.
    pub stop: StopSignal,
    /// The launcher's node on the run's bus.
    pub bus: Bus,
}

impl ProcessSet {
    /// Opens the bus, then starts the set in the topology's order, each process once every one
    /// before it reads what it reads (and has announced itself, where it does).
    pub fn start(run: &Prepared) -> Result<Self, Error> {
        // Open the bus and listen for the recorder's announcement before anything starts.
        let bus = Bus::open(&run.id, "launcher")?;
        // After the bus: opening it installs iceoryx2's own SIGINT/SIGTERM handlers, which would
        // replace ours; registered after them, ours runs first and then hands the signal on.
        let stop = StopSignal::register()?;
        let reports =
            bus.observer_with_buffer::<RecorderReport>(Stream::RecorderReport, bus::MAX_BUFFER)?;
        let mut sup = Supervisor::start(&[])?;
        // The bridge first, as it only watches: it then sends every sample from the first, and
        // its readers count in every wait below.
        let mut bridged = PerStream::<usize>::default();
        if let Some((args, out)) = &run.bridge {
            let statuses = bus.observer_with_buffer::<Status>(Stream::Status, bus::MAX_BUFFER)?;
            sup.spawn(&run.child(Process::Bridge.name(), args))?;
            for s in out {
                bridged[*s] += 1;
            }
            wait_for_bridge(&bus, &mut sup, &stop, &statuses, &bridged)?;
        }
        let mut reports = Some(reports);
        for (k, node) in TOPOLOGY.iter().enumerate() {
            if let Some(r) = reports.as_ref().filter(|_| k > 0) {
                let announced = TOPOLOGY[..k].iter().any(|n| n.announces());
                let mut need = readers_before(k);
                for (s, n) in bridged.iter() {
                    need[s] += n;
                }
                wait_until_ready(&bus, &mut sup, &stop, r, &need, announced)?;
            }
            let extra = match node.role {
                Role::Control => &run.common,
                Role::Recorder => &run.monitor,
                Role::Source => {
                    // Unread from here on, it would still cost every status writer a
                    // notification and an overflow per sample.
                    reports = None;
                    &run.planner
                }
            };
            sup.spawn(&run.child(node.process.name(), extra))?;
        }
        Ok(Self { sup, stop, bus })
    }
}

/// Waits until every stream has `need` readers and, if `recorder`, the recorder has announced
/// itself; fails if a child ends first or it takes too long. Monitors attached from outside may
/// count among the readers; the announcement is what makes sure the recorder is one of them.
fn wait_until_ready(
    bus: &Bus,
    sup: &mut Supervisor,
    stop: &StopSignal,
    reports: &Subscriber<RecorderReport>,
    need: &PerStream<usize>,
    recorder: bool,
) -> Result<(), Error> {
    let recorder_pid = sup
        .pids()
        .into_iter()
        .find(|(n, _)| n == bus::Process::Monitor.name())
        .map(|(_, p)| p)
        .unwrap_or(0);
    let mut announced = false;
    wait_for(bus, sup, stop, need, || {
        while let Some(r) = reports.try_recv() {
            announced |= bus::report::announced_by(&r) == Some(recorder_pid);
        }
        (recorder && !announced).then(|| "the recorder has not announced itself".into())
    })
}

/// Waits until the bridge reads every stream it sends (`need`) and reports `running` (which,
/// asked to wait for a far host, it does once one subscribes), as [`wait_until_ready`].
fn wait_for_bridge(
    bus: &Bus,
    sup: &mut Supervisor,
    stop: &StopSignal,
    statuses: &Subscriber<Status>,
    need: &PerStream<usize>,
) -> Result<(), Error> {
    let mut running = false;
    wait_for(bus, sup, stop, need, || {
        while let Some(s) = statuses.try_recv() {
            running |=
                s.process == Process::Bridge.code() && s.state == ProcessState::Running.code();
        }
        (!running).then(|| "the bridge is not running (no host subscribed?)".into())
    })
}

/// Waits until every stream has `need` readers and `also` names nothing missing; fails if a
/// child ends first, on a signal, or after [`READY_TIMEOUT`], naming what was missing.
fn wait_for(
    bus: &Bus,
    sup: &mut Supervisor,
    stop: &StopSignal,
    need: &PerStream<usize>,
    mut also: impl FnMut() -> Option<String>,
) -> Result<(), Error> {
    let probes = bus.reader_probes()?;
    let started = Instant::now();
    loop {
        let have = probes.readers();
        let mut missing: Vec<String> = need
            .iter()
            .filter(|(s, need)| have[*s] < **need)
            .map(|(s, need)| format!("{} has {} of {need} readers", s.topic(), have[s]))
            .collect();
        missing.extend(also());
        if missing.is_empty() {
            return Ok(());
        }
        match sup.watch(stop, Some(Duration::from_millis(20))) {
            Ending::Exited { name, status } => {
                return Err(Error::EndedWhileStarting { name, status })
            }
            Ending::Stopped => return Err(Error::StoppedWhileStarting),
            Ending::TimedOut => {}
        }
        if started.elapsed() > READY_TIMEOUT {
            return Err(Error::NotReady { missing });
        }
    }
}
