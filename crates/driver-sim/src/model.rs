//! The drive model: 30 cable axes stepped at the control rate.
//!
//! Each axis is a first-order lag toward its command (time constant τ) whose velocity is limited
//! in speed and in acceleration, and whose position is kept within the stroke. The encoder reads
//! the position on a grid (1 µm) with optional seeded Gaussian noise. Tension: the arm takes the
//! pose that best fits the 30 paid-out lengths (the decoupling solve); a cable paid out shorter
//! than that pose needs is stretched, a longer one is slack, so its tension is the pretension plus
//! the stiffness times that misfit, never below zero. A watchdog holds every axis where it is
//! when no fresh command has arrived for a while.

use bus::cable_fault as faults;
use kinematics::cables::{cables_to_joints_from, joints_to_cables, DecoupleOptions};
use kinematics::{Angles, CableChanges, RobotParams, CABLES};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
pub use scenario::{DriveConfig, DriveConfigError};

/// What the drives measure after one step, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Encoder readings of the cable length changes, m.
    pub dl: CableChanges,
    /// Axis velocities, m/s.
    pub rate: CableChanges,
    /// Cable tensions, N.
    pub tension: CableChanges,
    /// `bus::cable_fault` bits.
    pub faults: u32,
}

/// The 30 simulated axes.
#[derive(Debug, Clone)]
pub struct Drives {
    robot: RobotParams,
    tau: f64,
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
    pos: CableChanges,
    vel: CableChanges,
    target: CableChanges,
    since_command: f64,
    holding: bool,
    commanded: bool,
    pose: Angles,
}

impl Drives {
    /// Validates a configuration; all axes start at rest at zero (the straight arm).
    pub fn new(robot: RobotParams, c: &DriveConfig) -> Result<Self, DriveConfigError> {
        c.validate()?;
        let noise = (c.noise_um > 0.0)
            .then(|| Normal::new(0.0, c.noise_um * 1e-6).expect("a positive, finite deviation"));
        Ok(Self {
            robot,
            tau: c.tau_ms * 1e-3,
            vmax: c.max_speed_mm_s * 1e-3,
            amax: c.max_accel_mm_s2 * 1e-3,
            stroke: c.stroke_mm * 1e-3,
            grid: c.encoder_um * 1e-6,
            stiffness: c.stiffness_n_per_mm * 1e3,
            pretension: c.pretension_n,
            slack: c.slack_alarm_n,
            watchdog: c.watchdog_ms * 1e-3,
            noise,
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(c.seed),
            pos: CableChanges::zeros(),
            vel: CableChanges::zeros(),
            target: CableChanges::zeros(),
            since_command: 0.0,
            holding: false,
            commanded: false,
            pose: Angles::zeros(),
        })
    }

    /// True positions of the axes (no encoder), m.
    pub fn positions(&self) -> &CableChanges {
        &self.pos
    }

