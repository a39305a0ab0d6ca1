//! The samples, one type per stream, and the [`Stream`] list.
//!
//! Every sample is `#[repr(C)]`, `Pod` (so it has no padding: bytemuck refuses to derive `Pod`
//! otherwise) and starts with the same header: `seq` (per publisher, from 0), `stamp_ns` (mission
//! time since start) and `publish_time` (wall clock when sent). Fields are ordered so each sits at
//! a multiple of its own size; the bytes are then the CDR little-endian body of the stream's
//! ros2msg schema (CDR aligns every primitive to its size from the start of the body).

use core::fmt::Debug;
use core::mem::size_of;
use std::time::{SystemTime, UNIX_EPOCH};

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::schema;

/// Number of joint angles (10 universal joints, 2 angles each).
pub const ANGLES: usize = 20;
/// Number of cables (3 per joint).
pub const CABLES: usize = 30;

/// A wall-clock time, laid out as ROS 2 `builtin_interfaces/Time`: seconds and nanoseconds since
/// the Unix epoch.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Pod, Zeroable, ZeroCopySend,
)]
#[type_name("cablearm/Time")]
pub struct Time {
    /// Whole seconds since the Unix epoch (s).
    pub sec: i32,
    /// Nanoseconds within the second, 0..1e9 (ns).
    pub nanosec: u32,
}

