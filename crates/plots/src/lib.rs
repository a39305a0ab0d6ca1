//! The figures of cablearm, drawn with plotters, text in an embedded font (no system font is
//! needed):
//!
//! - [`recording::write`]: a recorded run as five figures, each PNG and SVG (`cablearm analyze
//!   --plots`), from what [`analysis::PlotSink`] gathered in the analysis' pass and from the
//!   analysis' [`analysis::Report`];
//! - [`mission_svg`]: the planned mission as one SVG (`cablearm plan --svg`).
//!
//! The crate only draws: the decimation, the bins and every figure that is a number come from
//! `analysis` and `planner`. Both kinds of figure share the views, the tank and the font, so they
//! draw the tank alike. Millimetres and degrees on every axis, seconds of mission time.

#![warn(missing_docs)]

mod error;
mod font;
mod layout;
mod mission;
mod mm_chart;
pub mod recording;
mod tank;
mod view;

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

pub use error::PlotError;
pub use font::{register_font, FONT};
pub use mission::mission_svg;

/// An RGB image (8 bits a channel, rows top to bottom, `w` × `h` pixels) as a PNG file's
/// bytes; `what` names it in the error.
pub fn encode_png(rgb: &[u8], (w, h): (u32, u32), what: &str) -> Result<Vec<u8>, PlotError> {
    let encode = || -> Result<Vec<u8>, png::EncodingError> {
        let mut out = Vec::new();
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::High);
        let mut writer = encoder.write_header()?;
        writer.write_image_data(rgb)?;
        writer.finish()?;
        Ok(out)
    };
    encode().map_err(|source| PlotError::Encode {
        what: what.into(),
        source,
    })
}

/// A point in a view's plane (mm).
pub(crate) type Pt = (f64, f64);

/// A chart with `f64` on both axes.
pub(crate) type F64Chart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What drawing on backend `DB` fails with.
pub(crate) type DrawError<DB> = DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>;

/// A drawing on backend `DB` that can fail.
pub(crate) type Drawn<DB> = Result<(), DrawError<DB>>;
