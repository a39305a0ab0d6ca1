//! Waiting on several subscribers at once with an iceoryx2 `WaitSet`, with per-subscriber
//! deadlines and a periodic tick; SIGINT and SIGTERM end every wait.

use core::ops::ControlFlow;
use core::sync::atomic::{AtomicBool, Ordering};
use core::time::Duration;
use std::time::Instant;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{
    ipc, CallbackProgression, WaitSet, WaitSetAttachmentId, WaitSetBuilder, WaitSetGuard,
};
use iceoryx2::waitset::WaitSetRunResult;

use crate::samples::Sample;
use crate::{BusError, Subscriber};

static STOP: AtomicBool = AtomicBool::new(false);

/// How often a [`Waiter::run`] with neither deadlines nor an interval looks for notifications
/// it was not woken for (see [`Waiter`]).
pub const RECOVERY_PERIOD: Duration = Duration::from_millis(10);

pub(crate) fn latch_stop() {
    STOP.store(true, Ordering::SeqCst);
}

pub(crate) fn stop_latched() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// Whether SIGINT or SIGTERM has been seen by any wait of this process ([`Waiter`],
/// [`wait_any`], [`crate::Bus::sleep`], [`crate::Bus::stop_requested`]). Latched: once true it
/// stays true, and every later wait returns at once. (iceoryx2 consumes a signal when it reports
/// it, so this flag is what lets several loops in one process all see it.)
pub fn stop_requested() -> bool {
    stop_latched()
}

/// Asks the kernel to end this thread's timed waits ([`crate::Bus::sleep`], a [`Waiter`]'s
/// timeouts) within 1 µs of their deadline instead of its default slack of 50 µs
/// (`PR_SET_TIMERSLACK`). For the threads that keep a control clock; others should not, as it
/// costs the kernel the batching of timer wake-ups.
pub fn tight_timer_slack() {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument and touches no memory of ours.
    let _ = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1_000 as libc::c_ulong) };
}

/// Anything with a listener a [`Waiter`] can wait on (every [`Subscriber`]).
pub trait Listens {
    /// The listener woken by each publish on the stream.
    fn listener(&self) -> &Listener<ipc::Service>;
    /// Whether samples are waiting to be read, notified or not.
    fn has_unread(&self) -> bool;
}

impl<T: Sample> Listens for Subscriber<T> {
    fn listener(&self) -> &Listener<ipc::Service> {
        Subscriber::listener(self)
    }

    fn has_unread(&self) -> bool {
        Subscriber::has_unread(self)
    }
}

/// What woke a [`Waiter`]; indices are those returned by [`Waiter::watch`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Subscriber `i` has new data (its notifications are already consumed: read it with
    /// `try_recv` until `None`).
    Data(usize),
    /// Subscriber `i` got nothing within its deadline.
    Missed(usize),
    /// The interval elapsed.
    Tick,
}

/// Why [`Waiter::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// SIGINT or SIGTERM was received (see [`stop_requested`]).
    Signal,
    /// The callback returned `ControlFlow::Break`.
    Stopped,
}

/// What one [`Waiter::wait`] saw.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WaitOutcome {
    /// These fired (at least one).
    Woke(Vec<Wake>),
    /// Nothing fired within the timeout.
    Timeout,
    /// SIGINT or SIGTERM was received (see [`stop_requested`]).
    Signal,
}

/// Waits on several subscribers' listeners, optional per-subscriber deadlines and an optional
/// interval, in one iceoryx2 `WaitSet`. Borrows the subscribers, which stay usable (`try_recv`
/// takes `&self`), so the callback of [`Waiter::run`] can read them.
///
/// Lost wake-ups: iceoryx2 0.10 can leave a listener marked as notified with nothing in its
/// socket (a notification landing while the listener empties it); later notifiers then send
/// nothing, and a wait on it alone would never end. So every tick, missed deadline and timeout
/// first drains every watched listener, reporting [`Wake::Data`] for each that held events, and
/// [`Waiter::run`] without deadlines or an interval ticks every [`RECOVERY_PERIOD`] for that
/// alone. A lost notification costs at most that long; a spurious `Data` reads nothing.
pub struct Waiter<'a> {
    waitset: WaitSet<ipc::Service>,
    watched: Vec<(&'a dyn Listens, Option<Duration>)>,
    interval: Option<Duration>,
}

