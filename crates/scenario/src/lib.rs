//! The scenario of a run, shared by every process: robot, tank, mission, limits, drives, the
//! controller, and what the simulated drives really are, from TOML (millimetres, degrees,
//! seconds) with built-in defaults: the paper's oil-tank task needs no file.

use kinematics::params::toml_error_line;
use kinematics::scene::{Tank, TankConfig};
use kinematics::{RobotConfig, RobotParams};
use serde::{Deserialize, Serialize};

/// A whole scenario as written in TOML. Every table and key is optional; unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioConfig {
    /// The robot (see `kinematics::RobotConfig`).
    pub robot: RobotConfig,
    /// The oil tank.
    pub tank: TankConfig,
    /// The tip's path.
    pub mission: MissionConfig,
    /// What the plan must hold at every instant.
    pub limits: LimitsConfig,
    /// The cable drives, as their data sheet gives them: what the controller assumes.
    pub drives: DriveConfig,
    /// The controller that streams the plan's cables to the drives.
    pub control: ControlConfig,
    /// What the simulated drives really are, where they differ from `drives`, and the faults
    /// the simulation injects.
    pub plant: PlantConfig,
    /// Real-time scheduling of the control path and the recorder (real-time runs only).
    pub realtime: RealtimeConfig,
}

/// Real-time scheduling (`[realtime]`): in a real-time run the drives, the decoupler, the
/// planner and the recorder's reader run under `SCHED_FIFO` with their memory locked, so
/// other work on the machine (a build, a busy process at normal priority) cannot hold them off
/// the processor. Where the system does not permit it, each process says so once and runs on
/// at the normal priority. Lockstep runs never use it: they run flat out, and under
/// `SCHED_FIFO` would starve the rest of the machine for the whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// Ask for real-time scheduling (`cablearm launch --no-realtime` overrides it).
    pub enabled: bool,
    /// The drives' `SCHED_FIFO` priority; the decoupler runs 5 below it, the planner 10 below,
    /// the recorder's reader 20 below (see [`RealtimeRole`]), so the stage nearest the motors
    /// wins. 21 to 98.
    pub priority: i32,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            priority: 80,
        }
    }
}

/// A thread that runs under real-time scheduling, by how near the motors it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RealtimeRole {
    /// The drives' step loop.
    Drives,
    /// The decoupler's loop.
    Decoupler,
    /// The planner's tick loop.
    Planner,
    /// The recorder's reading thread (not its file writer).
    Recorder,
}

impl RealtimeConfig {
    /// Lowest accepted [`RealtimeConfig::priority`]: the recorder runs 20 below it, at 1 or more.
    pub const MIN_PRIORITY: i32 = 21;
    /// Highest accepted [`RealtimeConfig::priority`]: 99 is the kernel's own.
    pub const MAX_PRIORITY: i32 = 98;

    /// The `SCHED_FIFO` priority of `role`.
    pub fn priority_of(&self, role: RealtimeRole) -> i32 {
        self.priority
            - match role {
                RealtimeRole::Drives => 0,
                RealtimeRole::Decoupler => 5,
                RealtimeRole::Planner => 10,
                RealtimeRole::Recorder => 20,
            }
    }

    /// Refuses a priority outside [`Self::MIN_PRIORITY`]..=[`Self::MAX_PRIORITY`], naming the key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if !(Self::MIN_PRIORITY..=Self::MAX_PRIORITY).contains(&self.priority) {
            return Err(ScenarioError(format!(
                "`realtime.priority` = {} must be a whole number from {} to {}",
                self.priority,
                Self::MIN_PRIORITY,
                Self::MAX_PRIORITY
            )));
        }
        Ok(())
    }
}

