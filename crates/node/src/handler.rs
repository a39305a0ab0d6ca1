//! What a process is to the harness: a handler of its samples.

use crate::{Context, Ended};
use bus::{Bus, BusError, Waiter, Wake};
use std::ops::ControlFlow;
use std::time::Instant;

/// What woke a handler.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// Input `i` (its index in the order [`Handler::watch`] attached it) has samples: read it
    /// until it has none.
    Data(usize),
    /// Input `i` had nothing within its deadline.
    Missed(usize),
    /// The phase's interval elapsed.
    Tick,
    /// The instant [`Handler::due`] named has come.
    Due,
}

impl From<Wake> for Event {
    fn from(w: Wake) -> Event {
        match w {
            Wake::Data(i) => Event::Data(i),
            Wake::Missed(i) => Event::Missed(i),
            Wake::Tick => Event::Tick,
        }
    }
}

/// How a handler is woken in its current phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schedule {
    /// By what [`Handler::watch`] attaches: samples, deadlines, an interval.
    Events,
    /// At each instant [`Handler::due`] names, asleep in between (a control clock: the timer
    /// slack is 1 µs, [`bus::tight_timer_slack`]).
    Clock,
    /// Nothing more: the loop is over.
    Done,
}

/// A process as the harness runs it ([`crate::run`]). Like a sink with an associated error
/// type and begin / finish hooks: the harness opens, waits, reports and sleeps; the handler
/// reads its inputs and publishes, one wake-up at a time.
///
/// Its inputs (the subscribers it reads) are kept apart from it, owned by the harness, so a
/// WaitSet can borrow them for a phase while the handler changes.
pub trait Handler: Sized {
    /// What the handler is made from, prepared before the bus is opened (a checked plan, a
    /// scenario).
    type Config;
    /// The subscribers it reads.
    type Inputs;
    /// What a run gives back.
    type Output;
    /// Its errors; the harness's own (the bus's) convert into them.
    type Error: From<BusError>;

    /// Makes the handler once the bus is open: its subscribers returned, its publishers kept.
    /// `realtime`: whether the process runs under `SCHED_FIFO`.
    fn start(
        config: Self::Config,
        bus: &Bus,
        realtime: bool,
    ) -> Result<(Self, Self::Inputs), Self::Error>;

    /// Once, after `running` is reported and before the first wake-up.
    fn begin(&mut self, inputs: &Self::Inputs, ctx: &mut Context) -> Result<(), Self::Error> {
        let _ = (inputs, ctx);
        Ok(())
    }

    /// How it is woken now: asked before the first phase and after every phase that
    /// [`Handler::process`] ended.
    fn schedule(&self) -> Schedule;

    /// For [`Schedule::Events`]: attaches what wakes it to `waiter` (the indices of
    /// [`Event::Data`] and [`Event::Missed`] are the order of attaching).
    fn watch<'a>(&self, inputs: &'a Self::Inputs, waiter: &mut Waiter<'a>) {
        let _ = (inputs, waiter);
    }

    /// For [`Schedule::Clock`]: when the next [`Event::Due`] is.
    fn due(&self) -> Instant {
        Instant::now()
    }

    /// One wake-up. `Break` ends the phase (then [`Handler::schedule`] is asked again).
    fn process(
        &mut self,
        inputs: &Self::Inputs,
        event: Event,
        ctx: &mut Context,
    ) -> Result<ControlFlow<()>, Self::Error>;

    /// Once, after the loop, however it ended: [`Ended::Signal`] on SIGINT or SIGTERM,
    /// [`Ended::Stopped`] once the handler was done, or the error it failed with. Returns the
    /// run's result.
    fn finish(
        &mut self,
        inputs: &Self::Inputs,
        ended: Result<Ended, Self::Error>,
        ctx: &mut Context,
    ) -> Result<Self::Output, Self::Error>;

    /// The stamp of the final report (`stopped` or `fault`), ns of mission time.
    fn final_stamp_ns(&self) -> u64 {
        0
    }
}
