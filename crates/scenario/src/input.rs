//! What a process of a run is given: its command line and the text files it reads.

use crate::{check_rate, RealtimeRole, Scenario, ScenarioError};

/// The largest text file read as input (a scenario, parameters, a metadata file), bytes: far
/// more than any scenario needs, and a bound on what `/dev/zero` named as one costs.
pub const MAX_TEXT_FILE: u64 = 1 << 20;

/// Reads the text file at `path`, at most [`MAX_TEXT_FILE`] bytes of UTF-8; the one-line
/// reason it cannot be had otherwise (without the path, which the caller names).
pub fn read_text_file(path: &std::path::Path) -> Result<String, String> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err("it is a directory".into());
    }
    let mut bytes = Vec::new();
    file.take(MAX_TEXT_FILE + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > MAX_TEXT_FILE {
        return Err(format!(
            "it holds more than {MAX_TEXT_FILE} bytes, more than any text input needs"
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        format!(
            "it is not UTF-8 text (byte {} is not)",
            e.utf8_error().valid_up_to()
        )
    })
}

/// The scenario file and the control rate: what every command that plans or runs the mission
/// takes (`plan`, `launch`, and each process of a run).
#[derive(Debug, Clone, clap::Args)]
pub struct MissionArgs {
    /// Scenario (TOML: robot, tank, mission, limits, drives, …); the paper's oil-tank task when
    /// absent. Every process of a run reads the same file.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<std::path::PathBuf>,
    /// Control rate, Hz.
    #[arg(
        long,
        value_name = "HZ",
        default_value_t = 1000.0,
        allow_negative_numbers = true
    )]
    pub rate: f64,
}

impl Default for MissionArgs {
    /// The built-in scenario at 1 kHz.
    fn default() -> Self {
        Self {
            scenario: None,
            rate: 1000.0,
        }
    }
}

impl MissionArgs {
    /// The scenario these arguments name (validated), after checking the rate.
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        check_rate("--rate", self.rate).map_err(ScenarioError)?;
        match &self.scenario {
            None => Ok(Scenario::default()),
            Some(p) => {
                let text = read_text_file(p)
                    .map_err(|e| ScenarioError(format!("cannot read {}: {e}", p.display())))?;
                Scenario::from_toml_str(&text)
                    .map_err(|e| ScenarioError(format!("{}: {}", p.display(), e.0)))
            }
        }
    }
}

/// The command line every process of a run takes (`cablearm planner …`, `cablearm decoupler …`,
/// and the standalone binaries alike).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// The run to join: its id names the bus prefix, so runs never meet.
    #[arg(long, value_name = "ID")]
    pub run: String,
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Each stage waits for the one before it, as fast as possible: deterministic runs.
    #[arg(long)]
    pub lockstep: bool,
    /// Normal scheduling even where the scenario asks for real time (`[realtime]`).
    #[arg(long)]
    pub no_realtime: bool,
}

impl ProcessArgs {
    /// The `SCHED_FIFO` priority `role` should ask for in scenario `sc`: none in lockstep, with
    /// `--no-realtime`, or where `[realtime] enabled = false`.
    pub fn realtime_priority(&self, sc: &Scenario, role: RealtimeRole) -> Option<i32> {
        let rt = &sc.config.realtime;
        (rt.enabled && !self.lockstep && !self.no_realtime).then(|| rt.priority_of(role))
    }

    /// Whether a process of the control path should keep the processors out of their idle
    /// states (`[realtime] cpus_awake`): only where it runs in real time at all.
    pub fn cpus_awake(&self, sc: &Scenario) -> bool {
        let rt = &sc.config.realtime;
        rt.enabled && rt.cpus_awake && !self.lockstep && !self.no_realtime
    }

    /// The scenario these arguments name (validated), after checking the rate.
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        self.mission.load()
    }

    /// The control rate, Hz.
    pub fn rate(&self) -> f64 {
        self.mission.rate
    }
}
