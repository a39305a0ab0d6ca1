//! The drive model: 30 cable axes in cyclic synchronous position mode, stepped at the control
//! rate.
//!
//! Each command gives, for a mission time, the position of every axis and its rate. At each step
//! the drives take the latest command and extrapolate it to their own mission time, as
//! cyclic-synchronous drives interpolate between a controller's cycles, so a late or missing
//! command does not stop the axes. A position offset (the controller's correction) is added to
//! it; the drives ramp a new offset in, at most the step their position loop turns into half
//! the acceleration limit, so corrections that come in a burst do not jolt the axes. Each axis is a first-order lag (time constant τ) toward that
//! position plus the velocity feed-forward the drive is tuned for (`[drives] tau_ms` times the
//! rate), so with the axis as the data sheet says it follows a smooth command with no lag at
//! all. Speed and acceleration limits act as saturation, and the stroke bounds the travel. A
//! hold command or the watchdog brakes every axis to rest together, each decelerating in
//! proportion to its speed so the cables keep the direction they had, none faster than the
//! acceleration limit, and holds there.
//!
//! What the axes really are comes from `[plant]` (the same as `[drives]` unless it says
//! otherwise): their lag, limits, encoder, noise, a gain error per axis (the axis moves that
//! much more than the drive commands, and its encoder reads the true position), and injected
//! faults (a stuck axis, a slipped cable, a slow axis). The encoder reads the position on a grid
//! (1 µm) with optional seeded Gaussian noise. Tension: the arm takes the pose that best fits the
//! 30 paid-out lengths (the decoupling solve); a cable paid out shorter than that pose needs is
//! stretched, a longer one is slack, so its tension is the pretension plus the stiffness times
//! that misfit, never below zero.

use bus::{cable_fault as faults, drive_mode, injected};
use kinematics::cables::{cables_to_joints_from, joints_to_cables, DecoupleOptions};
use kinematics::{Angles, CableChanges, RobotParams, CABLES};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
pub use scenario::{DriveConfig, DriveConfigError, InjectedFault, PlantConfig};

/// What a cable command asks at one mission time, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Mission time the positions are for, s.
    pub t: f64,
    /// Cable length changes, m.
    pub dl: CableChanges,
    /// Cable rates, m/s.
    pub rate: CableChanges,
    /// Stop and hold, whatever the positions say.
    pub hold: bool,
}

/// What the drives measure at one step, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Encoder readings of the cable length changes, m.
    pub dl: CableChanges,
    /// Cable velocities, m/s.
    pub rate: CableChanges,
    /// Cable tensions, N.
    pub tension: CableChanges,
    /// `bus::cable_fault` bits.
    pub faults: u32,
    /// The axes those faults are on, bit k for ΔL(k+1).
    pub fault_cables: u32,
    /// Steps since the drives last had a command of their tick's own.
    pub silent_steps: u32,
    /// A `bus::drive_mode` code.
    pub mode: u32,
    /// `bus::injected` bits of the faults injected so far.
    pub injected: u32,
    /// The cables those faults act on, bit k for ΔL(k+1).
    pub injected_cables: u32,
}

/// Why the axes are braking.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Tracking,
    /// Braking to rest, each axis at its share of the deceleration (`Drives::braking`).
    Stopping,
    Held,
}

/// The 30 simulated axes.
#[derive(Debug, Clone)]
pub struct Drives {
    robot: RobotParams,
    /// The lag the drives' velocity feed-forward is tuned for (`[drives]`), s.
    tau_tuned: f64,
    /// The lag each axis really has, s.
    tau: [f64; CABLES],
    vmax: f64,
    amax: f64,
    stroke: f64,
    grid: f64,
    stiffness: f64,
    pretension: f64,
    slack: f64,
    watchdog: f64,
    noise: Option<Normal<f64>>,
    rng: rand_pcg::Pcg64Mcg,
    /// 1 + the gain error of each axis.
    gain: [f64; CABLES],
    /// Faults still to come, soonest last.
    pending: Vec<InjectedFault>,
    stuck: [bool; CABLES],
    /// Cable length lost on the drum by slipping, m.
    slip: CableChanges,
    injected: u32,
    injected_cables: u32,
    /// Axis positions as the drives count them, m (the cables move `gain` times as much).
    pos: CableChanges,
    /// Axis velocities as the drives count them, m/s.
    vel: CableChanges,
    last: Option<Setpoint>,
    /// The position offset commanded, and the part of it applied so far, m.
    offset: CableChanges,
    applied: CableChanges,
    since_command: f64,
    commanded: bool,
    hold: bool,
    mode: Mode,
    /// This step's fault bits, and the axes they are on.
    faults: u32,
    fault_cables: u32,
    /// While stopping: the speed each axis loses per second, m/s².
    braking: CableChanges,
    pose: Angles,
}

