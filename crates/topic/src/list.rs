//! `cablearm topic list`: the active runs, each stream with its sample type and who is on it.

use bus::{Bus, Stream, StreamPorts};
use serde::Serialize;

use crate::{out_line, TopicError};

/// The `topic list` command line.
#[derive(Debug, Clone, clap::Args)]
pub struct ListArgs {
    /// Only this run (every active run when absent).
    #[arg(long, value_name = "ID", value_parser = bus::runs::parse_run_id)]
    pub run: Option<String>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One stream of a run and who is on it, by node name.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamEntry {
    /// The topic, e.g. `/arm/joint_target`.
    pub topic: &'static str,
    /// The ros2msg type, e.g. `cablearm/msg/JointTarget`.
    pub schema: &'static str,
    /// Its publishers.
    pub publishers: Vec<String>,
    /// Its control-path readers, in the order a publish wakes them (first).
    pub control: Vec<String>,
    /// Its observers (monitors, the recorder, tools), in the order a publish wakes them, after
    /// the control path.
    pub observers: Vec<String>,
}

/// One active run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunEntry {
    /// The run id.
    pub run: String,
    /// Every stream, in pipeline order.
    pub streams: Vec<StreamEntry>,
}

/// The runs `run` names (it must be active), or every active one, with their streams.
pub fn runs(run: Option<&str>) -> Result<Vec<RunEntry>, TopicError> {
    let ids = match run {
        Some(r) => vec![bus::runs::attach_to(Some(r), false, |_| {})?.0],
        None => bus::runs::active_runs(),
    };
    ids.into_iter()
        .map(|id| {
            let bus = Bus::open(&id, "topic-list")?;
            let streams = Stream::ALL
                .into_iter()
                .map(|s| {
                    let StreamPorts {
                        publishers,
                        control,
                        observers,
                    } = bus.ports(s)?;
                    Ok(StreamEntry {
                        topic: s.topic(),
                        schema: s.schema_name(),
                        publishers,
                        control,
                        observers,
                    })
                })
                .collect::<Result<_, TopicError>>()?;
            Ok(RunEntry { run: id, streams })
        })
        .collect()
}

/// The runs as a table: a header line per run, then a line per stream.
pub fn table(runs: &[RunEntry]) -> String {
    if runs.is_empty() {
        return "no cablearm run is active".into();
    }
    let names = |v: &[String]| match v.is_empty() {
        true => "-".to_string(),
        false => v.join(", "),
    };
    let mut lines = Vec::new();
    for r in runs {
        lines.push(format!("run {}", r.run));
        let rows: Vec<[String; 5]> = r
            .streams
            .iter()
            .map(|s| {
                [
                    s.topic.into(),
                    s.schema.into(),
                    names(&s.publishers),
                    names(&s.control),
                    names(&s.observers),
                ]
            })
            .collect();
        let head = [
            "stream",
            "type",
            "publishers",
            "control readers",
            "observers",
        ]
        .map(String::from);
        let mut width = [0usize; 5];
        for row in std::iter::once(&head).chain(&rows) {
            for (w, cell) in width.iter_mut().zip(row) {
                *w = (*w).max(cell.chars().count());
            }
        }
        for row in std::iter::once(&head).chain(&rows) {
            let cells: Vec<String> = row
                .iter()
                .zip(width)
                .map(|(c, w)| format!("{c:<w$}"))
                .collect();
            lines.push(format!("  {}", cells.join("  ").trim_end()));
        }
    }
    lines.join("\n")
}

/// Runs `topic list`.
pub fn run(args: &ListArgs) -> Result<(), TopicError> {
    let runs = runs(args.run.as_deref())?;
    let text = match args.json {
        true => serde_json::json!({ "runs": runs }).to_string(),
        false => table(&runs),
    };
    out_line(&mut std::io::stdout().lock(), &text)?;
    Ok(())
}
