//! Synthetic recordings for the tests: every stream as the recorder writes them (ros2msg
//! schemas, CDR payloads, log time = receive wall time, publish time = stamp), with known
//! values, latencies, gaps and faults, mission segments, injected drive faults, optionally a
//! protective stop, late targets, extra channels and metadata.

#![allow(dead_code)] // each test binary uses its own part of this

use std::collections::BTreeMap;
use std::io::Cursor;

use bus::{
    cable_fault, cdr_payload, drive_mode, fault, injected, target_flag, CableCommand, CableState,
    JointEstimate, JointTarget, Process, ProcessState, Sample, Status, Stream, Time,
    MESSAGE_ENCODING, SCHEMA_ENCODING,
};
use mcap::records::{MessageHeader, Metadata};

/// Wall clock of the first tick (ns since the epoch).
pub const WALL0: i64 = 1_790_000_000_000_000_000;
/// Mission time between ticks (ns).
pub const TICK_NS: u64 = 1_000_000;
/// Ticks per mission segment: tick k is in segment k / 100.
pub const SEGMENT_TICKS: u64 = 100;
/// The segment names in the `run` metadata: fewer than the segments of a 400-tick mission.
pub const SEGMENT_NAMES: [&str; 3] = ["first", "second", "third"];
/// DeltaL14 sticks from this tick on; DeltaL3 turns slow from `SLOW_AT` on.
pub const STUCK_AT: u64 = 250;
/// See `STUCK_AT`.
pub const SLOW_AT: u64 = 300;
/// After a protective stop at tick S: its status is written at S + `STOP_REPORTED_AFTER`, the
/// drives brake from S + 1 and are held from S + `HELD_AFTER`, the `arm held` status comes at
/// S + `HELD_REPORTED_AFTER` with the value `REST_S`.
pub const STOP_REPORTED_AFTER: u64 = 3;
/// See `STOP_REPORTED_AFTER`.
pub const HELD_AFTER: u64 = 8;
/// See `STOP_REPORTED_AFTER`.
pub const HELD_REPORTED_AFTER: u64 = 10;
/// See `STOP_REPORTED_AFTER`.
pub const REST_S: f64 = 0.008;

/// What to write.
#[derive(Debug, Clone)]
pub struct Spec {
    /// Ticks of the mission (one sample per stream per tick).
    pub ticks: u64,
    /// Target seqs left out of the file (gaps).
    pub skip_targets: Vec<u64>,
    /// Write each cable command before the target it answers.
    pub commands_first: bool,
    /// Write each target this many ticks late: after the estimates of the ticks between.
    pub targets_late: u64,
    /// A protective stop (cable stuck, DeltaL14) measured at this tick.
    pub stop_at: Option<u64>,
    /// Add `/camera/image` (an unknown ros2msg schema) and `/debug/raw` (no schema).
    pub unknown_channels: bool,
    /// Add a known-schema channel whose payloads have the wrong size.
    pub bad_payloads: bool,
    /// Write the "run" metadata first and the "recording" metadata last.
    pub metadata: bool,
    /// Add an attachment.
    pub attachment: bool,
    /// Chunk size (bytes).
    pub chunk_size: u64,
}

impl Default for Spec {
    fn default() -> Self {
        Spec {
            ticks: 400,
            skip_targets: Vec::new(),
            commands_first: false,
            targets_late: 0,
            stop_at: None,
            unknown_channels: false,
            bad_payloads: false,
            metadata: true,
            attachment: false,
            chunk_size: 16 * 1024,
        }
    }
}

/// A written recording and the samples in it, each with its MCAP publish time.
#[derive(Debug, Clone, Default)]
pub struct Written {
    pub bytes: Vec<u8>,
    pub targets: Vec<(u64, JointTarget)>,
    pub commands: Vec<(u64, CableCommand)>,
    pub states: Vec<(u64, CableState)>,
    pub estimates: Vec<(u64, JointEstimate)>,
    pub statuses: Vec<(u64, Status)>,
    /// log time − wall publish time of every sample, by topic (ns).
    pub latency_ns: BTreeMap<&'static str, Vec<i64>>,
    /// Messages written, all channels.
    pub messages: u64,
    /// Messages written on unknown channels.
    pub unknown_messages: u64,
}

fn wall(tick: u64, offset_ns: i64) -> Time {
    Time::from_nanos(WALL0 + (tick * TICK_NS) as i64 + offset_ns)
}

