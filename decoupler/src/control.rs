//! Control in cable space: the plan's cables and rates fed forward to the drives, with an
//! integral of the measured cables' error sent beside them as a position offset, and the plan
//! remembered tick by tick so every measurement is judged against the plan at its own mission
//! time.
//!
//! The plan goes out ahead of its time (`[control] lead_ms`) and the drives hold it until then,
//! so a controller held off the processor does not show at the drives. The offset is the
//! feedback's latest: the drives add the newest one they have to whatever position is due, so
//! the correction is not delayed by the lead.
//!
//! The drives take a position and a rate and feed the rate forward through their own position
//! loop, so a drive that is what its data sheet says follows the plan's cables with no lag. What
//! is left is what the data sheet does not know: a lag that differs, an actuator whose gain is a
//! little off (a 2 % gain error on a 55 mm cable change is 1.1 mm), encoder noise. Only feedback
//! on the measured cables removes that. The integral is the whole correction by default (the
//! drives' own position loop is the proportional part): with a gain of 150/s it leaves about
//! 2 µm of cable error for a 2 % gain error and a lag 1.5 times the data sheet's, and stays
//! stable for up to 8 ticks of delay between a measurement and the command it corrects. Its
//! rate is not fed forward: the encoder's grid would then shake the commanded rate by the
//! integral gain times a micrometre every tick, which the drives' acceleration limit would see.

use kinematics::{CableChanges, CABLES};
use nalgebra::Vector3;
use scenario::ControlConfig;

/// The plan at one control tick, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanPoint {
    /// The control tick.
    pub tick: u64,
    /// Cable length changes (Eq. 13 of the target), m.
    pub dl: CableChanges,
    /// Cable rates (the cable Jacobian times the target's joint rates), m/s.
    pub rate: CableChanges,
    /// The tip's reference, world frame, m.
    pub tip: Vector3<f64>,
}

/// Slots of [`PlanMemory`]: ticks remembered.
const SLOTS: usize = 512;

/// The plan of the last [`SLOTS`] ticks, found by tick.
#[derive(Debug, Clone)]
pub struct PlanMemory {
    slots: Vec<Option<PlanPoint>>,
    latest: Option<u64>,
}

impl Default for PlanMemory {
    fn default() -> Self {
        Self::new()
    }
}

impl PlanMemory {
    /// An empty memory.
    pub fn new() -> Self {
        Self {
            slots: vec![None; SLOTS],
            latest: None,
        }
    }

    /// Remembers a tick of the plan.
    pub fn insert(&mut self, p: PlanPoint) {
        self.slots[p.tick as usize % SLOTS] = Some(p);
        self.latest = Some(self.latest.map_or(p.tick, |l| l.max(p.tick)));
    }

    /// The plan at `tick`: as remembered, or, for a tick after the latest one (a target still on
    /// its way), extrapolated along the latest one's rates. `None` before any plan, or for a tick
    /// too old to be remembered.
    pub fn at(&self, tick: u64, dt: f64) -> Option<PlanPoint> {
        if let Some(p) = self.slots[tick as usize % SLOTS].filter(|p| p.tick == tick) {
            return Some(p);
        }
        let latest = self.latest?;
        if tick < latest {
            return None;
        }
        let p = self.slots[latest as usize % SLOTS]?;
        let ahead = (tick - latest) as f64 * dt;
        let before = latest
            .checked_sub(1)
            .and_then(|b| self.slots[b as usize % SLOTS].filter(|p| p.tick == b));
        let tip_rate = before.map_or(Vector3::zeros(), |b| (p.tip - b.tip) / dt);
        Some(PlanPoint {
            tick,
            dl: p.dl + p.rate * ahead,
            rate: p.rate,
            tip: p.tip + tip_rate * ahead,
        })
    }

    /// The latest tick remembered.
    pub fn latest(&self) -> Option<u64> {
        self.latest
    }
}

/// The limits the commands must keep, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveLimits {
    /// Speed, m/s.
    pub speed: f64,
    /// Acceleration, m/s².
    pub accel: f64,
}

/// The feedback on the measured cables and the commands it makes.
#[derive(Debug, Clone)]
pub struct Controller {
    feedback: bool,
    kp: f64,
    ki: f64,
    limit: f64,
    drive: DriveLimits,
    dt: f64,
    integral: CableChanges,
    error: CableChanges,
    last_rate: Option<CableChanges>,
}

impl Controller {
    /// A controller for drives with `limits`, at a control period of `dt` (s).
    pub fn new(cfg: &ControlConfig, limits: DriveLimits, dt: f64) -> Self {
        Self {
            feedback: cfg.feedback,
            kp: cfg.proportional_gain,
            ki: cfg.integral_gain_per_s,
            limit: cfg.integral_limit_mm * 1e-3,
            drive: limits,
            dt,
            integral: CableChanges::zeros(),
            error: CableChanges::zeros(),
            last_rate: None,
        }
    }

