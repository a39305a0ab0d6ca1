//! The bridge to other hosts a launch starts (`[bridge]`).

use serde::{Deserialize, Serialize};

/// The bridge a launch starts beside the process set (`[bridge]`): none unless it listens or
/// connects somewhere.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeConfig {
    /// Endpoints to listen on for other hosts, e.g. `["tcp/0.0.0.0:7447"]`.
    pub listen: Vec<String>,
    /// Other hosts' bridges to connect to, e.g. `["tcp/10.0.0.2:7447"]`.
    pub connect: Vec<String>,
    /// The streams sent out: comma-separated names, `all` or `none`.
    pub out: String,
    /// The streams taken in: `none`, or names as for `out`.
    #[serde(rename = "in")]
    pub inbound: String,
    /// Start the mission only once another host subscribes to every stream sent out (within
    /// the launcher's 30 s for the set to be ready), so that it gets every sample.
    pub wait_for_remote: bool,
}

impl Default for BridgeConfig {
    /// No bridge; were one asked for, every stream out and nothing in.
    fn default() -> Self {
        BridgeConfig {
            listen: Vec::new(),
            connect: Vec::new(),
            out: "all".into(),
            inbound: "none".into(),
            wait_for_remote: false,
        }
    }
}

impl BridgeConfig {
    /// Whether a launch starts a bridge: it has an endpoint.
    pub fn enabled(&self) -> bool {
        !self.listen.is_empty() || !self.connect.is_empty()
    }
}
