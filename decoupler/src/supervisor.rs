//! The supervisor: every measured state judged against the plan at the same mission time, and
//! a protective stop when a limit is crossed.
//!
//! In order, the first that holds trips it:
//! 1. the drives report a fault (a limit reached, a slack cable, their watchdog);
//! 2. a measured cable is farther from the plan's than `limits.max_cable_error_mm`: it slipped
//!    if most of that came within one step, it is stuck if it moves at less than a tenth of its
//!    planned rate, and otherwise it does not follow;
//! 3. the measured cables fit no pose (the decoupling solve refuses them);
//! 4. the measured body is closer to the tank than `limits.min_clearance_mm`;
//! 5. the measured tip is farther from the plan than `limits.max_tracking_error_mm`.
//!
//! Before all of them: the plan has run out under the drives, the targets silent. The plan comes
//! ahead of its time, so this is when a state's mission time is past the newest target: by more
//! than `limits.stale_ms`, or at all once the drives' own watchdog says they have run on without
//! a command of their tick's own for its time. In real time cable states silent for
//! `limits.stale_ms` trip it too ([`Supervisor::silent`]). Once tripped it stays tripped.

use bus::{cable_fault, fault};
use kinematics::{CableChanges, CABLES};
use scenario::LimitsConfig;

/// Why the supervisor stopped the arm: a [`bus::fault`] code with its detail and value, and the
/// mission time of the measurement that crossed the limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trip {
    /// A [`bus::fault`] code.
    pub fault: u32,
    /// What it is about (cable, joint, link, stream), as the code says.
    pub detail: u32,
    /// The value that crossed the limit, SI units.
    pub value: f64,
    /// Mission time of the measurement, ns.
    pub stamp_ns: u64,
}

impl Trip {
    /// The reason in words, e.g. "DeltaL14 stuck, 0.052 mm off its plan".
    pub fn describe(&self) -> String {
        fault::describe(self.fault, self.detail, self.value)
    }
}

/// What the supervisor looks at in one measured state, SI units.
#[derive(Debug, Clone, Copy)]
pub struct Observation {
    /// Mission time, ns.
    pub stamp_ns: u64,
    /// The drives' fault bits.
    pub drive_faults: u32,
    /// The axes they are on, bit k for ΔL(k+1).
    pub fault_cables: u32,
    /// Measured cables, m.
    pub dl: CableChanges,
    /// Measured cable rates, m/s.
    pub rate: CableChanges,
    /// The plan's cables and rates at the same mission time, if the plan is known there.
    pub plan: Option<(CableChanges, CableChanges)>,
    /// How far this state's mission time is past the newest target, while the mission runs
    /// (s; 0 when a target of its tick or later has come).
    pub plan_gap: f64,
    /// The measured pose: the body's clearance (m) and its link, and the tip's distance from the
    /// plan (m, if the plan is known); or why the cables fit no pose (joint, misfit m).
    pub pose: Result<(f64, u32, Option<f64>), (u32, f64)>,
}

/// Watches the measured states; trips once.
#[derive(Debug, Clone)]
pub struct Supervisor {
    min_clearance: f64,
    max_tracking: f64,
    max_cable: f64,
    stale: f64,
    lead: f64,
    last_error: Option<CableChanges>,
    tripped: Option<Trip>,
}

impl Supervisor {
    /// A supervisor holding the live limits of `limits`, for targets that come `lead` (s) ahead
    /// of their time.
    pub fn new(limits: &LimitsConfig, lead: f64) -> Self {
        Self {
            min_clearance: limits.min_clearance_mm * 1e-3,
            max_tracking: limits.max_tracking_error_mm * 1e-3,
            max_cable: limits.max_cable_error_mm * 1e-3,
            stale: limits.stale_ms * 1e-3,
            lead,
            last_error: None,
            tripped: None,
        }
    }

    /// How long a control stream may stay silent, s.
    pub fn stale_after(&self) -> f64 {
        self.stale
    }

    /// The trip, once it happened.
    pub fn tripped(&self) -> Option<Trip> {
        self.tripped
    }

    /// Trips for a reason found elsewhere (a refused target), unless already tripped; returns
    /// the trip if this one is new.
    pub fn trip(&mut self, t: Trip) -> Option<Trip> {
        if self.tripped.is_some() {
            return None;
        }
        self.tripped = Some(t);
        Some(t)
    }

