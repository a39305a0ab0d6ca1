//! The robot's numbers: a human-facing TOML form in millimetres and degrees ([`RobotConfig`]) and
//! the validated SI form every computation takes ([`RobotParams`]).

use crate::{KinError, CABLES, JOINTS};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The robot as written in a TOML file, in millimetres and degrees (as in the paper).
/// Every key is optional and defaults to the value in docs/model.md; unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Length of one module (one link plus one joint), mm.
    pub pitch_mm: f64,
    /// Distance between the two disks of a joint, the paper's `d`, mm.
    pub disk_gap_mm: f64,
    /// Radius of the circle of cable holes on every disk, the paper's `r`, mm.
    pub hole_radius_mm: f64,
    /// Outer radius of the disks, the body's radius for clearance, mm.
    pub body_radius_mm: f64,
    /// Azimuth of joint 1's first cable, `β1`, deg.
    pub first_azimuth_deg: f64,
    /// Azimuth step from joint k to joint k+1, `βk+1 − βk`, deg.
    pub azimuth_step_deg: f64,
    /// Symmetric limit of every joint angle, deg (the joints move within ±this).
    pub joint_limit_deg: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            pitch_mm: 200.0,
            disk_gap_mm: 40.0,
            hole_radius_mm: 30.0,
            body_radius_mm: 40.0,
            first_azimuth_deg: 0.0,
            azimuth_step_deg: 12.0,
            joint_limit_deg: 45.0,
        }
    }
}

impl RobotConfig {
    /// Parses a TOML document holding the keys of [`RobotConfig`] at its top level.
    pub fn from_toml_str(text: &str) -> Result<Self, KinError> {
        toml::from_str(text).map_err(|e| {
            KinError::Params(format!("robot parameters: {}", toml_error_line(text, &e)))
        })
    }
}

/// Renders a TOML error as one line: `line N: message`.
pub fn toml_error_line(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}: {msg}")
        }
        None => msg,
    }
}

/// Validated robot parameters in SI units, with the per-cable trigonometry precomputed.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotParams {
    config: RobotConfig,
    pitch: f64,
    disk_gap: f64,
    hole_radius: f64,
    body_radius: f64,
    joint_limit: f64,
    /// `βk` per joint, rad.
    azimuths: [f64; JOINTS],
    /// `(cos, sin)` of each cable's azimuth, cable order.
    cable_dirs: [(f64, f64); CABLES],
    /// Each cable's hole on its disk, `r·cos β` and `r·sin β` (m), cable order, the lanes past
    /// the last cable zero: four cables per vector instruction.
    holes: [[f64; CABLE_LANES]; 2],
}

/// The cables padded to whole vectors of four.
pub(crate) const CABLE_LANES: usize = CABLES.div_ceil(4) * 4;

impl Default for RobotParams {
    fn default() -> Self {
        Self::new(RobotConfig::default()).expect("the defaults are valid")
    }
}

impl TryFrom<RobotConfig> for RobotParams {
    type Error = KinError;
    fn try_from(config: RobotConfig) -> Result<Self, KinError> {
        Self::new(config)
    }
}

impl RobotParams {
    /// Validates a configuration and converts it to SI. Each refusal names the offending key.
    pub fn new(config: RobotConfig) -> Result<Self, KinError> {
        let c = &config;
        let bad = |key: &str, value: f64, why: &str| {
            Err(KinError::Params(format!(
                "robot parameters: `{key}` = {value} {why}"
            )))
        };
        for (key, value) in [
            ("pitch_mm", c.pitch_mm),
            ("disk_gap_mm", c.disk_gap_mm),
            ("hole_radius_mm", c.hole_radius_mm),
            ("body_radius_mm", c.body_radius_mm),
            ("first_azimuth_deg", c.first_azimuth_deg),
            ("azimuth_step_deg", c.azimuth_step_deg),
            ("joint_limit_deg", c.joint_limit_deg),
        ] {
            if !value.is_finite() {
                return bad(key, value, "is not a finite number");
            }
        }
        for (key, value) in [
            ("pitch_mm", c.pitch_mm),
            ("disk_gap_mm", c.disk_gap_mm),
            ("hole_radius_mm", c.hole_radius_mm),
            ("body_radius_mm", c.body_radius_mm),
            ("joint_limit_deg", c.joint_limit_deg),
        ] {
            if value <= 0.0 {
                return bad(key, value, "must be positive");
            }
        }
        if c.disk_gap_mm > c.pitch_mm {
            return bad(
                "disk_gap_mm",
                c.disk_gap_mm,
                &format!("is larger than `pitch_mm` = {}", c.pitch_mm),
            );
        }
        if c.hole_radius_mm > c.body_radius_mm {
            return bad(
                "hole_radius_mm",
                c.hole_radius_mm,
                &format!(
                    "puts the cable holes outside the disks (`body_radius_mm` = {})",
                    c.body_radius_mm
                ),
            );
        }
        if c.joint_limit_deg >= 90.0 {
            return bad(
                "joint_limit_deg",
                c.joint_limit_deg,
                "must be below 90 (a universal joint cannot fold back on itself)",
            );
        }
        let deg = PI / 180.0;
        let mut azimuths = [0.0; JOINTS];
        let mut cable_dirs = [(0.0, 0.0); CABLES];
        for (k, beta) in azimuths.iter_mut().enumerate() {
            *beta = (c.first_azimuth_deg + c.azimuth_step_deg * k as f64) * deg;
            for m in 0..3 {
                let b = *beta + m as f64 * 2.0 * PI / 3.0;
                cable_dirs[3 * k + m] = (b.cos(), b.sin());
            }
        }
        let hole_radius = c.hole_radius_mm * 1e-3;
        let mut holes = [[0.0; CABLE_LANES]; 2];
        for (c, (cb, sb)) in cable_dirs.iter().enumerate() {
            holes[0][c] = hole_radius * cb;
            holes[1][c] = hole_radius * sb;
        }
        Ok(Self {
            holes,
            pitch: c.pitch_mm * 1e-3,
            disk_gap: c.disk_gap_mm * 1e-3,
            hole_radius,
            body_radius: c.body_radius_mm * 1e-3,
            joint_limit: c.joint_limit_deg * deg,
            azimuths,
            cable_dirs,
            config,
        })
    }

