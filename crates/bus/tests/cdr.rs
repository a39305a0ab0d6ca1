//! The CDR payload of every sample type, read back by an independent little-endian CDR reader that
//! walks the stream's ros2msg schema text, gives the sample's values field by field.

use bus::{
    cdr_payload, decode, CableCommand, CableState, JointEstimate, JointTarget, Sample, Status,
    Stream, Time, CDR_HEADER,
};

/// One decoded primitive, compared exactly (floats by bits).
#[derive(Debug, Clone, Copy, PartialEq)]
enum V {
    U(u64),
    I(i64),
    F(u64),
}

fn f(x: f64) -> V {
    V::F(x.to_bits())
}

/// A tiny CDR reader: walks the schema text's fields with CDR alignment (each primitive aligned
/// to its size, counted from the body start) and returns `(path, value)` for every primitive.
struct Reader<'a> {
    schema: &'a str,
    body: &'a [u8],
    pos: usize,
    out: Vec<(String, V)>,
}

impl<'a> Reader<'a> {
    fn read(schema: &'a str, payload: &'a [u8]) -> Vec<(String, V)> {
        assert_eq!(payload[..4], [0x00, 0x01, 0x00, 0x00], "CDR_LE header");
        let mut r = Reader {
            schema,
            body: &payload[4..],
            pos: 0,
            out: Vec::new(),
        };
        let top = r.section(None);
        r.message(&top, "");
        assert_eq!(r.pos, r.body.len(), "schema does not cover the whole body");
        r.out
    }

    /// The `(type, name)` lines of the top-level message (`None`) or of nested `pkg/Type`.
    fn section(&self, ty: Option<&str>) -> Vec<(String, String)> {
        let separator = "=".repeat(80);
        let mut sections = self.schema.split(separator.as_str());
        let lines = match ty {
            None => sections.next().unwrap().to_string(),
            Some(t) => {
                let (pkg, name) = t.split_once('/').unwrap();
                let long = format!("MSG: {pkg}/msg/{name}");
                let short = format!("MSG: {t}");
                sections
                    .find_map(|s| {
                        let s = s.trim_start_matches('\n');
                        let (head, rest) = s.split_once('\n')?;
                        (head == long || head == short).then(|| rest.to_string())
                    })
                    .unwrap_or_else(|| panic!("{t} not spelled out"))
            }
        };
        lines
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let (t, n) = l.split_once(' ').unwrap();
                (t.to_string(), n.trim().to_string())
            })
            .collect()
    }

    fn message(&mut self, fields: &[(String, String)], prefix: &str) {
        for (ty, name) in fields {
            let (base, count) = match ty.split_once('[') {
                Some((b, n)) => (b, Some(n.trim_end_matches(']').parse::<usize>().unwrap())),
                None => (ty.as_str(), None),
            };
            for k in 0..count.unwrap_or(1) {
                let path = match count {
                    Some(_) => format!("{prefix}{name}[{k}]"),
                    None => format!("{prefix}{name}"),
                };
                if !self.primitive(base, &path) {
                    let nested = self.section(Some(base));
                    self.message(&nested, &format!("{path}."));
                }
            }
        }
    }

    fn take(&mut self, n: usize) -> &[u8] {
        self.pos = self.pos.div_ceil(n) * n; // CDR alignment
        let b = &self.body[self.pos..self.pos + n];
        self.pos += n;
        b
    }

    fn primitive(&mut self, ty: &str, path: &str) -> bool {
        let v = match ty {
            "float64" => V::F(u64::from_le_bytes(self.take(8).try_into().unwrap())),
            "uint64" => V::U(u64::from_le_bytes(self.take(8).try_into().unwrap())),
            "int64" => V::I(i64::from_le_bytes(self.take(8).try_into().unwrap())),
            "uint32" => V::U(u32::from_le_bytes(self.take(4).try_into().unwrap()).into()),
            "int32" => V::I(i32::from_le_bytes(self.take(4).try_into().unwrap()).into()),
            "float32" => {
                V::F(f64::from(f32::from_le_bytes(self.take(4).try_into().unwrap())).to_bits())
            }
            "uint16" => V::U(u16::from_le_bytes(self.take(2).try_into().unwrap()).into()),
            "uint8" | "byte" | "char" | "bool" => V::U(self.take(1)[0].into()),
            _ => return false,
        };
        self.out.push((path.to_string(), v));
        true
    }
}