/// Writes a recording as `spec` says.
pub fn write(spec: &Spec) -> Written {
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .chunk_size(Some(spec.chunk_size))
        .profile("")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let mut channel = BTreeMap::new();
    for s in Stream::ALL {
        let schema = w
            .add_schema(s.schema_name(), SCHEMA_ENCODING, s.schema_text().as_bytes())
            .unwrap();
        let id = w
            .add_channel(schema, s.topic(), MESSAGE_ENCODING, &BTreeMap::new())
            .unwrap();
        channel.insert(s, id);
    }
    let out = Written::default();
    if spec.metadata {
        w.write_metadata(&Metadata {
            name: "run".into(),
            metadata: BTreeMap::from([
                ("run_id".to_string(), "r-test".to_string()),
                ("lockstep".to_string(), "true".to_string()),
                (
                    "segments".to_string(),
                    format!("{:?}", SEGMENT_NAMES).replace(", ", ","),
                ),
            ]),
        })
        .unwrap();
    }
    let (mut image, mut raw, mut bad) = (0, 0, 0);
    if spec.unknown_channels {
        let img = w
            .add_schema("sensor_msgs/msg/Image", "ros2msg", b"uint32 height\n")
            .unwrap();
        image = w
            .add_channel(img, "/camera/image", "cdr", &BTreeMap::new())
            .unwrap();
        raw = w
            .add_channel(
                0,
                "/debug/raw",
                "application/octet-stream",
                &BTreeMap::new(),
            )
            .unwrap();
    }
    if spec.bad_payloads {
        // The JointTarget schema's name with other text: a known stream, payloads too short.
        let jt = w
            .add_schema(
                Stream::JointTarget.schema_name(),
                SCHEMA_ENCODING,
                b"not the same text, so another schema id",
            )
            .unwrap();
        bad = w
            .add_channel(
                jt,
                "/arm/joint_target_old",
                MESSAGE_ENCODING,
                &BTreeMap::new(),
            )
            .unwrap();
    }
    let mut rec = Rec {
        w,
        log_time: 0,
        out,
    };
    let mut decoupler_seq = 0;
    let mut late: std::collections::VecDeque<(u64, i64, JointTarget)> = Default::default();
    for k in 0..spec.ticks {
        let stamp = k * TICK_NS;
        let kf = k as f64;
        let stopped = spec.stop_at.is_some_and(|s| k > s);
        // The target, published 10 µs into the tick, received 20–40 µs later.
        let mut t: JointTarget = bytemuck::Zeroable::zeroed();
        t.seq = k;
        t.stamp_ns = stamp;
        t.publish_time = wall(k, 10_000);
        for j in 0..20 {
            t.q[j] = 0.6 * (0.013 * kf * (j as f64 + 1.0) + j as f64).sin();
        }
        t.tip_target = [2.0, 0.0005 * (0.02 * kf).sin(), 0.0];
        t.segment = (k / SEGMENT_TICKS) as u32;
        if k + 1 == spec.ticks {
            t.flags = target_flag::LAST;
        }
        let t_log = t.publish_time.as_nanos() + 20_000 + (k % 11) as i64 * 2_000;
        // Its command, published 50 µs after it, received 30–90 µs later.
        let mut c: CableCommand = bytemuck::Zeroable::zeroed();
        c.seq = k;
        c.stamp_ns = stamp;
        c.publish_time = wall(k, 60_000);
        c.target_seq = k;
        for i in 0..30 {
            let w = 0.007 * (i as f64 + 2.0);
            c.dl[i] = out_dl(k, i);
            c.rate[i] = -0.03 * w * 1e3 * (w * kf - i as f64).sin();
            c.offset[i] = 1e-6 * (i as f64 - 15.0);
        }
        if stopped {
            c.mode = bus::command_mode::HOLD;
            c.fault = fault::CABLE_STUCK;
        }
        let c_log = c.publish_time.as_nanos() + 30_000 + (k % 13) as i64 * 5_000;
        let write_target = !spec.skip_targets.contains(&k) && spec.targets_late == 0;
        if spec.targets_late > 0 && !spec.skip_targets.contains(&k) {
            late.push_back((k + spec.targets_late, t_log, t));
        }
        if write_target && !spec.commands_first {
            rec.sample(channel[&Stream::JointTarget], stamp, t_log, &t);
            rec.out.targets.push((stamp, t));
        }
        rec.sample(channel[&Stream::CableCommand], stamp, c_log, &c);
        rec.out.commands.push((stamp, c));
        if write_target && spec.commands_first {
            rec.sample(channel[&Stream::JointTarget], stamp, t_log, &t);
            rec.out.targets.push((stamp, t));
        }
        // The drives' state, with a slack alarm on ticks 100..=102 (and a speed limit at 101).
        let mut s: CableState = bytemuck::Zeroable::zeroed();
        s.seq = k;
        s.stamp_ns = stamp;
        s.publish_time = wall(k, 200_000);
        s.command_seq = k;
        s.dl = c.dl;
        if let Some(at) = spec.stop_at.filter(|_| stopped) {
            // Braking: the cables creep on by less and less from where they were at the stop.
            let left = 1.0 / (k - at) as f64;
            for i in 0..30 {
                s.dl[i] = out_dl(at, i) + 2e-5 * (i as f64 - 10.0) * (1.0 - left);
            }
            s.mode = if k >= at + HELD_AFTER {
                drive_mode::HELD
            } else {
                drive_mode::STOPPING
            };
        }
        for i in 0..30 {
            s.rate[i] = 1e-4 * (0.01 * kf + i as f64).sin();
            s.tension[i] = 30.0 + (i as f64) * 0.1;
        }
        if k >= STUCK_AT {
            s.injected |= injected::STUCK;
            s.injected_cables |= 1 << 13;
        }
        if k >= SLOW_AT {
            s.injected |= injected::SLOW;
            s.injected_cables |= 1 << 2;
        }
        s.silent_steps = (k % 3) as u32;
        if (100..=102).contains(&k) {
            s.faults = cable_fault::SLACK;
            s.fault_cables = 1 << 4;
            if k == 101 {
                s.faults |= cable_fault::SPEED_LIMIT;
            }
        }
        let s_log = s.publish_time.as_nanos() + 15_000 + (k % 5) as i64 * 1_000;
        rec.sample(channel[&Stream::CableState], stamp, s_log, &s);
        rec.out.states.push((stamp, s));
        // The estimate: a tip error and a clearance that vary.
        let mut e: JointEstimate = bytemuck::Zeroable::zeroed();
        e.seq = k;
        e.stamp_ns = stamp;
        e.publish_time = wall(k, 300_000);
        e.state_seq = k;
        // The tip tens of µm off its target, more so in the later segments.
        let off = 1e-5 * (1.0 + (k / SEGMENT_TICKS) as f64);
        e.tip = [
            t.tip_target[0] - off * (0.05 * kf).sin(),
            t.tip_target[1] + off * (0.037 * kf).cos(),
            t.tip_target[2] + off * ((k % 7) as f64 - 3.0) / 3.0,
        ];
        e.tip_error = 1e-5 * (2.0 + (0.031 * kf).sin());
        e.clearance = 0.030 + 0.010 * (0.017 * kf + 1.0).cos();
        e.cable_error = 1e-5 * (1.5 + (0.023 * kf).cos());
        let e_log = e.publish_time.as_nanos() + 40_000 + (k % 3) as i64 * 10_000;
        rec.sample(channel[&Stream::JointEstimate], stamp, e_log, &e);
        rec.out.estimates.push((stamp, e));
        while late.front().is_some_and(|(due, _, _)| *due <= k) {
            let (_, _, t) = late.pop_front().unwrap();
            let t_log = e_log + 1_000;
            rec.sample(channel[&Stream::JointTarget], t.stamp_ns, t_log, &t);
            rec.out.targets.push((t.stamp_ns, t));
        }
        if let Some(at) = spec.stop_at {
            let (stop, held) = (at + STOP_REPORTED_AFTER, at + HELD_REPORTED_AFTER);
            if k == stop || k == held {
                let mut st: Status = bytemuck::Zeroable::zeroed();
                st.seq = decoupler_seq;
                decoupler_seq += 1;
                st.stamp_ns = if k == stop { at * TICK_NS } else { stamp };
                st.publish_time = wall(k, 350_000);
                st.process = Process::Decoupler.code();
                st.state = ProcessState::ProtectiveStop.code();
                if k == stop {
                    st.fault = fault::CABLE_STUCK;
                    st.detail = 14;
                    st.value = 5.2e-5;
                } else {
                    st.fault = fault::ARM_HELD;
                    st.value = REST_S;
                }
                let st_log = st.publish_time.as_nanos() + 25_000;
                rec.sample(channel[&Stream::Status], st.stamp_ns, st_log, &st);
                rec.out.statuses.push((st.stamp_ns, st));
            }
        }
        // Status: the planner every 50 ticks, the decoupler every 25 with a fault at 200.
        for (process, every) in [(Process::Planner, 50), (Process::Decoupler, 25)] {
            if k % every == 0 {
                let mut st: Status = bytemuck::Zeroable::zeroed();
                st.seq = if process == Process::Decoupler {
                    decoupler_seq += 1;
                    decoupler_seq - 1
                } else {
                    k / every
                };
                st.stamp_ns = stamp;
                st.publish_time = wall(k, 400_000);
                st.process = process.code();
                st.state = 2;
                if process == Process::Decoupler && k == 200 {
                    st.fault = fault::TARGET_BEYOND_LIMIT;
                    st.detail = 5;
                }
                let st_log = st.publish_time.as_nanos() + 25_000;
                rec.sample(channel[&Stream::Status], stamp, st_log, &st);
                rec.out.statuses.push((stamp, st));
            }
        }
        if spec.unknown_channels && k % 100 == 0 {
            rec.raw(image, k, stamp, &[0, 1, 0, 0, 7, 0, 0, 0]);
            rec.raw(raw, k, stamp, b"raw bytes");
            rec.out.unknown_messages += 2;
        }
        if spec.bad_payloads && k % 100 == 0 {
            rec.raw(bad, k, stamp, &[0, 1, 0, 0, 1, 2, 3]);
        }
    }
    for (_, _, t) in late {
        let log = rec.log_time as i64 + 1_000;
        rec.sample(channel[&Stream::JointTarget], t.stamp_ns, log, &t);
        rec.out.targets.push((t.stamp_ns, t));
    }
    let Rec {
        mut w,
        log_time,
        mut out,
    } = rec;
    if spec.attachment {
        w.attach(&mcap::Attachment {
            log_time: log_time + 1,
            create_time: 0,
            name: "notes.txt".into(),
            media_type: "text/plain".into(),
            data: std::borrow::Cow::Borrowed(b"attached"),
        })
        .unwrap();
    }
    if spec.metadata {
        let mut meta = BTreeMap::from([("ended".to_string(), "run_ended".to_string())]);
        let counts = [
            ("/arm/joint_target", out.targets.len() as u64, 7u64),
            ("/arm/cable_command", out.commands.len() as u64, 0),
            ("/arm/cable_state", out.states.len() as u64, 0),
            ("/arm/joint_estimate", out.estimates.len() as u64, 0),
            ("/arm/status", out.statuses.len() as u64, 0),
        ];
        for (topic, received, gaps) in counts {
            meta.insert(format!("{topic}.received"), received.to_string());
            meta.insert(format!("{topic}.gaps"), gaps.to_string());
        }
        w.write_metadata(&Metadata {
            name: "recording".into(),
            metadata: meta,
        })
        .unwrap();
    }
    w.finish().unwrap();
    out.bytes = w.into_inner().into_inner();
    out
}