impl Drives {
    /// Drives as `drives` describes them, really being what `plant` says; all axes start at
    /// rest at zero (the straight arm).
    pub fn new(
        robot: RobotParams,
        drives: &DriveConfig,
        plant: &PlantConfig,
    ) -> Result<Self, DriveConfigError> {
        drives.validate()?;
        let real = plant.apply(drives);
        real.validate()?;
        let noise = (real.noise_um > 0.0)
            .then(|| Normal::new(0.0, real.noise_um * 1e-6).expect("a positive, finite deviation"));
        let mut pending = plant.faults.clone();
        pending.sort_by(|a, b| b.at_s().total_cmp(&a.at_s()));
        let gains = plant.gains();
        Ok(Self {
            robot,
            tau_tuned: drives.tau_ms * 1e-3,
            tau: [real.tau_ms * 1e-3; CABLES],
            vmax: real.max_speed_mm_s * 1e-3,
            amax: real.max_accel_mm_s2 * 1e-3,
            stroke: real.stroke_mm * 1e-3,
            grid: real.encoder_um * 1e-6,
            stiffness: real.stiffness_n_per_mm * 1e3,
            pretension: real.pretension_n,
            slack: real.slack_alarm_n,
            watchdog: real.watchdog_ms * 1e-3,
            noise,
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(real.seed),
            gain: gains.map(|g| 1.0 + g),
            pending,
            stuck: [false; CABLES],
            slip: CableChanges::zeros(),
            injected: 0,
            injected_cables: 0,
            pos: CableChanges::zeros(),
            vel: CableChanges::zeros(),
            last: None,
            offset: CableChanges::zeros(),
            applied: CableChanges::zeros(),
            since_command: 0.0,
            commanded: false,
            hold: false,
            mode: Mode::Tracking,
            faults: 0,
            fault_cables: 0,
            braking: CableChanges::zeros(),
            pose: Angles::zeros(),
        })
    }

    /// True cable length changes (no encoder), m.
    pub fn positions(&self) -> CableChanges {
        CableChanges::from_fn(|i, _| self.gain[i] * self.pos[i] + self.slip[i])
    }

    /// True cable rates, m/s.
    fn rates(&self) -> CableChanges {
        CableChanges::from_fn(|i, _| {
            if self.stuck[i] {
                0.0
            } else {
                self.gain[i] * self.vel[i]
            }
        })
    }

    /// A command came for this step's tick (in real time the plan arrives ahead of its time,
    /// so this is when a command is due, not when it arrived): the watchdog starts over, and is
    /// armed by the first.
    pub fn received(&mut self) {
        self.since_command = 0.0;
        self.commanded = true;
    }

    /// The position offset to add to every setpoint from now on, m (ramped in; a non-finite
    /// one is ignored).
    pub fn set_offset(&mut self, offset: &CableChanges) {
        if offset.iter().all(|v| v.is_finite()) {
            self.offset = *offset;
        }
    }

