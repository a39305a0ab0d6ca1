//! The Zenoh session of a bridge or a mirror: peer mode, TCP only, the endpoints given, no
//! multicast scouting unless asked.

use std::str::FromStr;

use zenoh::Wait;

use crate::BridgeError;

/// How long a sample may wait for room in the sending queue before it is dropped (µs).
pub const DROP_WAIT_US: u64 = 20_000;

/// Where a bridge listens and what it connects to.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Endpoints {
    /// Endpoints to listen on (`tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to (`tcp/10.0.0.1:7447`); retried until they answer, and again
    /// whenever a link is lost.
    pub connect: Vec<String>,
    /// Find other hosts by UDP multicast too (off: only the endpoints given).
    pub scout: bool,
}

impl Endpoints {
    /// Checks every endpoint: a TCP endpoint Zenoh can parse (`tcp/HOST:PORT`), and at least
    /// one in all.
    pub fn check(&self) -> Result<(), BridgeError> {
        if self.listen.is_empty() && self.connect.is_empty() {
            return Err(BridgeError::NoEndpoint);
        }
        for e in self.listen.iter().chain(&self.connect) {
            check_endpoint(e)?;
        }
        Ok(())
    }

    /// The Zenoh configuration of these endpoints.
    pub fn config(&self) -> Result<zenoh::Config, BridgeError> {
        self.check()?;
        let mut c = zenoh::Config::default();
        let json = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        let set = |c: &mut zenoh::Config, key: &str, value: String| {
            c.insert_json5(key, &value)
                .map_err(|e| BridgeError::Config(format!("{key} = {value}: {e}")))
        };
        set(&mut c, "mode", "\"peer\"".into())?;
        set(&mut c, "listen/endpoints", json(&self.listen))?;
        set(&mut c, "connect/endpoints", json(&self.connect))?;
        // Reconnect soon after a link comes back (the default waits up to 4 s).
        set(
            &mut c,
            "connect/retry",
            "{period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2}".into(),
        )?;
        // A busy host can hold Zenoh's sending thread off for milliseconds: a deeper queue, and
        // a longer wait before a sample is dropped, so that only a link that cannot take them
        // loses samples (the defaults are 2 batches and 1 ms).
        set(&mut c, "transport/link/tx/queue/size/data", "16".into())?;
        set(
            &mut c,
            "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
            DROP_WAIT_US.to_string(),
        )?;
        set(&mut c, "scouting/multicast/enabled", self.scout.to_string())?;
        Ok(c)
    }

    /// Opens the session.
    pub fn open(&self) -> Result<zenoh::Session, BridgeError> {
        let config = self.config()?;
        zenoh::open(config)
            .wait()
            .map_err(|e| BridgeError::Open(one_line(&*e)))
    }
}

/// Checks one endpoint: TCP, and parsed by Zenoh.
pub fn check_endpoint(e: &str) -> Result<(), BridgeError> {
    if !e.starts_with("tcp/") {
        return Err(BridgeError::Endpoint {
            endpoint: e.into(),
            why: "only tcp/HOST:PORT endpoints are supported".into(),
        });
    }
    zenoh::config::EndPoint::from_str(e).map_err(|err| BridgeError::Endpoint {
        endpoint: e.into(),
        why: one_line(&*err),
    })?;
    let addr = e.trim_start_matches("tcp/");
    let port = addr.rsplit_once(':').map(|(_, p)| p);
    if port.is_none_or(|p| p.parse::<u16>().is_err()) {
        return Err(BridgeError::Endpoint {
            endpoint: e.into(),
            why: "it has no port (tcp/HOST:PORT)".into(),
        });
    }
    Ok(())
}

/// A Zenoh error on one line.
pub(crate) fn one_line(e: &(dyn std::error::Error + Send + Sync)) -> String {
    e.to_string().replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_tcp_endpoints_with_a_port_are_taken() {
        for good in ["tcp/127.0.0.1:7447", "tcp/0.0.0.0:0", "tcp/[::1]:7447"] {
            assert_eq!(check_endpoint(good), Ok(()), "{good}");
        }
        for bad in [
            "udp/127.0.0.1:7447",
            "127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/h:99999",
        ] {
            let e = check_endpoint(bad).unwrap_err();
            assert!(e.to_string().contains(bad), "{bad}: {e}");
        }
        assert_eq!(Endpoints::default().check(), Err(BridgeError::NoEndpoint));
    }

    #[test]
    fn the_config_has_the_endpoints_and_no_multicast_by_default() {
        let e = Endpoints {
            listen: vec!["tcp/127.0.0.1:7447".into()],
            connect: vec!["tcp/10.0.0.2:7447".into()],
            scout: false,
        };
        let c = e.config().unwrap();
        assert_eq!(c.get_json("mode").unwrap(), "\"peer\"");
        assert!(c
            .get_json("listen/endpoints")
            .unwrap()
            .contains("tcp/127.0.0.1:7447"));
        assert!(c
            .get_json("connect/endpoints")
            .unwrap()
            .contains("tcp/10.0.0.2:7447"));
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
    }
}
