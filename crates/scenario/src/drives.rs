//! The cable drives as their data sheet gives them (`[drives]`).

use serde::{Deserialize, Serialize};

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
