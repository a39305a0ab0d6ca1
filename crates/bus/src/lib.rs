//! The samples the processes exchange and the shared-memory plumbing (iceoryx2) they exchange
//! them over.
//!
//! - [`samples`]: every stream declared once; from that, one fixed-layout, padding-free
//!   `#[repr(C)]` sample type per [`Stream`], in SI units, its [`Field`] table and [`Decoded`]. Their bytes are, on a little-endian host, exactly the CDR body of the ros2msg schema
//!   each stream publishes ([`Stream::schema_text`]), so a recorder writes them to MCAP as they are.
//! - [`codes`]: the process and state enums and the fault codes carried by [`Status`] and
//!   [`CableState`].
//! - [`cdr`]: the 4-byte CDR header and the copy to and from an MCAP payload.
//! - [`Bus`], [`Publisher`], [`Subscriber`]: one iceoryx2 node per process, one pub/sub service
//!   (history 1, safe overflow) plus an event service of the same name per stream, so a
//!   [`Waiter`] can sleep until data arrives.
//! - [`Waiter`], [`wait_any`]: WaitSet-based waiting on several subscribers, deadlines and an
//!   interval; SIGINT/SIGTERM end the wait ([`stop_requested`]).
//!
//! Every run has its own iceoryx2 prefix derived from the run id and the user ([`run_prefix`]),
//! so runs and parallel tests never see each other's services, and every user has a bus root of
//! their own ([`bus_root`]): a run is its user's alone, nothing of it writable by anyone else.
//! Opening a run sweeps that run's dead nodes; [`sweep_dead_runs`] sweeps what crashed runs left
//! behind.

#![warn(missing_docs)]

#[cfg(not(target_endian = "little"))]
compile_error!(
    "the bus samples are their own CDR little-endian body: a little-endian host is required"
);

#[macro_use]
mod declare;
mod access;
mod bus;
pub mod cdr;
pub mod codes;
mod error;
pub mod field;
pub mod histogram;
pub mod link;
mod per_stream;
mod ports;
mod readers;
pub mod recording_info;
pub mod report;
mod run_files;
pub mod runs;
pub mod samples;
pub mod schema;
pub mod topology;
mod wait;

pub use access::User;
pub use bus::{
    Bus, StreamPorts, DEFAULT_BUFFER, EVENT_ID_MAX, HISTORY, MAX_BUFFER, MAX_NODES, MAX_PUBLISHERS,
    MAX_SUBSCRIBERS,
};
pub use cdr::{cdr_payload, decode, CDR_HEADER, MESSAGE_ENCODING, SCHEMA_ENCODING};
pub use codes::{
    cable_fault, command_mode, drive_mode, fault, injected, recorder_report, target_flag, Fault,
    Process, ProcessState,
};
pub use error::{one_line, BusError};
pub use field::{Elements, Field, FieldType, Value};
pub use per_stream::PerStream;
pub use ports::{Publisher, Subscriber};
pub use readers::{AnyPublisher, AnyReader, CountsReaders, ReaderProbes};
pub use run_files::{bus_root, run_is_live, run_prefix, sweep_dead_runs, Sweep};
pub use samples::{
    angle_name, cable_name, CableCommand, CableState, Decoded, JointEstimate, JointTarget,
    RecorderReport, Sample, Status, Stream, Time, ANGLES, CABLES,
};
pub use wait::{
    stop_requested, tight_timer_slack, wait_any, Ended, Listens, WaitOutcome, Waiter, Wake,
};

/// The iceoryx2 crate this bus is built on, re-exported so callers name the same version
/// (e.g. to attach a [`Subscriber::listener`] to a WaitSet of their own).
pub use iceoryx2;