/// Field list builder for the expected values.
#[derive(Default)]
struct Expect(Vec<(String, V)>);

impl Expect {
    fn header(seq: u64, stamp_ns: u64, t: Time) -> Expect {
        let mut e = Expect::default();
        e.one("seq", V::U(seq));
        e.one("stamp_ns", V::U(stamp_ns));
        e.one("publish_time.sec", V::I(t.sec.into()));
        e.one("publish_time.nanosec", V::U(t.nanosec.into()));
        e
    }
    fn one(&mut self, name: &str, v: V) -> &mut Self {
        self.0.push((name.to_string(), v));
        self
    }
    fn arr(&mut self, name: &str, xs: &[f64]) -> &mut Self {
        for (k, x) in xs.iter().enumerate() {
            self.0.push((format!("{name}[{k}]"), f(*x)));
        }
        self
    }
}

fn ramp<const N: usize>(a: f64, b: f64) -> [f64; N] {
    core::array::from_fn(|k| a + b * k as f64)
}

fn check<T: Sample>(sample: &T, expect: &Expect) {
    let payload = cdr_payload(sample);
    assert_eq!(payload.len(), 4 + T::STREAM.size());
    assert_eq!(payload[..4], CDR_HEADER);
    let got = Reader::read(T::STREAM.schema_text(), &payload);
    assert_eq!(got.len(), expect.0.len(), "{}: field count", T::STREAM);
    for (g, e) in got.iter().zip(&expect.0) {
        assert_eq!(g, e, "{}", T::STREAM);
    }
    let back: T = decode(&payload).unwrap();
    assert_eq!(bytemuck::bytes_of(&back), bytemuck::bytes_of(sample));
}

// Values chosen so every byte of a wrong order or offset shows: big seqs, negative seconds.
const T0: Time = Time {
    sec: -123_456_789,
    nanosec: 987_654_321,
};

#[test]
fn joint_target_cdr_matches_schema() {
    let s = JointTarget {
        seq: 0x0102_0304_0506_0708,
        stamp_ns: 80_000_000_001,
        publish_time: T0,
        q: ramp(-0.7, 0.071),
        qd: ramp(0.011, -0.0031),
        tip_target: [1.865, -0.363, -0.4344],
        segment: 0x0a0b_0c0d,
        flags: bus::target_flag::LAST,
    };
    let mut e = Expect::header(s.seq, s.stamp_ns, s.publish_time);
    e.arr("q", &s.q)
        .arr("qd", &s.qd)
        .arr("tip_target", &s.tip_target)
        .one("segment", V::U(s.segment.into()))
        .one("flags", V::U(s.flags.into()));
    check(&s, &e);
}

#[test]
fn cable_command_cdr_matches_schema() {
    let s = CableCommand {
        seq: u64::MAX - 1,
        stamp_ns: 17,
        publish_time: T0,
        target_seq: 0xdead_beef_0000_0001,
        dl: ramp(-0.06, 0.004),
        rate: ramp(0.009, -0.0007),
        offset: ramp(-2e-6, 1e-7),
        mode: bus::command_mode::HOLD,
        fault: bus::fault::CABLE_STUCK,
    };
    let mut e = Expect::header(s.seq, s.stamp_ns, s.publish_time);
    e.one("target_seq", V::U(s.target_seq))
        .arr("dl", &s.dl)
        .arr("rate", &s.rate)
        .arr("offset", &s.offset)
        .one("mode", V::U(s.mode.into()))
        .one("fault", V::U(s.fault.into()));
    check(&s, &e);
}

