//! The bridge to other hosts: a run's streams out over Zenoh, the streams allowed in onto the
//! bus, and a remote run mirrored on this host's bus for the tools that read it.
//!
//! Shared memory ends at the machine's edge; Zenoh (TCP only, explicit endpoints, no multicast
//! scouting unless asked) carries the streams between hosts. Every stream goes the same way:
//! a Zenoh sample on `cablearm/<run>/arm/<stream>` is a 40-byte header (the source publisher,
//! its `seq`, its publish time, the bridge's send time) and then the stream's CDR payload, the
//! same bytes a recording holds ([`wire`]), so hosts of any CPU architecture read them alike.
//!
//! - [`run`]: the `bridge` process ([`process`]). By default every stream goes out and nothing
//!   comes in; a stream taken in must be asked for, is refused if this host publishes it, and
//!   is published as the source published it (joint targets then pass the decoupler's guard as
//!   local ones do). The bridge reads the bus as an observer and never waits for the network,
//!   so a slow or cut link cannot delay the control path.
//! - [`Mirror`]: a remote run on this host's bus, for `monitor --connect` and `view
//!   --connect`, with the link's outages and the clock offset ([`link`]).

#![warn(missing_docs)]

mod args;
mod error;
mod inbound;
pub mod link;
mod mirror;
pub mod process;
pub mod session;
pub mod wire;

pub use args::BridgeArgs;
pub use error::{parse_streams, BridgeError};
pub use mirror::{Mirror, MirrorOptions};
pub use process::{run, BridgeOptions, BridgeSummary, RunAnswer};
pub use session::{check_endpoint, Endpoints};

/// Prints a bridge's summary on stderr: one line, or JSON on stdout with `json`.
pub fn print(summary: &BridgeSummary, json: bool) {
    if json {
        println!("{}", serde_json::to_string(summary).unwrap_or_default());
        return;
    }
    let sent: u64 = summary.sent.values().sum();
    let gaps: u64 = summary.local_gaps.values().sum();
    eprintln!(
        "bridge: run {}: {sent} samples sent ({gaps} lost before sending), {} received, {} \
         refused, {} dropped, link lost {} times",
        summary.run, summary.received, summary.rejected, summary.dropped, summary.link_losses
    );
}