    /// Judges one measured state; returns the trip if it crossed a limit now.
    pub fn observe(&mut self, o: &Observation) -> Option<Trip> {
        if self.tripped.is_some() {
            return None;
        }
        let trip = |fault, detail, value| Trip {
            fault,
            detail,
            value,
            stamp_ns: o.stamp_ns,
        };
        let limit_bits = cable_fault::STROKE_LIMIT
            | cable_fault::SPEED_LIMIT
            | cable_fault::ACCEL_LIMIT
            | cable_fault::SLACK
            | cable_fault::WATCHDOG;
        let starved = o.plan_gap > 0.0 && o.drive_faults & cable_fault::WATCHDOG != 0;
        let found = if o.plan_gap > self.stale || starved {
            // Index 0 of `bus::Stream::ALL`: the targets, silent for the lead and the gap.
            Some(trip(fault::WATCHDOG, 0, o.plan_gap + self.lead))
        } else if o.drive_faults & limit_bits != 0 {
            let first = match o.fault_cables {
                0 => 0.0,
                cables => f64::from(cables.trailing_zeros() + 1),
            };
            Some(trip(fault::DRIVE_FAULT, o.drive_faults & limit_bits, first))
        } else {
            self.cables(o).map(|(f, c, v)| trip(f, c, v))
        };
        let found = found.or_else(|| match o.pose {
            Err((joint, misfit)) => Some(trip(fault::DECOUPLING_FAILED, joint, misfit)),
            Ok((clearance, link, _)) if clearance < self.min_clearance => {
                Some(trip(fault::CLEARANCE, link, clearance))
            }
            Ok((_, _, Some(err))) if err > self.max_tracking => Some(trip(fault::TRACKING, 0, err)),
            Ok(_) => None,
        });
        if let Some(t) = found {
            self.tripped = Some(t);
        }
        found
    }

    /// The cable check: the worst cable beyond the window, and how it fails.
    fn cables(&mut self, o: &Observation) -> Option<(u32, u32, f64)> {
        let (plan, plan_rate) = o.plan?;
        let error = plan - o.dl;
        let last = self.last_error.replace(error);
        let c = error.iamax();
        if error[c].abs() <= self.max_cable {
            return None;
        }
        let cable = c as u32 + 1;
        let jump = last.map_or(0.0, |l| error[c] - l[c]);
        if jump.abs() > 0.5 * self.max_cable {
            // The measured cable moved by minus the error's jump against its plan.
            return Some((fault::CABLE_SLIPPED, cable, -jump));
        }
        if o.rate[c].abs() < 0.1 * plan_rate[c].abs() {
            return Some((fault::CABLE_STUCK, cable, error[c]));
        }
        Some((fault::CABLE_FOLLOWING, cable, error[c]))
    }

    /// A control stream has been silent for `silent` (s): trips if that is too long. `stream`
    /// is its index in `bus::Stream::ALL`.
    pub fn silent(&mut self, stream: u32, silent: f64, stamp_ns: u64) -> Option<Trip> {
        if silent <= self.stale {
            return None;
        }
        self.trip(Trip {
            fault: fault::WATCHDOG,
            detail: stream,
            value: silent,
            stamp_ns,
        })
    }
}

