//! What the figures of a run are drawn from, gathered in the same single pass over the file as
//! the analysis, in memory bounded whatever the size of the file.
//!
//! [`PlotSink`] keeps, over mission time (the message's publish time, the sample's
//! `stamp_ns`), decimated series ([`crate::decimate`]) of the joint angles, the cable changes,
//! the tracking error and the clearance, the planned and the reconstructed tip's paths, and per
//! stream its topic, what did not decode and its latencies in log-spaced bins
//! ([`LatencyBins`]: receive log time minus the sample's wall-clock publish time). Messages
//! that do not decode are counted and skipped, and so are values no axis can hold.

use std::collections::BTreeMap;

use bus::recording_info::RunInfo;
use bus::{PerStream, Stream, ANGLES, CABLES};

use crate::analyze::Sink;
use crate::decimate::{PathTrace, TimeSeries, PATH_BUCKETS, SERIES_BUCKETS};
use crate::latency_bins::LatencyBins;
use crate::read::{Event, MessageRef};
use crate::sample::Decoded;
use crate::AnalysisError;

/// Per stream: its topic and what could not be used.
#[derive(Debug, Clone, Default)]
pub struct StreamInfo {
    /// The topic of its first channel, `None` without a channel.
    pub topic: Option<String>,
    /// Messages read.
    pub messages: u64,
    /// Messages whose payload is not one of its samples (skipped).
    pub decode_errors: u64,
    /// Receive log time minus the sample's wall-clock publish time, of every decoded sample.
    pub latency: LatencyBins,
}

/// Takes the events of one pass and keeps what the figures of the run are drawn from; see the
/// module docs.
#[derive(Debug, Clone)]
pub struct PlotSink {
    joints: TimeSeries,
    cables: TimeSeries,
    planned: PathTrace,
    reconstructed: PathTrace,
    tip_error: TimeSeries,
    clearance: TimeSeries,
    streams: PerStream<StreamInfo>,
    t_end_ns: Option<u64>,
    run: Option<BTreeMap<String, String>>,
}

impl Default for PlotSink {
    fn default() -> Self {
        Self::new()
    }
}

impl Sink for PlotSink {
    fn event(&mut self, event: &Event<'_>) -> Result<(), AnalysisError> {
        match event {
            Event::Channel(c) => {
                if let Some(stream) = c.stream {
                    self.streams[stream]
                        .topic
                        .get_or_insert_with(|| c.topic.clone());
                }
            }
            Event::Metadata { name, entries } if *name == RunInfo::NAME && self.run.is_none() => {
                self.run = Some((*entries).clone());
            }
            Event::Message(m) => self.message(m),
            _ => {}
        }
        Ok(())
    }
}

impl PlotSink {
    /// A sink that has seen nothing yet.
    pub fn new() -> Self {
        PlotSink {
            joints: TimeSeries::new(ANGLES, SERIES_BUCKETS),
            cables: TimeSeries::new(CABLES, SERIES_BUCKETS),
            planned: PathTrace::new(PATH_BUCKETS),
            reconstructed: PathTrace::new(PATH_BUCKETS),
            tip_error: TimeSeries::new(1, SERIES_BUCKETS),
            clearance: TimeSeries::new(1, SERIES_BUCKETS),
            streams: PerStream::default(),
            t_end_ns: None,
            run: None,
        }
    }

    fn message(&mut self, m: &MessageRef<'_>) {
        let Some(stream) = m.channel.stream else {
            return;
        };
        let info = &mut self.streams[stream];
        info.messages += 1;
        let Ok(sample) = Decoded::decode(stream, m.data) else {
            info.decode_errors += 1;
            return;
        };
        let t = m.publish_time;
        self.t_end_ns = Some(self.t_end_ns.map_or(t, |e| e.max(t)));
        info.latency
            .record(i128::from(m.log_time) - i128::from(sample.publish_time().as_nanos()));
        let mm = |p: [f64; 3]| p.map(|v| v * 1e3);
        match sample {
            Decoded::JointTarget(s) => {
                self.joints.push(t, &s.q.map(f64::to_degrees));
                self.planned.push(t, mm(s.tip_target));
            }
            Decoded::CableCommand(s) => self.cables.push(t, &s.dl.map(|v| v * 1e3)),
            Decoded::JointEstimate(s) => {
                self.reconstructed.push(t, mm(s.tip));
                self.tip_error.push(t, &[s.tip_error * 1e3]);
                self.clearance.push(t, &[s.clearance * 1e3]);
            }
            Decoded::CableState(_) | Decoded::Status(_) | Decoded::RecorderReport(_) => {}
        }
    }