    /// One step at mission time `t` (s): the faults due by then strike, the encoders read the
    /// cables, then the axes move for `dt` (s) under the latest setpoint, `setpoint` if one is
    /// due at this step (a hold at once). The watchdog trips once no command has arrived
    /// ([`Drives::received`]) for its time. A setpoint with a non-finite value is never applied
    /// (the caller refuses it first; here it counts as none).
    pub fn step(&mut self, t: f64, setpoint: Option<&Setpoint>, dt: f64) -> Measurement {
        self.inject(t);
        (self.faults, self.fault_cables) = (0, 0);
        match setpoint {
            Some(c) if c.hold => self.hold = true,
            Some(c) if c.dl.iter().chain(c.rate.iter()).all(|v| v.is_finite()) => {
                for i in 0..CABLES {
                    if c.dl[i].abs() > self.stroke {
                        self.flag(faults::STROKE_LIMIT, Some(i));
                    }
                }
                self.last = Some(*c);
            }
            _ => {}
        }
        // Armed by the first command: drives waiting for a run to start are not timing out.
        let timed_out = self.commanded && self.since_command > self.watchdog;
        let silent_steps = (self.since_command / dt).round() as u32;
        self.since_command += dt;
        if timed_out {
            self.flag(faults::WATCHDOG, None);
        }
        let stop = self.hold || timed_out;
        match (stop, self.mode) {
            (true, Mode::Tracking) => {
                self.braking = self.braking();
                self.mode = Mode::Stopping;
            }
            // A fresh command after the watchdog resumes tracking; a hold never ends.
            (false, _) => self.mode = Mode::Tracking,
            _ => {}
        }
        let measured = self.measure();
        self.actuate(t, dt);
        Measurement {
            faults: self.faults,
            fault_cables: self.fault_cables,
            silent_steps,
            ..measured
        }
    }

    /// Reports a fault of this step, on an axis or on the drives as a whole.
    fn flag(&mut self, bit: u32, axis: Option<usize>) {
        self.faults |= bit;
        if let Some(i) = axis {
            self.fault_cables |= 1 << i;
        }
    }

    /// Starts every fault due by `t`.
    fn inject(&mut self, t: f64) {
        while self.pending.last().is_some_and(|f| f.at_s() <= t + 1e-9) {
            let Some(f) = self.pending.pop() else { break };
            let i = f.cable() as usize - 1;
            self.injected_cables |= 1 << i;
            match f {
                InjectedFault::Stick { .. } => {
                    self.stuck[i] = true;
                    self.vel[i] = 0.0;
                    self.injected |= injected::STUCK;
                }
                InjectedFault::Slip { slip_mm, .. } => {
                    self.slip[i] += slip_mm * 1e-3;
                    self.injected |= injected::SLIPPED;
                }
                InjectedFault::Slow { factor, .. } => {
                    self.tau[i] *= factor;
                    self.injected |= injected::SLOW;
                }
            }
        }
    }

    /// The deceleration of each axis that brings all of them to rest together, none beyond the
    /// acceleration limit (m/s²).
    fn braking(&self) -> CableChanges {
        let fastest = self.vel.abs().max();
        if fastest == 0.0 {
            return CableChanges::zeros();
        }
        self.vel.map(|v| v.abs() * self.amax / fastest)
    }

    /// What the encoders and the cables say now.
    fn measure(&mut self) -> Measurement {
        let truth = self.positions();
        let tension = self.tension(&truth);
        for i in 0..CABLES {
            if tension[i] < self.slack {
                self.flag(faults::SLACK, Some(i));
            }
        }
        let mut dl = truth;
        for v in dl.iter_mut() {
            if let Some(n) = &self.noise {
                *v += n.sample(&mut self.rng);
            }
            *v = (*v / self.grid).round() * self.grid;
        }
        Measurement {
            dl,
            rate: self.rates(),
            tension,
            faults: self.faults,
            fault_cables: self.fault_cables,
            silent_steps: 0,
            mode: match self.mode {
                Mode::Tracking => drive_mode::TRACKING,
                Mode::Stopping => drive_mode::STOPPING,
                Mode::Held => drive_mode::HELD,
            },
            injected: self.injected,
            injected_cables: self.injected_cables,
        }
    }

