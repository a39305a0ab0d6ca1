//! The scenario of a run, shared by every process: robot, tank, mission, limits, drives, the
//! controller, and what the simulated drives really are, from TOML (millimetres, degrees,
//! seconds) with built-in defaults: the paper's oil-tank task needs no file.

mod bridge;
mod config;
mod control;
mod drives;
mod input;
mod plant;
mod realtime;
mod recording;
mod time;
mod validate;

use kinematics::params::toml_error_line;
use kinematics::scene::Tank;
use kinematics::RobotParams;

pub use bridge::BridgeConfig;
pub use config::{LimitsConfig, MissionConfig, ScenarioConfig, SegmentConfig};
pub use control::ControlConfig;
pub use drives::{DriveConfig, DriveConfigError};
pub use input::{read_text_file, MissionArgs, ProcessArgs, MAX_TEXT_FILE};
pub use plant::{GainError, InjectedFault, PlantConfig};
pub use realtime::{RealtimeConfig, RealtimeRole};
pub use recording::{Compression, RecordingConfig};
pub use time::{
    check_rate, parse_duration_s, parse_offset_s, stamp_tick, tick_stamp_ns, MAX_SEGMENT_S,
    MAX_TICKS, RATE_RANGE_HZ,
};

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

    /// Validates a configuration: the robot, the tank and each table on its own, then the whole
    /// ([`validate`]: every value positive, the mission inside the tank and the joint limit, a
    /// path's segments). The first refusal is the error.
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
        validate::positive(&config)?;
        validate::mission_fits(&config)?;
        validate::segments(&config.mission.segments)?;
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
    fn the_recording_is_lz4_unless_the_scenario_names_another_compression() {
        let default = Scenario::from_toml_str("").unwrap();
        assert_eq!(default.config.recording.compression, Compression::Lz4);
        for (name, want) in [
            ("zstd", Compression::Zstd),
            ("none", Compression::None),
            ("lz4", Compression::Lz4),
        ] {
            let sc = Scenario::from_toml_str(&format!("[recording]\ncompression = \"{name}\"\n"))
                .unwrap();
            assert_eq!(sc.config.recording.compression, want);
            assert_eq!(want.name(), name);
        }
        let e = refused("[recording]\ncompression = \"gzip\"\n");
        assert!(e.contains("gzip") && e.contains("lz4"), "{e}");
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

    /// Each step of the whole scenario's validation words its refusal as it always has, and the
    /// steps run in order: a scenario wrong in several ways is refused for the first.
    #[test]
    fn the_whole_scenario_checks_word_their_refusals_in_order() {
        for (text, line) in [
            (
                "[limits]\nstale_ms = nan\n",
                "scenario: `limits.stale_ms` = NaN must be a positive number",
            ),
            (
                "[mission]\ncircle_s = 4000\n",
                "scenario: `mission.circle_s` = 4000 s is longer than the 3600 s a mission \
                 segment may last",
            ),
            (
                "[mission]\ncircle_radius_mm = 1e6\n",
                "scenario: `mission.circle_radius_mm` = 1000000 is not inside the tank (radius \
                 160 mm)",
            ),
            (
                "[limits]\nmax_angle_deg = 80\n",
                "scenario: `limits.max_angle_deg` = 80 is beyond the robot's `joint_limit_deg` = 45",
            ),
            (
                "[[mission.segments]]\nkind = \"line\"\nto_mm = [1, 2, 3]\nduration_s = 0\n",
                "scenario: `mission.segments[0].duration_s` = 0 must be a positive number",
            ),
            (
                "[[mission.segments]]\nkind = \"line\"\nto_mm = [1, nan, 3]\nduration_s = 1\n",
                "scenario: `mission.segments[0]` has a coordinate that is not a finite number",
            ),
            (
                "[limits]\nstale_ms = 0\nmax_angle_deg = 80\n[mission]\ncircle_radius_mm = 1e6\n",
                "scenario: `limits.stale_ms` = 0 must be a positive number",
            ),
            (
                "[limits]\nmax_angle_deg = 80\n[mission]\ncircle_radius_mm = 1e6\n",
                "scenario: `mission.circle_radius_mm` = 1000000 is not inside the tank (radius \
                 160 mm)",
            ),
        ] {
            assert_eq!(refused(text), line, "{text}");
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