/// The mission: by default the paper's (approach, insert, go to the circle of P, once around,
/// back to the axis, withdraw), built from the tank; `segments` replaces it with a path of its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MissionConfig {
    /// The first move leaves the straight arm sideways along an arc of this radius, mm ...
    pub lift_off_radius_mm: f64,
    /// ... turning by this angle, deg.
    pub lift_off_deg: f64,
    /// Where the insertion starts: this far before the near wall, on the tank axis, mm.
    pub approach_standoff_mm: f64,
    /// The approach ends this much farther back along the axis, so the tip comes in from outside
    /// the tank's shadow and then lines up with the axis, mm.
    pub line_up_mm: f64,
    /// Where the circle lies: this far before the far wall, mm.
    pub circle_standoff_mm: f64,
    /// Radius of the circle the tip traces around the axis, mm.
    pub circle_radius_mm: f64,
    /// Durations of the default mission's eight segments, s.
    pub lift_off_s: f64,
    pub approach_s: f64,
    pub line_up_s: f64,
    pub insert_s: f64,
    pub to_circle_s: f64,
    pub circle_s: f64,
    pub from_circle_s: f64,
    pub withdraw_s: f64,
    /// A path of one's own: the tip starts where the straight arm puts it and runs these in order.
    pub segments: Vec<SegmentConfig>,
}

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            lift_off_radius_mm: 800.0,
            lift_off_deg: 15.0,
            approach_standoff_mm: 100.0,
            line_up_mm: 250.0,
            circle_standoff_mm: 50.0,
            circle_radius_mm: 30.0,
            lift_off_s: 3.0,
            approach_s: 11.0,
            line_up_s: 6.0,
            insert_s: 15.0,
            to_circle_s: 5.0,
            circle_s: 20.0,
            from_circle_s: 5.0,
            withdraw_s: 15.0,
            segments: Vec::new(),
        }
    }
}

/// One segment of a path of one's own. Each starts where the previous one ended, at rest, and
/// runs with quintic time scaling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SegmentConfig {
    /// A straight line to `to_mm`.
    Line { to_mm: [f64; 3], duration_s: f64 },
    /// An arc through `via_mm` to `to_mm`.
    Arc {
        via_mm: [f64; 3],
        to_mm: [f64; 3],
        duration_s: f64,
    },
    /// One full turn around `centre_mm`, about `normal` (right-hand rule), back to the start.
    Circle {
        centre_mm: [f64; 3],
        normal: [f64; 3],
        duration_s: f64,
    },
}

/// What the plan must hold at every instant, between control ticks too.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Least body clearance to every tank surface, mm.
    pub min_clearance_mm: f64,
    /// Largest distance of the tip from its reference, mm.
    pub max_tip_error_mm: f64,
    /// Largest joint angle, deg (at most the robot's joint limit).
    pub max_angle_deg: f64,
    /// The cable drives' stroke: every cable change within ±this, mm.
    pub cable_stroke_mm: f64,
    /// Live: the measured tip farther than this from the plan at the same mission time stops
    /// the arm, mm.
    pub max_tracking_error_mm: f64,
    /// Live: a measured cable farther than this from the plan's stops the arm (a stuck,
    /// slipped or failing axis), mm.
    pub max_cable_error_mm: f64,
    /// Live: the plan run out under the drives by this much (the targets silent), or, in real
    /// time, the cable states silent this long, stops the arm, ms.
    pub stale_ms: f64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            min_clearance_mm: 5.0,
            max_tip_error_mm: 0.1,
            max_angle_deg: 45.0,
            cable_stroke_mm: 60.0,
            max_tracking_error_mm: 1.0,
            max_cable_error_mm: 0.05,
            stale_ms: 100.0,
        }
    }
}

/// The controller between the plan and the drives (`[control]`): the plan's cables and rates
/// are fed forward, and an integral of the measured cables' error is added.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Feedback on the measured cables; without it the plan goes out as it is.
    pub feedback: bool,
    /// Gain of the measured error in the command (1; the drives' own position loop is the
    /// proportional part already).
    pub proportional_gain: f64,
    /// Gain of the error's integral, 1/s: the loop's bandwidth in rad/s.
    pub integral_gain_per_s: f64,
    /// Anti-windup: the integral's correction stays within ±this, mm.
    pub integral_limit_mm: f64,
    /// Share of the drives' speed and acceleration the plan may not use: kept for the
    /// feedback. The planner refuses a plan beyond the rest.
    pub headroom: f64,
    /// Time constant of the filter that reads each cable from its encoder and its measured
    /// rate together, ms (0: the encoder's reading as it is).
    pub cable_filter_ms: f64,
    /// Real time: each target goes out this long before its mission time, and the drives hold
    /// the plan until its time comes, so a planner or decoupler held off the processor for less
    /// than this changes nothing at the drives, ms. The feedback's correction is not delayed.
    pub lead_ms: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            feedback: true,
            proportional_gain: 0.0,
            integral_gain_per_s: 150.0,
            integral_limit_mm: 2.0,
            headroom: 0.1,
            cable_filter_ms: 10.0,
            lead_ms: 50.0,
        }
    }
}

