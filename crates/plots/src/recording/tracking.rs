//! The tip's tracking error and the body's clearance over mission time: the error, the
//! clearance in full, and the clearance near its limit.

use analysis::decimate::{Extreme, TimeSeries};
use analysis::PlotSink;
use bus::Stream;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::headline;
use super::palette::{GREEN_, PURPLE};
use super::setting::Setting;
use super::time_panel::{time_panel, value_range, Line, TimePanel};
use super::words::{decimation_note, empty_note, skipped_note, topic};
use crate::Drawn;

/// The figure `tracking_error`: three panels over mission time, from `/arm/joint_estimate`.
pub(super) fn tracking_error<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sink: &PlotSink,
    ctx: &Setting,
) -> Drawn<DB> {
    let info = sink.stream(Stream::JointEstimate);
    let estimate = topic(sink, Stream::JointEstimate);
    let (e, c) = (sink.tip_error(), sink.clearance());
    let body = headline(
        root,
        "Tip tracking error and body clearance over mission time",
        &format!(
            "{estimate} (tip reconstructed from the measured cables) · {}{}{}",
            ctx.run,
            decimation_note(e),
            skipped_note(e.skipped() + c.skipped(), info.decode_errors)
        ),
    )?;
    let panels = body.split_evenly((3, 1));
    let empty = empty_note(e.samples(), Some(&estimate));
    error_panel(&panels[0], e, &empty, ctx)?;
    clearance_panel(&panels[1], c, &empty, ctx)?;
    near_limit_panel(&panels[2], c, &empty, ctx)
}

/// One line of `points`, none without points.
fn lines(label: &str, color: RGBColor, points: Vec<(f64, f64)>) -> Vec<Line> {
    if points.is_empty() {
        Vec::new()
    } else {
        vec![Line::new(label.into(), color, points)]
    }
}

/// The tracking error (mm), its largest value marked.
fn error_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    e: &TimeSeries,
    empty: &str,
    ctx: &Setting,
) -> Drawn<DB> {
    let ex = e.extremes();
    let e_points = e.points(0);
    let (lo, hi) = value_range(ex, None);
    time_panel(
        area,
        &TimePanel {
            caption: "tracking error: distance from the reconstructed tip to its target".into(),
            x_desc: None,
            y_desc: "tip error [mm]",
            t: ctx.t_range,
            y: (lo.max(0.0).min(hi - 1e-9), hi),
            marks: ex
                .map(|(_, hi)| {
                    vec![(
                        (hi.t_s, hi.value),
                        format!("max {:.3} mm at {:.3} s", hi.value, hi.t_s),
                    )]
                })
                .unwrap_or_default(),
            note: e_points.is_empty().then(|| empty.to_string()),
            lines: lines("tip error", PURPLE, e_points),
            limits: Vec::new(),
        },
        ctx.raster,
    )
}

/// The scenario's least clearance, dashed and labelled.
fn clearance_limits(ctx: &Setting) -> Vec<(f64, String)> {
    let limit = ctx.min_clearance_mm;
    vec![(limit, format!("least clearance allowed {limit} mm"))]
}

/// The least clearance marked with its value and time, nothing without one.
fn least_mark(cx: Option<(Extreme, Extreme)>) -> Vec<((f64, f64), String)> {
    cx.map(|(lo, _)| {
        vec![(
            (lo.t_s, lo.value),
            format!("least {:.3} mm at {:.3} s", lo.value, lo.t_s),
        )]
    })
    .unwrap_or_default()
}

/// The body's clearance (mm) in full, against the scenario's least clearance.
fn clearance_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: &TimeSeries,
    empty: &str,
    ctx: &Setting,
) -> Drawn<DB> {
    let cx = c.extremes();
    let c_points = c.points(0);
    let limit = ctx.min_clearance_mm;
    let (mut lo, hi) = value_range(cx, None);
    lo = lo.min(0.0);
    time_panel(
        area,
        &TimePanel {
            caption:
                "body clearance: least distance from the body to the tank, minus the body's radius"
                    .into(),
            x_desc: None,
            y_desc: "clearance [mm]",
            t: ctx.t_range,
            y: (lo, hi.max(limit * 1.5)),
            marks: least_mark(cx),
            note: c_points.is_empty().then(|| empty.to_string()),
            lines: lines("clearance", GREEN_, c_points),
            limits: clearance_limits(ctx),
        },
        ctx.raster,
    )
}

/// The same near the limit: up to a few times the limit or the least clearance; the line is
/// left out where it runs above.
fn near_limit_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: &TimeSeries,
    empty: &str,
    ctx: &Setting,
) -> Drawn<DB> {
    let cx = c.extremes();
    let limit = ctx.min_clearance_mm;
    let least_mm = cx.map_or(limit, |(lo, _)| lo.value);
    let cap = (6.0 * limit).max(3.0 * least_mm).max(1.0);
    let mut pieces = vec![Vec::new()];
    for p in c.points(0) {
        if p.1 <= cap {
            if let Some(run) = pieces.last_mut() {
                run.push(p);
            }
        } else if pieces.last().is_some_and(|r| !r.is_empty()) {
            pieces.push(Vec::new());
        }
    }
    pieces.retain(|r| !r.is_empty());
    time_panel(
        area,
        &TimePanel {
            caption: format!("body clearance near the limit: 0 to {cap:.0} mm (the line leaves out what is above)"),
            x_desc: Some("mission time [s]"),
            y_desc: "clearance [mm]",
            t: ctx.t_range,
            y: (least_mm.min(0.0) - 0.05 * cap, cap),
            marks: least_mark(cx),
            note: pieces.is_empty().then(|| {
                if cx.is_some() {
                    format!("the clearance is above {cap:.0} mm throughout")
                } else {
                    empty.to_string()
                }
            }),
            lines: if pieces.is_empty() {
                Vec::new()
            } else {
                vec![Line {
                    label: "clearance".into(),
                    color: GREEN_,
                    width: 2,
                    pieces,
                }]
            },
            limits: clearance_limits(ctx),
        },
        ctx.raster,
    )
}