impl core::fmt::Debug for Waiter<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Waiter")
            .field("watched", &self.watched.len())
            .field("interval", &self.interval)
            .finish()
    }
}

struct Attached<'w, 'a> {
    subs: Vec<WaitSetGuard<'w, 'a, ipc::Service>>,
    tick: Option<WaitSetGuard<'w, 'static, ipc::Service>>,
    /// The recovery tick of a [`Waiter::run`] with nothing else periodic.
    recovery: Option<WaitSetGuard<'w, 'static, ipc::Service>>,
}

impl<'a> Waiter<'a> {
    /// An empty waiter (with iceoryx2's SIGINT/SIGTERM handling).
    pub fn new() -> Result<Waiter<'a>, BusError> {
        let waitset = WaitSetBuilder::new()
            .create::<ipc::Service>()
            .map_err(|e| BusError::Wait(e.into()))?;
        Ok(Waiter {
            waitset,
            watched: Vec::new(),
            interval: None,
        })
    }

    /// Wakes on every publish to `sub`; returns its index for [`Wake::Data`].
    pub fn watch(&mut self, sub: &'a dyn Listens) -> usize {
        self.watched.push((sub, None));
        self.watched.len() - 1
    }

    /// Like [`Waiter::watch`], and also wakes with [`Wake::Missed`] when `sub` has had no
    /// publish for `deadline` (restarted by every publish and every miss).
    pub fn watch_with_deadline(&mut self, sub: &'a dyn Listens, deadline: Duration) -> usize {
        self.watched.push((sub, Some(deadline)));
        self.watched.len() - 1
    }

    /// Also wakes with [`Wake::Tick`] every `period`.
    pub fn set_interval(&mut self, period: Duration) {
        self.interval = Some(period);
    }

    fn attach(&self, recovery: bool) -> Result<Attached<'_, 'a>, BusError> {
        let err = |e: iceoryx2::waitset::WaitSetAttachmentError| BusError::Wait(e.into());
        let mut subs = Vec::with_capacity(self.watched.len());
        for (sub, deadline) in &self.watched {
            let guard = match deadline {
                Some(d) => self.waitset.attach_deadline(sub.listener(), *d),
                None => self.waitset.attach_notification(sub.listener()),
            }
            .map_err(err)?;
            subs.push(guard);
        }
        let tick = match self.interval {
            Some(p) => Some(self.waitset.attach_interval(p).map_err(err)?),
            None => None,
        };
        let periodic = tick.is_some() || self.watched.iter().any(|(_, d)| d.is_some());
        let recovery = match recovery && !periodic {
            true => Some(self.waitset.attach_interval(RECOVERY_PERIOD).map_err(err)?),
            false => None,
        };
        Ok(Attached {
            subs,
            tick,
            recovery,
        })
    }

    /// Drains every watched listener; a [`Wake::Data`] for each that held notifications it was
    /// not woken for, or whose subscriber holds samples no notification announced (a listener
    /// that came up after the notify, or one consumed by an earlier wake-up whose reader
    /// stopped short).
    fn recover(&self, woke: &mut Vec<Wake>) {
        for (i, (sub, _)) in self.watched.iter().enumerate() {
            let notified = sub.listener().try_wait(|_| {}).unwrap_or(0) > 0;
            if notified || sub.has_unread() {
                woke.push(Wake::Data(i));
            }
        }
    }

    /// What attachment `id` means, recovered wake-ups first: one [`Wake::Data`] as it comes,
    /// or, on a tick or a missed deadline, what [`Waiter::recover`] finds and then the tick or
    /// the miss (a miss of a subscriber that held data is none).
    fn wakes(
        &self,
        at: &Attached<'_, 'a>,
        id: &WaitSetAttachmentId<ipc::Service>,
        woke: &mut Vec<Wake>,
    ) {
        match self.classify(at, id) {
            Some(Wake::Data(i)) => woke.push(Wake::Data(i)),
            Some(other) => {
                self.recover(woke);
                match other {
                    Wake::Missed(i) if woke.contains(&Wake::Data(i)) => {}
                    _ => woke.push(other),
                }
            }
            None if at.recovery.as_ref().is_some_and(|r| id.has_event_from(r)) => {
                self.recover(woke)
            }
            None => {}
        }
    }

    /// Which attachment `id` is; consumes a subscriber's pending notifications.
    fn classify(
        &self,
        at: &Attached<'_, 'a>,
        id: &WaitSetAttachmentId<ipc::Service>,
    ) -> Option<Wake> {
        for (i, g) in at.subs.iter().enumerate() {
            if id.has_event_from(g) {
                // Consume the notifications, or the WaitSet fires again at once.
                let _ = self.watched[i].0.listener().try_wait(|_| {});
                return Some(Wake::Data(i));
            }
            if id.has_missed_deadline(g) {
                return Some(Wake::Missed(i));
            }
        }
        match &at.tick {
            Some(t) if id.has_event_from(t) => Some(Wake::Tick),
            _ => None,
        }
    }

    /// Calls `on_wake` for everything that fires until it returns `ControlFlow::Break(())`
    /// ([`Ended::Stopped`]) or SIGINT/SIGTERM arrives ([`Ended::Signal`]). A signal caught by a
    /// thread other than the waiting one is seen at the next wake-up: with an interval set it
    /// ends the loop within one period.
    pub fn run(&self, mut on_wake: impl FnMut(Wake) -> ControlFlow<()>) -> Result<Ended, BusError> {
        if stop_latched() {
            return Ok(Ended::Signal);
        }
        if self.watched.is_empty() && self.interval.is_none() {
            return Err(BusError::Wait("nothing to wait on".into()));
        }
        let at = self.attach(true)?;
        let mut woke = Vec::with_capacity(self.watched.len() + 1);
        let mut callback = |id: WaitSetAttachmentId<ipc::Service>| {
            woke.clear();
            self.wakes(&at, &id, &mut woke);
            match woke.iter().any(|w| on_wake(*w).is_break()) {
                true => CallbackProgression::Stop,
                false => CallbackProgression::Continue,
            }
        };
        loop {
            match self.waitset.wait_and_process_once(&mut callback) {
                // Interrupt: some signal cut the wait short; the next round's check tells
                // whether it was a termination request.
                Ok(WaitSetRunResult::AllEventsHandled | WaitSetRunResult::Interrupt) => {}
                Ok(WaitSetRunResult::StopRequest) => return Ok(Ended::Stopped),
                Ok(WaitSetRunResult::TerminationRequest) => {
                    latch_stop();
                    return Ok(Ended::Signal);
                }
                Err(e) => return Err(BusError::Wait(e.into())),
            }
        }
    }

    /// Waits until something fires, `timeout` passes, or SIGINT/SIGTERM arrives. Deadlines and
    /// the interval count from the start of this call.
    pub fn wait(&self, timeout: Duration) -> Result<WaitOutcome, BusError> {
        if stop_latched() {
            return Ok(WaitOutcome::Signal);
        }
        if self.watched.is_empty() && self.interval.is_none() {
            return Err(BusError::Wait("nothing to wait on".into()));
        }
        let end = Instant::now().checked_add(timeout);
        let at = self.attach(false)?;
        let mut woke = Vec::new();
        loop {
            let left = end.map_or(Duration::MAX, |e| {
                e.saturating_duration_since(Instant::now())
            });
            let result = self.waitset.wait_and_process_once_with_timeout(
                |id| {
                    self.wakes(&at, &id, &mut woke);
                    CallbackProgression::Continue
                },
                left,
            );
            match result {
                Ok(WaitSetRunResult::TerminationRequest) => {
                    latch_stop();
                    return Ok(WaitOutcome::Signal);
                }
                Ok(_) if !woke.is_empty() => return Ok(WaitOutcome::Woke(woke)),
                Ok(_) if left.is_zero() => {
                    self.recover(&mut woke);
                    return Ok(match woke.is_empty() {
                        true => WaitOutcome::Timeout,
                        false => WaitOutcome::Woke(woke),
                    });
                }
                Ok(_) => {}
                Err(e) => return Err(BusError::Wait(e.into())),
            }
        }
    }
}

/// Waits until one of `subs` gets data, `timeout` passes, or SIGINT/SIGTERM arrives; the
/// indices in [`WaitOutcome::Woke`] are positions in `subs`.
pub fn wait_any(subs: &[&dyn Listens], timeout: Duration) -> Result<WaitOutcome, BusError> {
    let mut waiter = Waiter::new()?;
    for s in subs {
        waiter.watch(*s);
    }
    waiter.wait(timeout)
}
