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
    /// [default: every stream not taken in]
    #[arg(long, value_name = "STREAMS")]
    pub out: Option<String>,
    /// The streams taken in from other hosts onto this bus, as their source published them:
    /// `none`, or names as for --out. A stream this host already publishes is refused; joint
    /// targets taken in pass the decoupler's guard as local ones do
    #[arg(long = "in", value_name = "STREAMS", default_value = "none")]
    pub inbound: String,
    /// Before subscribing on the bus, wait until another host subscribes to every stream sent
    /// out, so that whatever waits for the bridge's readers (a launch, `play
    /// --wait-for-readers`) sends nothing that host misses
    #[arg(long)]
    pub wait_for_remote: bool,
    /// Find other hosts by UDP multicast scouting too (off: only the endpoints given)
    #[arg(long)]
    pub scout: bool,
    /// Add KEY=VALUE to the run's metadata as other hosts are told it (repeatable)
    #[arg(long = "meta", value_name = "KEY=VALUE", value_parser = key_value)]
    pub meta: Vec<(String, String)>,
    /// Run every thread of the bridge (Zenoh's too) under SCHED_FIFO at this priority (1 to 98),
    /// below the control path's: what the launcher gives its bridge in a real-time run. Where
    /// not permitted, a warning and the normal priority
    #[arg(long, value_name = "PRIORITY", value_parser = clap::value_parser!(i32).range(1..=98))]
    pub realtime: Option<i32>,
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
        let inbound = parse_streams(&self.inbound)?;
        let opts = BridgeOptions {
            run: self.run.clone(),
            wait: self.wait,
            endpoints: Endpoints {
                listen: self.listen.clone(),
                connect: self.connect.clone(),
                scout: self.scout,
            },
            out: match &self.out {
                Some(list) => parse_streams(list)?,
                None => bus::Stream::ALL
                    .into_iter()
                    .filter(|s| !inbound.contains(s))
                    .collect(),
            },
            inbound,
            wait_for_remote: self.wait_for_remote,
            metadata: self.meta.clone(),
            realtime: self.realtime,
            ..BridgeOptions::default()
        };
        opts.check()?;
        Ok(opts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::Stream;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: BridgeArgs,
    }

    fn options(args: &[&str]) -> Result<BridgeOptions, BridgeError> {
        let mut all = vec!["bridge", "--listen", "tcp/127.0.0.1:7447"];
        all.extend(args);
        Cli::try_parse_from(all).unwrap().args.options()
    }

    #[test]
    fn by_default_every_stream_not_taken_in_goes_out() {
        assert_eq!(options(&[]).unwrap().out, Stream::ALL.to_vec());
        let o = options(&["--in", "joint_target"]).unwrap();
        assert_eq!(o.inbound, vec![Stream::JointTarget]);
        assert_eq!(o.out.len(), Stream::COUNT - 1);
        assert!(!o.out.contains(&Stream::JointTarget), "{:?}", o.out);
        // Asked for both ways, it is refused.
        let both = options(&["--in", "joint_target", "--out", "all"]).unwrap_err();
        assert!(
            matches!(both, BridgeError::BothWays(Stream::JointTarget)),
            "{both}"
        );
    }
}