#[test]
fn cable_state_cdr_matches_schema() {
    let s = CableState {
        seq: 42,
        stamp_ns: 1_000_000,
        publish_time: T0,
        command_seq: 41,
        dl: ramp(0.001, 0.0001),
        rate: ramp(-0.02, 0.0013),
        tension: ramp(5.0, 0.5),
        faults: 0b1_0101,
        fault_cables: 1 << 29 | 1,
        mode: bus::drive_mode::HELD,
        silent_steps: 0x0102_0304,
        injected: bus::injected::SLIPPED,
        injected_cables: 1 << 13,
    };
    let mut e = Expect::header(s.seq, s.stamp_ns, s.publish_time);
    e.one("command_seq", V::U(s.command_seq))
        .arr("dl", &s.dl)
        .arr("rate", &s.rate)
        .arr("tension", &s.tension)
        .one("faults", V::U(s.faults.into()))
        .one("fault_cables", V::U(s.fault_cables.into()))
        .one("mode", V::U(s.mode.into()))
        .one("silent_steps", V::U(s.silent_steps.into()))
        .one("injected", V::U(s.injected.into()))
        .one("injected_cables", V::U(s.injected_cables.into()));
    check(&s, &e);
}

#[test]
fn joint_estimate_cdr_matches_schema() {
    let s = JointEstimate {
        seq: 7,
        stamp_ns: 3,
        publish_time: T0,
        state_seq: 6,
        q: ramp(0.3, -0.02),
        tip: [1.4232, -0.8486, 0.0711],
        tip_error: 1.2e-6,
        clearance: 0.0101,
        cable_error: 3.5e-6,
    };
    let mut e = Expect::header(s.seq, s.stamp_ns, s.publish_time);
    e.one("state_seq", V::U(s.state_seq))
        .arr("q", &s.q)
        .arr("tip", &s.tip)
        .one("tip_error", f(s.tip_error))
        .one("clearance", f(s.clearance))
        .one("cable_error", f(s.cable_error));
    check(&s, &e);
}

#[test]
fn status_cdr_matches_schema() {
    let s = Status {
        seq: 9,
        stamp_ns: 10,
        publish_time: T0,
        process: bus::Process::DriverSim.code(),
        state: bus::ProcessState::Fault.code(),
        fault: bus::fault::TARGET_BEYOND_LIMIT,
        detail: 5,
        value: -0.8727,
        heartbeat: 123_456,
    };
    let mut e = Expect::header(s.seq, s.stamp_ns, s.publish_time);
    e.one("process", V::U(4))
        .one("state", V::U(5))
        .one("fault", V::U(2))
        .one("detail", V::U(5))
        .one("value", f(s.value))
        .one("heartbeat", V::U(s.heartbeat));
    check(&s, &e);
}

#[test]
fn schema_covers_whole_body() {
    // The reader asserts it ends exactly at the end of the body.
    for stream in Stream::ALL {
        let mut payload = vec![0u8; 4 + stream.size()];
        payload[..4].copy_from_slice(&CDR_HEADER);
        let fields = Reader::read(stream.schema_text(), &payload);
        assert!(fields.len() > 4, "{stream}");
    }
    assert_eq!(Stream::JointTarget.size(), 376);
    assert_eq!(Stream::CableCommand.size(), 760);
    assert_eq!(Stream::CableState.size(), 776);
    assert_eq!(Stream::JointEstimate.size(), 240);
    assert_eq!(Stream::Status.size(), 56);
}

#[test]
fn decode_refuses_bad_payloads() {
    let s = Status {
        seq: 1,
        ..bytemuck::Zeroable::zeroed()
    };
    let mut p = cdr_payload(&s);
    assert!(decode::<Status>(&p[..p.len() - 1]).is_err());
    assert!(decode::<JointTarget>(&p).is_err());
    p[1] = 0x00; // big-endian CDR
    let e = decode::<Status>(&p).unwrap_err().to_string();
    assert!(e.contains("little-endian"), "{e}");
    assert!(!e.contains('\n'));
}
