//! The streams, each declared once: its sample with the fields' units, from which
//! [`streams!`](crate::declare) generates the struct, the ros2msg schema, the field table, the
//! [`Stream`] tables and [`Decoded`].
//!
//! Every sample is `#[repr(C)]`, `Pod` (so it has no padding: bytemuck refuses to derive `Pod`
//! otherwise) and starts with the same header: `seq` (per publisher, from 0), `stamp_ns` (mission
//! time since start) and `publish_time` (wall clock when sent). Fields are ordered so each sits at
//! a multiple of its own size; the bytes are then the CDR little-endian body of the stream's
//! ros2msg schema (CDR aligns every primitive to its size from the start of the body).
//!
//! To add a stream: declare it below, give it a producer (`bus.publisher::<NewSample>()`), and
//! add it to the topology of the processes that publish or read it.

use core::fmt::Debug;
use core::mem::size_of;
use std::time::{SystemTime, UNIX_EPOCH};

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::schema;

pub use kinematics::{angle_name, cable_name, ANGLES, CABLES};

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

streams! {
    /// `/arm/joint_target`, from the planner: the joint angles and rates to follow this tick.
    JointTarget("joint_target") {
        /// Target joint angles α1, ψ1, …, α10, ψ10 (rad).
        q: [f64; 20] as angles in "rad",
        /// Target joint rates (rad/s).
        qd: [f64; 20] as angles in "rad/s",
        /// Tip position the target was resolved for, world frame (m).
        tip_target: [f64; 3] as axes in "m",
        /// The mission segment this tick belongs to, from 0, in the order of the mission (the
        /// names are in the recording's `run` metadata, `segments`).
        segment: u32 in "",
        /// [`crate::target_flag`] bits (0 = none).
        flags: u32 in "",
    }

    /// `/arm/cable_command`, from the decoupler: what the drives are to do at mission time
    /// `stamp_ns`, as cyclic-synchronous servo drives take it: the plan's position and rate
    /// there (sent ahead of time, held by the drives until then), the feedback's position offset
    /// to apply from now on, or hold.
    CableCommand("cable_command") {
        /// `seq` of the [`JointTarget`] this command answers.
        target_seq: u64 in "",
        /// The plan's cable length changes ΔL1…ΔL30 at `stamp_ns`, positive = longer (m).
        dl: [f64; 30] as cables in "m",
        /// The plan's cable rates at `stamp_ns`: the velocity feed-forward, and the slope the
        /// drives extrapolate `dl` along if the next command is late (m/s).
        rate: [f64; 30] as cables in "m/s",
        /// The feedback's correction, added to whatever position the drives are at from the
        /// moment this command arrives (m).
        offset: [f64; 30] as cables in "m",
        /// [`crate::command_mode`]: follow `dl` and `rate`, or stop and hold.
        mode: u32 in "",
        /// With [`crate::command_mode::HOLD`], the [`crate::fault`] code that stopped the arm
        /// (0 otherwise).
        fault: u32 in "",
    }

    /// `/arm/cable_state`, from the (simulated) drives: what the 30 cable axes measure.
    CableState("cable_state") {
        /// `seq` of the [`CableCommand`] the drives followed at this step (the latest at or
        /// before `stamp_ns`, which is the drives' own mission time).
        command_seq: u64 in "",
        /// Measured cable length changes ΔL1…ΔL30, positive = longer (m).
        dl: [f64; 30] as cables in "m",
        /// Measured cable rates (m/s).
        rate: [f64; 30] as cables in "m/s",
        /// Measured cable tensions (N).
        tension: [f64; 30] as cables in "N",
        /// Drive fault bits, [`crate::cable_fault`] (0 = none).
        faults: u32 in "",
        /// The axes those faults are on, bit k for ΔL(k+1) (the watchdog is on none).
        fault_cables: u32 in "",
        /// What the drives are doing, a [`crate::drive_mode`] code.
        mode: u32 in "",
        /// Steps since the drives last had a command of their own tick (0: one came for this
        /// step); meanwhile they extrapolate the last one, and after their watchdog time they
        /// hold.
        silent_steps: u32 in "",
        /// Simulation only, the truth the controller never reads: the kinds of fault injected
        /// so far, [`crate::injected`] bits (0 = none).
        injected: u32 in "",
        /// Simulation only: the cables an injected fault acts on, bit k for ΔL(k+1).
        injected_cables: u32 in "",
    }

    /// `/arm/joint_estimate`, from the decoupler: the joint angles solved from the measured
    /// cables.
    JointEstimate("joint_estimate") {
        /// `seq` of the [`CableState`] this estimate was solved from.
        state_seq: u64 in "",
        /// Estimated joint angles α1, ψ1, …, α10, ψ10 (rad).
        q: [f64; 20] as angles in "rad",
        /// Tip position from the estimated angles, world frame (m).
        tip: [f64; 3] as axes in "m",
        /// Distance from the estimated tip to the planned tip at the same mission time (m).
        tip_error: f64 in "m",
        /// Least distance from the body to any obstacle surface, minus the body radius (m).
        clearance: f64 in "m",
        /// Largest distance of a measured cable from the plan's at the same mission time (m).
        cable_error: f64 in "m",
    }

    /// `/arm/status`, from every process: its state, its heartbeat and its last fault.
    Status("status") {
        /// Which process reports, a [`crate::Process`] code.
        process: u32 in "",
        /// Its state, a [`crate::ProcessState`] code.
        state: u32 in "",
        /// Its current fault, a [`crate::fault`] code (0 = none).
        fault: u32 in "",
        /// What the fault is about (e.g. the 1-based joint or cable number, or the drive fault
        /// bits), 0 when nothing applies; see each [`crate::fault`] code.
        detail: u32 in "",
        /// The number going with the fault, e.g. the offending value, in the SI unit of that
        /// quantity (0 when none).
        value: f64 in "",
        /// Heartbeat count of the process, from 0.
        heartbeat: u64 in "",
    }

    /// `/arm/recorder`, from the recorder: that it reads every stream (an announcement), and
    /// in lockstep each joint estimate it has written (an acknowledgement), which the planner
    /// waits for so that such a run never outruns its recording.
    RecorderReport("recorder") {
        /// What this report says, a [`crate::recorder_report`] code.
        kind: u32 in "",
        /// The recorder's process id.
        pid: u32 in "",
        /// With an acknowledgement, the `seq` of the estimate written (0 otherwise).
        estimate_seq: u64 in "",
        /// Joint estimates the recorder has received so far.
        estimates: u64 in "",
    }
}

