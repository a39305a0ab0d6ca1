//! The scenario of a run, shared by every process: robot, tank, mission, limits and drives, from
//! TOML (millimetres, degrees, seconds) with built-in defaults: the paper's oil-tank task needs no
//! file.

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
    /// The cable drives.
    pub drives: DriveConfig,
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
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            min_clearance_mm: 5.0,
            max_tip_error_mm: 0.1,
            max_angle_deg: 45.0,
            cable_stroke_mm: 60.0,
        }
    }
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
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ScenarioError(format!(
                    "`{key}` = {v} must be a positive number"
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
}

impl ProcessArgs {
    /// The scenario these arguments name (validated), and the checked rate.
    pub fn load(&self) -> Result<Scenario, ScenarioError> {
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return Err(ScenarioError(format!(
                "--rate must be a positive number of Hz, got {}",
                self.rate
            )));
        }
        match &self.scenario {
            None => Ok(Scenario::default()),
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .map_err(|e| ScenarioError(format!("cannot read {}: {e}", p.display())))?;
                Scenario::from_toml_str(&text)
                    .map_err(|e| ScenarioError(format!("{}: {}", p.display(), e.0)))
            }
        }
    }
}
