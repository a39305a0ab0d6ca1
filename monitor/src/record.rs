//! The MCAP recorder: one schema and one channel per stream, chunks (LZ4 by default) closed at
//! least twice a second, a "run" metadata record first and a "recording" one last (their entries:
//! `bus::recording_info`); written on a thread of its own.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::recording_info::{RecordingInfo, RunInfo};
use bus::{Decoded, PerStream, Stream, CDR_HEADER, MESSAGE_ENCODING, SCHEMA_ENCODING};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use crate::MonitorError;

/// How often the open chunk is closed and written out (its index and CRC with it); what a
/// `kill -9` loses is less, as the reader takes what decompresses of the open chunk.
pub(crate) const FLUSH_PERIOD: Duration = Duration::from_millis(500);
/// How often the writer thread takes what was queued: a few hundred messages a round in real
/// time, well inside the queue in lockstep.
const POLL_PERIOD: Duration = Duration::from_millis(10);
/// Niceness of the writer thread when the run has no real-time scheduling. Compressing a chunk
/// takes milliseconds of CPU in one go; at the lowest priority it runs in the gaps between the
/// run's wake-ups instead of in front of them (the recorder's own wake-ups included), and it
/// still runs whenever a core is idle. Under load it starves: see [`WriterPriority::Fifo`].
pub(crate) const WRITER_NICE: i32 = 19;

/// How the writer thread is scheduled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum WriterPriority {
    /// The normal policy at this nice value.
    Nice(i32),
    /// `SCHED_FIFO` at this priority: in a real-time run, the lowest (1), below the control
    /// path and the reader, which it can then never delay, but above every normal process, so
    /// a busy machine cannot starve it until its queue fills and stalls the reader.
    Fifo(i32),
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

/// Batches the receive loop may be ahead of the file writer: a batch is one wake-up's
/// messages, so at least 65,536 messages, about 13 s of a real-time run's streams at 1 kHz
/// (~5 MB). A full queue makes the receive loop wait.
const QUEUE: usize = 1 << 16;
/// Emptied batches the writer hands back for reuse; more are dropped.
const SPARE: usize = 16;

/// The messages of one wake-up, their CDR payloads back to back in one buffer: queuing a
/// sample copies it once, and once the writer has handed a few batches back, allocates nothing.
#[derive(Default)]
struct Batch {
    /// Each message's stream, its header and its payload's length (bytes), in order.
    messages: Vec<(Stream, MessageHeader, usize)>,
    /// The payloads, one after the other.
    payloads: Vec<u8>,
}

impl Batch {
    fn push(&mut self, stream: Stream, header: MessageHeader, body: &[u8]) {
        self.payloads.extend_from_slice(&CDR_HEADER);
        self.payloads.extend_from_slice(body);
        self.messages
            .push((stream, header, CDR_HEADER.len() + body.len()));
    }

    fn is_empty(&self) -> bool {
        self.messages.is_empty()
    }

    fn clear(&mut self) {
        self.messages.clear();
        self.payloads.clear();
    }
}

/// Writes every sample to an MCAP file, on a thread of its own: the receive loop only stamps a
/// sample and adds it to the wake-up's batch, handed to the writer in one go
/// ([`Recorder::hand_over`]), so compression and disk writes never delay a wake-up (nor an ack).
pub(crate) struct Recorder {
    queue: Option<SyncSender<Job>>,
    /// What this wake-up received so far.
    batch: Batch,
    /// Batches the writer has emptied, for reuse.
    spare: Receiver<Batch>,
    thread: Option<JoinHandle<Result<(), MonitorError>>>,
    path: PathBuf,
    last_log_time: u64,
}

/// What the writer thread is asked to do.
enum Job {
    /// The messages of a wake-up.
    Batch(Batch),
    /// The "recording" metadata record (none when it says nothing), the summary and the
    /// footer; then the thread ends.
    Finish(RecordingInfo),
}

/// The writer thread's state.
struct FileWriter {
    writer: Writer<BufWriter<File>>,
    path: PathBuf,
    channels: PerStream<u16>,
    unflushed: bool,
    last_flush: Instant,
    /// Where emptied batches go back to the receive loop.
    spare: SyncSender<Batch>,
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
        let (give_back, spare) = sync_channel(SPARE);
        let file = FileWriter::create(path, run, compression, give_back)?;
        let (queue, jobs) = sync_channel(QUEUE);
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || {
                match writer {
                    WriterPriority::Nice(n) => set_thread_nice(n),
                    WriterPriority::Fifo(p) => {
                        if !realtime::enter("recorder's writer", p, false).is_realtime() {
                            set_thread_nice(WRITER_NICE);
                        }
                    }
                }
                file.serve(&jobs)
            })
            .map_err(|e| MonitorError::Record {
                path: path.to_path_buf(),
                source: format!("cannot start the writer thread: {e}").into(),
            })?;
        Ok(Recorder {
            queue: Some(queue),
            batch: Batch::default(),
            spare,
            thread: Some(thread),
            path: path.to_path_buf(),
            last_log_time: 0,
        })
    }

    /// The file written.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Adds `sample`, received at wall time `received_ns` (ns since the epoch), to the batch as
    /// one message: `log_time` the receive time (made strictly increasing within the file),
    /// `publish_time` the sample's `stamp_ns`, `sequence` its `seq` (wrapping at 2³²). The
    /// writer gets it with the batch, at [`Recorder::hand_over`].
    pub(crate) fn write(&mut self, sample: &Decoded, received_ns: u64) {
        let log_time = received_ns.max(self.last_log_time + 1);
        self.last_log_time = log_time;
        let header = MessageHeader {
            channel_id: 0, // set by the writer
            sequence: sample.seq() as u32,
            log_time,
            publish_time: sample.stamp_ns(),
        };
        self.batch.push(sample.stream(), header, sample.bytes());
    }

    /// Hands the batch to the writer (nothing when it is empty), and starts the next one in a
    /// batch the writer has emptied, if one is back. Fails with the writer's error once it
    /// has failed.
    pub(crate) fn hand_over(&mut self) -> Result<(), MonitorError> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let next = self.spare.try_recv().unwrap_or_default();
        let full = std::mem::replace(&mut self.batch, next);
        self.send(Job::Batch(full))
    }

    fn send(&mut self, job: Job) -> Result<(), MonitorError> {
        let sent = self.queue.as_ref().is_some_and(|q| q.send(job).is_ok());
        if sent {
            return Ok(());
        }
        // The writer has stopped: its result says why.
        self.queue = None;
        Err(self.join().err().unwrap_or_else(|| MonitorError::Record {
            path: self.path.clone(),
            source: "the writer thread has stopped".into(),
        }))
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
        self.hand_over()?;
        self.send(Job::Finish(recording))?;
        self.queue = None;
        self.join()?;
        Ok(self.path.clone())
    }
}