/// What the simulated drives really are (`[plant]`); every key left out is as `[drives]` says.
/// The controller never reads this table: it is how a model mismatch is tested.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// First-order lag of the axes, ms.
    pub tau_ms: Option<f64>,
    /// Speed limit, mm/s.
    pub max_speed_mm_s: Option<f64>,
    /// Acceleration limit, mm/s².
    pub max_accel_mm_s2: Option<f64>,
    /// Encoder resolution, µm.
    pub encoder_um: Option<f64>,
    /// Standard deviation of the encoder noise, µm.
    pub noise_um: Option<f64>,
    /// Seed of the noise.
    pub seed: Option<u64>,
    /// Gain error of the actuators, %: the axis moves this much more than commanded (less when
    /// negative), and its encoder reads the true position. One number for every axis, or 30,
    /// ΔL1 first.
    pub gain_error_pct: Option<GainError>,
    /// Drive faults to inject, each at a mission time.
    pub faults: Vec<InjectedFault>,
}

/// A gain error for every axis alike, or one per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum GainError {
    /// The same error on every axis, %.
    All(f64),
    /// One error per axis, ΔL1 … ΔL30, %.
    PerAxis(Vec<f64>),
}

/// A drive fault the simulation injects (`[[plant.faults]]`), from mission time `at_s` on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InjectedFault {
    /// The axis of cable `cable` (1…30) sticks: it no longer moves.
    Stick { cable: u32, at_s: f64 },
    /// Cable `cable` slips on its drum by `slip_mm` (positive = longer).
    Slip { cable: u32, at_s: f64, slip_mm: f64 },
    /// The axis of cable `cable` turns slow: its lag is multiplied by `factor`.
    Slow { cable: u32, at_s: f64, factor: f64 },
}

impl InjectedFault {
    /// The cable it acts on (1…30).
    pub fn cable(&self) -> u32 {
        match self {
            InjectedFault::Stick { cable, .. }
            | InjectedFault::Slip { cable, .. }
            | InjectedFault::Slow { cable, .. } => *cable,
        }
    }

    /// When it starts, s of mission time.
    pub fn at_s(&self) -> f64 {
        match self {
            InjectedFault::Stick { at_s, .. }
            | InjectedFault::Slip { at_s, .. }
            | InjectedFault::Slow { at_s, .. } => *at_s,
        }
    }
}

impl PlantConfig {
    /// The drives as they really are: `drives` with this table's values where it gives them.
    pub fn apply(&self, drives: &DriveConfig) -> DriveConfig {
        DriveConfig {
            tau_ms: self.tau_ms.unwrap_or(drives.tau_ms),
            max_speed_mm_s: self.max_speed_mm_s.unwrap_or(drives.max_speed_mm_s),
            max_accel_mm_s2: self.max_accel_mm_s2.unwrap_or(drives.max_accel_mm_s2),
            encoder_um: self.encoder_um.unwrap_or(drives.encoder_um),
            noise_um: self.noise_um.unwrap_or(drives.noise_um),
            seed: self.seed.unwrap_or(drives.seed),
            ..drives.clone()
        }
    }

