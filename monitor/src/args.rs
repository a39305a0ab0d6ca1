//! The command-line flags of the monitor, shared by the `monitor` binary and any command that
//! embeds it (`#[command(flatten)]`).

use std::path::{Path, PathBuf};

use scenario::Scenario;

use crate::{Limits, MonitorError, MonitorOptions};

/// The monitor's flags.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {
    /// The run to attach to [default: the only active run]
    #[arg(long, value_name = "ID", value_parser = bus::runs::parse_run_id)]
    pub run: Option<String>,
    /// Wait for the run (the one named by --run, or without it any one) to become active,
    /// instead of refusing when it is not
    #[arg(long)]
    pub wait: bool,
    /// Record every stream to this MCAP file (created or overwritten)
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Print one JSON line of statistics per second on stdout instead of the full-screen view
    /// (also the output when stdout is not a terminal)
    #[arg(long)]
    pub headless: bool,
    /// Acknowledge every joint estimate on /arm/status, so a lockstep planner never outruns
    /// the recorder
    #[arg(long)]
    pub ack: bool,
    /// Announce on /arm/status once every stream is subscribed (implied by --ack), so a
    /// launcher starts the run only when its recorder misses nothing
    #[arg(long)]
    pub announce: bool,
    /// Add KEY=VALUE to the recording's "run" metadata (repeatable)
    #[arg(long = "meta", value_name = "KEY=VALUE", value_parser = key_value)]
    pub meta: Vec<(String, String)>,
    /// Add KEY with the contents of FILE to the recording's "run" metadata (repeatable), e.g.
    /// scenario=mission.toml
    #[arg(long = "meta-file", value_name = "KEY=FILE", value_parser = key_value)]
    pub meta_file: Vec<(String, String)>,
    /// The iceoryx2 node name of the monitor
    #[arg(long, value_name = "NAME", default_value = "monitor")]
    pub node_name: String,
    /// The run's scenario (TOML), for the joint limit and cable stroke the terminal view draws
    /// its bars against [default: the built-in scenario's, ±45° and ±60 mm]
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
    /// Read the streams under SCHED_FIFO at this priority (1 to 98), memory locked: what the
    /// launcher gives its recorder in a real-time run. Where not permitted, a warning and the
    /// normal priority.
    #[arg(long, value_name = "PRIORITY", value_parser = clap::value_parser!(i32).range(1..=98))]
    pub realtime: Option<i32>,
    /// With --realtime: read at the normal priority while every sample arrives within 2 ms of
    /// its publish time, and under SCHED_FIFO from a later one until 2 s pass without another
    /// (doubled, up to 64 s, while it keeps falling behind): what the launcher gives its
    /// recorder, so a reader that keeps up never preempts the other monitors
    #[arg(long, requires = "realtime")]
    pub when_late: bool,
    /// How the recording's chunks are compressed (`[recording] compression` in a launch)
    #[arg(long, value_enum, default_value_t = scenario::Compression::Lz4)]
    pub compression: scenario::Compression,
}

fn key_value(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.is_empty() => Ok((k.into(), v.into())),
        _ => Err(format!("{s:?} is not KEY=VALUE")),
    }
}

impl MonitorArgs {
    /// The options these flags ask for; reads the `--meta-file` files and the `--scenario`.
    pub fn options(&self) -> Result<MonitorOptions, MonitorError> {
        let mut metadata = self.meta.clone();
        for (key, file) in &self.meta_file {
            let text = scenario::read_text_file(file.as_ref()).map_err(|reason| {
                MonitorError::MetaFile {
                    key: key.clone(),
                    path: file.into(),
                    source: reason.into(),
                }
            })?;
            metadata.push((key.clone(), text));
        }
        let limits = match &self.scenario {
            Some(path) => scenario_limits(path)?,
            None => Limits::default(),
        };
        Ok(MonitorOptions {
            run: self.run.clone(),
            wait: self.wait,
            record: self.record.clone(),
            headless: self.headless,
            ack: self.ack,
            announce: self.announce || self.ack,
            metadata,
            node_name: self.node_name.clone(),
            limits,
            realtime: self.realtime,
            when_late: self.when_late,
            compression: self.compression,
            link: None,
        })
    }
}