    /// Takes a measurement's error: the plan's cables at its mission time minus the measured
    /// ones (m). The integral moves by `ki·dt` of it, within its limit.
    pub fn measured(&mut self, error: &CableChanges) {
        if !self.feedback || error.iter().any(|e| !e.is_finite()) {
            return;
        }
        self.error = *error;
        let step = error * (self.ki * self.dt);
        self.integral = (self.integral + step).map(|v| v.clamp(-self.limit, self.limit));
    }

    /// The correction the feedback adds to the plan's cables now (m).
    pub fn correction(&self) -> CableChanges {
        if !self.feedback {
            return CableChanges::zeros();
        }
        self.integral + self.error * self.kp
    }

    /// The command for a tick of the plan: its cables, its rates (no faster than the drives and
    /// no more than their acceleration from the last command), and the correction the drives
    /// are to add from now on (m).
    pub fn command(&mut self, plan: &PlanPoint) -> (CableChanges, CableChanges, CableChanges) {
        let mut rate = plan
            .rate
            .map(|v| v.clamp(-self.drive.speed, self.drive.speed));
        if let Some(last) = self.last_rate {
            let dv = self.drive.accel * self.dt;
            for c in 0..CABLES {
                rate[c] = rate[c].clamp(last[c] - dv, last[c] + dv);
            }
        }
        self.last_rate = Some(rate);
        (plan.dl, rate, self.correction())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn point(tick: u64, dl: f64, rate: f64) -> PlanPoint {
        PlanPoint {
            tick,
            dl: CableChanges::from_element(dl),
            rate: CableChanges::from_element(rate),
            tip: Vector3::new(tick as f64 * 1e-3, 0.0, 0.0),
        }
    }

    #[test]
    fn the_memory_finds_each_tick_and_extrapolates_the_next() {
        let mut m = PlanMemory::new();
        assert_eq!(m.at(0, DT), None);
        for k in 0..1000 {
            m.insert(point(k, k as f64 * 1e-6, 1e-3));
        }
        assert_eq!(m.at(700, DT), Some(point(700, 700e-6, 1e-3)));
        // Forgotten: too old.
        assert_eq!(m.at(10, DT), None);
        // Two ticks past the latest: along its rate, and the tip along its last step.
        let p = m.at(1001, DT).unwrap();
        assert!((p.dl[0] - (999e-6 + 2e-6)).abs() < 1e-15);
        assert!((p.tip.x - 1.001).abs() < 1e-12);
    }

    fn controller(feedback: bool) -> Controller {
        Controller::new(
            &ControlConfig {
                feedback,
                ..ControlConfig::default()
            },
            DriveLimits {
                speed: 0.02,
                accel: 0.1,
            },
            DT,
        )
    }

    /// An axis that moves 2 % more than commanded, following each command a tick later: the
    /// largest cable error over the last second of a 5 mm/s ramp.
    fn ramp_error(mut c: Controller) -> f64 {
        let mut pos = 0.0;
        let mut worst = 0.0f64;
        for k in 0..3000u64 {
            let plan = point(k, k as f64 * 5e-6, 5e-3);
            let e = plan.dl[0] - pos;
            if k >= 2000 {
                worst = worst.max(e.abs());
            }
            c.measured(&CableChanges::from_element(e));
            let (u, _, offset) = c.command(&point(k + 1, (k + 1) as f64 * 5e-6, 5e-3));
            pos = 1.02 * (u[0] + offset[0]);
        }
        worst
    }

    #[test]
    fn the_integral_removes_a_gain_error_that_open_loop_keeps() {
        let open = ramp_error(controller(false));
        let closed = ramp_error(controller(true));
        // Open loop: 2 % of 10 to 15 mm.
        assert!(open > 0.2e-3, "{open}");
        // Closed: the ramp of the error (2 % of 5 mm/s) over the integral gain, ~0.7 µm.
        assert!(closed < 1e-6, "{closed}");
    }

    #[test]
    fn the_integral_stays_within_its_limit() {
        let mut c = controller(true);
        for _ in 0..100_000 {
            c.measured(&CableChanges::from_element(1e-3));
        }
        assert!((c.correction().max() - 2e-3).abs() < 1e-15);
        c.measured(&CableChanges::from_element(f64::NAN));
        assert!(c.correction().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn commanded_rates_keep_the_drives_limits() {
        let mut c = controller(true);
        let (_, r, _) = c.command(&point(0, 0.0, 0.0));
        assert_eq!(r.max(), 0.0);
        // A plan asking 50 mm/s at once gets the acceleration limit, then the speed limit.
        let (_, r, _) = c.command(&point(1, 0.0, 0.05));
        assert!((r.max() - 0.1 * DT).abs() < 1e-15);
        let mut last = r.max();
        for k in 2..1000 {
            let (_, r, _) = c.command(&point(k, 0.0, 0.05));
            assert!(r.max() <= 0.02 && r.max() - last <= 0.1 * DT + 1e-15);
            last = r.max();
        }
        assert_eq!(last, 0.02);
    }
}
