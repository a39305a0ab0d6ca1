//! The MCAP recorder: one schema and one channel per stream, chunks (LZ4 by default) closed at
//! least twice a second, a "run" metadata record first and a "recording" one last (their entries:
//! `bus::recording_info`); written on a thread of its own.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::recording_info::{RecordingInfo, RunInfo};
use bus::{Decoded, PerStream, Stream, CDR_HEADER, MESSAGE_ENCODING, SCHEMA_ENCODING};
use bytemuck::Zeroable;
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use crate::MonitorError;

/// How often the open chunk is closed and written out (its index and CRC with it); what a
/// `kill -9` loses is less, as the reader takes what decompresses of the open chunk.
pub(crate) const FLUSH_PERIOD: Duration = Duration::from_millis(500);
/// How often the writer thread takes what was queued: a few hundred messages a round in real
/// time, well inside the queue in lockstep.
const POLL_PERIOD: Duration = Duration::from_millis(10);
/// Niceness of the writer thread while it keeps up. Compressing a block takes up to a
/// millisecond of CPU in one go; at the lowest priority it runs in the gaps between the run's
/// wake-ups instead of in front of them (the recorder's own wake-ups included), any process
/// woken on its core takes the core at once, and it still runs whenever a core is idle. Under
/// load it starves: see [`WriterPriority::WhenBehind`].
pub(crate) const WRITER_NICE: i32 = 19;
/// Bytes waiting in the ring at which [`WriterPriority::WhenBehind`] raises the writer: about
/// half a second of a real-time run's streams.
const RAISE_AT: usize = 1 << 20;
/// Bytes waiting below which a raised writer goes back to [`WRITER_NICE`].
const LOWER_AT: usize = 64 << 10;

/// How the writer thread is scheduled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum WriterPriority {
    /// The normal policy at this nice value.
    Nice(i32),
    /// A real-time run's: [`WRITER_NICE`] while it keeps up, and `SCHED_FIFO` at this priority
    /// (the lowest, 1: below the control path and the reader, above every normal process) from
    /// [`RAISE_AT`] bytes behind until it is back under [`LOWER_AT`]. A busy machine cannot
    /// starve it until its ring fills and stalls the reader, and on a quiet one its bursts of
    /// compression never hold a core that a monitor was woken onto.
    WhenBehind(i32),
}

/// Whether the writer should run raised: `raised` whether it does, `backlog` the bytes
/// waiting for it.
fn raise_writer(raised: bool, backlog: usize) -> bool {
    match raised {
        true => backlog >= LOWER_AT,
        false => backlog >= RAISE_AT,
    }
}

/// Sets the calling thread's nice value to `nice`. On Linux the nice value belongs to the
/// thread, so the recorder's receiving thread keeps its own. Raising one's niceness needs
/// no privilege; should it fail anyway, the thread just runs at the normal priority.
fn set_thread_nice(nice: i32) {
    #[cfg(target_os = "linux")]
    // SAFETY: two system calls on the calling thread that take and return plain integers.
    unsafe {
        let tid = libc::gettid();
        let _ = libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, nice);
    }
}

/// Bytes the receive loop may be ahead of the file writer: about 6 s of a real-time run's
/// streams at 1 kHz. A full ring makes the receive loop wait.
const RING: usize = 16 << 20;
/// How long the receive loop waits before it looks again at a full ring.
const FULL_WAIT: Duration = Duration::from_micros(100);

/// The head of a message in the ring, followed by its `len` bytes of CDR payload.
#[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
struct Head {
    log_time: u64,
    publish_time: u64,
    sequence: u32,
    len: u32,
    /// [`Stream::index`].
    stream: u32,
    pad: u32,
}

/// The bytes of `parts`, one after the other, into the two slices of a ring chunk.
fn scatter(parts: &[&[u8]], (a, b): (&mut [u8], &mut [u8])) {
    let mut at = 0;
    for part in parts {
        let mut part = *part;
        while !part.is_empty() {
            let dst = match at < a.len() {
                true => &mut a[at..],
                false => &mut b[at - a.len()..],
            };
            let k = part.len().min(dst.len());
            dst[..k].copy_from_slice(&part[..k]);
            part = &part[k..];
            at += k;
        }
    }
}

