//! Why a launch failed.

use crate::{describe, LaunchError};
use std::path::PathBuf;
use std::process::ExitStatus;

/// Why a launch failed. Each message is one line; the causes are [`std::error::Error::source`]s.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The drives' sync shift does not fit in the control period.
    #[error(
        "drives: sync_shift_ms = {shift_ms} must be below the control period ({period_ms} ms at --rate {rate_hz})"
    )]
    SyncShift {
        /// The scenario's `drives.sync_shift_ms`, ms.
        shift_ms: f64,
        /// The control period, ms.
        period_ms: f64,
        /// The control rate, Hz.
        rate_hz: f64,
    },
    /// The run id cannot be registered (e.g. a live run has it).
    #[error("cannot register run {id}: {error}")]
    Register { id: String, error: std::io::Error },
    /// The recording's directory cannot be made.
    #[error("cannot create the directory of {}", path.display())]
    RecordDir {
        /// The recording.
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The private directory for the recorder's summary cannot be made.
    #[error("cannot create a directory for the recorder's summary")]
    SummaryDir(#[source] std::io::Error),
    /// The running binary, which every child runs again, cannot be found.
    #[error("cannot find the cablearm binary")]
    Exe(#[source] std::io::Error),
    /// The scenario's mission cannot be built.
    #[error(transparent)]
    Mission(#[from] kinematics::KinError),
    /// The run's bus.
    #[error(transparent)]
    Bus(#[from] bus::BusError),
    /// Starting or watching the children.
    #[error(transparent)]
    Supervise(#[from] LaunchError),
    /// A child ended before every process was started.
    #[error("the {name} {} while starting", describe(.status))]
    EndedWhileStarting { name: String, status: ExitStatus },
    /// SIGINT or SIGTERM before every process was started.
    #[error("stopped by signal while starting")]
    StoppedWhileStarting,
    /// The processes did not open their streams in time: what was missing.
    #[error("the processes did not start in time: {}", .missing.join(", "))]
    NotReady { missing: Vec<String> },
    /// A child other than the planner ended on its own, or the planner failed; the others were
    /// stopped.
    #[error("the {name} {}; the others were stopped", describe(.status))]
    ChildEnded { name: String, status: ExitStatus },
    /// The recorder left no summary.
    #[error("the monitor left no summary at {}", path.display())]
    NoSummary {
        /// Where it was to be.
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The recorder's summary is not JSON.
    #[error(transparent)]
    Summary(#[from] serde_json::Error),
    /// The recording to replay cannot be read, or holds no target.
    #[error(transparent)]
    Replay(planner::ProcessError),
    /// The recording to replay holds no `/arm/joint_target` sample.
    #[error("{} holds no /arm/joint_target sample to replay", path.display())]
    NothingToReplay {
        /// The recording.
        path: PathBuf,
    },
    /// The scenario recorded with the run to replay cannot be written for the processes.
    #[error("cannot write the recorded scenario to {}", path.display())]
    RecordedScenario {
        /// Where it was to go.
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The scenario's `[bridge]` cannot be used.
    #[error("{0}")]
    Bridge(String),
    /// A protective stop ended the mission: what stopped the arm, when, in one line.
    #[error("{line}")]
    ProtectiveStop { line: String },
}

impl Error {
    /// Whether the user's input is at fault (the options or the scenario), not the run.
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            Error::SyncShift { .. }
                | Error::Register { .. }
                | Error::Replay(_)
                | Error::NothingToReplay { .. }
                | Error::Bridge(_)
        )
    }
}