    /// Moves the axes for `dt` from mission time `t`, flagging the limits they reach.
    fn actuate(&mut self, t: f64, dt: f64) {
        match self.mode {
            Mode::Held => self.vel = CableChanges::zeros(),
            Mode::Stopping => {
                for i in 0..CABLES {
                    let dv = self.braking[i] * dt;
                    self.vel[i] = if self.vel[i].abs() <= dv {
                        0.0
                    } else {
                        self.vel[i] - dv * self.vel[i].signum()
                    };
                }
                if self.vel.iter().all(|v| *v == 0.0) {
                    self.mode = Mode::Held;
                }
            }
            Mode::Tracking => {
                let Some(c) = self.last else {
                    return;
                };
                let ahead = t - c.t;
                // The largest step of the offset: the position loop turns it into half the
                // acceleration limit.
                let ramp = 0.5 * self.amax * dt * self.tau_tuned;
                for i in 0..CABLES {
                    self.applied[i] += (self.offset[i] - self.applied[i]).clamp(-ramp, ramp);
                    if self.stuck[i] {
                        // It cannot move, whatever it is asked: no limit is reached either.
                        continue;
                    }
                    let want = (c.dl[i] + c.rate[i] * ahead + self.applied[i])
                        .clamp(-self.stroke, self.stroke);
                    // The feed-forward, and the lag's pull on the error; the pull no faster
                    // than the axis can brake from, so a large error is closed without
                    // overshoot. A smooth command leaves no error for it to act on.
                    let ff = self.tau_tuned * c.rate[i] / self.tau[i];
                    let err = want - self.pos[i];
                    let cap = (2.0 * self.amax * err.abs()).sqrt();
                    let v = ff + (err / self.tau[i]).clamp(-cap, cap);
                    if v.abs() > self.vmax {
                        self.flag(faults::SPEED_LIMIT, Some(i));
                    }
                    let dv = v.clamp(-self.vmax, self.vmax) - self.vel[i];
                    let dv_max = self.amax * dt;
                    if dv.abs() > dv_max {
                        self.flag(faults::ACCEL_LIMIT, Some(i));
                    }
                    self.vel[i] += dv.clamp(-dv_max, dv_max);
                }
            }
        }
        for i in 0..CABLES {
            if self.stuck[i] {
                self.vel[i] = 0.0;
                continue;
            }
            let next = self.pos[i] + self.vel[i] * dt;
            if next.abs() > self.stroke {
                self.flag(faults::STROKE_LIMIT, Some(i));
                self.vel[i] = 0.0;
            }
            self.pos[i] = next.clamp(-self.stroke, self.stroke);
        }
    }

