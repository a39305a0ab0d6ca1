//! The controller between the plan and the drives (`[control]`).

use serde::{Deserialize, Serialize};

use crate::ScenarioError;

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
