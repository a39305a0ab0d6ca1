//! The two metadata records of a recording, typed: [`RunInfo`], the `run` record the monitor
//! writes first (what the run is), and [`RecordingInfo`], the `recording` record it writes
//! last (how the recording went). In the file each is an MCAP metadata record, a map of strings
//! to strings: `to_metadata` makes that map and `from_metadata` reads it back.
//!
//! Reading never fails: every entry is optional (an older file, a foreign one, a recording whose
//! writer was killed before its last record), and an entry that does not hold what its key says
//! is kept among the record's other entries, so any map reads back into the same map.

use std::collections::BTreeMap;

/// The key of the run's id in the `run` record.
const RUN_ID: &str = "run_id";
/// The key of the scenario (TOML text) in the `run` record.
const SCENARIO: &str = "scenario";
/// The key of the segment names (a JSON list) in the `run` record.
const SEGMENTS: &str = "segments";
/// The key of why the recording ended in the `recording` record.
const ENDED: &str = "ended";
/// After a topic: the key of the samples received on it, in the `recording` record.
const RECEIVED: &str = ".received";
/// After a topic: the key of the samples lost on it, in the `recording` record.
const GAPS: &str = ".gaps";

/// The `run` metadata record: the run's id and what its launcher said about it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunInfo {
    /// `run_id`: the run's id (the monitor always writes one).
    pub run_id: Option<String>,
    /// `scenario`: the run's scenario, as TOML text.
    pub scenario: Option<String>,
    /// `segments`: the mission's segment names in the order of [`JointTarget::segment`], as the
    /// text of a JSON list of strings (read as such by whoever uses them).
    ///
    /// [`JointTarget::segment`]: crate::JointTarget::segment
    pub segments: Option<String>,
    /// Every other entry, as given (the launcher's `rate_hz` and `lockstep`, a user's
    /// `--meta KEY=VALUE`).
    pub other: BTreeMap<String, String>,
}

impl RunInfo {
    /// The name of the record in the file.
    pub const NAME: &'static str = "run";

    /// The record's entries, as written to the file.
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut meta = self.other.clone();
        for (key, value) in [
            (RUN_ID, &self.run_id),
            (SCENARIO, &self.scenario),
            (SEGMENTS, &self.segments),
        ] {
            if let Some(v) = value {
                meta.insert(key.to_string(), v.clone());
            }
        }
        meta
    }

    /// The record read from its entries; any entry may be missing.
    pub fn from_metadata(meta: &BTreeMap<String, String>) -> RunInfo {
        let mut other = meta.clone();
        RunInfo {
            run_id: other.remove(RUN_ID),
            scenario: other.remove(SCENARIO),
            segments: other.remove(SEGMENTS),
            other,
        }
    }
}

/// What the recorder counted on one topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecorderCounts {
    /// `<topic>.received`: samples received (and recorded).
    pub received: Option<u64>,
    /// `<topic>.gaps`: samples lost on the bus (`seq` gaps).
    pub gaps: Option<u64>,
}

/// The `recording` metadata record: why the recording ended and what the recorder counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordingInfo {
    /// `ended`: why the recording ended (the monitor's end reason: `signal`, `run_ended`,
    /// `quit`).
    pub ended: Option<String>,
    /// The recorder's counts by topic.
    pub streams: BTreeMap<String, RecorderCounts>,
    /// Every other entry, as found (nothing the monitor writes; a count that is not a number).
    pub other: BTreeMap<String, String>,
}

impl RecordingInfo {
    /// The name of the record in the file.
    pub const NAME: &'static str = "recording";

    /// The record's entries, as written to the file.
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut meta = self.other.clone();
        if let Some(ended) = &self.ended {
            meta.insert(ENDED.to_string(), ended.clone());
        }
        for (topic, counts) in &self.streams {
            for (suffix, count) in [(RECEIVED, counts.received), (GAPS, counts.gaps)] {
                if let Some(n) = count {
                    meta.insert(format!("{topic}{suffix}"), n.to_string());
                }
            }
        }
        meta
    }

    /// The record read from its entries; any entry may be missing, and a count that is not a
    /// number is as if missing (it stays among [`RecordingInfo::other`]).
    pub fn from_metadata(meta: &BTreeMap<String, String>) -> RecordingInfo {
        let mut info = RecordingInfo::default();
        for (key, value) in meta {
            if key == ENDED {
                info.ended = Some(value.clone());
                continue;
            }
            let count = |suffix| Some((key.strip_suffix(suffix)?, value.parse::<u64>().ok()?));
            if let Some((topic, n)) = count(RECEIVED) {
                info.streams.entry(topic.to_string()).or_default().received = Some(n);
            } else if let Some((topic, n)) = count(GAPS) {
                info.streams.entry(topic.to_string()).or_default().gaps = Some(n);
            } else {
                info.other.insert(key.clone(), value.clone());
            }
        }
        info
    }

    /// What the recorder counted on `topic`: nothing when the record says nothing of it.
    pub fn counts(&self, topic: &str) -> RecorderCounts {
        self.streams.get(topic).copied().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(entries: &[(&str, &str)]) -> BTreeMap<String, String> {
        entries
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn the_run_record_reads_back_into_the_same_entries() {
        let meta = map(&[
            ("run_id", "r7"),
            ("rate_hz", "1000"),
            ("lockstep", "true"),
            ("scenario", "[mission]\nrate = 1000"),
            ("segments", r#"["lift","reach"]"#),
        ]);
        let run = RunInfo::from_metadata(&meta);
        assert_eq!(run.run_id.as_deref(), Some("r7"));
        assert_eq!(run.segments.as_deref(), Some(r#"["lift","reach"]"#));
        assert_eq!(run.other, map(&[("rate_hz", "1000"), ("lockstep", "true")]));
        assert_eq!(run.to_metadata(), meta);
        assert_eq!(RunInfo::from_metadata(&BTreeMap::new()), RunInfo::default());
    }

    #[test]
    fn the_recording_record_reads_back_into_the_same_entries() {
        let meta = map(&[
            ("ended", "signal"),
            ("/arm/joint_target.received", "397"),
            ("/arm/joint_target.gaps", "7"),
            ("/arm/status.received", "12"),
            ("/arm/status.gaps", "many"),
            ("note", "x"),
        ]);
        let rec = RecordingInfo::from_metadata(&meta);
        assert_eq!(rec.ended.as_deref(), Some("signal"));
        assert_eq!(
            rec.counts("/arm/joint_target"),
            RecorderCounts {
                received: Some(397),
                gaps: Some(7)
            }
        );
        // A count that is not a number is not a count; a topic not named has none.
        assert_eq!(rec.counts("/arm/status").gaps, None);
        assert_eq!(rec.counts("/arm/cable_state"), RecorderCounts::default());
        assert_eq!(
            rec.other,
            map(&[("/arm/status.gaps", "many"), ("note", "x")])
        );
        assert_eq!(rec.to_metadata(), meta);
        assert!(RecordingInfo::default().to_metadata().is_empty());
    }
}