    /// The gain error of each axis as a factor (0.02 for 2 %), ΔL1 first.
    pub fn gains(&self) -> [f64; 30] {
        match &self.gain_error_pct {
            None => [0.0; 30],
            Some(GainError::All(g)) => [g * 1e-2; 30],
            Some(GainError::PerAxis(v)) => {
                std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0) * 1e-2)
            }
        }
    }

    /// Refuses what no drive can be, naming the key.
    pub fn validate(&self, drives: &DriveConfig) -> Result<(), ScenarioError> {
        self.apply(drives).validate().map_err(|e| {
            ScenarioError(format!(
                "plant: {}",
                e.to_string().trim_start_matches("drives: ")
            ))
        })?;
        match &self.gain_error_pct {
            Some(GainError::PerAxis(v)) if v.len() != 30 => {
                return Err(ScenarioError(format!(
                    "`plant.gain_error_pct` has {} values, not 1 or 30",
                    v.len()
                )))
            }
            _ => {}
        }
        if let Some(g) = self
            .gains()
            .iter()
            .find(|g| !(g.is_finite() && g.abs() < 0.5))
        {
            return Err(ScenarioError(format!(
                "`plant.gain_error_pct` = {} must be a number within ±50",
                g * 1e2
            )));
        }
        for (i, f) in self.faults.iter().enumerate() {
            let key = |k: &str| format!("`plant.faults[{i}].{k}`");
            if !(1..=30).contains(&f.cable()) {
                return Err(ScenarioError(format!(
                    "{} = {} must name a cable, 1 to 30",
                    key("cable"),
                    f.cable()
                )));
            }
            if !(f.at_s().is_finite() && f.at_s() >= 0.0) {
                return Err(ScenarioError(format!(
                    "{} = {} must be zero or a positive number",
                    key("at_s"),
                    f.at_s()
                )));
            }
            match f {
                InjectedFault::Slip { slip_mm, .. } if !slip_mm.is_finite() => {
                    return Err(ScenarioError(format!(
                        "{} = {slip_mm} must be a finite number",
                        key("slip_mm")
                    )))
                }
                InjectedFault::Slow { factor, .. } if !(factor.is_finite() && *factor >= 1.0) => {
                    return Err(ScenarioError(format!(
                        "{} = {factor} must be a number of at least 1",
                        key("factor")
                    )))
                }
                _ => {}
            }
        }
        Ok(())
    }
}

impl ControlConfig {
    /// Refuses gains no controller can run with, naming the key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        for (key, v, lo, hi) in [
            (
                "control.proportional_gain",
                self.proportional_gain,
                0.0,
                10.0,
            ),
            (
                "control.integral_gain_per_s",
                self.integral_gain_per_s,
                0.0,
                1000.0,
            ),
            (
                "control.integral_limit_mm",
                self.integral_limit_mm,
                0.0,
                60.0,
            ),
            ("control.headroom", self.headroom, 0.0, 0.9),
            ("control.cable_filter_ms", self.cable_filter_ms, 0.0, 1000.0),
            ("control.lead_ms", self.lead_ms, 0.0, 100.0),
        ] {
            if !(v.is_finite() && (lo..=hi).contains(&v)) {
                return Err(ScenarioError(format!(
                    "`{key}` = {v} must be a number from {lo} to {hi}"
                )));
            }
        }
        Ok(())
    }
}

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

/// The control rates a run may have, Hz: from a step a second to the 10 kHz past which no
/// drive bus streams positions.
pub const RATE_RANGE_HZ: (f64, f64) = (1.0, 10_000.0);

/// The most ticks a mission may have at its rate: a plan is held whole (about 360 B a tick, so
/// 360 MB at this limit), and it is 1000 s at 1 kHz.
pub const MAX_TICKS: u64 = 1_000_000;

/// The longest a mission segment may last, s.
pub const MAX_SEGMENT_S: f64 = 3600.0;

/// Checks a control rate given as `flag`: a finite number of Hz within [`RATE_RANGE_HZ`] whose
/// period is a whole number of nanoseconds, so every tick's stamp is exact. The error is one
/// line naming `flag`.
pub fn check_rate(flag: &str, rate_hz: f64) -> Result<(), String> {
    let (lo, hi) = RATE_RANGE_HZ;
    if !(rate_hz.is_finite() && (lo..=hi).contains(&rate_hz)) {
        return Err(format!(
            "{flag} {rate_hz}: the control rate must be a number of Hz from {lo} to {hi}"
        ));
    }
    let period_ns = 1e9 / rate_hz;
    if (period_ns - period_ns.round()).abs() > 1e-6 {
        return Err(format!(
            "{flag} {rate_hz}: its period, {period_ns:.3} ns, is not a whole number of \
             nanoseconds (the stamps are); take a rate that divides a second evenly, e.g. 1000, \
             500 or 250"
        ));
    }
    Ok(())
}

/// The mission time of control tick `k` at `rate_hz`, ns (the stamp every stream carries).
pub fn tick_stamp_ns(k: u64, rate_hz: f64) -> u64 {
    (k as f64 * 1e9 / rate_hz).round() as u64
}

