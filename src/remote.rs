//! A run on another host, mirrored on this one for the tool that reads it (`--connect`).

use anyhow::Result;

use crate::cli::input_error;

/// Starts the mirror of the run behind `connect` for a monitor, and points `opts` at it: the
/// run, the remote run's metadata before the user's own entries, its scenario's limits (unless
/// `own_scenario`), and the link.
pub fn mirror_for_monitor(
    connect: &[String],
    opts: &mut monitor::MonitorOptions,
    own_scenario: bool,
) -> Result<bridge::Mirror> {
    // At the reader's priority: what arrives is not held back behind the tool's other work.
    let mirror = start(connect, opts.run.clone(), opts.wait, opts.realtime)?;
    opts.run = Some(mirror.run_id().to_string());
    let mut metadata: Vec<(String, String)> = mirror.metadata().clone().into_iter().collect();
    metadata.append(&mut opts.metadata);
    opts.metadata = metadata;
    if !own_scenario {
        if let Some(sc) = remote_scenario(&mirror) {
            opts.limits = monitor::Limits::from_scenario(&sc);
        }
    }
    opts.link = Some(monitor::RemoteLink(mirror.link()));
    Ok(mirror)
}

/// The mirror of the run behind `connect` (`run` if named), waiting for it with `wait`, its
/// threads under `SCHED_FIFO` at `realtime` if given.
pub fn start(
    connect: &[String],
    run: Option<String>,
    wait: bool,
    realtime: Option<i32>,
) -> Result<bridge::Mirror> {
    let opts = bridge::MirrorOptions {
        connect: connect.to_vec(),
        run,
        wait,
        // The tool's own readers: it gets every sample from the first.
        readers: 1,
        realtime,
    };
    bridge::Mirror::start(&opts).map_err(|e| match e.is_input() {
        true => input_error(e.to_string()),
        false => e.into(),
    })
}

/// The scenario the remote run's bridge gave, if it gave one that reads.
pub fn remote_scenario(mirror: &bridge::Mirror) -> Option<scenario::Scenario> {
    let text = mirror.metadata().get("scenario")?;
    match scenario::Scenario::from_toml_str(text) {
        Ok(sc) => Some(sc),
        Err(e) => {
            tracing::warn!(
                "the remote run's scenario does not read ({}): using the built-in one",
                e.0
            );
            None
        }
    }
}
