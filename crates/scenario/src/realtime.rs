//! Real-time scheduling of the control path and the recorder (`[realtime]`).

use serde::{Deserialize, Serialize};

use crate::ScenarioError;

/// Real-time scheduling (`[realtime]`): in a real-time run the drives, the decoupler, the
/// planner and the recorder's reader run under `SCHED_FIFO` with their memory locked, so
/// other work on the machine (a build, a busy process at normal priority) cannot hold them off
/// the processor. Where the system does not permit it, each process says so once and runs on
/// at the normal priority. Lockstep runs never use it: they run flat out, and under
/// `SCHED_FIFO` would starve the rest of the machine for the whole run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeConfig {
    /// Ask for real-time scheduling (`cablearm launch --no-realtime` overrides it).
    pub enabled: bool,
    /// The drives' `SCHED_FIFO` priority; the decoupler runs 5 below it, the planner 10 below,
    /// the recorder's reader 20 below and a bridge to other hosts 21 below (see
    /// [`RealtimeRole`]), so the stage nearest the motors wins. 22 to 98.
    pub priority: i32,
    /// Keep the processors out of their idle states while the control path runs: the drives,
    /// the decoupler and the planner each hold the kernel's wake-up latency bound
    /// (`/dev/cpu_dma_latency`) at 0 µs, so an idle core polls instead of sleeping and a
    /// sample wakes its reader without an idle exit first. Costs the idle time's power (on a
    /// virtual machine, the host's CPU while idle); needs root, else each warns once.
    pub cpus_awake: bool,
    /// Run the recorder's reader at the normal priority while every sample reaches it within
    /// 2 ms, and at its `SCHED_FIFO` priority from a later one until 2 s pass without another
    /// (doubled, up to 64 s, for each raise soon after the last): a recorder that keeps up
    /// then never preempts the other monitors, and one that a busy machine holds back is
    /// raised long before its 128-sample buffers fill. `false`: under `SCHED_FIFO` throughout.
    pub recorder_when_late: bool,
    /// Run a launched bridge to other hosts ([`RealtimeRole::Bridge`]) under `SCHED_FIFO`, all
    /// its threads, below the recorder: the machine's other work then does not hold the link
    /// back. `false`: at the normal priority.
    pub bridge: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            priority: 80,
            cpus_awake: true,
            recorder_when_late: true,
            bridge: true,
        }
    }
}

/// A thread that runs under real-time scheduling, by how near the motors it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RealtimeRole {
    /// The drives' step loop.
    Drives,
    /// The decoupler's loop.
    Decoupler,
    /// The planner's tick loop.
    Planner,
    /// The recorder's reading thread (not its file writer).
    Recorder,
    /// Every thread of a bridge to other hosts: below the recorder, as the local recording
    /// comes before a remote one.
    Bridge,
}

impl RealtimeConfig {
    /// Lowest accepted [`RealtimeConfig::priority`]: a bridge runs 21 below it, at 1 or more.
    pub const MIN_PRIORITY: i32 = 22;
    /// Highest accepted [`RealtimeConfig::priority`]: 99 is the kernel's own.
    pub const MAX_PRIORITY: i32 = 98;

    /// The `SCHED_FIFO` priority of `role`.
    pub fn priority_of(&self, role: RealtimeRole) -> i32 {
        self.priority
            - match role {
                RealtimeRole::Drives => 0,
                RealtimeRole::Decoupler => 5,
                RealtimeRole::Planner => 10,
                RealtimeRole::Recorder => 20,
                RealtimeRole::Bridge => 21,
            }
    }

    /// Refuses a priority outside [`Self::MIN_PRIORITY`]..=[`Self::MAX_PRIORITY`], naming the key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if !(Self::MIN_PRIORITY..=Self::MAX_PRIORITY).contains(&self.priority) {
            return Err(ScenarioError(format!(
                "`realtime.priority` = {} must be a whole number from {} to {}",
                self.priority,
                Self::MIN_PRIORITY,
                Self::MAX_PRIORITY
            )));
        }
        Ok(())
    }
}