/// The control tick nearest to mission time `stamp_ns` at `rate_hz`.
pub fn stamp_tick(stamp_ns: u64, rate_hz: f64) -> u64 {
    (stamp_ns as f64 * rate_hz / 1e9).round() as u64
}

/// The drives as written in a TOML file (`[drives]`), in the units of their data sheets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveConfig {
    /// First-order lag time constant, ms.
    pub tau_ms: f64,
    /// Speed limit, mm/s.
    pub max_speed_mm_s: f64,
    /// Acceleration limit, mm/s².
    pub max_accel_mm_s2: f64,
    /// Stroke: every axis within ±this, mm.
    pub stroke_mm: f64,
    /// Encoder resolution, µm.
    pub encoder_um: f64,
    /// Standard deviation of the encoder noise, µm (0: off).
    pub noise_um: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Cable stiffness, N/mm.
    pub stiffness_n_per_mm: f64,
    /// Tension with the cable at its nominal length, N.
    pub pretension_n: f64,
    /// Tension below which a cable is reported slack, N.
    pub slack_alarm_n: f64,
    /// No fresh command for this long: hold position and report, ms.
    pub watchdog_ms: f64,
    /// Real time: how long after a cable command is published the drives take it and step,
    /// ms. The drives keep their clock locked to this phase of the commands (as drives on a
    /// distributed clock are shifted against the controller's cycle), so a cable state answers
    /// its command after this fixed delay. Below the control period.
    pub sync_shift_ms: f64,
}

impl DriveConfig {
    /// Refuses impossible values, naming the key.
    pub fn validate(&self) -> Result<(), DriveConfigError> {
        let c = self;
        let positive = [
            ("tau_ms", c.tau_ms),
            ("max_speed_mm_s", c.max_speed_mm_s),
            ("max_accel_mm_s2", c.max_accel_mm_s2),
            ("stroke_mm", c.stroke_mm),
            ("encoder_um", c.encoder_um),
            ("stiffness_n_per_mm", c.stiffness_n_per_mm),
            ("pretension_n", c.pretension_n),
            ("watchdog_ms", c.watchdog_ms),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(DriveConfigError {
                    key,
                    value,
                    why: "must be a positive number",
                });
            }
        }
        for (key, value) in [
            ("noise_um", c.noise_um),
            ("slack_alarm_n", c.slack_alarm_n),
            ("sync_shift_ms", c.sync_shift_ms),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(DriveConfigError {
                    key,
                    value,
                    why: "must be zero or a positive number",
                });
            }
        }
        if c.slack_alarm_n >= c.pretension_n {
            return Err(DriveConfigError {
                key: "slack_alarm_n",
                value: c.slack_alarm_n,
                why: "must be below `pretension_n`",
            });
        }
        Ok(())
    }
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            tau_ms: 10.0,
            max_speed_mm_s: 20.0,
            max_accel_mm_s2: 100.0,
            stroke_mm: 60.0,
            encoder_um: 1.0,
            noise_um: 0.0,
            seed: 0,
            stiffness_n_per_mm: 20.0,
            pretension_n: 30.0,
            slack_alarm_n: 5.0,
            watchdog_ms: 50.0,
            sync_shift_ms: 0.4,
        }
    }
}

/// Why a drive configuration was refused. One line, naming the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("drives: `{key}` = {value} {why}")]
pub struct DriveConfigError {
    pub key: &'static str,
    pub value: f64,
    pub why: &'static str,
}

/// Why a scenario was refused. One line, naming the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scenario: {0}")]
pub struct ScenarioError(pub String);

/// A validated scenario in SI units.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub config: ScenarioConfig,
    pub robot: RobotParams,
    pub tank: Tank,
}