impl Stream {
    /// The stream with this topic, if any.
    pub fn from_topic(topic: &str) -> Option<Stream> {
        Stream::ALL.into_iter().find(|s| s.topic() == topic)
    }

    /// The stream named by its topic (`/arm/joint_estimate`) or its short name
    /// (`joint_estimate`), as a user types it.
    pub fn named(name: &str) -> Option<Stream> {
        Stream::ALL
            .into_iter()
            .find(|s| s.topic() == name || s.name() == name)
    }
}

impl Stream {
    /// The streams a user lists: topics or short names, comma-separated, each once in the
    /// order given; `all` for every stream, `none` (or nothing) for none. The error names the
    /// word that is not a stream and lists the streams.
    pub fn parse_list(list: &str) -> Result<Vec<Stream>, String> {
        match list.trim() {
            "all" => return Ok(Stream::ALL.to_vec()),
            "none" | "" => return Ok(Vec::new()),
            _ => {}
        }
        let mut out = Vec::new();
        for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            let s = Stream::named(name).ok_or_else(|| {
                format!(
                    "{name:?} is not a stream (one of: {})",
                    Stream::ALL.map(|s| s.name()).join(", ")
                )
            })?;
            if !out.contains(&s) {
                out.push(s);
            }
        }
        Ok(out)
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

const _: () = assert!(size_of::<Time>() == 8 && core::mem::align_of::<Time>() == 4);

#[cfg(test)]
mod tests {
    use super::*;
    use core::mem::offset_of;

    #[test]
    fn the_field_tables_cover_each_sample_in_order() {
        for s in Stream::ALL {
            let mut at = 0;
            for f in s.fields() {
                assert_eq!(f.offset, at, "{s} {}", f.name);
                at += f.size();
            }
            assert_eq!(at, s.size(), "{s}");
            assert_eq!(
                &s.fields()[..3].iter().map(|f| f.name).collect::<Vec<_>>(),
                &["seq", "stamp_ns", "publish_time"]
            );
        }
    }

    #[test]
    fn a_field_reads_its_element_out_of_the_sample_bytes() {
        let mut e = JointEstimate::zeroed();
        e.q[19] = -0.25;
        e.tip[2] = 1.5;
        e.publish_time = Time { sec: 7, nanosec: 9 };
        let d = Decoded::JointEstimate(e);
        let field = |n: &str| {
            *Stream::JointEstimate
                .fields()
                .iter()
                .find(|f| f.name == n)
                .unwrap()
        };
        assert_eq!(
            field("q").get(d.bytes(), 19),
            Some(crate::Value::F64(-0.25))
        );
        assert_eq!(field("q").get(d.bytes(), 20), None);
        assert_eq!(field("tip").get(d.bytes(), 2), Some(crate::Value::F64(1.5)));
        assert_eq!(field("tip").element_name(2), "tip_z");
        assert_eq!(field("q").element_name(0), "q_Theta1");
        assert_eq!(
            field("publish_time").get(d.bytes(), 0),
            Some(crate::Value::Time(Time { sec: 7, nanosec: 9 }))
        );
    }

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
    fn stream_lists_take_topics_short_names_all_and_none() {
        assert_eq!(Stream::parse_list("all").unwrap(), Stream::ALL.to_vec());
        assert_eq!(Stream::parse_list("none").unwrap(), vec![]);
        assert_eq!(
            Stream::parse_list("joint_target, /arm/status,joint_target").unwrap(),
            vec![Stream::JointTarget, Stream::Status]
        );
        let e = Stream::parse_list("status,bogus").unwrap_err();
        assert!(e.starts_with("\"bogus\" is not a stream"), "{e}");
        assert!(e.contains("joint_estimate"), "{e}");
    }

    #[test]
    fn topics_are_unique_and_found() {
        for s in Stream::ALL {
            assert_eq!(Stream::from_topic(s.topic()), Some(s));
            assert_eq!(s.topic(), format!("/arm/{}", s.name()));
            assert!(s.schema_name().starts_with("cablearm/msg/"));
        }
        assert_eq!(Stream::from_topic("/arm/nothing"), None);
    }
}