    /// Steps every axis by `dt` (s). `command` is a fresh cable command (m) if one arrived this
    /// tick. A command with a non-finite value is never applied: the caller refuses it first.
    pub fn step(&mut self, command: Option<&CableChanges>, dt: f64) -> Measurement {
        let mut faults = 0;
        match command {
            Some(c) if c.iter().all(|v| v.is_finite()) => {
                self.since_command = 0.0;
                self.commanded = true;
                for i in 0..CABLES {
                    if c[i].abs() > self.stroke {
                        faults |= faults::STROKE_LIMIT;
                    }
                    self.target[i] = c[i].clamp(-self.stroke, self.stroke);
                }
            }
            _ => self.since_command += dt,
        }
        // Armed by the first command: drives waiting for a run to start are not timing out.
        if self.commanded && self.since_command > self.watchdog {
            faults |= faults::WATCHDOG;
            if !self.holding {
                // Hold: stop where the axes can, braking at the acceleration limit.
                self.holding = true;
                self.target = self.pos + self.vel.map(|v| v * v.abs() / (2.0 * self.amax));
            }
        } else {
            self.holding = false;
        }
        for i in 0..CABLES {
            let err = self.target[i] - self.pos[i];
            let want = err / self.tau;
            if want.abs() > self.vmax {
                faults |= faults::SPEED_LIMIT;
            }
            // Never faster than the speed limit, nor than the axis can brake from in time.
            let cap = self.vmax.min((2.0 * self.amax * err.abs()).sqrt());
            let limited = want.clamp(-cap, cap);
            let dv = limited - self.vel[i];
            let dv_max = self.amax * dt;
            if dv.abs() > dv_max {
                faults |= faults::ACCEL_LIMIT;
            }
            self.vel[i] += dv.clamp(-dv_max, dv_max);
            self.pos[i] = (self.pos[i] + self.vel[i] * dt).clamp(-self.stroke, self.stroke);
        }
        let tension = self.tension();
        if tension.iter().any(|t| *t < self.slack) {
            faults |= faults::SLACK;
        }
        let mut dl = self.pos;
        for v in dl.iter_mut() {
            if let Some(n) = &self.noise {
                *v += n.sample(&mut self.rng);
            }
            *v = (*v / self.grid).round() * self.grid;
        }
        Measurement {
            dl,
            rate: self.vel,
            tension,
            faults,
        }
    }

