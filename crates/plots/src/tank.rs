//! The oil tank as the figures draw it: its outline and inside in each view, and the names of
//! its parts.

use std::f64::consts::FRAC_1_SQRT_2;

use kinematics::scene::Tank;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::font::FONT;
use crate::mm_chart::MmChart;
use crate::view::View;
use crate::{Drawn, Pt};

/// The colour of the tank in every figure.
pub(crate) const TANK: RGBColor = RGBColor(31, 78, 140);

/// The tank as drawn, world frame, mm.
pub(crate) struct TankOutline {
    /// x of the near and the far wall (mm).
    pub(crate) near_x: f64,
    pub(crate) far_x: f64,
    /// A point on the axis (mm); the axis runs along x.
    pub(crate) axis: [f64; 3],
    /// Radius of the shell and of the two openings (mm).
    pub(crate) radius: f64,
    pub(crate) near_opening: f64,
    pub(crate) far_opening: f64,
}

impl TankOutline {
    /// The outline of `tank` (SI units) in mm.
    pub(crate) fn new(tank: &Tank) -> Self {
        let p = tank.axis_point();
        Self {
            near_x: tank.near_x() * 1e3,
            far_x: tank.far_x() * 1e3,
            axis: [p.x * 1e3, p.y * 1e3, p.z * 1e3],
            radius: tank.radius() * 1e3,
            near_opening: tank.near_opening_radius() * 1e3,
            far_opening: tank.far_opening_radius() * 1e3,
        }
    }

    /// The tank's outline in a view: walls (with their openings left open) and shell seen from
    /// the side, or the shell and the two openings as circles seen along the axis.
    pub(crate) fn lines(&self, view: &View) -> Vec<Vec<Pt>> {
        if view.h == 0 {
            let c = self.axis[view.v];
            let (r, n, f) = (self.radius, self.near_x, self.far_x);
            let wall = |x: f64, opening: f64| {
                [
                    vec![(x, c - r), (x, c - opening)],
                    vec![(x, c + opening), (x, c + r)],
                ]
            };
            let mut lines = Vec::new();
            lines.extend(wall(n, self.near_opening));
            lines.extend(wall(self.far_x, self.far_opening));
            lines.push(vec![(n, c - r), (f, c - r)]);
            lines.push(vec![(n, c + r), (f, c + r)]);
            lines
        } else {
            let c = (self.axis[view.h], self.axis[view.v]);
            [self.radius, self.near_opening, self.far_opening]
                .iter()
                .map(|&r| circle(c, r))
                .collect()
        }
    }

    /// The tank's inside, lightly filled.
    pub(crate) fn area(&self, view: &View) -> Vec<Pt> {
        if view.h == 0 {
            let (c, r) = (self.axis[view.v], self.radius);
            vec![
                (self.near_x, c - r),
                (self.far_x, c - r),
                (self.far_x, c + r),
                (self.near_x, c + r),
            ]
        } else {
            circle((self.axis[view.h], self.axis[view.v]), self.radius)
        }
    }
}

/// A circle as a closed polyline.
pub(crate) fn circle((cx, cy): Pt, r: f64) -> Vec<Pt> {
    (0..=120)
        .map(|k| {
            let a = k as f64 / 120.0 * std::f64::consts::TAU;
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

/// The tank's inside in a view: a light fill and its centre line (the axis seen from the side,
/// a cross seen along it).
pub(crate) fn draw_tank_inside<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    tank: &TankOutline,
    view: &View,
) -> Drawn<DB> {
    chart.draw_series(std::iter::once(Polygon::new(
        tank.area(view),
        TANK.mix(0.10).filled(),
    )))?;
    if view.h == 0 {
        let c = tank.axis[view.v];
        let ext = 0.25 * (tank.far_x - tank.near_x);
        chart.draw_series(std::iter::once(DashedPathElement::new(
            vec![(tank.near_x - ext, c), (tank.far_x + ext, c)],
            8,
            4,
            TANK.mix(0.5).stroke_width(1),
        )))?;
    } else {
        let (cx, cy) = (tank.axis[view.h], tank.axis[view.v]);
        let d = 0.25 * tank.radius;
        for seg in [[(cx - d, cy), (cx + d, cy)], [(cx, cy - d), (cx, cy + d)]] {
            chart.draw_series(std::iter::once(PathElement::new(
                seg.to_vec(),
                TANK.mix(0.5).stroke_width(1),
            )))?;
        }
    }
    Ok(())
}

/// The tank's outline in a view (a legend entry when `legend`) and the names of its parts.
pub(crate) fn draw_tank_outline<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    tank: &TankOutline,
    view: &View,
    legend: bool,
) -> Drawn<DB> {
    for (k, line) in tank.lines(view).into_iter().enumerate() {
        let s = chart.draw_series(std::iter::once(PathElement::new(
            line,
            TANK.stroke_width(2),
        )))?;
        if legend && k == 0 {
            s.label("tank (walls with their openings, shell)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], TANK.stroke_width(2)));
        }
    }
    tank_notes(chart, tank, view)
}

/// Names on the tank: the walls seen from the side, the circles seen along the axis.
fn tank_notes<DB: DrawingBackend>(
    chart: &mut MmChart<'_, DB>,
    tank: &TankOutline,
    view: &View,
) -> Drawn<DB> {
    let font = (FONT, 12).into_font().color(&TANK);
    if view.h == 0 {
        // Above the tank: the arm comes in from below (toward the base line).
        let above = font.clone().pos(Pos::new(HPos::Center, VPos::Bottom));
        let y = tank.axis[view.v] + 1.06 * tank.radius;
        chart.draw_series([
            Text::new("near wall", (tank.near_x, y), above.clone()),
            Text::new("far wall (P)", (tank.far_x, y), above),
        ])?;
    } else {
        // Names to the upper left of the shell, each with a leader to its circle at 135°.
        let (cx, cy) = (tank.axis[view.h], tank.axis[view.v]);
        let r = tank.radius;
        let right = font.pos(Pos::new(HPos::Right, VPos::Center));
        let notes = [
            (format!("shell R {:.0}", r), r, 1.05),
            (
                format!("near opening r {:.0}", tank.near_opening),
                tank.near_opening,
                0.75,
            ),
            (
                format!("opening P r {:.0}", tank.far_opening),
                tank.far_opening,
                0.45,
            ),
        ];
        for (text, radius, height) in notes {
            let on = (cx - radius * FRAC_1_SQRT_2, cy + radius * FRAC_1_SQRT_2);
            let label = (cx - 1.2 * r, cy + height * r);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![on, (label.0 + 0.03 * r, label.1), label],
                TANK.mix(0.6).stroke_width(1),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                text,
                (label.0 - 0.03 * r, label.1),
                right.clone(),
            )))?;
        }
    }
    Ok(())
}
