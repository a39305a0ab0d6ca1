//! The checks of a whole scenario beyond each table's own: every length, angle, duration and
//! limit positive, the mission inside the tank and the robot's joint limit, and a path of one's
//! own made of finite points and durations. Each names the key it refuses.

use crate::{ScenarioConfig, ScenarioError, SegmentConfig, MAX_SEGMENT_S};

/// Every length, angle and duration of the mission, and every limit, is a positive number; a
/// duration no longer than [`MAX_SEGMENT_S`].
pub(crate) fn positive(config: &ScenarioConfig) -> Result<(), ScenarioError> {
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
    Ok(())
}

/// The default mission's circle lies inside the tank, and the angle limit within the robot's
/// joint limit.
pub(crate) fn mission_fits(config: &ScenarioConfig) -> Result<(), ScenarioError> {
    let m = &config.mission;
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
    for (key, v) in [
        ("limits.max_joint_use_pct", config.limits.max_joint_use_pct),
        (
            "limits.max_stroke_use_pct",
            config.limits.max_stroke_use_pct,
        ),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= 100.0) {
            return Err(ScenarioError(format!(
                "`{key}` = {v} must be a share above 0 and at most 100 (%)"
            )));
        }
    }
    if config.limits.max_angle_deg > config.robot.joint_limit_deg {
        return Err(ScenarioError(format!(
            "`limits.max_angle_deg` = {} is beyond the robot's `joint_limit_deg` = {}",
            config.limits.max_angle_deg, config.robot.joint_limit_deg
        )));
    }
    Ok(())
}

/// Each segment of a path of one's own lasts a positive time, at most [`MAX_SEGMENT_S`], and
/// its points are finite.
pub(crate) fn segments(segments: &[SegmentConfig]) -> Result<(), ScenarioError> {
    for (i, s) in segments.iter().enumerate() {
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
    Ok(())
}