impl Time {
    /// The wall clock now (the Unix epoch if the clock is before it; saturates in 2038).
    pub fn now() -> Time {
        let d = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .unwrap_or_default();
        Time {
            sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX),
            nanosec: d.subsec_nanos(),
        }
    }

    /// This time as nanoseconds since the Unix epoch (ns; negative before it).
    pub fn as_nanos(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// A time from nanoseconds since the Unix epoch (ns), normalised so `nanosec < 1e9`;
    /// seconds beyond the `i32` range saturate.
    pub fn from_nanos(ns: i64) -> Time {
        let sec = ns.div_euclid(1_000_000_000);
        Time {
            sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
}

/// `/arm/joint_target`, from the planner: the joint angles and rates to follow this tick.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, ZeroCopySend)]
#[type_name("cablearm/JointTarget")]
pub struct JointTarget {
    /// Sequence number of this sample on its publisher, from 0 (set by [`crate::Publisher`]).
    pub seq: u64,
    /// Mission time since start (ns).
    pub stamp_ns: u64,
    /// Wall-clock time the sample was sent, for latency (set by [`crate::Publisher`]).
    pub publish_time: Time,
    /// Target joint angles α1, ψ1, …, α10, ψ10 (rad).
    pub q: [f64; ANGLES],
    /// Target joint rates (rad/s).
    pub qd: [f64; ANGLES],
    /// Tip position the target was resolved for, world frame (m).
    pub tip_target: [f64; 3],
    /// The mission segment this tick belongs to, from 0, in the order of the mission (the
    /// names are in the recording's `run` metadata, `segments`).
    pub segment: u32,
    /// [`crate::target_flag`] bits (0 = none).
    pub flags: u32,
}

/// `/arm/cable_command`, from the decoupler: what the drives are to do at mission time
/// `stamp_ns`, as cyclic-synchronous servo drives take it: the plan's position and rate there
/// (sent ahead of time, held by the drives until then), the feedback's position offset to apply
/// from now on, or hold.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, ZeroCopySend)]
#[type_name("cablearm/CableCommand")]
pub struct CableCommand {
    /// Sequence number of this sample on its publisher, from 0 (set by [`crate::Publisher`]).
    pub seq: u64,
    /// Mission time since start (ns).
    pub stamp_ns: u64,
    /// Wall-clock time the sample was sent, for latency (set by [`crate::Publisher`]).
    pub publish_time: Time,
    /// `seq` of the [`JointTarget`] this command answers.
    pub target_seq: u64,
    /// The plan's cable length changes ΔL1…ΔL30 at `stamp_ns`, positive = longer (m).
    pub dl: [f64; CABLES],
    /// The plan's cable rates at `stamp_ns`: the velocity feed-forward, and the slope the drives
    /// extrapolate `dl` along if the next command is late (m/s).
    pub rate: [f64; CABLES],
    /// The feedback's correction, added to whatever position the drives are at from the moment
    /// this command arrives (m).
    pub offset: [f64; CABLES],
    /// [`crate::command_mode`]: follow `dl` and `rate`, or stop and hold.
    pub mode: u32,
    /// With [`crate::command_mode::HOLD`], the [`crate::fault`] code that stopped the arm
    /// (0 otherwise).
    pub fault: u32,
}

/// `/arm/cable_state`, from the (simulated) drives: what the 30 cable axes measure.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, ZeroCopySend)]
#[type_name("cablearm/CableState")]
pub struct CableState {
    /// Sequence number of this sample on its publisher, from 0 (set by [`crate::Publisher`]).
    pub seq: u64,
    /// Mission time since start (ns).
    pub stamp_ns: u64,
    /// Wall-clock time the sample was sent, for latency (set by [`crate::Publisher`]).
    pub publish_time: Time,
    /// `seq` of the [`CableCommand`] the drives followed at this step (the latest at or before
    /// `stamp_ns`, which is the drives' own mission time).
    pub command_seq: u64,
    /// Measured cable length changes ΔL1…ΔL30, positive = longer (m).
    pub dl: [f64; CABLES],
    /// Measured cable rates (m/s).
    pub rate: [f64; CABLES],
    /// Measured cable tensions (N).
    pub tension: [f64; CABLES],
    /// Drive fault bits, [`crate::cable_fault`] (0 = none).
    pub faults: u32,
    /// The axes those faults are on, bit k for ΔL(k+1) (the watchdog is on none).
    pub fault_cables: u32,
    /// What the drives are doing, a [`crate::drive_mode`] code.
    pub mode: u32,
    /// Steps since the drives last had a command of their own tick (0: one came for this step);
    /// meanwhile they extrapolate the last one, and after their watchdog time they hold.
    pub silent_steps: u32,
    /// Simulation only, the truth the controller never reads: the kinds of fault injected so
    /// far, [`crate::injected`] bits (0 = none).
    pub injected: u32,
    /// Simulation only: the cables an injected fault acts on, bit k for ΔL(k+1).
    pub injected_cables: u32,
}

/// `/arm/joint_estimate`, from the decoupler: the joint angles solved from the measured cables.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, ZeroCopySend)]
#[type_name("cablearm/JointEstimate")]
pub struct JointEstimate {
    /// Sequence number of this sample on its publisher, from 0 (set by [`crate::Publisher`]).
    pub seq: u64,
    /// Mission time since start (ns).
    pub stamp_ns: u64,
    /// Wall-clock time the sample was sent, for latency (set by [`crate::Publisher`]).
    pub publish_time: Time,
    /// `seq` of the [`CableState`] this estimate was solved from.
    pub state_seq: u64,
    /// Estimated joint angles α1, ψ1, …, α10, ψ10 (rad).
    pub q: [f64; ANGLES],
    /// Tip position from the estimated angles, world frame (m).
    pub tip: [f64; 3],
    /// Distance from the estimated tip to the planned tip at the same mission time (m).
    pub tip_error: f64,
    /// Least distance from the body to any obstacle surface, minus the body radius (m).
    pub clearance: f64,
    /// Largest distance of a measured cable from the plan's at the same mission time (m).
    pub cable_error: f64,
}

/// `/arm/status`, from every process: its state, its heartbeat and its last fault.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, ZeroCopySend)]
#[type_name("cablearm/Status")]
pub struct Status {
    /// Sequence number of this sample on its publisher, from 0 (set by [`crate::Publisher`]).
    pub seq: u64,
    /// Mission time since start (ns).
    pub stamp_ns: u64,
    /// Wall-clock time the sample was sent, for latency (set by [`crate::Publisher`]).
    pub publish_time: Time,
    /// Which process reports, a [`crate::Process`] code.
    pub process: u32,
    /// Its state, a [`crate::ProcessState`] code.
    pub state: u32,
    /// Its current fault, a [`crate::fault`] code (0 = none).
    pub fault: u32,
    /// What the fault is about (e.g. the 1-based joint or cable number, or the drive fault bits),
    /// 0 when nothing applies; see each [`crate::fault`] code.
    pub detail: u32,
    /// The number going with the fault, e.g. the offending value, in the SI unit of that
    /// quantity (0 when none).
    pub value: f64,
    /// Heartbeat count of the process, from 0.
    pub heartbeat: u64,
}

/// The five streams on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stream {
    /// `/arm/joint_target` ([`JointTarget`], planner).
    JointTarget,
    /// `/arm/cable_command` ([`CableCommand`], decoupler).
    CableCommand,
    /// `/arm/cable_state` ([`CableState`], driver-sim).
    CableState,
    /// `/arm/joint_estimate` ([`JointEstimate`], decoupler).
    JointEstimate,
    /// `/arm/status` ([`Status`], every process).
    Status,
}

impl Stream {
    /// All streams, in pipeline order.
    pub const ALL: [Stream; 5] = [
        Stream::JointTarget,
        Stream::CableCommand,
        Stream::CableState,
        Stream::JointEstimate,
        Stream::Status,
    ];

    /// The position of the stream in [`Stream::ALL`], for tables with a slot per stream.
    pub const fn index(self) -> usize {
        match self {
            Stream::JointTarget => 0,
            Stream::CableCommand => 1,
            Stream::CableState => 2,
            Stream::JointEstimate => 3,
            Stream::Status => 4,
        }
    }

    /// The topic, also the iceoryx2 service name and the MCAP channel topic (e.g. `/arm/joint_target`).
    pub const fn topic(self) -> &'static str {
        match self {
            Stream::JointTarget => "/arm/joint_target",
            Stream::CableCommand => "/arm/cable_command",
            Stream::CableState => "/arm/cable_state",
            Stream::JointEstimate => "/arm/joint_estimate",
            Stream::Status => "/arm/status",
        }
    }

    /// The ros2msg schema name (e.g. `cablearm/msg/JointTarget`).
    pub const fn schema_name(self) -> &'static str {
        match self {
            Stream::JointTarget => "cablearm/msg/JointTarget",
            Stream::CableCommand => "cablearm/msg/CableCommand",
            Stream::CableState => "cablearm/msg/CableState",
            Stream::JointEstimate => "cablearm/msg/JointEstimate",
            Stream::Status => "cablearm/msg/Status",
        }
    }

    /// The ros2msg schema text: top-level fields first, then each nested type after a line of
    /// 80 `=` and a `MSG: pkg/msg/Type` line.
    pub const fn schema_text(self) -> &'static str {
        match self {
            Stream::JointTarget => schema::JOINT_TARGET,
            Stream::CableCommand => schema::CABLE_COMMAND,
            Stream::CableState => schema::CABLE_STATE,
            Stream::JointEstimate => schema::JOINT_ESTIMATE,
            Stream::Status => schema::STATUS,
        }
    }

    /// Size of one sample, which is also its CDR body (bytes).
    pub const fn size(self) -> usize {
        match self {
            Stream::JointTarget => size_of::<JointTarget>(),
            Stream::CableCommand => size_of::<CableCommand>(),
            Stream::CableState => size_of::<CableState>(),
            Stream::JointEstimate => size_of::<JointEstimate>(),
            Stream::Status => size_of::<Status>(),
        }
    }

    /// The stream with this topic, if any.
    pub fn from_topic(topic: &str) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.topic() == topic)
    }
}