impl Drop for Recorder {
    /// Without [`Recorder::finish`] (an error elsewhere): the writer still writes what was
    /// received and closes the file properly.
    fn drop(&mut self) {
        let _ = self.hand_over();
        if let Some(q) = self.queue.take() {
            let _ = q.send(Job::Finish(RecordingInfo::default()));
        }
        let _ = self.join();
    }
}

impl FileWriter {
    fn create(
        path: &Path,
        run: &RunInfo,
        compression: scenario::Compression,
        spare: SyncSender<Batch>,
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
            spare,
        })
    }

    fn error(&self, e: impl Into<crate::options::Cause>) -> MonitorError {
        MonitorError::Record {
            path: self.path.clone(),
            source: e.into(),
        }
    }

    /// Writes what was queued every [`POLL_PERIOD`], closing the open chunk every
    /// [`FLUSH_PERIOD`] when something was written since, until asked to finish (or the queue is
    /// dropped). The thread sleeps between rounds instead of waiting on the queue, so queuing a
    /// sample never has to wake it: the receive loop pays no system call per sample.
    fn serve(mut self, jobs: &Receiver<Job>) -> Result<(), MonitorError> {
        loop {
            loop {
                match jobs.try_recv() {
                    Ok(Job::Batch(batch)) => self.write(batch)?,
                    Ok(Job::Finish(recording)) => return self.finish(recording),
                    Err(TryRecvError::Empty) => break,
                    Err(TryRecvError::Disconnected) => {
                        return self.finish(RecordingInfo::default())
                    }
                }
            }
            if self.unflushed && self.last_flush.elapsed() >= FLUSH_PERIOD {
                self.writer.flush().map_err(|e| self.error(e))?;
                self.unflushed = false;
                self.last_flush = Instant::now();
            }
            std::thread::sleep(POLL_PERIOD);
        }
    }

    /// Writes a batch's messages, then hands it back emptied.
    fn write(&mut self, mut batch: Batch) -> Result<(), MonitorError> {
        let mut at = 0;
        for (stream, header, len) in &mut batch.messages {
            header.channel_id = self.channels[*stream];
            let payload = &batch.payloads[at..at + *len];
            at += *len;
            self.writer
                .write_to_known_channel(header, payload)
                .map_err(|e| self.error(e))?;
        }
        self.unflushed |= !batch.is_empty();
        batch.clear();
        // A full stock of spares (or a receive loop gone): this one is dropped.
        let _ = self.spare.try_send(batch);
        Ok(())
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

    #[test]
    fn a_batch_the_writer_emptied_is_reused_and_every_message_reaches_the_file() {
        let dir = std::env::temp_dir().join(format!("cablearm-batches-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("batches.mcap");
        let mut r = Recorder::create(
            &path,
            &RunInfo::default(),
            WriterPriority::Nice(0),
            scenario::Compression::None,
        )
        .unwrap();
        let mut written = 0u64;
        let mut state: bus::CableState = bytemuck::Zeroable::zeroed();
        let mut write = |r: &mut Recorder| {
            state.seq = written;
            r.write(&Decoded::CableState(state), 1_000 + written);
            written += 1;
        };
        let first = 8;
        for _ in 0..first {
            write(&mut r);
        }
        let size = CDR_HEADER.len() + size_of::<bus::CableState>();
        r.hand_over().unwrap();
        // A fresh batch until the writer has emptied the first one (within its poll period).
        let deadline = Instant::now() + Duration::from_secs(10);
        let reused = loop {
            if r.batch.payloads.capacity() >= first * size {
                break true;
            }
            if Instant::now() > deadline {
                break false;
            }
            std::thread::sleep(POLL_PERIOD);
            write(&mut r);
            r.hand_over().unwrap();
        };
        assert!(reused, "no emptied batch came back");
        assert!(r.batch.is_empty(), "a reused batch still holds messages");
        r.finish(RecordingInfo::default()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let seqs: Vec<u32> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| m.unwrap().sequence)
            .collect();
        assert_eq!(seqs, (0..written as u32).collect::<Vec<_>>());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
