//! `cablearm kin`: the kinematics calculator. A stable interface: one JSON object on stdout.

use crate::cli::{input_error, ParamsArg};
use anyhow::Result;
use kinematics::cables::{cables_to_joints, DecoupleOptions};
use kinematics::pose::{beyond_limit, PoseReport};
use kinematics::{angle_name, Angles, CableChanges, ANGLES, CABLES};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["angles_deg", "cables_mm"])))]
pub struct KinArgs {
    /// The 20 joint angles in degrees, α1,ψ1,α2,ψ2,…,α10,ψ10 (the paper's Theta1…Theta20).
    #[arg(long, value_name = "A1,…,A20", allow_hyphen_values = true)]
    angles_deg: Option<String>,
    /// The 30 cable length changes in mm, ΔL1,…,ΔL30: solved back to joint angles.
    #[arg(long, value_name = "L1,…,L30", allow_hyphen_values = true)]
    cables_mm: Option<String>,
    /// Largest misfit of a joint's three cables (mm) still taken as a consistent cable set.
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 0.01,
        allow_negative_numbers = true
    )]
    tolerance_mm: f64,
    #[command(flatten)]
    params: ParamsArg,
}

pub fn run(args: &KinArgs) -> Result<()> {
    let params = args.params.load()?;
    let report = if let Some(list) = &args.angles_deg {
        let deg = parse_list("--angles-deg", list, ANGLES, "angles (α1,ψ1,…,α10,ψ10)")?;
        let q = Angles::from_iterator(deg.iter().map(|d| d.to_radians()));
        if let Some(i) = beyond_limit(&params, &q) {
            return Err(input_error(format!(
                "--angles-deg: {} = {}° is beyond the joint limit of ±{}°",
                angle_name(i),
                q[i].to_degrees(),
                params.config().joint_limit_deg
            )));
        }
        // Echo the angles exactly as given: degrees → radians → degrees is not exact.
        PoseReport::new(&params, &q, deg, None)
    } else if let Some(list) = &args.cables_mm {
        let mm = parse_list("--cables-mm", list, CABLES, "cable changes (ΔL1,…,ΔL30)")?;
        if !(args.tolerance_mm.is_finite() && args.tolerance_mm > 0.0) {
            return Err(input_error(format!(
                "--tolerance-mm must be a positive number, got {}",
                args.tolerance_mm
            )));
        }
        let dl = CableChanges::from_iterator(mm.iter().map(|l| l * 1e-3));
        let opts = DecoupleOptions {
            tolerance: args.tolerance_mm * 1e-3,
            ..DecoupleOptions::default()
        };
        let sol = cables_to_joints(&params, &dl, &opts)
            .map_err(|e| input_error(format!("--cables-mm: {e}")))?;
        let deg = sol.q.iter().map(|v| v.to_degrees()).collect();
        PoseReport::new(&params, &sol.q, deg, Some(sol.residual))
    } else {
        unreachable!("clap requires one of the inputs")
    };
    println!("{}", serde_json::to_string(&report)?);
    Ok(())
}

/// Parses `n` comma-separated finite numbers.
fn parse_list(flag: &str, text: &str, n: usize, what: &str) -> Result<Vec<f64>> {
    let items: Vec<&str> = text.split(',').map(str::trim).collect();
    if items.len() != n {
        return Err(input_error(format!(
            "{flag} needs {n} {what}, got {}",
            items.len()
        )));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let v: f64 = s.parse().map_err(|_| {
                input_error(format!("{flag}: value {} ({s:?}) is not a number", i + 1))
            })?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(input_error(format!(
                    "{flag}: value {} is {s}, not a finite number",
                    i + 1
                )))
            }
        })
        .collect()
}
