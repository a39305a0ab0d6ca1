//! The scenario as written in TOML: the whole file, the mission and the limits.

use kinematics::scene::TankConfig;
use kinematics::RobotConfig;
use serde::{Deserialize, Serialize};

use crate::{
    BridgeConfig, ControlConfig, DriveConfig, PlantConfig, RealtimeConfig, RecordingConfig,
};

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
    /// How the recorder writes its file.
    pub recording: RecordingConfig,
    /// The bridge to other hosts a launch starts (none by default).
    pub bridge: BridgeConfig,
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
    /// The largest share of `max_angle_deg` a plan may use, %: what is left is the margin for
    /// tracking errors and calibration offsets. 85 % of 45° is 38.25°, 1.7° inside the paper's
    /// own run of the task (39.2°).
    pub max_joint_use_pct: f64,
    /// The largest share of `cable_stroke_mm` a plan may use, %: what is left is the margin
    /// for cables that stretch and for the feedback. 70 % of 60 mm is 42 mm.
    pub max_stroke_use_pct: f64,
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
            max_joint_use_pct: 85.0,
            max_stroke_use_pct: 70.0,
            max_tracking_error_mm: 1.0,
            max_cable_error_mm: 0.05,
            stale_ms: 100.0,
        }
    }
}
