//! `cablearm plan`: the mission planned offline, one CSV row per control tick and a JSON summary.
//! A stable interface.

use crate::cli::input_error;
use anyhow::{Context, Result};
use planner::scenario::{MissionArgs, Scenario};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    #[command(flatten)]
    mission: MissionArgs,
    /// Where to write one row per tick: t_s, q1_rad … q20_rad, tip_x_mm, tip_y_mm, tip_z_mm.
    #[arg(long, value_name = "FILE")]
    csv: Option<PathBuf>,
    /// Where to draw the planned path with the tank and the arm (SVG: top, side and end views).
    #[arg(long, value_name = "FILE.svg")]
    svg: Option<PathBuf>,
}

/// The scenario `m` names (the file, or the default one) after checking the rate; both
/// refusals are input errors.
pub fn load_mission(m: &MissionArgs) -> Result<Scenario> {
    scenario::check_rate("--rate", m.rate).map_err(input_error)?;
    crate::cli::load_file("--scenario", &m.scenario, Scenario::from_toml_str)
}

pub fn run(args: &PlanArgs) -> Result<()> {
    let sc = load_mission(&args.mission)?;
    let rate = args.mission.rate;
    let plan = planner::plan::plan(&sc, rate).map_err(|e| input_error(node::one_line(&e)))?;
    if let Some(path) = &args.csv {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create --csv {}", path.display()))?;
        plan.write_csv(std::io::BufWriter::new(file))?;
    }
    if let Some(path) = &args.svg {
        plots::mission_svg(path, &sc, &plan)?;
    }
    // The floor of any tracking error measured through the encoders, on this plan's poses.
    let floor =
        planner::plan::encoder_floor(&sc.robot, &plan, sc.config.drives.encoder_um * 1e-6, 1)
            .context("the encoder floor")?;
    #[derive(serde::Serialize)]
    struct Out<'a> {
        #[serde(flatten)]
        summary: &'a planner::plan::Summary,
        encoder_floor: planner::plan::EncoderFloor,
    }
    let out = Out {
        summary: &plan.summary,
        encoder_floor: floor,
    };
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}
