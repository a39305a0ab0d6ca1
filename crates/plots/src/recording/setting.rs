//! What every figure of a run shares: the run's name, the tank, the limits, the time axis.

use analysis::PlotSink;
use bus::recording_info::RunInfo;
use scenario::Scenario;

use crate::tank::TankOutline;

/// What every figure shares: the run's name, the tank, the limits, the time axis.
pub(super) struct Setting {
    /// "run r… (file's scenario)" or a note that the default scenario stands in.
    pub(super) run: String,
    /// The tank of the scenario, as drawn.
    pub(super) tank: TankOutline,
    /// Joint limit (°), cable stroke (mm), least clearance (mm).
    pub(super) joint_limit_deg: f64,
    pub(super) stroke_mm: f64,
    pub(super) min_clearance_mm: f64,
    /// The mission time axis shared by the time plots (s).
    pub(super) t_range: (f64, f64),
    /// Drawn on a raster (PNG) rather than as vectors (SVG).
    pub(super) raster: bool,
}

impl Setting {
    /// The setting of the run `sink` saw, drawn on a raster (PNG) or not (SVG).
    pub(super) fn new(sink: &PlotSink, raster: bool) -> Self {
        let info = sink.run().map(RunInfo::from_metadata).unwrap_or_default();
        let run_id = info.run_id.as_ref().map_or_else(
            || "run (no id recorded)".to_string(),
            |id| format!("run {id}"),
        );
        let text = info.scenario.as_deref();
        let (sc, note) = match text.map(Scenario::from_toml_str) {
            Some(Ok(sc)) => (sc, String::new()),
            Some(Err(e)) => (
                Scenario::default(),
                format!(
                    " · its scenario does not load ({e}): tank and limits of the default scenario"
                ),
            ),
            None => (
                Scenario::default(),
                " · no scenario recorded: tank and limits of the default scenario".to_string(),
            ),
        };
        let end = sink.t_end_ns().map_or(0.0, |t| t as f64 / 1e9);
        Setting {
            run: format!("{run_id}{note}"),
            tank: TankOutline::new(&sc.tank),
            joint_limit_deg: sc.config.robot.joint_limit_deg,
            stroke_mm: sc.config.limits.cable_stroke_mm,
            min_clearance_mm: sc.config.limits.min_clearance_mm,
            t_range: (0.0, if end > 0.0 { end } else { 1.0 }),
            raster,
        }
    }
}
