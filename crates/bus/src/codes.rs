//! The codes carried as `u32` in [`crate::Status`] and [`crate::CableState`]: which process, in
//! which state, with which fault. Codes are stable: they are recorded, never renumber them.

/// Declares a `u32`-coded enum once: the enum, `ALL`, `code`, `from_code`, `name`, the
/// conversions to and from `u32` and `Display` (its name).
macro_rules! codes {
    (
        $(#[$meta:meta])*
        pub enum $enum:ident {
            $(
                $(#[doc = $doc:literal])*
                $variant:ident = $code:literal, $name:literal;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u32)]
        pub enum $enum {
            $($(#[doc = $doc])* $variant = $code,)*
        }

        impl $enum {
            /// Every value, in code order.
            pub const ALL: [$enum; [$($code),*].len()] = [$($enum::$variant),*];

            /// The `u32` code.
            pub const fn code(self) -> u32 {
                self as u32
            }

            /// The value with this code, if any.
            pub const fn from_code(code: u32) -> Option<$enum> {
                match code {
                    $($code => Some($enum::$variant),)*
                    _ => None,
                }
            }

            /// Its name as reports and screens show it.
            pub const fn name(self) -> &'static str {
                match self {
                    $($enum::$variant => $name,)*
                }
            }
        }

        impl From<$enum> for u32 {
            fn from(v: $enum) -> u32 {
                v.code()
            }
        }

        impl TryFrom<u32> for $enum {
            type Error = u32;
            /// The value with this code; the unknown code back as the error.
            fn try_from(code: u32) -> Result<$enum, u32> {
                $enum::from_code(code).ok_or(code)
            }
        }

        impl core::fmt::Display for $enum {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

codes! {
    /// A process of the arm's software, as carried in [`crate::Status::process`]. Its name is
    /// also its subcommand and node name (e.g. `driver-sim`).
    pub enum Process {
        /// The launcher: starts, watches and stops the others.
        Launcher = 1, "launcher";
        /// The trajectory planner (publishes [`crate::JointTarget`]).
        Planner = 2, "planner";
        /// The decoupler (publishes [`crate::CableCommand`] and [`crate::JointEstimate`]).
        Decoupler = 3, "decoupler";
        /// The simulated cable drives (publishes [`crate::CableState`]).
        DriverSim = 4, "driver-sim";
        /// The monitor and recorder.
        Monitor = 5, "monitor";
        /// The bridge to other hosts (Zenoh): sends streams out, publishes what comes in.
        Bridge = 6, "bridge";
    }
}

codes! {
    /// The state of a process, as carried in [`crate::Status::state`].
    pub enum ProcessState {
        /// Opening the bus, waiting for its inputs.
        Starting = 1, "starting";
        /// Doing its work.
        Running = 2, "running";
        /// Asked to stop (signal or end of mission), finishing.
        Stopping = 3, "stopping";
        /// Stopped cleanly; the last status it sends.
        Stopped = 4, "stopped";
        /// Stopped on a fault ([`crate::Status::fault`] says which).
        Fault = 5, "fault";
        /// A protective stop: the arm is braked and held, and the run ends. The supervisor
        /// reports it with the fault that triggered it ([`crate::Status::fault`]), then once
        /// more with [`fault::ARM_HELD`] when the arm has come to rest.
        ProtectiveStop = 6, "protective stop";
    }
}

/// Declares every fault once: the [`Fault`] enum, its codes and names, and the `u32` constants
/// of [`fault`] the samples carry.
macro_rules! faults {
    ($(
        $(#[doc = $doc:literal])*
        $variant:ident / $konst:ident = $code:literal, $name:literal;
    )*) => {
        codes! {
            /// A fault a process reports in [`crate::Status::fault`] (and a hold in
            /// [`crate::CableCommand::fault`]), with what `detail` and `value` carry.
            pub enum Fault {
                $($(#[doc = $doc])* $variant = $code, $name;)*
            }
        }

        /// Fault codes of [`crate::Status::fault`] (0 = none), as the samples carry them: the
        /// codes of [`Fault`].
        pub mod fault {
            use super::Fault;
            $(
                $(#[doc = $doc])*
                pub const $konst: u32 = Fault::$variant.code();
            )*

            /// Every code with its name, in code order.
            pub const ALL: [(u32, &str); Fault::ALL.len()] = [$(($konst, $name)),*];
            /// The name of a fault code (`"unknown"` for a code not listed).
            pub fn name(code: u32) -> &'static str {
                Fault::from_code(code).map_or("unknown", Fault::name)
            }

    /// One line in the paper's units saying what a status with this fault, `detail` and
    /// `value` reports, e.g. "DeltaL14 stuck, 0.052 mm off its plan".
    pub fn describe(code: u32, detail: u32, value: f64) -> String {
        let cable = |d: u32| format!("DeltaL{d}");
        let mm = value * 1e3;
        match code {
            NONE => "no fault".into(),
            TARGET_NON_FINITE => format!("a joint target that is not finite (angle {detail})"),
            TARGET_BEYOND_LIMIT => format!(
                "a joint target beyond the joint limit (Theta{detail} = {:.3}°)",
                value.to_degrees()
            ),
            TARGET_BEYOND_STROKE => format!(
                "a joint target beyond the stroke ({} = {mm:.3} mm)",
                cable(detail)
            ),
            TARGET_TOO_FAST if detail == 0 => {
                format!("a joint target out of order (stamp {value:.3} s)")
            }
            TARGET_TOO_FAST => format!(
                "a joint target too fast for the drives ({} at {:.1} mm/s)",
                cable(detail),
                mm
            ),
            WATCHDOG => format!(
                "{} silent for {:.0} ms",
                crate::Stream::ALL
                    .get(detail as usize)
                    .map_or("a stream", |s| s.topic()),
                value * 1e3
            ),
            DECOUPLING_FAILED => {
                format!("the measured cables fit no pose (joint {detail}, misfit {mm:.3} mm)")
            }
            DRIVE_FAULT => {
                let names: Vec<_> = crate::cable_fault::names(detail).collect();
                match value {
                    v if v >= 1.0 => {
                        format!(
                            "the drives report {} on {}",
                            names.join(", "),
                            cable(v as u32)
                        )
                    }
                    _ => format!("the drives report {}", names.join(", ")),
                }
            }
            CLEARANCE => {
                format!("the measured body is {mm:.3} mm from the tank (link {detail})")
            }
            TRACKING => format!("the measured tip is {mm:.3} mm off the plan"),
            CABLE_STUCK => format!("{} stuck, {:.3} mm off its plan", cable(detail), mm.abs()),
            CABLE_SLIPPED => format!("{} slipped by {mm:.3} mm", cable(detail)),
            CABLE_FOLLOWING => format!(
                "{} does not follow its command, {:.3} mm off its plan",
                cable(detail),
                mm.abs()
            ),
            ARM_HELD => format!("the arm came to rest {:.0} ms after the stop", value * 1e3),
            LINK_DOWN => format!("no other host reached for {value:.1} s"),
            other => match name(other) {
                "unknown" => format!("fault {other} (detail {detail}, value {value})"),
                n => n.to_string(),
            },
        }
    }
        }
    };
}

faults! {
    /// No fault.
    None / NONE = 0, "none";
    /// A joint target was rejected: a non-finite number. `detail` = 1-based angle number (0 for
    /// the tip target).
    TargetNonFinite / TARGET_NON_FINITE = 1, "target non-finite";
    /// A joint target was rejected: an angle beyond its joint limit. `detail` = 1-based angle
    /// number, `value` = the angle (rad).
    TargetBeyondLimit / TARGET_BEYOND_LIMIT = 2, "target beyond joint limit";
    /// A joint target was rejected: its cables would move faster than the drives can follow, or
    /// it came out of order. `detail` = 1-based cable number, `value` = the cable speed asked
    /// for (m/s); for a target out of order `detail` = 0 and `value` = its stamp (s).
    TargetTooFast / TARGET_TOO_FAST = 3, "target too fast for the drives";
    /// An input went stale: no fresh sample within the watchdog time. `detail` = index of the
    /// silent stream in [`crate::Stream::ALL`], `value` = time since the last one (s).
    Watchdog / WATCHDOG = 4, "watchdog";
    /// The decoupling solve failed (measured cables no pose can produce). `detail` = 1-based
    /// joint number, `value` = the misfit (m).
    DecouplingFailed / DECOUPLING_FAILED = 5, "decoupling failed";
    /// A child process died. `detail` = its [`crate::Process`] code, `value` = its exit code, or
    /// minus the signal number that killed it.
    ChildDied / CHILD_DIED = 6, "child died";
    /// The drives report a fault. `detail` = the [`crate::CableState::faults`] bits
    /// ([`crate::cable_fault`]), `value` = the 1-based number of the first cable they are on
    /// (0 for none, as the watchdog).
    DriveFault / DRIVE_FAULT = 7, "drive fault";
    /// The measured body came closer to an obstacle than allowed. `detail` = the body link
    /// (0 = base to Q1, i = Qi to Qi+1, 10 = Q10 to the tip), `value` = the clearance (m).
    Clearance / CLEARANCE = 8, "clearance";
    /// The measured tip strayed too far from the plan. `value` = the tip error (m).
    Tracking / TRACKING = 9, "tracking";
    /// Samples were lost on an input (sequence gaps). `detail` = index of the stream in
    /// [`crate::Stream::ALL`], `value` = samples lost.
    SamplesLost / SAMPLES_LOST = 10, "samples lost";
    /// Startup failed (bus, configuration, plan). No detail.
    StartupFailed / STARTUP_FAILED = 11, "startup failed";
    /// An internal error (a bug). No detail.
    Internal / INTERNAL = 12, "internal error";
    /// A cable does not move although its command does (a stuck axis). `detail` = 1-based cable
    /// number, `value` = how far it is from the plan (m, plan minus measured).
    CableStuck / CABLE_STUCK = 13, "cable stuck";
    /// A cable jumped away from its command within one step (it slipped). `detail` = 1-based
    /// cable number, `value` = the jump (m).
    CableSlipped / CABLE_SLIPPED = 14, "cable slipped";
    /// A cable moves, but not as commanded: it is too far from the plan (a slow or failing
    /// axis). `detail` = 1-based cable number, `value` = how far (m, plan minus measured).
    CableFollowing / CABLE_FOLLOWING = 15, "cable not following";
    /// After a protective stop the arm has come to rest and is held. `value` = the time from the
    /// stop to rest (s).
    ArmHeld / ARM_HELD = 16, "arm held";
    /// A joint target was rejected: its cables would go beyond the drives' stroke. `detail` =
    /// 1-based cable number, `value` = the cable change asked for (m).
    TargetBeyondStroke / TARGET_BEYOND_STROKE = 17, "target beyond the stroke";
    /// The bridge lost every host it sent to or heard from. `detail` = hosts connected now
    /// (0), `value` = how long ago the last one went (s).
    LinkDown / LINK_DOWN = 18, "link down";
}

/// What a [`crate::CableCommand`] asks of the drives ([`crate::CableCommand::mode`]).
pub mod command_mode {
    /// Follow the commanded positions and rates.
    pub const TRACK: u32 = 0;
    /// A protective stop: brake every axis to rest within the acceleration limit, all of them
    /// together, and hold there, whatever the later commands say.
    pub const HOLD: u32 = 1;
}

/// What the drives are doing ([`crate::CableState::mode`]).
pub mod drive_mode {
    /// Following the commands.
    pub const TRACKING: u32 = 0;
    /// Braking to rest (a hold command, or the watchdog).
    pub const STOPPING: u32 = 1;
    /// At rest and held.
    pub const HELD: u32 = 2;

    /// The name of a mode code.
    pub fn name(mode: u32) -> &'static str {
        match mode {
            TRACKING => "tracking",
            STOPPING => "stopping",
            HELD => "held",
            _ => "unknown",
        }
    }
}

/// Kinds of simulated drive fault ([`crate::CableState::injected`]): simulation truth, for the
/// analysis; nothing in the control path reads it.
pub mod injected {
    /// An axis stuck: it no longer moves.
    pub const STUCK: u32 = 1 << 0;
    /// A cable slipped on its drum by a length.
    pub const SLIPPED: u32 = 1 << 1;
    /// An axis turned slow: its lag multiplied by a factor.
    pub const SLOW: u32 = 1 << 2;

    /// Every bit with its name.
    pub const ALL: [(u32, &str); 3] = [(STUCK, "stuck"), (SLIPPED, "slipped"), (SLOW, "slow")];
}

/// What a [`crate::RecorderReport`] says ([`crate::RecorderReport::kind`]).
pub mod recorder_report {
    /// The recorder reads every stream: a launcher may start the mission.
    pub const ANNOUNCE: u32 = 1;
    /// The recorder has written the joint estimate `estimate_seq`.
    pub const ACK: u32 = 2;
}

/// Bits of [`crate::JointTarget::flags`].
pub mod target_flag {
    /// The last target of the mission: no more follow, so silence after it is not a fault.
    pub const LAST: u32 = 1 << 0;
}

/// Fault bits of [`crate::CableState::faults`] (0 = none; several may be set).
pub mod cable_fault {
    /// A cable reached its stroke limit (commanded ΔL beyond the drive's travel).
    pub const STROKE_LIMIT: u32 = 1 << 0;
    /// A cable's commanded speed exceeded the drive's speed limit (clipped).
    pub const SPEED_LIMIT: u32 = 1 << 1;
    /// A cable's acceleration exceeded the drive's acceleration limit (clipped).
    pub const ACCEL_LIMIT: u32 = 1 << 2;
    /// Slack: a cable's tension fell below the alarm level.
    pub const SLACK: u32 = 1 << 3;
    /// Watchdog: no fresh [`crate::CableCommand`] for 50 ms; the drives hold position.
    pub const WATCHDOG: u32 = 1 << 4;

    /// The drives' watchdog time: a command older than this trips [`WATCHDOG`] (s).
    pub const WATCHDOG_TIMEOUT_S: f64 = 0.050;

    /// Every bit with its name, lowest bit first.
    pub const ALL: [(u32, &str); 5] = [
        (STROKE_LIMIT, "stroke limit"),
        (SPEED_LIMIT, "speed limit"),
        (ACCEL_LIMIT, "acceleration limit"),
        (SLACK, "slack"),
        (WATCHDOG, "watchdog"),
    ];

    /// The names of the bits set in `bits`, lowest bit first; a bit without a name is `bit N`.
    pub fn names(bits: u32) -> impl Iterator<Item = std::borrow::Cow<'static, str>> {
        (0..32).filter(move |i| bits & (1 << i) != 0).map(|i| {
            match ALL.iter().find(|(b, _)| *b == 1 << i) {
                Some((_, n)) => (*n).into(),
                None => format!("bit {i}").into(),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip() {
        for p in Process::ALL {
            assert_eq!(Process::try_from(u32::from(p)), Ok(p));
        }
        assert_eq!(Process::try_from(0), Err(0));
        for c in 1..=6 {
            assert_eq!(ProcessState::from_code(c).map(u32::from), Some(c));
        }
        assert_eq!(ProcessState::try_from(7), Err(7));
    }

    #[test]
    fn faults_round_trip_through_their_codes() {
        for f in Fault::ALL {
            assert_eq!(Fault::try_from(f.code()), Ok(f));
            assert_eq!(fault::name(f.code()), f.name());
        }
        assert_eq!(Fault::try_from(999), Err(999));
        assert_eq!(fault::ALL.len(), Fault::ALL.len());
    }

    #[test]
    fn fault_names() {
        for (i, (code, _)) in fault::ALL.iter().enumerate() {
            assert_eq!(*code as usize, i);
        }
        assert_eq!(fault::name(fault::CHILD_DIED), "child died");
        assert_eq!(fault::name(999), "unknown");
        assert_eq!(
            fault::describe(fault::CABLE_STUCK, 14, 0.052e-3),
            "DeltaL14 stuck, 0.052 mm off its plan"
        );
        assert_eq!(
            fault::describe(fault::CLEARANCE, 7, 0.0048),
            "the measured body is 4.800 mm from the tank (link 7)"
        );
        assert_eq!(
            fault::describe(fault::WATCHDOG, 0, 0.052),
            "/arm/joint_target silent for 52 ms"
        );
        for (code, name) in fault::ALL {
            let d = fault::describe(code, 1, 1e-3);
            assert!(!d.is_empty() && !d.contains('\n'), "{name}: {d}");
        }
        let names: Vec<_> =
            cable_fault::names(cable_fault::SLACK | cable_fault::STROKE_LIMIT | 1 << 30).collect();
        assert_eq!(names, ["stroke limit", "slack", "bit 30"]);
        let all = cable_fault::ALL.iter().fold(0, |a, (b, _)| {
            assert_eq!(a & b, 0);
            a | b
        });
        assert_eq!(all, 0b1_1111);
    }
}
