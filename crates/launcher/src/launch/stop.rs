//! The fourth phase: the set stopped in the topology's order, and what the run's ending means.

use super::prepare::Prepared;
use super::start::ProcessSet;
use super::{Error, STOP_EXIT_CODE};
use crate::Ending;
use bus::topology::{self, Role, TOPOLOGY};
use bus::Process;
use std::path::Path;
use std::time::Duration;

/// How long a stopped child of the control path may take to end before it is killed: it only
/// has to leave its loop.
const GRACE: Duration = Duration::from_secs(5);
/// The recorder writes out what it still has queued and closes the file, which on a loaded
/// machine can take long; killing it would cut the recording. It is waited for as long as its
/// file grows, and killed only once the file has not grown for this long.
const RECORDER_STALL: Duration = Duration::from_secs(10);

impl ProcessSet {
    /// Stops the set after `ending` and removes what dead children left on the bus. Returns
    /// whether a protective stop ended the mission; a child that ended on its own otherwise (or
    /// a failed planner) is [`Error::ChildEnded`].
    pub fn stop(&mut self, run: &Prepared, ending: Ending) -> Result<bool, Error> {
        // The source's end ends the run.
        let source = TOPOLOGY
            .iter()
            .find(|n| n.role == Role::Source)
            .map_or("", |n| n.process.name());
        let mut stopped = false;
        match ending {
            Ending::Exited { name, status } if name == source && status.success() => {
                self.stop_in_order(&run.record);
            }
            // The supervisor stopped the arm, and the planner ended the mission.
            Ending::Exited { name, status }
                if name == source && status.code() == Some(STOP_EXIT_CODE.into()) =>
            {
                self.stop_in_order(&run.record);
                stopped = true;
            }
            Ending::Exited { name, status } => {
                self.stop_in_order(&run.record);
                self.tidy(&run.id);
                return Err(Error::ChildEnded { name, status });
            }
            Ending::Stopped | Ending::TimedOut => {
                self.stop_in_order(&run.record);
                eprintln!("cablearm: stopped by signal; the recording is closed");
            }
        }
        self.tidy(&run.id);
        Ok(stopped)
    }

    /// The topology's stop order: the control path, then the recorder for as long as its file
    /// (`record`) grows, then anything left (a child that has ended already is skipped).
    fn stop_in_order(&mut self, record: &Path) {
        for process in topology::stop_order() {
            let recorder = TOPOLOGY
                .iter()
                .any(|n| n.process == process && n.role == Role::Recorder);
            if recorder {
                // The bridge before the recorder: it sends on what the others sent last.
                self.sup
                    .stop_while_progressing(Process::Bridge.name(), GRACE, || 0);
                self.sup
                    .stop_while_progressing(process.name(), RECORDER_STALL, || {
                        std::fs::metadata(record).map_or(0, |m| m.len())
                    });
            } else {
                self.sup.stop_while_progressing(process.name(), GRACE, || 0);
            }
        }
        self.sup.shutdown(&[], GRACE);
    }

    /// Once the set is down: what a killed child left on the bus goes too, so nothing of the run
    /// stays (the launcher's own node, the last, then removes the run's last file).
    fn tidy(&self, id: &str) {
        let n = self.bus.cleanup_dead_nodes();
        if n > 0 {
            tracing::debug!("removed {n} dead nodes of run {id}");
        }
    }
}
