//! The colours and line widths of the figures of a run.

use plotters::style::RGBColor;

pub(super) const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub(super) const ORANGE: RGBColor = RGBColor(230, 115, 0);
pub(super) const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub(super) const RED_: RGBColor = RGBColor(214, 39, 40);
pub(super) const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub(super) const GREY: RGBColor = RGBColor(90, 90, 90);
/// One colour per line of a panel.
pub(super) const PALETTE: [RGBColor; 3] = [BLUE_, ORANGE, GREEN_];
/// Widths of the lines of a panel, px: each narrower than the one before, so a line drawn over
/// another one (α and ψ of a joint often move together) leaves it in sight.
pub(super) const WIDTHS: [u32; 3] = [3, 2, 1];