/// Writes every sample to an MCAP file, on a thread of its own: the receive loop only stamps a
/// sample and copies it into a ring of bytes the writer reads, so compression and disk writes
/// never delay a wake-up (nor an ack). The two threads share that fixed ring and nothing else:
/// no lock, and no memory allocated by one and freed by the other, so the writer can run below
/// every other process without ever holding up the receive loop.
pub(crate) struct Recorder {
    ring: rtrb::Producer<u8>,
    /// How the writer is told to finish: the "recording" metadata record.
    finish: Option<SyncSender<RecordingInfo>>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<Result<(), MonitorError>>>,
    path: PathBuf,
    last_log_time: u64,
}

/// What the receive loop and the writer thread see of the writer's state.
#[derive(Debug, Default)]
struct Shared {
    /// The writer thread's id (0 until it runs).
    tid: AtomicI32,
    /// How many times it was raised.
    raises: AtomicU64,
}

/// The writer thread's state.
struct FileWriter {
    writer: Writer<BufWriter<File>>,
    path: PathBuf,
    channels: PerStream<u16>,
    unflushed: bool,
    last_flush: Instant,
    /// A message's payload, when the ring splits it.
    payload: Vec<u8>,
    shared: Arc<Shared>,
    /// With [`WriterPriority::WhenBehind`], the priority to raise it to, until refused.
    raise_to: Option<i32>,
    /// Whether it runs raised now.
    raised: bool,
}

impl Recorder {
    /// Creates (or truncates) `path` and writes the header, the schemas, the channels and the
    /// "run" metadata record `run`, then flushes so even an empty recording is readable; then
    /// starts the writer thread, scheduled as `writer` says; chunks compressed as
    /// `compression` says.
    pub(crate) fn create(
        path: &Path,
        run: &RunInfo,
        writer: WriterPriority,
        compression: scenario::Compression,
    ) -> Result<Recorder, MonitorError> {
        Self::with_ring(path, run, writer, compression, RING)
    }

    fn with_ring(
        path: &Path,
        run: &RunInfo,
        writer: WriterPriority,
        compression: scenario::Compression,
        bytes: usize,
    ) -> Result<Recorder, MonitorError> {
        let shared = Arc::new(Shared::default());
        let mut file = FileWriter::create(path, run, compression, shared.clone())?;
        let (ring, mut queued) = rtrb::RingBuffer::new(bytes);
        let (finish, finished) = sync_channel(1);
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                #[cfg(target_os = "linux")]
                // SAFETY: a plain system call that returns the calling thread's id.
                file.shared
                    .tid
                    .store(unsafe { libc::gettid() }, Ordering::Relaxed);
                match writer {
                    WriterPriority::Nice(n) => set_thread_nice(n),
                    WriterPriority::WhenBehind(p) => {
                        // Not the receive thread's policy, whatever it is.
                        realtime::leave(WRITER_NICE);
                        file.raise_to = Some(p);
                    }
                }
                file.serve(&mut queued, &finished)
            })
            .map_err(|e| MonitorError::Record {
                path: path.to_path_buf(),
                source: format!("cannot start the writer thread: {e}").into(),
            })?;
        Ok(Recorder {
            ring,
            finish: Some(finish),
            shared,
            thread: Some(thread),
            path: path.to_path_buf(),
            last_log_time: 0,
        })
    }

    /// The file written.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Queues `sample`, received at wall time `received_ns` (ns since the epoch), as one
    /// message: `log_time` the receive time (made strictly increasing within the file),
    /// `publish_time` the sample's `stamp_ns`, `sequence` its `seq` (wrapping at 2³²). Waits
    /// while the ring is full; fails with the writer's error once it has failed.
    pub(crate) fn write(&mut self, sample: &Decoded, received_ns: u64) -> Result<(), MonitorError> {
        let log_time = received_ns.max(self.last_log_time + 1);
        self.last_log_time = log_time;
        let body = sample.bytes();
        let head = Head {
            log_time,
            publish_time: sample.stamp_ns(),
            sequence: sample.seq() as u32,
            len: (CDR_HEADER.len() + body.len()) as u32,
            stream: sample.stream().index() as u32,
            pad: 0,
        };
        let n = size_of::<Head>() + head.len as usize;
        // A writer that failed has let go of the ring: say why now, not once it is full.
        if self.ring.is_abandoned() {
            return Err(self.stopped());
        }
        loop {
            if let Ok(mut chunk) = self.ring.write_chunk(n) {
                scatter(
                    &[bytemuck::bytes_of(&head), &CDR_HEADER, body],
                    chunk.as_mut_slices(),
                );
                chunk.commit_all();
                return Ok(());
            }
            if self.ring.is_abandoned() {
                return Err(self.stopped());
            }
            std::thread::sleep(FULL_WAIT);
        }
    }

    /// Why the writer stopped, once it has: its result.
    fn stopped(&mut self) -> MonitorError {
        self.finish = None;
        self.join().err().unwrap_or_else(|| MonitorError::Record {
            path: self.path.clone(),
            source: "the writer thread has stopped".into(),
        })
    }

    fn join(&mut self) -> Result<(), MonitorError> {
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(MonitorError::Record {
                path: self.path.clone(),
                source: "the writer thread panicked".into(),
            }),
            None => Ok(()),
        }
    }

    /// Writes everything queued, then the "recording" metadata record `recording`, the summary
    /// and the footer, and flushes the file.
    pub(crate) fn finish(mut self, recording: RecordingInfo) -> Result<PathBuf, MonitorError> {
        let told = self
            .finish
            .take()
            .is_some_and(|f| f.send(recording).is_ok());
        if !told {
            return Err(self.stopped());
        }
        self.join()?;
        let raises = self.shared.raises.load(Ordering::Relaxed);
        if raises > 0 {
            tracing::info!(
                "recorder's writer fell behind {raises} times and was raised to real time until \
                 it caught up"
            );
        }
        Ok(self.path.clone())
    }
}