    /// Parses and validates a TOML document of [`RobotConfig`] keys.
    pub fn from_toml_str(text: &str) -> Result<Self, KinError> {
        Self::new(RobotConfig::from_toml_str(text)?)
    }

    /// The configuration these parameters came from (mm, deg).
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }
    /// Module length (link plus joint), m.
    pub fn pitch(&self) -> f64 {
        self.pitch
    }
    /// Disk spacing across a joint, the paper's `d`, m.
    pub fn disk_gap(&self) -> f64 {
        self.disk_gap
    }
    /// Radius of the cable-hole circle, the paper's `r`, m.
    pub fn hole_radius(&self) -> f64 {
        self.hole_radius
    }
    /// Outer radius of the body (disks), m.
    pub fn body_radius(&self) -> f64 {
        self.body_radius
    }
    /// Symmetric joint limit, rad: every angle lies in `[-limit, +limit]`.
    pub fn joint_limit(&self) -> f64 {
        self.joint_limit
    }
    /// Length of the whole arm, m.
    pub fn length(&self) -> f64 {
        self.pitch * JOINTS as f64
    }
    /// `βk` of joint `k` (0-based), rad.
    pub fn azimuth(&self, k: usize) -> f64 {
        self.azimuths[k]
    }
    /// Azimuth of cable `c` (0-based, 0…29), rad: `β(c/3) + (c mod 3)·2π/3`.
    pub fn cable_azimuth(&self, c: usize) -> f64 {
        self.azimuths[c / 3] + (c % 3) as f64 * 2.0 * PI / 3.0
    }
    /// `(cos, sin)` of cable `c`'s azimuth.
    pub(crate) fn cable_dir(&self, c: usize) -> (f64, f64) {
        self.cable_dirs[c]
    }
    /// The holes of cables `4g…4g+3`, `r·cos β` and `r·sin β` (m; zero past the last cable).
    #[inline]
    pub(crate) fn holes4(&self, g: usize) -> (wide::f64x4, wide::f64x4) {
        let lanes = |xy: &[f64; CABLE_LANES]| {
            wide::f64x4::new([xy[4 * g], xy[4 * g + 1], xy[4 * g + 2], xy[4 * g + 3]])
        };
        (lanes(&self.holes[0]), lanes(&self.holes[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_documented_model() {
        let p = RobotParams::default();
        assert_eq!(p.pitch(), 0.2);
        assert_eq!(p.disk_gap(), 0.04);
        assert_eq!(p.hole_radius(), 0.03);
        assert_eq!(p.body_radius(), 0.04);
        assert!((p.joint_limit() - 45f64.to_radians()).abs() < 1e-15);
        assert!((p.azimuth(9) - 108f64.to_radians()).abs() < 1e-15);
        assert!((p.cable_azimuth(29) - (108f64 + 240.0).to_radians()).abs() < 1e-14);
        assert!((p.length() - 2.0).abs() < 1e-15);
    }

    #[test]
    fn toml_overrides_and_keeps_defaults() {
        let p = RobotParams::from_toml_str("hole_radius_mm = 25\njoint_limit_deg = 60\n").unwrap();
        assert_eq!(p.hole_radius(), 0.025);
        assert!((p.joint_limit() - 60f64.to_radians()).abs() < 1e-15);
        assert_eq!(p.pitch(), 0.2);
    }

    fn refusal(text: &str) -> String {
        RobotParams::from_toml_str(text).unwrap_err().to_string()
    }

    #[test]
    fn bad_files_are_refused_naming_the_key() {
        let cases = [
            ("pitch_mmm = 3", "pitch_mmm"),
            ("hole_radius_mm = -30", "hole_radius_mm"),
            ("disk_gap_mm = 250", "disk_gap_mm"),
            ("joint_limit_deg = 95", "joint_limit_deg"),
            ("joint_limit_deg = 90", "joint_limit_deg"),
            ("body_radius_mm = 20", "hole_radius_mm"),
            ("pitch_mm = nan", "pitch_mm"),
            ("pitch_mm = \"200\"", "line 1"),
        ];
        for (text, key) in cases {
            let msg = refusal(text);
            assert!(
                msg.contains(key),
                "{text:?} gave {msg:?}, which does not name {key}"
            );
            assert!(!msg.contains('\n'), "{msg:?} is not one line");
        }
    }
}
