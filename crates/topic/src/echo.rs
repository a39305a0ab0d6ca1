//! `cablearm topic echo STREAM`: a stream's samples as they come, decoded by the stream's field
//! table, as YAML documents (each field's unit as a comment) or JSON lines (with a `units`
//! object); all of each sample or one field or element (`--field q`, `--field tip_z`).

use std::io::Write;
use std::ops::ControlFlow;

use bus::{Decoded, Elements, Field, Stream, Value};

use crate::attach::{ending, observe, Attach, Event};
use crate::{out_line, parse_stream, TopicError};

/// The `topic echo` command line.
#[derive(Debug, Clone, clap::Args)]
pub struct EchoArgs {
    /// The stream: its topic (`/arm/joint_estimate`) or short name (`joint_estimate`).
    #[arg(value_name = "STREAM")]
    pub stream: String,
    /// The run, waiting for it, and for how long.
    #[command(flatten)]
    pub attach: Attach,
    /// Print one sample and end.
    #[arg(long, conflicts_with = "count")]
    pub once: bool,
    /// End after N samples.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    pub count: Option<u64>,
    /// Print only this field (`q`) or one element of it (`q_Theta3`, `tip_z`, `dl_DeltaL14`).
    #[arg(long, value_name = "NAME")]
    pub field: Option<String>,
    /// Print JSON lines instead of YAML documents.
    #[arg(long)]
    pub json: bool,
}