impl core::fmt::Display for Stream {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.topic())
    }
}

/// A sample type of one [`Stream`]: what [`crate::Publisher`] and [`crate::Subscriber`] carry.
pub trait Sample: Pod + ZeroCopySend + Debug + Send {
    /// The stream this type travels on.
    const STREAM: Stream;
    /// Sequence number on its publisher, from 0.
    fn seq(&self) -> u64;
    /// Mission time since start (ns).
    fn stamp_ns(&self) -> u64;
    /// Wall-clock time the sample was sent.
    fn publish_time(&self) -> Time;
    /// Sets the header fields the publisher owns (`seq` and `publish_time`).
    fn set_header(&mut self, seq: u64, publish_time: Time);
}

macro_rules! sample {
    ($ty:ident, $size:expr) => {
        impl Sample for $ty {
            const STREAM: Stream = Stream::$ty;
            fn seq(&self) -> u64 {
                self.seq
            }
            fn stamp_ns(&self) -> u64 {
                self.stamp_ns
            }
            fn publish_time(&self) -> Time {
                self.publish_time
            }
            fn set_header(&mut self, seq: u64, publish_time: Time) {
                self.seq = seq;
                self.publish_time = publish_time;
            }
        }

        const _: () = assert!(size_of::<$ty>() == $size, "sample size changed");
        const _: () = assert!(
            size_of::<$ty>() == schema::cdr_size(Stream::$ty.schema_text()),
            "sample size differs from the sum of its schema's field sizes"
        );
        const _: () = assert!(core::mem::align_of::<$ty>() == 8);
    };
}

sample!(JointTarget, 376);
sample!(CableCommand, 760);
sample!(CableState, 776);
sample!(JointEstimate, 240);
sample!(Status, 56);

const _: () = assert!(size_of::<Time>() == 8 && core::mem::align_of::<Time>() == 4);

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn a_stream_s_index_is_its_place_in_all() {
        for (i, s) in Stream::ALL.into_iter().enumerate() {
            assert_eq!(s.index(), i, "{s}");
        }
    }

    #[test]
    fn header_offsets_are_common() {
        assert_eq!(offset_of!(JointTarget, publish_time), 16);
        assert_eq!(offset_of!(CableCommand, dl), 32);
        assert_eq!(offset_of!(CableState, faults), 752);
        assert_eq!(offset_of!(CableCommand, mode), 752);
        assert_eq!(offset_of!(JointTarget, segment), 368);
        assert_eq!(offset_of!(JointEstimate, clearance), 224);
        assert_eq!(offset_of!(Status, value), 40);
    }

    #[test]
    fn time_nanos_round_trip() {
        for ns in [
            0i64,
            1,
            999_999_999,
            1_000_000_000,
            -1,
            1_700_000_000_123_456_789,
        ] {
            assert_eq!(Time::from_nanos(ns).as_nanos(), ns);
            assert!(Time::from_nanos(ns).nanosec < 1_000_000_000);
        }
        assert!(Time::now().sec > 1_600_000_000);
    }

    #[test]
    fn topics_are_unique_and_found() {
        for s in Stream::ALL {
            assert_eq!(Stream::from_topic(s.topic()), Some(s));
            assert!(s.schema_name().starts_with("cablearm/msg/"));
        }
        assert_eq!(Stream::from_topic("/arm/nothing"), None);
    }
}