    /// Tensions from the misfit between the paid-out lengths and the pose that fits them best.
    fn tension(&mut self) -> CableChanges {
        let opts = DecoupleOptions {
            tolerance: f64::INFINITY,
            limit_margin: f64::INFINITY,
            ..DecoupleOptions::default()
        };
        if let Ok(sol) = cables_to_joints_from(&self.robot, &self.pos, &self.pose, &opts) {
            self.pose = sol.q;
        }
        let fit = joints_to_cables(&self.robot, &self.pose);
        (fit - self.pos).map(|m| (self.pretension + self.stiffness * m).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 1e-3;

    fn drives() -> Drives {
        Drives::new(RobotParams::default(), &DriveConfig::default()).unwrap()
    }

    fn consistent(q: &Angles) -> CableChanges {
        joints_to_cables(&RobotParams::default(), q)
    }

    #[test]
    fn a_small_step_settles_with_the_lag() {
        // A 0.1 mm step stays below the speed limit (0.1 mm / 10 ms = 10 mm/s < 20 mm/s)
        // but not the acceleration limit at first; after 10 τ it is there to the encoder grid.
        let mut d = drives();
        let mut q = Angles::zeros();
        q[0] = 0.1e-3 / 0.03; // about 0.1 mm on joint 1's cables
        let c = consistent(&q);
        let mut m = d.step(Some(&c), DT);
        for _ in 0..200 {
            m = d.step(Some(&c), DT);
        }
        assert!(
            (m.dl - c).abs().max() <= 1e-6,
            "{:?}",
            (m.dl - c).abs().max()
        );
        assert_eq!(m.faults & faults::WATCHDOG, 0);
    }

    #[test]
    fn speed_and_acceleration_are_limited() {
        let mut d = drives();
        let c = CableChanges::from_element(0.01); // 10 mm at once
        let mut prev = CableChanges::zeros();
        let mut saw_speed = false;
        for k in 0..2000 {
            let m = d.step(Some(&c), DT);
            let v = m.rate.abs().max();
            assert!(v <= 0.02 + 1e-12, "speed {v} m/s");
            let a = ((m.rate - prev) / DT).abs().max();
            assert!(a <= 0.1 + 1e-9, "acceleration {a} m/s² at step {k}");
            prev = m.rate;
            saw_speed |= m.faults & faults::SPEED_LIMIT != 0;
        }
        assert!(saw_speed);
        assert!((d.positions() - c).abs().max() < 1e-6);
    }

    #[test]
    fn commands_beyond_the_stroke_are_clamped_and_reported() {
        let mut d = drives();
        let c = CableChanges::from_element(0.08);
        let m = d.step(Some(&c), DT);
        assert_ne!(m.faults & faults::STROKE_LIMIT, 0);
        for _ in 0..10_000 {
            d.step(Some(&c), DT);
        }
        assert!(d.positions().max() <= 0.06 + 1e-15);
    }

    #[test]
    fn the_encoder_reads_on_its_grid() {
        let mut d = drives();
        let c = CableChanges::from_element(1.23456e-4);
        let mut m = d.step(Some(&c), DT);
        for _ in 0..100 {
            m = d.step(Some(&c), DT);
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
        let cfg = DriveConfig {
            noise_um: 2.0,
            seed: 7,
            ..DriveConfig::default()
        };
        let run = |cfg: &DriveConfig| {
            let mut d = Drives::new(RobotParams::default(), cfg).unwrap();
            (0..50)
                .map(|_| d.step(Some(&CableChanges::zeros()), DT).dl)
                .collect::<Vec<_>>()
        };
        let (a, b) = (run(&cfg), run(&cfg));
        assert_eq!(a, b);
        let c = run(&DriveConfig {
            seed: 8,
            ..cfg.clone()
        });
        assert_ne!(a, c);
        assert!(a.iter().any(|m| m.abs().max() > 0.0), "no noise at all");
    }

    #[test]
    fn consistent_cables_keep_the_pretension_and_a_slack_cable_alarms() {
        let mut d = drives();
        let mut q = Angles::zeros();
        q[2] = 0.02;
        q[3] = -0.01;
        let c = consistent(&q);
        let mut m = d.step(Some(&c), DT);
        for _ in 0..2000 {
            m = d.step(Some(&c), DT);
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
        for _ in 0..2000 {
            m = d.step(Some(&slack), DT);
        }
        assert!(m.tension[4] < 5.0, "{}", m.tension[4]);
        assert_ne!(m.faults & faults::SLACK, 0);
    }

    #[test]
    fn the_watchdog_holds_after_50_ms_without_commands() {
        let mut d = drives();
        let c = CableChanges::from_element(0.005);
        for _ in 0..100 {
            d.step(Some(&c), DT);
        }
        let mut tripped_at = None;
        for k in 1..=400 {
            let m = d.step(None, DT);
            if m.faults & faults::WATCHDOG != 0 && tripped_at.is_none() {
                tripped_at = Some(k);
            }
        }
        let k = tripped_at.expect("the watchdog tripped");
        assert!((50..=52).contains(&k), "tripped after {k} ms");
        // Held: stopped, short of the old target.
        let held = *d.positions();
        d.step(None, DT);
        assert!((d.positions() - held).abs().max() < 1e-12);
        assert!(held.max() < 0.005);
        // A fresh command clears it.
        let m = d.step(Some(&c), DT);
        assert_eq!(m.faults & faults::WATCHDOG, 0);
    }

    #[test]
    fn the_watchdog_waits_for_the_first_command() {
        let mut d = drives();
        for _ in 0..200 {
            assert_eq!(d.step(None, DT).faults & faults::WATCHDOG, 0);
        }
    }

    #[test]
    fn bad_configurations_are_refused_naming_the_key() {
        for (cfg, key) in [
            (
                DriveConfig {
                    tau_ms: 0.0,
                    ..DriveConfig::default()
                },
                "tau_ms",
            ),
            (
                DriveConfig {
                    stroke_mm: f64::NAN,
                    ..DriveConfig::default()
                },
                "stroke_mm",
            ),
            (
                DriveConfig {
                    noise_um: -1.0,
                    ..DriveConfig::default()
                },
                "noise_um",
            ),
            (
                DriveConfig {
                    slack_alarm_n: 40.0,
                    ..DriveConfig::default()
                },
                "slack_alarm_n",
            ),
        ] {
            let e = Drives::new(RobotParams::default(), &cfg)
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{e}");
        }
    }
}