/// What of each sample is printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// Every field, in declaration order.
    All,
    /// One field, all its elements.
    Field(&'static Field),
    /// One element of an array field.
    Element(&'static Field, usize),
}

impl Selection {
    /// The selection `--field name` makes on `stream`: a field's name, or an element's
    /// ([`Field::element_name`]); [`Selection::All`] for none.
    pub fn of(stream: Stream, name: Option<&str>) -> Result<Selection, TopicError> {
        let Some(name) = name else {
            return Ok(Selection::All);
        };
        for f in stream.fields() {
            if f.name == name {
                return Ok(Selection::Field(f));
            }
            if f.elements != Elements::One {
                if let Some(i) = (0..f.len()).find(|&i| f.element_name(i) == name) {
                    return Ok(Selection::Element(f, i));
                }
            }
        }
        Err(TopicError::UnknownField {
            stream,
            name: name.into(),
            fields: stream
                .fields()
                .iter()
                .map(|f| f.name)
                .collect::<Vec<_>>()
                .join(", "),
        })
    }

    /// The (name, field, elements) this selection prints.
    fn parts(self, stream: Stream) -> Vec<(String, &'static Field, Option<usize>)> {
        match self {
            Selection::All => stream
                .fields()
                .iter()
                .map(|f| (f.name.to_string(), f, None))
                .collect(),
            Selection::Field(f) => vec![(f.name.to_string(), f, None)],
            Selection::Element(f, i) => vec![(f.element_name(i), f, Some(i))],
        }
    }
}

/// One sample as a YAML document: `name: value` per field (arrays in flow style), each
/// field's unit as a comment, then `---`.
pub fn yaml(sample: &Decoded, sel: Selection) -> String {
    let bytes = sample.bytes();
    let mut doc = String::new();
    for (name, f, element) in sel.parts(sample.stream()) {
        let value = match (element, f.elements) {
            (Some(i), _) => yaml_value(f.get(bytes, i)),
            (None, Elements::One) => yaml_value(f.get(bytes, 0)),
            (None, _) => {
                let all: Vec<String> = (0..f.len()).map(|i| yaml_value(f.get(bytes, i))).collect();
                format!("[{}]", all.join(", "))
            }
        };
        doc.push_str(&format!("{name}: {value}"));
        if !f.unit.is_empty() {
            doc.push_str(&format!("  # {}", f.unit));
        }
        doc.push('\n');
    }
    doc.push_str("---");
    doc
}

fn yaml_value(v: Option<Value>) -> String {
    match v {
        None => "null".into(),
        Some(Value::U64(x)) => x.to_string(),
        Some(Value::U32(x)) => x.to_string(),
        Some(Value::I32(x)) => x.to_string(),
        Some(Value::F64(x)) if x.is_nan() => ".nan".into(),
        Some(Value::F64(x)) if x.is_infinite() => match x > 0.0 {
            true => ".inf".into(),
            false => "-.inf".into(),
        },
        // Debug keeps a float a float (`2.0`, `1e-7`) and round-trips it.
        Some(Value::F64(x)) => format!("{x:?}"),
        Some(Value::Time(t)) => format!("{{sec: {}, nanosec: {}}}", t.sec, t.nanosec),
    }
}

/// One sample as a JSON line: `topic`, the fields in declaration order (arrays as arrays,
/// times as `{"sec", "nanosec"}`, non-finite numbers as `null`), then `units`, the unit of each
/// field that has one.
pub fn json(sample: &Decoded, sel: Selection) -> String {
    let bytes = sample.bytes();
    let stream = sample.stream();
    let mut line = format!("{{\"topic\":{}", serde_json::json!(stream.topic()));
    let mut units = serde_json::Map::new();
    for (name, f, element) in sel.parts(stream) {
        let value = match (element, f.elements) {
            (Some(i), _) => json_value(f.get(bytes, i)),
            (None, Elements::One) => json_value(f.get(bytes, 0)),
            (None, _) => (0..f.len()).map(|i| json_value(f.get(bytes, i))).collect(),
        };
        line.push_str(&format!(",{}:{value}", serde_json::json!(name)));
        if !f.unit.is_empty() {
            units.insert(name, f.unit.into());
        }
    }
    line.push_str(&format!(
        ",\"units\":{}}}",
        serde_json::Value::Object(units)
    ));
    line
}

fn json_value(v: Option<Value>) -> serde_json::Value {
    match v {
        None => serde_json::Value::Null,
        Some(Value::U64(x)) => x.into(),
        Some(Value::U32(x)) => x.into(),
        Some(Value::I32(x)) => x.into(),
        // `null` for a non-finite number, as JSON has none.
        Some(Value::F64(x)) => x.into(),
        Some(Value::Time(t)) => serde_json::json!({"sec": t.sec, "nanosec": t.nanosec}),
    }
}

/// Runs `topic echo` until its end (see the crate docs); the ending on standard error.
pub fn run(args: &EchoArgs) -> Result<(), TopicError> {
    let stream = parse_stream(&args.stream)?;
    let sel = Selection::of(stream, args.field.as_deref())?;
    let limit = match args.once {
        true => Some(1),
        false => args.count,
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut printed = 0u64;
    let observed = observe(&args.attach, stream, "topic-echo", |event| {
        let sample = match event {
            Event::Attached(run, _) => {
                eprintln!("topic echo {stream}: attached to run {run}");
                return Ok(ControlFlow::Continue(()));
            }
            Event::Second { .. } => return Ok(ControlFlow::Continue(())),
            Event::Sample(sample, _) => sample,
        };
        let text = match args.json {
            true => json(&sample, sel),
            false => yaml(&sample, sel),
        };
        if !out_line(&mut out, &text)? {
            return Ok(ControlFlow::Break(()));
        }
        printed += 1;
        Ok(match limit.is_some_and(|n| printed >= n) {
            true => ControlFlow::Break(()),
            false => ControlFlow::Continue(()),
        })
    })?;
    let _ = out.flush();
    eprintln!("{}", ending("echo", stream, &observed));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{JointEstimate, Time};

    fn estimate() -> Decoded {
        let mut e: JointEstimate = bytemuck_zeroed();
        e.seq = 7;
        e.stamp_ns = 7_000_000;
        e.publish_time = Time {
            sec: 12,
            nanosec: 5,
        };
        e.q[2] = 0.25;
        e.q[19] = f64::NAN;
        e.tip = [2.0, -1e-7, 0.5];
        Decoded::JointEstimate(e)
    }

    fn bytemuck_zeroed() -> JointEstimate {
        match Decoded::zeroed(Stream::JointEstimate) {
            Decoded::JointEstimate(e) => e,
            _ => unreachable!(),
        }
    }

    #[test]
    fn a_yaml_document_names_every_field_with_its_unit() {
        let doc = yaml(&estimate(), Selection::All);
        let lines: Vec<&str> = doc.lines().collect();
        assert_eq!(lines[0], "seq: 7");
        assert_eq!(lines[1], "stamp_ns: 7000000  # ns");
        assert_eq!(lines[2], "publish_time: {sec: 12, nanosec: 5}");
        let q = lines.iter().find(|l| l.starts_with("q: [")).unwrap();
        assert!(q.starts_with("q: [0.0, 0.0, 0.25, 0.0,"), "{q}");
        assert!(q.ends_with(", .nan]  # rad"), "{q}");
        assert_eq!(q.matches(", ").count(), 19, "{q}");
        assert!(lines.contains(&"tip: [2.0, -1e-7, 0.5]  # m"), "{doc}");
        assert_eq!(lines.len(), Stream::JointEstimate.fields().len() + 1);
        assert_eq!(*lines.last().unwrap(), "---");
    }

    #[test]
    fn a_json_line_holds_the_values_in_order_and_the_units() {
        let line = json(&estimate(), Selection::All);
        let v: serde_json::Value = serde_json::from_str(&line).unwrap();
        assert_eq!(v["topic"], "/arm/joint_estimate");
        assert_eq!(v["seq"], 7);
        assert_eq!(v["publish_time"]["nanosec"], 5);
        assert_eq!(v["q"][2], 0.25);
        assert!(v["q"][19].is_null());
        assert_eq!(v["tip"][1], -1e-7);
        assert_eq!(v["units"]["q"], "rad");
        assert_eq!(v["units"]["stamp_ns"], "ns");
        assert!(v["units"].get("seq").is_none());
        // Declaration order: seq first, units last.
        assert!(line.find("\"seq\"").unwrap() < line.find("\"q\"").unwrap());
        assert!(line.find("\"q\"").unwrap() < line.find("\"units\"").unwrap());
    }

    #[test]
    fn a_field_or_one_element_can_be_chosen() {
        let s = Stream::JointEstimate;
        let e = estimate();
        let q = Selection::of(s, Some("q")).unwrap();
        assert_eq!(yaml(&e, q).lines().count(), 2);
        let tip_x = Selection::of(s, Some("tip_x")).unwrap();
        assert_eq!(yaml(&e, tip_x), "tip_x: 2.0  # m\n---");
        let theta3 = Selection::of(s, Some("q_Theta3")).unwrap();
        let v: serde_json::Value = serde_json::from_str(&json(&e, theta3)).unwrap();
        assert_eq!(v["q_Theta3"], 0.25);
        assert_eq!(v["units"]["q_Theta3"], "rad");
        let err = Selection::of(s, Some("qq")).unwrap_err();
        assert!(err.is_input());
        assert!(err
            .to_string()
            .contains("fields: seq, stamp_ns, publish_time, "));
    }
}
