//! The process set as data: which process publishes and reads which stream, in which order the
//! processes start, and when each counts as ready. The launcher derives from [`TOPOLOGY`] how
//! many readers each stream must have before it starts the next process, and the order it stops
//! them in; a process added here is started and stopped with the others.

use crate::{PerStream, Process, Stream};

/// How a process reads a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reads {
    /// On the control path: a publish wakes it first ([`crate::Bus::subscriber_with_buffer`]).
    Control,
    /// Only watching: woken after every control reader ([`crate::Bus::observer_with_buffer`]).
    Observer,
}

/// What a process does in the set, which decides how it is started and stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A stage of the control path: started first, stopped once the mission is over.
    Control,
    /// Records every stream: started once the control path reads, announces itself when it
    /// has subscribed, stopped last so it writes out everything the others sent.
    Recorder,
    /// Sends the mission: started last, once everything that reads it is ready; its end ends
    /// the run.
    Source,
}

/// One process of the set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Node {
    /// Which process.
    pub process: Process,
    /// Its part in the set.
    pub role: Role,
    /// The streams it publishes.
    pub publishes: &'static [Stream],
    /// The streams it reads in every run, and how; a reader counts once it has subscribed.
    pub reads: &'static [(Stream, Reads)],
}

impl Node {
    /// Whether the next process may start only once this one has announced itself on the bus
    /// (the recorder, so that it is among the readers counted).
    pub const fn announces(&self) -> bool {
        matches!(self.role, Role::Recorder)
    }
}

/// The process set, in start order. Each process is started once every one before it reads
/// what it reads ([`readers_before`]); it is stopped in [`stop_order`].
pub const TOPOLOGY: [Node; 4] = [
    Node {
        process: Process::DriverSim,
        role: Role::Control,
        publishes: &[Stream::CableState, Stream::Status],
        reads: &[(Stream::CableCommand, Reads::Control)],
    },
    Node {
        process: Process::Decoupler,
        role: Role::Control,
        publishes: &[Stream::CableCommand, Stream::JointEstimate, Stream::Status],
        reads: &[
            (Stream::JointTarget, Reads::Control),
            (Stream::CableState, Reads::Control),
        ],
    },
    Node {
        process: Process::Monitor,
        role: Role::Recorder,
        publishes: &[Stream::RecorderReport],
        reads: &[
            (Stream::JointTarget, Reads::Observer),
            (Stream::CableCommand, Reads::Observer),
            (Stream::CableState, Reads::Observer),
            (Stream::JointEstimate, Reads::Observer),
            (Stream::Status, Reads::Observer),
            (Stream::RecorderReport, Reads::Observer),
        ],
    },
    Node {
        process: Process::Planner,
        role: Role::Source,
        publishes: &[Stream::JointTarget, Stream::Status],
        // The statuses (the supervisor's stop); in lockstep also the estimates and the
        // recorder's reports (its acknowledgements), on the control path.
        reads: &[(Stream::Status, Reads::Observer)],
    },
];

/// How many readers each stream has once the processes `nodes` have all subscribed.
pub fn readers(nodes: &[Node]) -> PerStream<usize> {
    let mut n = PerStream::default();
    for node in nodes {
        for (s, _) in node.reads {
            n[*s] += 1;
        }
    }
    n
}

/// The readers each stream must have before process `k` of [`TOPOLOGY`] starts: those of every
/// process started before it.
pub fn readers_before(k: usize) -> PerStream<usize> {
    readers(&TOPOLOGY[..k.min(TOPOLOGY.len())])
}

/// The order the set is stopped in: the source, then the control path from its head (the
/// reverse of the start order), then the recorder, which writes out what the others sent.
pub fn stop_order() -> Vec<Process> {
    let rank = |r: Role| match r {
        Role::Source => 0,
        Role::Control => 1,
        Role::Recorder => 2,
    };
    let mut nodes: Vec<(usize, &Node)> = TOPOLOGY.iter().enumerate().collect();
    nodes.sort_by_key(|(i, n)| (rank(n.role), core::cmp::Reverse(*i)));
    nodes.into_iter().map(|(_, n)| n.process).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stream_has_one_publishing_role_and_a_recorder() {
        for s in Stream::ALL {
            let producers = TOPOLOGY.iter().filter(|n| n.publishes.contains(&s)).count();
            assert!(producers >= 1, "{s} has no producer");
            assert!(
                TOPOLOGY
                    .iter()
                    .any(|n| n.role == Role::Recorder && n.reads.iter().any(|(r, _)| *r == s)),
                "{s} is not recorded"
            );
        }
    }

    #[test]
    fn each_process_starts_once_what_it_feeds_is_read() {
        // Before the recorder: the control path reads targets, commands and states.
        assert_eq!(readers_before(2).values(), &[1, 1, 1, 0, 0, 0]);
        // Before the planner: the control path and the recorder on every stream.
        assert_eq!(readers_before(3).values(), &[2, 2, 2, 1, 1, 1]);
        // What the source sends is read before it starts.
        let source = TOPOLOGY
            .iter()
            .position(|n| n.role == Role::Source)
            .unwrap();
        for s in TOPOLOGY[source].publishes {
            assert!(readers_before(source)[*s] > 0, "{s}");
        }
    }

    #[test]
    fn the_set_stops_from_the_source_down_and_the_recorder_last() {
        assert_eq!(
            stop_order(),
            [
                Process::Planner,
                Process::Decoupler,
                Process::DriverSim,
                Process::Monitor
            ]
        );
    }
}