const _: () = assert!(CABLES <= 32, "cable numbers fit the detail field");

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(plan: f64, measured: f64, rate: f64, plan_rate: f64) -> Observation {
        let mut dl = CableChanges::from_element(plan);
        dl[13] = measured;
        let mut r = CableChanges::from_element(plan_rate);
        r[13] = rate;
        Observation {
            stamp_ns: 5_000_000,
            drive_faults: 0,
            fault_cables: 0,
            dl,
            rate: r,
            plan: Some((
                CableChanges::from_element(plan),
                CableChanges::from_element(plan_rate),
            )),
            plan_gap: 0.0,
            pose: Ok((0.02, 3, Some(1e-5))),
        }
    }

    fn supervisor() -> Supervisor {
        Supervisor::new(&LimitsConfig::default(), 0.05)
    }

    #[test]
    fn a_state_within_every_limit_passes() {
        let mut s = supervisor();
        assert_eq!(s.observe(&obs(0.01, 0.01 + 40e-6, 5e-3, 5e-3)), None);
        assert_eq!(s.tripped(), None);
    }

    #[test]
    fn a_stuck_cable_a_slipped_one_and_one_that_lags_are_told_apart() {
        // Stuck: 60 µm behind, not moving while its plan moves at 5 mm/s.
        let mut s = supervisor();
        s.observe(&obs(0.01, 0.01 - 45e-6, 0.0, 5e-3));
        let t = s.observe(&obs(0.01, 0.01 - 60e-6, 0.0, 5e-3)).unwrap();
        assert_eq!((t.fault, t.detail), (fault::CABLE_STUCK, 14));
        assert!((t.value - 60e-6).abs() < 1e-12);
        assert_eq!(t.describe(), "DeltaL14 stuck, 0.060 mm off its plan");
        // Slipped: from on the plan to 0.4 mm longer in one step.
        let mut s = supervisor();
        s.observe(&obs(0.01, 0.01, 5e-3, 5e-3));
        let t = s.observe(&obs(0.01, 0.0104, 5e-3, 5e-3)).unwrap();
        assert_eq!((t.fault, t.detail), (fault::CABLE_SLIPPED, 14));
        assert!((t.value - 0.4e-3).abs() < 1e-12);
        // Lagging: moving, but 60 µm behind.
        let mut s = supervisor();
        s.observe(&obs(0.01, 0.01 - 45e-6, 4e-3, 5e-3));
        let t = s.observe(&obs(0.01, 0.01 - 60e-6, 4e-3, 5e-3)).unwrap();
        assert_eq!(t.fault, fault::CABLE_FOLLOWING);
    }

    #[test]
    fn clearance_tracking_drive_faults_and_a_bad_fit_trip_it_and_it_stays_tripped() {
        let good = obs(0.01, 0.01, 5e-3, 5e-3);
        let cases = [
            (
                Observation {
                    pose: Ok((0.0049, 7, Some(1e-5))),
                    ..good
                },
                fault::CLEARANCE,
                7,
            ),
            (
                Observation {
                    pose: Ok((0.02, 3, Some(1.2e-3))),
                    ..good
                },
                fault::TRACKING,
                0,
            ),
            (
                Observation {
                    drive_faults: cable_fault::ACCEL_LIMIT,
                    fault_cables: 1 << 4,
                    ..good
                },
                fault::DRIVE_FAULT,
                cable_fault::ACCEL_LIMIT,
            ),
            (
                Observation {
                    pose: Err((4, 0.5e-3)),
                    ..good
                },
                fault::DECOUPLING_FAILED,
                4,
            ),
        ];
        for (o, code, detail) in cases {
            let mut s = supervisor();
            let t = s.observe(&o).expect("tripped");
            assert_eq!((t.fault, t.detail, t.stamp_ns), (code, detail, 5_000_000));
            if code == fault::DRIVE_FAULT {
                assert_eq!(
                    t.describe(),
                    "the drives report acceleration limit on DeltaL5"
                );
            }
            // Tripped once: the next breach is not a new trip.
            assert_eq!(s.observe(&o), None);
            assert_eq!(s.tripped(), Some(t));
        }
    }

    #[test]
    fn without_the_plan_only_what_needs_no_plan_is_judged() {
        let mut s = supervisor();
        let o = Observation {
            plan: None,
            plan_gap: 0.0,
            pose: Ok((0.02, 3, None)),
            ..obs(0.01, 0.02, 0.0, 5e-3)
        };
        assert_eq!(s.observe(&o), None);
    }

    #[test]
    fn silent_cable_states_trip_it_after_the_stale_time() {
        let mut s = supervisor();
        assert_eq!(s.silent(2, 0.099, 1), None);
        let t = s.silent(2, 0.101, 1).unwrap();
        assert_eq!((t.fault, t.detail), (fault::WATCHDOG, 2));
        assert_eq!(t.describe(), "/arm/cable_state silent for 101 ms");
    }

    #[test]
    fn a_plan_run_out_under_the_drives_trips_it_naming_the_targets() {
        let good = obs(0.01, 0.01, 5e-3, 5e-3);
        // Past the newest target, within the stale time: the drives extrapolate, no trip.
        let mut s = supervisor();
        let o = Observation {
            plan_gap: 0.03,
            ..good
        };
        assert_eq!(s.observe(&o), None);
        // Beyond it, or once the drives' watchdog says they ran on too long: the targets.
        for o in [
            Observation {
                plan_gap: 0.101,
                ..good
            },
            Observation {
                plan_gap: 0.05,
                drive_faults: cable_fault::WATCHDOG,
                ..good
            },
        ] {
            let t = supervisor().observe(&o).unwrap();
            assert_eq!((t.fault, t.detail), (fault::WATCHDOG, 0));
            // Silent for the lead and the gap.
            assert_eq!(t.value, o.plan_gap + 0.05);
        }
        // The drives' watchdog with the plan there is theirs: a drive fault.
        let t = supervisor()
            .observe(&Observation {
                drive_faults: cable_fault::WATCHDOG,
                ..good
            })
            .unwrap();
        assert_eq!(t.fault, fault::DRIVE_FAULT);
    }
}