/// The limits of the scenario in `path`.
fn scenario_limits(path: &Path) -> Result<Limits, MonitorError> {
    let err = |reason: String| MonitorError::Scenario {
        path: path.into(),
        source: reason.into(),
    };
    let text = scenario::read_text_file(path).map_err(|e| err(format!("cannot be read: {e}")))?;
    let sc = Scenario::from_toml_str(&text).map_err(|e| err(e.0))?;
    Ok(Limits::from_scenario(&sc))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        args: MonitorArgs,
    }

    #[test]
    fn flags_become_options() {
        let file = std::env::temp_dir().join(format!("monitor-args-{}.toml", std::process::id()));
        std::fs::write(&file, "[mission]\nrate = 1000\n").unwrap();
        let cli = Cli::try_parse_from([
            "monitor".into(),
            "--run".into(),
            "r1".into(),
            "--record".into(),
            "out.mcap".into(),
            "--headless".into(),
            "--ack".into(),
            "--meta".into(),
            "params=a=b".into(),
            "--meta-file".into(),
            format!("scenario={}", file.display()),
        ])
        .unwrap();
        let o = cli.args.options().unwrap();
        std::fs::remove_file(&file).unwrap();
        assert_eq!(o.run.as_deref(), Some("r1"));
        assert_eq!(o.record, Some(PathBuf::from("out.mcap")));
        assert!(o.headless && o.ack && o.announce, "--ack announces too");
        assert_eq!(o.node_name, "monitor");
        assert_eq!(
            o.metadata,
            [
                ("params".to_string(), "a=b".to_string()),
                (
                    "scenario".to_string(),
                    "[mission]\nrate = 1000\n".to_string()
                )
            ]
        );

        let o = Cli::try_parse_from(["monitor"])
            .unwrap()
            .args
            .options()
            .unwrap();
        assert_eq!(o.run, None);
        assert!(!o.headless && !o.ack && !o.announce && o.metadata.is_empty());
        let o = Cli::try_parse_from(["monitor", "--announce"])
            .unwrap()
            .args
            .options()
            .unwrap();
        assert!(o.announce && !o.ack);
        let o = Cli::try_parse_from(["monitor", "--realtime", "60", "--when-late"])
            .unwrap()
            .args
            .options()
            .unwrap();
        assert_eq!((o.realtime, o.when_late), (Some(60), true));
        let alone = Cli::try_parse_from(["monitor", "--when-late"]).unwrap_err();
        assert!(alone.to_string().contains("--realtime"), "{alone}");
        assert!(Cli::try_parse_from(["monitor", "--meta", "novalue"]).is_err());
        assert!(Cli::try_parse_from(["monitor", "--meta", "=v"]).is_err());
        let missing = Cli::try_parse_from(["monitor", "--meta-file", "k=/nonexistent/file"])
            .unwrap()
            .args
            .options()
            .unwrap_err()
            .to_string();
        assert!(
            missing.starts_with("cannot read --meta-file k=/nonexistent/file"),
            "{missing}"
        );
    }

    #[test]
    fn the_scenario_gives_the_limits_and_a_bad_one_is_an_input_error() {
        let dir = std::env::temp_dir();
        let good = dir.join(format!("monitor-args-{}-good.toml", std::process::id()));
        let bad = dir.join(format!("monitor-args-{}-bad.toml", std::process::id()));
        std::fs::write(
            &good,
            "[limits]\nmax_angle_deg = 30\ncable_stroke_mm = 50\n",
        )
        .unwrap();
        std::fs::write(&bad, "[limits]\nmax_angle_deg = -3\n").unwrap();
        let options = |file: &Path| {
            Cli::try_parse_from(["monitor".into(), "--scenario".into(), file.to_path_buf()])
                .map(|c| c.args.options())
                .unwrap()
        };
        let o = options(&good).unwrap();
        let bad_err = options(&bad).unwrap_err();
        let missing_err = options(&dir.join("monitor-args-none/x.toml")).unwrap_err();
        std::fs::remove_file(&good).unwrap();
        std::fs::remove_file(&bad).unwrap();

        assert!((o.limits.joint_rad - 30f64.to_radians()).abs() < 1e-15);
        assert!((o.limits.cable_m - 0.050).abs() < 1e-15);
        let default = Cli::try_parse_from(["monitor"])
            .unwrap()
            .args
            .options()
            .unwrap();
        assert_eq!(default.limits, Limits::default());

        let msg = bus::one_line(&bad_err);
        assert!(bad_err.is_input(), "{msg}");
        assert!(
            msg.starts_with(&format!("--scenario {}: ", bad.display()))
                && msg.contains("limits.max_angle_deg")
                && !msg.contains('\n'),
            "{msg}"
        );
        let msg = bus::one_line(&missing_err);
        assert!(missing_err.is_input(), "{msg}");
        assert!(
            msg.contains("x.toml: cannot be read: ") && !msg.contains('\n'),
            "{msg}"
        );
    }
}
