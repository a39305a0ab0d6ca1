//! The joint angles and the cable changes over mission time: ten panels, one per universal
//! joint, each with that joint's channels.

use analysis::decimate::TimeSeries;
use analysis::{cable_name, joint_name, PlotSink};
use bus::Stream;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::headline;
use super::palette::{PALETTE, WIDTHS};
use super::setting::Setting;
use super::time_panel::{time_panel, value_range, Line, TimePanel};
use super::words::{decimation_note, empty_note, range_words, skipped_note, topic};
use crate::Drawn;

/// The figure `joint_angles`: Theta1 … Theta20 (°), α and ψ of a joint in its panel.
pub(super) fn joint_angles<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let s = sink.joints();
    let info = sink.stream(Stream::JointTarget);
    let body = headline(
        root,
        "Joint angles Theta1 … Theta20 over mission time",
        &format!(
            "{} · {} · {}{}{}",
            topic(sink, Stream::JointTarget),
            ctx.run,
            range_words(s, joint_name, "°"),
            decimation_note(s),
            skipped_note(s.skipped(), info.decode_errors)
        ),
    )?;
    joint_panels(
        &body,
        s,
        2,
        joint_name,
        angle_note,
        "angle [°]",
        "°",
        (ctx.joint_limit_deg, "joint limit"),
        ctx,
        &empty_note(s.samples(), Some(&topic(sink, Stream::JointTarget))),
    )
}

/// The figure `cable_changes`: DeltaL1 … DeltaL30 (mm), a joint's three cables in its panel.
pub(super) fn cable_changes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let s = sink.cables();
    let info = sink.stream(Stream::CableCommand);
    let body = headline(
        root,
        "Cable length changes DeltaL1 … DeltaL30 over mission time (positive = longer)",
        &format!(
            "{} · {} · {}{}{}",
            topic(sink, Stream::CableCommand),
            ctx.run,
            range_words(s, cable_name, " mm"),
            decimation_note(s),
            skipped_note(s.skipped(), info.decode_errors)
        ),
    )?;
    joint_panels(
        &body,
        s,
        3,
        cable_name,
        |_| String::new(),
        "cable change [mm]",
        " mm",
        (ctx.stroke_mm, "cable stroke"),
        ctx,
        &empty_note(s.samples(), Some(&topic(sink, Stream::CableCommand))),
    )
}

/// "α1" or "ψ1" after Theta(2k−1) and Theta(2k).
fn angle_note(i: usize) -> String {
    format!(
        " ({}{})",
        if i.is_multiple_of(2) { "α" } else { "ψ" },
        i / 2 + 1
    )
}

/// Ten panels, one per universal joint (column-wise: joints 1–5 left, 6–10 right), each with the
/// `per_joint` channels of that joint. `unit` follows a number as it is (`"°"`, `" mm"`).
#[allow(clippy::too_many_arguments)]
fn joint_panels<DB: DrawingBackend>(
    body: &DrawingArea<DB, Shift>,
    series: &TimeSeries,
    per_joint: usize,
    name: fn(usize) -> String,
    channel_note: fn(usize) -> String,
    y_desc: &str,
    unit: &str,
    limit: (f64, &str),
    ctx: &Setting,
    empty: &str,
) -> Drawn<DB> {
    let extremes = series.extremes();
    let y = value_range(extremes, Some(limit.0));
    let panels = body.split_evenly((5, 2));
    for joint in 0..10 {
        let (row, col) = (joint % 5, joint / 5);
        let area = &panels[row * 2 + col];
        let channels: Vec<usize> = (joint * per_joint..(joint + 1) * per_joint).collect();
        let lines = channels
            .iter()
            .enumerate()
            .map(|(k, &ch)| Line {
                width: WIDTHS[k % WIDTHS.len()],
                ..Line::new(
                    format!("{}{}", name(ch), channel_note(ch)),
                    PALETTE[k % PALETTE.len()],
                    series.points(ch),
                )
            })
            .filter(|l| l.last().is_some())
            .collect::<Vec<_>>();
        let limits = if y.1 >= limit.0 {
            vec![
                (limit.0, format!("{} ±{}{unit}", limit.1, limit.0)),
                (-limit.0, String::new()),
            ]
        } else {
            Vec::new()
        };
        let mut marks = Vec::new();
        if let Some((lo, hi)) = extremes {
            for (e, what) in [(lo, "min"), (hi, "max")] {
                if channels.contains(&e.channel) {
                    marks.push((
                        (e.t_s, e.value),
                        format!(
                            "{what} {:.2}{unit} ({}, {:.2} s)",
                            e.value,
                            name(e.channel),
                            e.t_s
                        ),
                    ));
                }
            }
        }
        time_panel(
            area,
            &TimePanel {
                caption: format!("joint {}", joint + 1),
                x_desc: (row == 4).then_some("mission time [s]"),
                y_desc,
                t: ctx.t_range,
                y,
                note: lines.is_empty().then(|| empty.to_string()),
                lines,
                limits,
                marks,
            },
            ctx.raster,
        )?;
    }
    Ok(())
}