impl Scenario {
    /// Parses and validates a TOML scenario.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let config: ScenarioConfig =
            toml::from_str(text).map_err(|e| ScenarioError(toml_error_line(text, &e)))?;
        Self::new(config)
    }

    /// Validates a configuration.
    pub fn new(config: ScenarioConfig) -> Result<Self, ScenarioError> {
        let robot =
            RobotParams::new(config.robot.clone()).map_err(|e| ScenarioError(e.to_string()))?;
        let tank = Tank::new(config.tank.clone()).map_err(|e| ScenarioError(e.to_string()))?;
        config
            .drives
            .validate()
            .map_err(|e| ScenarioError(e.to_string()))?;
        config.plant.validate(&config.drives)?;
        config.control.validate()?;
        config.realtime.validate()?;
        let m = &config.mission;
        let positive = [
            ("mission.approach_standoff_mm", m.approach_standoff_mm),
            ("mission.circle_standoff_mm", m.circle_standoff_mm),
            ("mission.circle_radius_mm", m.circle_radius_mm),
            ("mission.line_up_mm", m.line_up_mm),
            ("mission.lift_off_radius_mm", m.lift_off_radius_mm),
            ("mission.lift_off_deg", m.lift_off_deg),
            ("mission.lift_off_s", m.lift_off_s),
            ("mission.approach_s", m.approach_s),
            ("mission.line_up_s", m.line_up_s),
            ("mission.insert_s", m.insert_s),
            ("mission.to_circle_s", m.to_circle_s),
            ("mission.circle_s", m.circle_s),
            ("mission.from_circle_s", m.from_circle_s),
            ("mission.withdraw_s", m.withdraw_s),
            ("limits.min_clearance_mm", config.limits.min_clearance_mm),
            ("limits.max_tip_error_mm", config.limits.max_tip_error_mm),
            ("limits.max_angle_deg", config.limits.max_angle_deg),
            ("limits.cable_stroke_mm", config.limits.cable_stroke_mm),
            (
                "limits.max_tracking_error_mm",
                config.limits.max_tracking_error_mm,
            ),
            (
                "limits.max_cable_error_mm",
                config.limits.max_cable_error_mm,
            ),
            ("limits.stale_ms", config.limits.stale_ms),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ScenarioError(format!(
                    "`{key}` = {v} must be a positive number"
                )));
            }
            if key.ends_with("_s") && v > MAX_SEGMENT_S {
                return Err(ScenarioError(format!(
                    "`{key}` = {v} s is longer than the {MAX_SEGMENT_S} s a mission segment may last"
                )));
            }
        }
        let depth = config.tank.far_wall_x_mm - config.tank.near_wall_x_mm;
        if m.circle_standoff_mm >= depth {
            return Err(ScenarioError(format!(
                "`mission.circle_standoff_mm` = {} puts the circle outside the tank (depth {depth} mm)",
                m.circle_standoff_mm
            )));
        }
        if m.circle_radius_mm >= config.tank.radius_mm {
            return Err(ScenarioError(format!(
                "`mission.circle_radius_mm` = {} is not inside the tank (radius {} mm)",
                m.circle_radius_mm, config.tank.radius_mm
            )));
        }
        if config.limits.max_angle_deg > config.robot.joint_limit_deg {
            return Err(ScenarioError(format!(
                "`limits.max_angle_deg` = {} is beyond the robot's `joint_limit_deg` = {}",
                config.limits.max_angle_deg, config.robot.joint_limit_deg
            )));
        }
        for (i, s) in m.segments.iter().enumerate() {
            let (d, points): (f64, Vec<&[f64; 3]>) = match s {
                SegmentConfig::Line { to_mm, duration_s } => (*duration_s, vec![to_mm]),
                SegmentConfig::Arc {
                    via_mm,
                    to_mm,
                    duration_s,
                } => (*duration_s, vec![via_mm, to_mm]),
                SegmentConfig::Circle {
                    centre_mm,
                    normal,
                    duration_s,
                } => (*duration_s, vec![centre_mm, normal]),
            };
            if !(d.is_finite() && d > 0.0) {
                return Err(ScenarioError(format!(
                    "`mission.segments[{i}].duration_s` = {d} must be a positive number"
                )));
            }
            if d > MAX_SEGMENT_S {
                return Err(ScenarioError(format!(
                    "`mission.segments[{i}].duration_s` = {d} s is longer than the \
                     {MAX_SEGMENT_S} s a mission segment may last"
                )));
            }
            if points.iter().any(|p| p.iter().any(|v| !v.is_finite())) {
                return Err(ScenarioError(format!(
                    "`mission.segments[{i}]` has a coordinate that is not a finite number"
                )));
            }
        }
        Ok(Self {
            config,
            robot,
            tank,
        })
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self::new(ScenarioConfig::default()).expect("the default scenario is valid")
    }
}

