//! The real-time run's recording, read for its gaps, latencies and the pipeline's stages.

use std::collections::{BTreeMap, HashMap};

use bus::{CableCommand, CableState, JointEstimate, Stream};

use crate::lead_ms;

#[derive(Default)]
pub(crate) struct StreamRec {
    pub(crate) count: u64,
    pub(crate) gaps: u64,
    next: Option<u64>,
    pub(crate) latency: Vec<i64>,
}

#[derive(Default)]
pub(crate) struct Recording {
    pub(crate) streams: BTreeMap<String, StreamRec>,
    /// (seq, wall-clock publish time ns) of every target recorded.
    pub(crate) target_wall: Vec<(u64, i64)>,
    pub(crate) decoupler_hop: Vec<i64>,
    pub(crate) drive_hop: Vec<i64>,
    pub(crate) estimate_hop: Vec<i64>,
}

impl Recording {
    pub(crate) fn read(bytes: &[u8]) -> Recording {
        let mut r = Recording::default();
        // Publish times by seq: the drives and the decoupler publish before the first target.
        let mut target_wall: HashMap<u64, i64> = HashMap::new();
        // Commands by stamp: a state answers the command that came `lead` before its own tick
        // (the freshest at its step), not the one it follows, which came `lead` earlier.
        let mut command_wall: HashMap<u64, i64> = HashMap::new();
        let lead_ns = (lead_ms() * 1e6).round() as u64;
        let mut state_wall: HashMap<u64, i64> = HashMap::new();
        for m in mcap::MessageStream::new(bytes).expect("mcap") {
            let m = m.expect("message");
            let data = &m.data[..];
            let word = |at: usize| u64::from_le_bytes(data[4 + at..12 + at].try_into().unwrap());
            let seq = word(0);
            let sec = i32::from_le_bytes(data[20..24].try_into().unwrap());
            let nsec = u32::from_le_bytes(data[24..28].try_into().unwrap());
            let published = i64::from(sec) * 1_000_000_000 + i64::from(nsec);
            let topic = m.channel.topic.clone();
            let s = r.streams.entry(topic.clone()).or_default();
            s.count += 1;
            // The status stream has several publishers: its gaps come from the monitors.
            if topic != Stream::Status.topic() {
                s.gaps += seq.saturating_sub(s.next.unwrap_or(seq));
                s.next = Some(seq + 1);
            }
            s.latency.push(m.log_time as i64 - published);
            match topic.as_str() {
                t if t == Stream::JointTarget.topic() => {
                    r.target_wall.push((seq, published));
                    target_wall.insert(seq, published);
                }
                t if t == Stream::CableCommand.topic() => {
                    let c: CableCommand = bus::decode(data).expect("command");
                    command_wall.insert(c.stamp_ns, published);
                    if let Some(t) = target_wall.get(&c.target_seq) {
                        r.decoupler_hop.push(published - t);
                    }
                }
                t if t == Stream::CableState.topic() => {
                    let c: CableState = bus::decode(data).expect("state");
                    state_wall.insert(seq, published);
                    // Count only the first state that answers a command.
                    if let Some(t) = command_wall.remove(&(c.stamp_ns + lead_ns)) {
                        r.drive_hop.push(published - t);
                    }
                }
                t if t == Stream::JointEstimate.topic() => {
                    let e: JointEstimate = bus::decode(data).expect("estimate");
                    if let Some(t) = state_wall.remove(&e.state_seq) {
                        r.estimate_hop.push(published - t);
                    }
                }
                _ => {}
            }
        }
        r
    }
}
