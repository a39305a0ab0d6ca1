//! Polylines that look the same on a raster as in vectors.

use plotters::prelude::*;

use crate::{Drawn, F64Chart};

/// Draws a polyline of `style` on `chart`. On a raster a line wider than one pixel is drawn as
/// one-pixel lines side by side in both directions (a square pen): plotters fills a wide polyline
/// as one polygon, which leaves holes where the line doubles back, as a min–max line does in
/// every bucket. A lone point is a dot.
pub(super) fn draw_polyline<DB: DrawingBackend>(
    chart: &mut F64Chart<'_, DB>,
    points: &[(f64, f64)],
    style: ShapeStyle,
    raster: bool,
) -> Drawn<DB> {
    match points {
        [] => {}
        [p] => {
            let r = style.stroke_width.max(2);
            chart.draw_series(std::iter::once(Circle::new(*p, r, style.filled())))?;
        }
        _ if raster && style.stroke_width > 1 => {
            let area = chart.plotting_area();
            let (bx, by) = area.get_base_pixel();
            let mut px: Vec<(i32, i32)> = Vec::with_capacity(points.len());
            for p in points {
                let (x, y) = chart.backend_coord(p);
                let q = (x - bx, y - by);
                if px.last() != Some(&q) {
                    px.push(q);
                }
            }
            let flat = area.strip_coord_spec();
            let one = ShapeStyle {
                stroke_width: 1,
                ..style
            };
            let pen = style.stroke_width as i32;
            for dx in 0..pen {
                for dy in 0..pen {
                    let (ox, oy) = (dx - pen / 2, dy - pen / 2);
                    let shifted: Vec<(i32, i32)> =
                        px.iter().map(|&(x, y)| (x + ox, y + oy)).collect();
                    flat.draw(&PathElement::new(shifted, one))?;
                }
            }
        }
        _ => {
            chart.draw_series(std::iter::once(PathElement::new(points.to_vec(), style)))?;
        }
    }
    Ok(())
}