/// The command line every process of a run takes (`cablearm planner …`, `cablearm decoupler …`,
/// and the standalone binaries alike).
#[derive(Debug, Clone, clap::Args)]
pub struct ProcessArgs {
    /// The run to join: its id names the bus prefix, so runs never meet.
    #[arg(long, value_name = "ID")]
    pub run: String,
    /// Scenario (TOML); the built-in oil-tank task when absent. Every process of a run reads the
    /// same file.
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

    /// The scenario these arguments name (validated), and the checked rate.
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

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(text: &str) -> String {
        Scenario::from_toml_str(text).unwrap_err().to_string()
    }

    #[test]
    fn the_plant_is_the_data_sheet_unless_it_says_otherwise() {
        let sc = Scenario::from_toml_str(
            "[plant]\ntau_ms = 15\ngain_error_pct = 2\n[[plant.faults]]\nkind = \"stick\"\ncable = 14\nat_s = 25\n",
        )
        .unwrap();
        let real = sc.config.plant.apply(&sc.config.drives);
        assert_eq!(real.tau_ms, 15.0);
        assert_eq!(real.max_speed_mm_s, sc.config.drives.max_speed_mm_s);
        assert_eq!(sc.config.plant.gains(), [0.02; 30]);
        assert_eq!(
            sc.config.plant.faults,
            vec![InjectedFault::Stick {
                cable: 14,
                at_s: 25.0
            }]
        );
        // One gain per axis.
        let per: Vec<String> = (0..30).map(|i| format!("{}", i as f64 * 0.1)).collect();
        let sc =
            Scenario::from_toml_str(&format!("[plant]\ngain_error_pct = [{}]\n", per.join(",")))
                .unwrap();
        assert!((sc.config.plant.gains()[29] - 0.029).abs() < 1e-15);
        // The default: no plant of its own, feedback on.
        let sc = Scenario::default();
        assert_eq!(sc.config.plant.apply(&sc.config.drives), sc.config.drives);
        assert!(sc.config.control.feedback);
    }

    #[test]
    fn bad_plants_faults_controls_and_limits_are_refused_naming_the_key() {
        for (text, key) in [
            ("[plant]\ntau_ms = 0\n", "tau_ms"),
            ("[plant]\ngain_error_pct = [1, 2]\n", "gain_error_pct"),
            ("[plant]\ngain_error_pct = 80\n", "gain_error_pct"),
            (
                "[[plant.faults]]\nkind = \"stick\"\ncable = 31\nat_s = 1\n",
                "plant.faults[0].cable",
            ),
            (
                "[[plant.faults]]\nkind = \"slow\"\ncable = 3\nat_s = 1\nfactor = 0.5\n",
                "plant.faults[0].factor",
            ),
            (
                "[[plant.faults]]\nkind = \"slip\"\ncable = 3\nat_s = -1\nslip_mm = 1\n",
                "plant.faults[0].at_s",
            ),
            (
                "[[plant.faults]]\nkind = \"melt\"\ncable = 3\nat_s = 1\n",
                "melt",
            ),
            (
                "[control]\nintegral_gain_per_s = -1\n",
                "integral_gain_per_s",
            ),
            ("[control]\nlead_ms = 500\n", "lead_ms"),
            ("[control]\nheadroom = 1\n", "headroom"),
            ("[limits]\nmax_cable_error_mm = 0\n", "max_cable_error_mm"),
            ("[limits]\nstale_ms = nan\n", "stale_ms"),
        ] {
            let e = refused(text);
            assert!(e.contains(key), "{text}: {e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }

    #[test]
    fn ticks_and_stamps_convert_both_ways() {
        for rate in [1000.0, 500.0, 333.0, 4000.0] {
            for k in [0u64, 1, 7, 80_000, 1_234_567] {
                assert_eq!(
                    stamp_tick(tick_stamp_ns(k, rate), rate),
                    k,
                    "{rate} Hz, tick {k}"
                );
            }
        }
        assert_eq!(tick_stamp_ns(80_000, 1000.0), 80_000_000_000);
    }
}