    /// `/arm/joint_target` angles (°), Theta1 … Theta20.
    pub fn joints(&self) -> &TimeSeries {
        &self.joints
    }

    /// `/arm/cable_command` changes (mm), DeltaL1 … DeltaL30.
    pub fn cables(&self) -> &TimeSeries {
        &self.cables
    }

    /// `/arm/joint_target` `tip_target` (mm, world frame).
    pub fn planned(&self) -> &PathTrace {
        &self.planned
    }

    /// `/arm/joint_estimate` `tip`, reconstructed from the measured cables (mm, world frame).
    pub fn reconstructed(&self) -> &PathTrace {
        &self.reconstructed
    }

    /// `/arm/joint_estimate` `tip_error` (mm).
    pub fn tip_error(&self) -> &TimeSeries {
        &self.tip_error
    }

    /// `/arm/joint_estimate` `clearance` (mm).
    pub fn clearance(&self) -> &TimeSeries {
        &self.clearance
    }

    /// What was seen of `stream`.
    pub fn stream(&self, stream: Stream) -> &StreamInfo {
        &self.streams[stream]
    }

    /// Latest mission time of any decoded sample (ns), `None` without one.
    pub fn t_end_ns(&self) -> Option<u64> {
        self.t_end_ns
    }

    /// The entries of the first `run` metadata record (`run_id`, `scenario`, …), if any.
    pub fn run(&self) -> Option<&BTreeMap<String, String>> {
        self.run.as_ref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::read::ChannelInfo;
    use bus::{JointTarget, MESSAGE_ENCODING, SCHEMA_ENCODING};

    fn channel(id: u16, topic: &str, stream: Stream) -> ChannelInfo {
        ChannelInfo {
            id,
            topic: topic.to_string(),
            schema_id: id,
            schema_name: stream.schema_name().to_string(),
            schema_encoding: SCHEMA_ENCODING.to_string(),
            message_encoding: MESSAGE_ENCODING.to_string(),
            metadata: BTreeMap::new(),
            stream: Some(stream),
        }
    }

    #[test]
    fn keeps_the_first_topic_and_run_and_counts_what_does_not_decode() {
        let mut sink = PlotSink::new();
        let (a, b) = (
            channel(1, "/a", Stream::JointTarget),
            channel(2, "/b", Stream::JointTarget),
        );
        let first = BTreeMap::from([("run_id".to_string(), "r1".to_string())]);
        let second = BTreeMap::from([("run_id".to_string(), "r2".to_string())]);
        let mut t: JointTarget = bytemuck::Zeroable::zeroed();
        t.q[0] = std::f64::consts::FRAC_PI_2;
        t.publish_time = bus::Time::from_nanos(1_000);
        let good = bus::cdr_payload(&t);
        let message = |channel, data, publish_time| {
            Event::Message(MessageRef {
                channel,
                sequence: 0,
                log_time: 6_000,
                publish_time,
                data,
            })
        };
        for e in [
            Event::Channel(&a),
            Event::Channel(&b),
            Event::Metadata {
                name: "run",
                entries: &first,
            },
            Event::Metadata {
                name: "run",
                entries: &second,
            },
            message(&b, &good, 2_000_000),
            message(&a, &good[..8], 3_000_000),
        ] {
            sink.event(&e).unwrap();
        }
        let info = sink.stream(Stream::JointTarget);
        assert_eq!(info.topic.as_deref(), Some("/a"));
        assert_eq!((info.messages, info.decode_errors), (2, 1));
        // 6 µs after its wall-clock publish time.
        assert_eq!(info.latency.len(), 1);
        assert!(info
            .latency
            .bins()
            .iter()
            .all(|&(lo, hi, _)| lo <= 5.0 && 5.0 < hi));
        assert_eq!(sink.run().and_then(|r| r.get("run_id")).unwrap(), "r1");
        // Only the decoded sample counts: degrees at its mission time.
        assert_eq!(sink.t_end_ns(), Some(2_000_000));
        let (_, hi) = sink.joints().extremes().unwrap();
        assert_eq!((hi.value, hi.channel, hi.t_s), (90.0, 0, 0.002));
        assert!(sink.stream(Stream::CableCommand).topic.is_none());
    }
}
