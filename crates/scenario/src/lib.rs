//! The scenario of a run, shared by every process: robot, tank, mission, limits, drives, the
//! controller, and what the simulated drives really are, from TOML (millimetres, degrees,
//! seconds) with built-in defaults: the paper's oil-tank task needs no file.

mod config;
mod control;
mod drives;
mod input;
mod plant;
mod realtime;
mod time;

use kinematics::params::toml_error_line;
use kinematics::scene::Tank;
use kinematics::RobotParams;

pub use config::{LimitsConfig, MissionConfig, ScenarioConfig, SegmentConfig};
pub use control::ControlConfig;
pub use drives::{DriveConfig, DriveConfigError};
pub use input::{read_text_file, ProcessArgs, MAX_TEXT_FILE};
pub use plant::{GainError, InjectedFault, PlantConfig};
pub use realtime::{RealtimeConfig, RealtimeRole};
pub use time::{check_rate, stamp_tick, tick_stamp_ns, MAX_SEGMENT_S, MAX_TICKS, RATE_RANGE_HZ};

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
