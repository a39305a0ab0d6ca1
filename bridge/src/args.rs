//! The bridge's command-line flags (`cablearm bridge`, and the standalone binary).

use crate::{parse_streams, BridgeError, BridgeOptions, Endpoints};

/// The bridge's flags.
#[derive(Debug, Clone, clap::Args)]
pub struct BridgeArgs {
    /// The run to bridge [default: the only active run]
    #[arg(long, value_name = "ID", value_parser = bus::runs::parse_run_id)]
    pub run: Option<String>,
    /// Wait for the run to become active instead of refusing when it is not
    #[arg(long)]
    pub wait: bool,
    /// Listen for other hosts here (repeatable), e.g. tcp/0.0.0.0:7447
    #[arg(long, value_name = "tcp/HOST:PORT")]
    pub listen: Vec<String>,
    /// Connect to another host's bridge here (repeatable), retried until it answers and
    /// whenever the link is lost, e.g. tcp/10.0.0.1:7447
    #[arg(long, value_name = "tcp/HOST:PORT")]
    pub connect: Vec<String>,
    /// The streams sent out: comma-separated topics or short names, `all` or `none`
    #[arg(long, value_name = "STREAMS", default_value = "all")]
    pub out: String,
    /// The streams taken in from other hosts onto this bus, as their source published them:
    /// `none`, or names as for --out. A stream this host already publishes is refused; joint
    /// targets taken in pass the decoupler's guard as local ones do
    #[arg(long = "in", value_name = "STREAMS", default_value = "none")]
    pub inbound: String,
    /// Before reading the bus, wait until another host subscribes to every stream sent out,
    /// so that it gets every sample from the first
    #[arg(long)]
    pub wait_for_remote: bool,
    /// Find other hosts by UDP multicast scouting too (off: only the endpoints given)
    #[arg(long)]
    pub scout: bool,
    /// Add KEY=VALUE to the run's metadata as other hosts are told it (repeatable)
    #[arg(long = "meta", value_name = "KEY=VALUE", value_parser = key_value)]
    pub meta: Vec<(String, String)>,
    /// Print the summary at the end as JSON
    #[arg(long)]
    pub json: bool,
}

fn key_value(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.is_empty() => Ok((k.into(), v.into())),
        _ => Err(format!("{s:?} is not KEY=VALUE")),
    }
}

impl BridgeArgs {
    /// The options these flags ask for, checked.
    pub fn options(&self) -> Result<BridgeOptions, BridgeError> {
        let opts = BridgeOptions {
            run: self.run.clone(),
            wait: self.wait,
            endpoints: Endpoints {
                listen: self.listen.clone(),
                connect: self.connect.clone(),
                scout: self.scout,
            },
            out: parse_streams(&self.out)?,
            inbound: parse_streams(&self.inbound)?,
            wait_for_remote: self.wait_for_remote,
            metadata: self.meta.clone(),
            ..BridgeOptions::default()
        };
        opts.check()?;
        Ok(opts)
    }
}
