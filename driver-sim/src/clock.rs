//! The drives' step clock in real time: a fixed period whose phase is locked to the commands.
//!
//! Drives on a distributed clock latch their setpoint at a fixed shift after the controller's
//! cycle, so the delay from command to measurement is the same at every step. [`StepClock`] does
//! the same against the published cable commands: at each step it sees how old the freshest
//! new command is, measured against the step's own tick ([`age_at_tick`]), and moves the next
//! step by a bounded fraction of the difference from the wanted shift. A late or missing
//! command changes nothing: the clock runs on at its period.
//! Pure arithmetic on seconds, so it is tested without a clock.

/// Fraction of the phase error corrected per step.
const GAIN: f64 = 0.1;
/// Largest correction per step, as a fraction of the period.
const MAX_SLEW: f64 = 0.02;
/// Most steps taken at once after oversleeping (a watchdog's worth at 1 kHz); the drive time
/// beyond is dropped.
pub const MAX_CATCH_UP: u64 = 50;

/// When the drives step: times in seconds on the caller's monotonic axis.
#[derive(Debug, Clone)]
pub struct StepClock {
    period: f64,
    shift: f64,
    next: f64,
}

impl StepClock {
    /// A clock of `period` (s) whose first step is one period after `start` (s); it pulls
    /// its steps to `shift` (s, `0 ≤ shift < period`) after each command's publish.
    pub fn new(start: f64, period: f64, shift: f64) -> StepClock {
        StepClock {
            period,
            shift,
            next: start + period,
        }
    }

    /// When the next step is due (s).
    pub fn next_step(&self) -> f64 {
        self.next
    }

    /// A step was taken at `now` (s, at or after [`StepClock::next_step`]);
    /// `command_age` is `now` minus the publish time (s) of the freshest command that arrived
    /// since the last step, if one did. Returns how many drive periods are due now (one, more
    /// after oversleeping, at most [`MAX_CATCH_UP`]) and schedules the next step.
    pub fn stepped(&mut self, now: f64, command_age: Option<f64>) -> u64 {
        let missed = ((now - self.next) / self.period).floor().max(0.0);
        self.next += (missed + 1.0) * self.period;
        if let Some(age) = command_age.filter(|a| a.is_finite()) {
            let limit = MAX_SLEW * self.period;
            self.next -= (GAIN * (age - self.shift)).clamp(-limit, limit);
        }
        (missed as u64 + 1).min(MAX_CATCH_UP)
    }
}

