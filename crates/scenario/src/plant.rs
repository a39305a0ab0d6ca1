//! What the simulated drives really are (`[plant]`) and the faults they are given.

use serde::{Deserialize, Serialize};

use crate::{DriveConfig, ScenarioError};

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
