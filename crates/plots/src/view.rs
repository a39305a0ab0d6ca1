//! The projections a figure shows a world point (mm) in: which world axes go right and up.

use crate::Pt;

/// One panel: which world axes go right and up.
pub(crate) struct View {
    pub(crate) title: &'static str,
    /// World axis drawn to the right and up: 0 = x, 1 = y, 2 = z.
    pub(crate) h: usize,
    pub(crate) v: usize,
}

/// The three projections: top (x–y), side (x–z) and end (y–z) view.
pub(crate) const VIEWS: [View; 3] = [
    View {
        title: "top view (x–y)",
        h: 0,
        v: 1,
    },
    View {
        title: "side view (x–z)",
        h: 0,
        v: 2,
    },
    View {
        title: "end view (y–z)",
        h: 1,
        v: 2,
    },
];

/// The world axes by index, as the axis labels name them.
pub(crate) const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// A world point (mm) in a view's plane.
pub(crate) fn project(view: &View, p: &[f64; 3]) -> Pt {
    (p[view.h], p[view.v])
}

/// Drops points closer than `min` to the last one kept (the last point is always kept).
pub(crate) fn thin(points: &[Pt], min: f64) -> Vec<Pt> {
    let mut out: Vec<Pt> = Vec::with_capacity(points.len());
    for (i, &p) in points.iter().enumerate() {
        let far = out
            .last()
            .is_none_or(|q| (p.0 - q.0).hypot(p.1 - q.1) >= min);
        if far || i + 1 == points.len() {
            out.push(p);
        }
    }
    out
}