impl Drop for Recorder {
    /// Without [`Recorder::finish`] (an error elsewhere): the writer still writes what was
    /// queued and closes the file properly.
    fn drop(&mut self) {
        if let Some(f) = self.finish.take() {
            let _ = f.send(RecordingInfo::default());
        }
        let _ = self.join();
    }
}

impl FileWriter {
    fn create(
        path: &Path,
        run: &RunInfo,
        compression: scenario::Compression,
        shared: Arc<Shared>,
    ) -> Result<FileWriter, MonitorError> {
        let err = |e: &dyn std::fmt::Display| MonitorError::Record {
            path: path.to_path_buf(),
            source: e.to_string().into(),
        };
        let file = File::create(path).map_err(|e| err(&e))?;
        // Not zstd by default: it compresses a block every ~55 ms in 2 to 4 ms of CPU at once,
        // and in a real-time run the writer is above every normal process, so the monitors
        // queued behind it on that core waited as long (their p99 was 3 to 12 times a bare
        // reader's). LZ4 takes at most 0.8 ms a block and a third of the CPU time.
        let compression = match compression {
            scenario::Compression::Lz4 => Some(Compression::Lz4),
            scenario::Compression::Zstd => Some(Compression::Zstd),
            scenario::Compression::None => None,
        };
        let mut writer = WriteOptions::new()
            .compression(compression)
            // zstd's default is a worker thread per core; on a small, loaded machine the
            // recorder should not compete with the control loop for every core.
            .compression_threads(0)
            .profile("")
            .create(BufWriter::new(file))
            .map_err(|e| err(&e))?;
        let mut channels = PerStream::<u16>::default();
        for stream in Stream::ALL {
            let schema = writer
                .add_schema(
                    stream.schema_name(),
                    SCHEMA_ENCODING,
                    stream.schema_text().as_bytes(),
                )
                .map_err(|e| err(&e))?;
            channels[stream] = writer
                .add_channel(schema, stream.topic(), MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(|e| err(&e))?;
        }
        writer
            .write_metadata(&Metadata {
                name: RunInfo::NAME.into(),
                metadata: run.to_metadata(),
            })
            .map_err(|e| err(&e))?;
        writer.flush().map_err(|e| err(&e))?;
        Ok(FileWriter {
            writer,
            path: path.to_path_buf(),
            channels,
            unflushed: false,
            last_flush: Instant::now(),
            payload: Vec::new(),
            shared,
            raise_to: None,
            raised: false,
        })
    }

    fn error(&self, e: impl Into<crate::options::Cause>) -> MonitorError {
        MonitorError::Record {
            path: self.path.clone(),
            source: e.into(),
        }
    }

    /// Writes what was queued every [`POLL_PERIOD`], closing the open chunk every
    /// [`FLUSH_PERIOD`] when something was written since, until asked to finish (or the
    /// recorder is gone). The thread sleeps between rounds instead of waiting on the ring, so
    /// queuing a sample never has to wake it: the receive loop pays no system call per sample.
    fn serve(
        mut self,
        queued: &mut rtrb::Consumer<u8>,
        finish: &Receiver<RecordingInfo>,
    ) -> Result<(), MonitorError> {
        loop {
            // What is asked before the ring is read: everything queued before it is in there.
            let asked = finish.try_recv();
            // Looked at before every message: a writer starved in the middle of a long backlog
            // is raised as soon as it runs at all.
            while {
                self.schedule(queued.slots());
                self.take(queued)?
            } {}
            match asked {
                Ok(recording) => return self.finish(recording),
                Err(TryRecvError::Disconnected) => return self.finish(RecordingInfo::default()),
                Err(TryRecvError::Empty) => {}
            }
            self.schedule(queued.slots());
            if self.unflushed && self.last_flush.elapsed() >= FLUSH_PERIOD {
                self.writer.flush().map_err(|e| self.error(e))?;
                self.unflushed = false;
                self.last_flush = Instant::now();
            }
            std::thread::sleep(POLL_PERIOD);
        }
    }

    /// Writes the oldest message of the ring, if there is one; says whether there was.
    fn take(&mut self, queued: &mut rtrb::Consumer<u8>) -> Result<bool, MonitorError> {
        let mut head = Head::zeroed();
        let Ok(chunk) = queued.read_chunk(size_of::<Head>()) else {
            return Ok(false);
        };
        let (a, b) = chunk.as_slices();
        let bytes = bytemuck::bytes_of_mut(&mut head);
        bytes[..a.len()].copy_from_slice(a);
        bytes[a.len()..].copy_from_slice(b);
        chunk.commit_all();
        // The head and its payload were committed together.
        let chunk = queued
            .read_chunk(head.len as usize)
            .map_err(|_| self.error("a message's payload is missing from the ring"))?;
        let payload = match chunk.as_slices() {
            (a, []) => a,
            (a, b) => {
                self.payload.clear();
                self.payload.extend_from_slice(a);
                self.payload.extend_from_slice(b);
                &self.payload
            }
        };
        let stream = Stream::ALL[head.stream as usize];
        let header = MessageHeader {
            channel_id: self.channels[stream],
            sequence: head.sequence,
            log_time: head.log_time,
            publish_time: head.publish_time,
        };
        let written = self.writer.write_to_known_channel(&header, payload);
        chunk.commit_all();
        written.map_err(|e| self.error(e))?;
        self.unflushed = true;
        Ok(true)
    }

    /// With [`WriterPriority::WhenBehind`]: raises or lowers the thread as [`raise_writer`]
    /// says for `backlog` bytes waiting. A refused raise is said once and not tried again.
    fn schedule(&mut self, backlog: usize) {
        let Some(priority) = self.raise_to else {
            return;
        };
        match (self.raised, raise_writer(self.raised, backlog)) {
            (false, true) => {
                if realtime::enter("recorder's writer, behind", priority, false).is_realtime() {
                    tracing::debug!("recorder's writer: {backlog} bytes behind, raised");
                    self.raised = true;
                    self.shared.raises.fetch_add(1, Ordering::Relaxed);
                } else {
                    self.raise_to = None;
                }
            }
            (true, false) => {
                realtime::leave(WRITER_NICE);
                self.raised = false;
            }
            _ => {}
        }
    }

    fn finish(mut self, recording: RecordingInfo) -> Result<(), MonitorError> {
        let metadata = recording.to_metadata();
        if !metadata.is_empty() {
            self.writer
                .write_metadata(&Metadata {
                    name: RecordingInfo::NAME.into(),
                    metadata,
                })
                .map_err(|e| self.error(e))?;
        }
        self.writer.finish().map_err(|e| self.error(e))?;
        let path = self.path;
        self.writer
            .into_inner()
            .flush()
            .map_err(|e| MonitorError::Record {
                path,
                source: e.into(),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(test: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("cablearm-{test}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A thread's policy (0: `SCHED_OTHER`, 1: `SCHED_FIFO`) and nice value, from `/proc`.
    fn policy_and_nice(tid: i32) -> (u32, i32) {
        let stat = std::fs::read_to_string(format!("/proc/self/task/{tid}/stat")).unwrap();
        let f: Vec<&str> = stat
            .rsplit_once(')')
            .unwrap()
            .1
            .split_whitespace()
            .collect();
        (
            f[38].parse::<u32>().unwrap() & !0x4000_0000,
            f[16].parse().unwrap(),
        )
    }

    fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
        let deadline = Instant::now() + Duration::from_secs(20);
        while !done() {
            assert!(Instant::now() < deadline, "{what}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// The sequence numbers of the messages in the file at `path`, in file order.
    fn sequences(path: &Path) -> Vec<u32> {
        let bytes = std::fs::read(path).unwrap();
        mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().sequence)
            .collect()
    }

    fn state(seq: u64) -> Decoded {
        let mut s: bus::CableState = Zeroable::zeroed();
        s.seq = seq;
        s.dl[7] = seq as f64 * 1e-6;
        Decoded::CableState(s)
    }

    #[test]
    fn between_the_two_marks_the_writer_stays_as_it_is() {
        let between = (LOWER_AT + RAISE_AT) / 2;
        assert!(!raise_writer(false, between));
        assert!(raise_writer(true, between));
        assert!(raise_writer(false, RAISE_AT));
        assert!(!raise_writer(true, LOWER_AT - 1));
    }

    #[test]
    fn through_a_ring_that_wraps_and_fills_every_message_reaches_the_file_whole() {
        let dir = scratch("ring");
        let path = dir.join("ring.mcap");
        // Room for a few messages only: the ring wraps inside messages, and the receive side
        // waits for the writer again and again.
        let one = size_of::<Head>() + CDR_HEADER.len() + size_of::<bus::CableState>();
        let mut r = Recorder::with_ring(
            &path,
            &RunInfo::default(),
            WriterPriority::Nice(0),
            scenario::Compression::None,
            3 * one + one / 3,
        )
        .unwrap();
        let n = 200u64;
        for k in 0..n {
            r.write(&state(k), 1_000 + k).unwrap();
        }
        r.finish(RecordingInfo::default()).unwrap();
        assert_eq!(sequences(&path), (0..n as u32).collect::<Vec<_>>());
        let bytes = std::fs::read(&path).unwrap();
        for (k, m) in mcap::MessageStream::new(&bytes).unwrap().enumerate() {
            let m = m.unwrap();
            let back: bus::CableState = bus::decode(&m.data).unwrap();
            let Decoded::CableState(sent) = state(k as u64) else {
                unreachable!()
            };
            assert_eq!(bytemuck::bytes_of(&back), bytemuck::bytes_of(&sent));
            assert_eq!((m.log_time, m.publish_time), (1_000 + k as u64, 0));
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_writer_behind_is_raised_until_it_has_caught_up() {
        // Whether this process may use SCHED_FIFO at all.
        let permitted = std::thread::spawn(|| {
            let granted = realtime::enter("probe", 1, false).is_realtime();
            realtime::leave(0);
            granted
        })
        .join()
        .unwrap();
        let dir = scratch("raised-writer");
        let path = dir.join("raised.mcap");
        let mut r = Recorder::create(
            &path,
            &RunInfo::default(),
            WriterPriority::WhenBehind(1),
            scenario::Compression::None,
        )
        .unwrap();
        let shared = r.shared.clone();
        wait_for("the writer never started", || {
            shared.tid.load(Ordering::Relaxed) != 0
        });
        let tid = shared.tid.load(Ordering::Relaxed);
        wait_for(
            "the writer is not at nice 19 under the normal policy",
            || policy_and_nice(tid) == (0, WRITER_NICE),
        );
        // A message every millisecond: it keeps up, and is never raised.
        let mut k = 0;
        for _ in 0..50 {
            r.write(&state(k), k).unwrap();
            k += 1;
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(shared.raises.load(Ordering::Relaxed), 0);
        // Messages as fast as they can be queued, until the writer finds itself behind.
        let one = size_of::<Head>() + CDR_HEADER.len() + size_of::<bus::CableState>();
        while permitted && shared.raises.load(Ordering::Relaxed) == 0 {
            r.write(&state(k), k).unwrap();
            k += 1;
            assert!(k * one as u64 <= 100 * RING as u64, "never raised");
        }
        if !permitted {
            for _ in 0..2 * RAISE_AT / one {
                r.write(&state(k), k).unwrap();
                k += 1;
            }
        }
        // Then caught up, and lowered again.
        wait_for("not lowered again", || {
            policy_and_nice(tid) == (0, WRITER_NICE)
        });
        r.finish(RecordingInfo::default()).unwrap();
        assert_eq!(shared.raises.load(Ordering::Relaxed) > 0, permitted);
        assert_eq!(sequences(&path), (0..k as u32).collect::<Vec<_>>());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