/// The commanded cable change `i` at tick `k` (m).
fn out_dl(k: u64, i: usize) -> f64 {
    let w = 0.007 * (i as f64 + 2.0);
    0.03 * (w * k as f64 - i as f64).cos()
}

/// The writer, the last log time written, and what was written.
struct Rec {
    w: mcap::Writer<Cursor<Vec<u8>>>,
    log_time: u64,
    out: Written,
}

impl Rec {
    /// Writes a message received at `log` (made strictly increasing, as the recorder does).
    fn put(&mut self, ch: u16, seq: u64, publish_time: u64, log: u64, data: &[u8]) -> u64 {
        self.log_time = log.max(self.log_time + 1);
        self.w
            .write_to_known_channel(
                &MessageHeader {
                    channel_id: ch,
                    sequence: seq as u32,
                    log_time: self.log_time,
                    publish_time,
                },
                data,
            )
            .unwrap();
        self.out.messages += 1;
        self.log_time
    }

    /// Writes a sample received at wall time `log` (ns) and notes its latency.
    fn sample<T: Sample>(&mut self, ch: u16, stamp: u64, log: i64, s: &T) {
        let log = self.put(ch, s.seq(), stamp, log as u64, &cdr_payload(s));
        self.out
            .latency_ns
            .entry(T::STREAM.topic())
            .or_default()
            .push(log as i64 - s.publish_time().as_nanos());
    }

    /// Writes bytes on another channel, received just after the last message.
    fn raw(&mut self, ch: u16, seq: u64, stamp: u64, data: &[u8]) {
        let log = self.log_time + 1;
        self.put(ch, seq, stamp, log, data);
    }
}

/// The chunks of a complete file, from its summary: (start offset, length, messages in it).
pub fn chunks(bytes: &[u8]) -> Vec<(u64, u64, usize)> {
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    summary
        .chunk_indexes
        .iter()
        .map(|idx| {
            let n = summary.stream_chunk(bytes, idx).unwrap().count();
            (idx.chunk_start_offset, idx.chunk_length, n)
        })
        .collect()
}

/// Messages a strict reader reads in a complete file.
pub fn strict_messages(bytes: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), m.log_time, m.data.into_owned())
        })
        .collect()
}