/// How old a command is (s) against the step of tick `step_tick`, when it is `age` s old now
/// and is for tick `command_tick`: its age less the periods between the tick at which it went
/// out and the step's. Commands go out `lead` ticks before their own (the first `lead` of a
/// run all at its start), so for the step's own command this is its age; a command one tick
/// newer is a period older than that, one a tick older a period younger. Locking this to the
/// shift keeps each step on its own command: a phase that drifted past a command's publish
/// (while a backlog of commands cleared, say) comes back, a period's worth at the slew limit,
/// instead of leaving the drives a period behind the commands for the rest of the run.
pub fn age_at_tick(age: f64, period: f64, step_tick: u64, command_tick: u64, lead: u64) -> f64 {
    let sent_at = command_tick.saturating_sub(lead);
    age + (sent_at as f64 - step_tick as f64) * period
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;
    const SHIFT: f64 = 0.4e-3;

    /// Steps `n` periods against commands published at `publish(k)` for period k, the drives
    /// waking `late` after each due time; returns the ages of the commands each step took.
    fn run(
        clock: &mut StepClock,
        n: usize,
        publish: impl Fn(usize) -> Option<f64>,
        late: f64,
    ) -> Vec<Option<f64>> {
        let mut seen = 0;
        let mut ages = Vec::new();
        for _ in 0..n {
            let now = clock.next_step() + late;
            // The freshest command published before now and not yet taken.
            let mut freshest = None;
            while let Some(t) = publish(seen).filter(|t| *t <= now) {
                freshest = Some(t);
                seen += 1;
            }
            let age = freshest.map(|t| now - t);
            assert_eq!(clock.stepped(now, age), 1);
            ages.push(age);
        }
        ages
    }

    #[test]
    fn the_steps_lock_to_the_shift_after_each_command_from_any_start_phase() {
        for start_phase in [0.0, 0.1e-3, 0.45e-3, 0.9e-3, 0.999e-3] {
            let mut clock = StepClock::new(start_phase, DT, SHIFT);
            let ages = run(
                &mut clock,
                400,
                |k| Some(0.02 + k as f64 * DT + 60e-6),
                30e-6,
            );
            for age in &ages[200..] {
                let age = age.expect("every period has its command");
                assert!((age - SHIFT).abs() < 1e-6, "start {start_phase}: age {age}");
            }
        }
    }

    #[test]
    fn jittery_commands_move_the_phase_by_at_most_the_slew_limit() {
        let mut clock = StepClock::new(0.0, DT, SHIFT);
        // Lock on regular commands first.
        run(&mut clock, 300, |k| Some(k as f64 * DT + 50e-6), 0.0);
        let before = clock.next_step();
        // One command 0.35 ms late: it is 50 µs old at the step instead of 400 µs.
        let now = before;
        clock.stepped(now, Some(50e-6));
        let moved = clock.next_step() - (before + DT);
        assert!((moved - MAX_SLEW * DT).abs() < 1e-12, "moved {moved}");
    }

    #[test]
    fn without_commands_the_clock_keeps_its_period() {
        let mut clock = StepClock::new(0.25e-3, DT, SHIFT);
        for k in 1..=1000 {
            let due = clock.next_step();
            assert!((due - (0.25e-3 + k as f64 * DT)).abs() < 1e-9);
            clock.stepped(due + 40e-6, None);
        }
    }

    /// Drives that count their ticks from `first_tick` and step on the clock against commands
    /// published every period for the tick `LEAD` ahead (tick `n + LEAD` at `n` periods), each
    /// wake-up 10 µs late; `by_tick` measures the commands' age against the step's own tick.
    /// Per step: (the step's tick, the tick the freshest command says it is, the step's time).
    fn drives(first_tick: u64, start: f64, by_tick: bool) -> Vec<(u64, u64, f64)> {
        const LEAD: u64 = 50;
        let mut clock = StepClock::new(start, DT, SHIFT);
        let mut out = Vec::new();
        for tick in first_tick..first_tick + 400 {
            let now = clock.next_step() + 10e-6;
            let current = (now / DT).floor() as u64;
            let (command, age) = (current + LEAD, now - current as f64 * DT);
            let age = match by_tick {
                true => age_at_tick(age, DT, tick, command, LEAD),
                false => age,
            };
            assert_eq!(clock.stepped(now, Some(age)), 1);
            out.push((tick, current, now));
        }
        out
    }

    #[test]
    fn drives_a_tick_behind_the_commands_catch_up_without_skipping_one() {
        // Locked at the shift after the freshest command, but counting a tick behind: what a
        // phase that drifted past a command's publish at the start leaves.
        let behind = drives(0, 0.39e-3, false);
        assert!(behind[200..].iter().all(|(t, now, _)| t + 1 == *now));
        let steps = drives(0, 0.39e-3, true);
        for (tick, now, _) in &steps[100..] {
            assert_eq!(tick, now, "still behind at tick {tick}");
        }
        // One step per tick, never two periods' motion in one: at most the slew limit faster.
        for w in steps.windows(2) {
            assert_eq!(w[1].0, w[0].0 + 1);
            assert!(w[1].2 - w[0].2 >= DT * (1.0 - MAX_SLEW) - 1e-12);
        }
        // Already in step, it stays there, at the shift after its own command.
        let aligned = drives(0, -0.61e-3, true);
        for (tick, now, t) in &aligned[100..] {
            assert_eq!(tick, now);
            assert!(
                (t - *now as f64 * DT - SHIFT).abs() < 2e-6,
                "tick {tick} at {t}"
            );
        }
    }

    #[test]
    fn a_command_is_aged_against_its_own_tick() {
        // The step's own command: its age.
        assert_eq!(age_at_tick(0.4e-3, DT, 10, 60, 50), 0.4e-3);
        // One tick newer (the drives a tick behind): a period older.
        assert!((age_at_tick(0.4e-3, DT, 10, 61, 50) - 1.4e-3).abs() < 1e-15);
        // One tick older (the drives a tick ahead): a period younger.
        assert!((age_at_tick(0.4e-3, DT, 10, 59, 50) + 0.6e-3).abs() < 1e-15);
        // The run's first commands all go out at its start, tick 0's time.
        assert_eq!(age_at_tick(0.4e-3, DT, 0, 30, 50), 0.4e-3);
    }

    #[test]
    fn oversleeping_steps_the_missed_periods_at_once_up_to_the_cap() {
        let mut clock = StepClock::new(0.0, DT, SHIFT);
        assert_eq!(clock.stepped(1e-3 + 3.5e-3, None), 4);
        assert!((clock.next_step() - 5e-3).abs() < 1e-12);
        assert_eq!(clock.stepped(5e-3 + 10.0, None), MAX_CATCH_UP);
        assert!(clock.next_step() > 5e-3 + 10.0);
    }
}