    /// Tensions from the misfit between the paid-out lengths and the pose that fits them best.
    fn tension(&mut self, cables: &CableChanges) -> CableChanges {
        let opts = DecoupleOptions {
            tolerance: f64::INFINITY,
            limit_margin: f64::INFINITY,
            ..DecoupleOptions::default()
        };
        if let Ok(sol) = cables_to_joints_from(&self.robot, cables, &self.pose, &opts) {
            self.pose = sol.q;
        }
        let fit = joints_to_cables(&self.robot, &self.pose);
        (fit - cables).map(|m| (self.pretension + self.stiffness * m).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::GainError;

    const DT: f64 = 1e-3;

    fn drives() -> Drives {
        with_plant(PlantConfig::default())
    }

    fn with_plant(plant: PlantConfig) -> Drives {
        Drives::new(RobotParams::default(), &DriveConfig::default(), &plant).unwrap()
    }

    fn consistent(q: &Angles) -> CableChanges {
        joints_to_cables(&RobotParams::default(), q)
    }

    /// A command arrives for `t` and the drives step there.
    fn feed(d: &mut Drives, t: f64, sp: &Setpoint) -> Measurement {
        d.received();
        d.step(t, Some(sp), DT)
    }

    fn at(t: f64, dl: CableChanges, rate: CableChanges) -> Setpoint {
        Setpoint {
            t,
            dl,
            rate,
            hold: false,
        }
    }

    /// A smooth move of the arm in 2 s (quintic time scaling), joint 1 by 8° and every other
    /// joint a little: its cables and their rates at `t` (s).
    fn quintic(t: f64) -> (CableChanges, CableChanges) {
        let s = (t / 2.0).clamp(0.0, 1.0);
        let p = 10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5);
        let v = (30.0 * s.powi(2) - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / 2.0;
        let end = Angles::from_fn(|j, _| {
            if j == 0 {
                0.14
            } else {
                0.02 * (j as f64).sin()
            }
        });
        let robot = RobotParams::default();
        let q = end * p;
        let rate = kinematics::cables::cable_jacobian(&robot, &q) * (end * v);
        (joints_to_cables(&robot, &q), rate)
    }

    /// Runs the quintic move through `d`, one command per step, `every` steps a command (the
    /// others missed); returns the largest distance of a true cable from the move at the same
    /// time, and the fault bits seen.
    fn follow(d: &mut Drives, every: usize) -> (f64, u32) {
        let mut worst = 0.0f64;
        let mut bits = 0;
        for k in 0..2500 {
            let t = k as f64 * DT;
            let (p, v) = quintic(t);
            worst = worst.max((d.positions() - p).abs().max());
            let m = match k % every {
                0 => feed(d, t, &at(t, p, v)),
                _ => d.step(t, None, DT),
            };
            bits |= m.faults;
        }
        (worst, bits)
    }

    #[test]
    fn with_the_rate_fed_forward_the_axes_follow_a_smooth_move_without_lag() {
        let (worst, bits) = follow(&mut drives(), 1);
        // A pure lag would trail by τ·v = 10 ms × 4.7 mm/s = 47 µm.
        assert!(worst < 0.5e-6, "{worst} m");
        assert_eq!(bits, 0, "no limit was reached");
    }

    #[test]
    fn missed_commands_are_extrapolated_on_the_drives_clock() {
        // Four of every five commands lost: the drives carry on along the last one's rate.
        let (worst, bits) = follow(&mut drives(), 5);
        assert!(worst < 2e-6, "{worst} m");
        assert_eq!(bits, 0);
    }

    #[test]
    fn a_gain_error_moves_the_cables_that_much_more() {
        let mut d = with_plant(PlantConfig {
            gain_error_pct: Some(GainError::All(2.0)),
            ..PlantConfig::default()
        });
        follow(&mut d, 1);
        let want = quintic(2.0).0 * 1.02;
        assert!((d.positions() - want).abs().max() < 1e-7);
    }

    #[test]
    fn a_slower_plant_lags_the_feed_forward_tuned_for_the_data_sheet() {
        let (worst, _) = follow(
            &mut with_plant(PlantConfig {
                tau_ms: Some(15.0),
                ..PlantConfig::default()
            }),
            1,
        );
        // (15 − 10) ms × the fastest cable's peak rate.
        let peak = (0..2000)
            .map(|k| quintic(k as f64 * DT).1.abs().max())
            .fold(0.0, f64::max);
        let lag = 5e-3 * peak;
        assert!(
            worst > 0.8 * lag && worst < 1.05 * lag,
            "{worst} m, {lag} m"
        );
    }

    #[test]
    fn speed_and_acceleration_saturate_and_are_reported() {
        let mut d = drives();
        let c = at(0.0, CableChanges::from_element(0.01), CableChanges::zeros());
        let mut prev = CableChanges::zeros();
        let (mut saw, mut on) = (0, 0);
        for k in 0..2000 {
            let m = feed(&mut d, k as f64 * DT, &c);
            on |= m.fault_cables;
            let v = m.rate.abs().max();
            assert!(v <= 0.02 + 1e-12, "speed {v} m/s");
            let a = ((m.rate - prev) / DT).abs().max();
            assert!(a <= 0.1 + 1e-9, "acceleration {a} m/s² at step {k}");
            prev = m.rate;
            saw |= m.faults;
        }
        assert_ne!(saw & faults::SPEED_LIMIT, 0);
        assert_ne!(saw & faults::ACCEL_LIMIT, 0);
        assert_eq!(on, (1 << 30) - 1, "every axis reported");
        assert!((d.positions().add_scalar(-0.01)).abs().max() < 1e-6);
    }

    #[test]
    fn commands_beyond_the_stroke_are_clamped_and_reported() {
        let mut d = drives();
        let c = at(0.0, CableChanges::from_element(0.08), CableChanges::zeros());
        let m = feed(&mut d, 0.0, &c);
        assert_ne!(m.faults & faults::STROKE_LIMIT, 0);
        for k in 1..10_000 {
            feed(&mut d, k as f64 * DT, &c);
        }
        assert!(d.positions().max() <= 0.06 + 1e-15);
    }

    #[test]
    fn the_encoder_reads_on_its_grid() {
        let mut d = drives();
        let c = at(
            0.0,
            CableChanges::from_element(1.23456e-4),
            CableChanges::zeros(),
        );
        let mut m = feed(&mut d, 0.0, &c);
        for k in 1..100 {
            m = feed(&mut d, k as f64 * DT, &c);
        }
        for v in m.dl.iter() {
            let steps = v / 1e-6;
            assert!(
                (steps - steps.round()).abs() < 1e-6,
                "{v} is off the 1 µm grid"
            );
        }
    }

    #[test]
    fn noise_is_seeded() {
        let plant = |seed| PlantConfig {
            noise_um: Some(2.0),
            seed: Some(seed),
            ..PlantConfig::default()
        };
        let run = |p: PlantConfig| {
            let mut d = with_plant(p);
            let c = at(0.0, CableChanges::zeros(), CableChanges::zeros());
            (0..50)
                .map(|k| feed(&mut d, k as f64 * DT, &c).dl)
                .collect::<Vec<_>>()
        };
        let a = run(plant(7));
        assert_eq!(a, run(plant(7)));
        assert_ne!(a, run(plant(8)));
        assert!(a.iter().any(|m| m.abs().max() > 0.0), "no noise at all");
    }

    #[test]
    fn consistent_cables_keep_the_pretension_and_a_slack_cable_alarms() {
        let mut d = drives();
        let mut q = Angles::zeros();
        q[2] = 0.02;
        q[3] = -0.01;
        let c = consistent(&q);
        let mut m = feed(&mut d, 0.0, &at(0.0, c, CableChanges::zeros()));
        for k in 1..2000 {
            m = feed(&mut d, k as f64 * DT, &at(0.0, c, CableChanges::zeros()));
        }
        assert!(
            (m.tension.add_scalar(-30.0)).abs().max() < 0.1,
            "{:?}",
            m.tension
        );
        assert_eq!(m.faults & faults::SLACK, 0);
        // Pay out one cable 5 mm more than the pose needs. The best fit takes up two thirds of it
        // (three cables 120° apart leave the misfit along (1, 1, 1)/√3), so 5/3 mm remain:
        // 30 N − 20 N/mm × 1.67 mm < 0, slack, and the alarm is raised.
        let mut slack = c;
        slack[4] += 0.005;
        for k in 2000..4000 {
            m = feed(
                &mut d,
                k as f64 * DT,
                &at(0.0, slack, CableChanges::zeros()),
            );
        }
        assert!(m.tension[4] < 5.0, "{}", m.tension[4]);
        assert_ne!(m.faults & faults::SLACK, 0);
    }

    /// Drives half way through the quintic move, every cable at a speed of its own, then
    /// `stop` applied at each step from there.
    fn moving_then(stop: impl Fn(&mut Drives, f64) -> Measurement) -> (Drives, Vec<Measurement>) {
        let mut d = drives();
        for k in 0..1000 {
            let t = k as f64 * DT;
            let (p, v) = quintic(t);
            feed(&mut d, t, &at(t, p, v));
        }
        let after = (1000..1300).map(|k| stop(&mut d, k as f64 * DT)).collect();
        (d, after)
    }

    #[test]
    fn a_hold_brakes_every_axis_to_rest_together_and_holds_whatever_comes_next() {
        let (d, after) = moving_then(|d, t| {
            let hold = Setpoint {
                hold: true,
                ..at(t, CableChanges::zeros(), CableChanges::zeros())
            };
            // The first hold, then tracking commands again: the hold stays.
            let later = at(t, CableChanges::from_element(0.01), CableChanges::zeros());
            feed(d, t, if t < 1.0005 { &hold } else { &later })
        });
        // At the fastest cable's speed v and 100 mm/s², v / a to rest, every axis together,
        // none faster than the limit.
        let v0 = after[0].rate;
        let fastest = v0.abs().max();
        let rest = after
            .iter()
            .position(|m| m.rate.iter().all(|v| *v == 0.0))
            .expect("at rest");
        let want = (fastest / 0.1 / DT).ceil() as usize;
        assert!(
            rest.abs_diff(want) <= 1,
            "at rest after {rest} ms, not {want}"
        );
        for w in after.windows(2) {
            let a = ((w[1].rate - w[0].rate) / DT).abs().max();
            assert!(a <= 0.1 + 1e-9, "{a} m/s²");
            // Proportional braking keeps every cable's speed the same share of its own start.
            let f = w[1].rate.abs().max() / fastest;
            assert!((w[1].rate - v0 * f).abs().max() < 1e-12);
        }
        assert_eq!(after[0].mode, drive_mode::STOPPING);
        assert_eq!(after.last().unwrap().mode, drive_mode::HELD);
        assert_eq!(
            after.iter().fold(0, |b, m| b | m.faults),
            0,
            "no limit reached"
        );
        let held = d.positions();
        assert!((held - after.last().unwrap().dl).abs().max() <= 0.5e-6);
    }

    #[test]
    fn the_watchdog_brakes_after_50_ms_without_commands_and_a_command_resumes() {
        let (mut d, after) = moving_then(|d, t| d.step(t, None, DT));
        let tripped = after
            .iter()
            .position(|m| m.faults & faults::WATCHDOG != 0)
            .expect("the watchdog tripped");
        assert!((49..=51).contains(&tripped), "tripped after {tripped} ms");
        // Counted in steps since the last command, and on no axis in particular.
        assert_eq!(after[tripped].silent_steps as usize, tripped + 1);
        assert_eq!(after[tripped].fault_cables, 0);
        assert_eq!(after.last().unwrap().mode, drive_mode::HELD);
        let held = d.positions();
        let m = d.step(0.8, None, DT);
        assert_eq!(m.mode, drive_mode::HELD);
        assert!((d.positions() - held).abs().max() < 1e-12);
        let c = at(0.8, held, CableChanges::zeros());
        let m = feed(&mut d, 0.801, &c);
        assert_eq!(m.faults & faults::WATCHDOG, 0);
        assert_eq!(m.mode, drive_mode::TRACKING);
    }

    #[test]
    fn the_watchdog_waits_for_the_first_command() {
        let mut d = drives();
        for k in 0..200 {
            assert_eq!(d.step(k as f64 * DT, None, DT).faults & faults::WATCHDOG, 0);
        }
    }

    #[test]
    fn injected_faults_strike_at_their_time_and_are_reported() {
        let mut d = with_plant(PlantConfig {
            faults: vec![
                InjectedFault::Stick {
                    cable: 3,
                    at_s: 0.5,
                },
                InjectedFault::Slip {
                    cable: 7,
                    at_s: 1.0,
                    slip_mm: 0.4,
                },
                InjectedFault::Slow {
                    cable: 30,
                    at_s: 0.2,
                    factor: 10.0,
                },
            ],
            ..PlantConfig::default()
        });
        let mut seen = Vec::new();
        for k in 0..2500 {
            let t = k as f64 * DT;
            let (p, v) = quintic(t);
            let m = feed(&mut d, t, &at(t, p, v));
            seen.push((p, v, m));
        }
        let (_, _, last) = seen.last().unwrap();
        assert_eq!(
            last.injected,
            injected::STUCK | injected::SLIPPED | injected::SLOW
        );
        assert_eq!(last.injected_cables, 1 << 2 | 1 << 6 | 1 << 29);
        // Stuck at 0.5 s: cable 3 reads what it read then, to the end.
        let at_stick = seen[500].2.dl[2];
        assert!(seen[500..].iter().all(|(_, _, m)| m.dl[2] == at_stick));
        assert_eq!(seen[499].2.injected, injected::SLOW);
        // Slipped by 0.4 mm at 1 s: cable 7 jumps by that much off its move.
        let off = |k: usize| seen[k].2.dl[6] - seen[k].0[6];
        assert!(
            (off(1000) - off(999) - 0.4e-3).abs() < 3e-6,
            "{}",
            off(1000) - off(999)
        );
        // Slow from 0.2 s: cable 30 trails its move by about (100 − 10) ms of its rate.
        let (p, v, m) = &seen[1000];
        let trail = (p[29] - m.dl[29]) / v[29];
        assert!(trail > 0.07 && trail < 0.095, "{trail} s");
    }

    #[test]
    fn bad_configurations_are_refused_naming_the_key() {
        for (cfg, plant, key) in [
            (
                DriveConfig {
                    tau_ms: 0.0,
                    ..DriveConfig::default()
                },
                PlantConfig::default(),
                "tau_ms",
            ),
            (
                DriveConfig {
                    stroke_mm: f64::NAN,
                    ..DriveConfig::default()
                },
                PlantConfig::default(),
                "stroke_mm",
            ),
            (
                DriveConfig::default(),
                PlantConfig {
                    noise_um: Some(-1.0),
                    ..PlantConfig::default()
                },
                "noise_um",
            ),
            (
                DriveConfig {
                    slack_alarm_n: 40.0,
                    ..DriveConfig::default()
                },
                PlantConfig::default(),
                "slack_alarm_n",
            ),
        ] {
            let e = Drives::new(RobotParams::default(), &cfg, &plant)
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{e}");
        }
    }
}
