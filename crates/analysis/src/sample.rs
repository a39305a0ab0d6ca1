//! The five streams' samples decoded from MCAP payloads, and the names of joints and cables.

use bus::{
    BusError, CableCommand, CableState, JointEstimate, JointTarget, Sample, Status, Stream, Time,
};

/// A decoded sample of one of the five streams (SI units, as on the bus).
#[derive(Debug, Clone, Copy)]
// One lives on the stack per message; boxing the large variants would allocate per message.
#[allow(clippy::large_enum_variant)]
pub enum Decoded {
    /// `/arm/joint_target`.
    JointTarget(JointTarget),
    /// `/arm/cable_command`.
    CableCommand(CableCommand),
    /// `/arm/cable_state`.
    CableState(CableState),
    /// `/arm/joint_estimate`.
    JointEstimate(JointEstimate),
    /// `/arm/status`.
    Status(Status),
}

impl Decoded {
    /// Decodes the CDR payload of a message of `stream` ([`bus::decode`]: little-endian CDR,
    /// exactly the sample's size).
    pub fn decode(stream: Stream, payload: &[u8]) -> Result<Decoded, BusError> {
        Ok(match stream {
            Stream::JointTarget => Decoded::JointTarget(bus::decode(payload)?),
            Stream::CableCommand => Decoded::CableCommand(bus::decode(payload)?),
            Stream::CableState => Decoded::CableState(bus::decode(payload)?),
            Stream::JointEstimate => Decoded::JointEstimate(bus::decode(payload)?),
            Stream::Status => Decoded::Status(bus::decode(payload)?),
        })
    }

    /// The sample's `seq` (per publisher, from 0).
    pub fn seq(&self) -> u64 {
        match self {
            Decoded::JointTarget(s) => s.seq(),
            Decoded::CableCommand(s) => s.seq(),
            Decoded::CableState(s) => s.seq(),
            Decoded::JointEstimate(s) => s.seq(),
            Decoded::Status(s) => s.seq(),
        }
    }

    /// The sample's wall-clock publish time.
    pub fn publish_time(&self) -> Time {
        match self {
            Decoded::JointTarget(s) => s.publish_time(),
            Decoded::CableCommand(s) => s.publish_time(),
            Decoded::CableState(s) => s.publish_time(),
            Decoded::JointEstimate(s) => s.publish_time(),
            Decoded::Status(s) => s.publish_time(),
        }
    }
}

/// The name of joint angle `i` (0-based) in the paper's order: `Theta1` … `Theta20`
/// (α1, ψ1, …, α10, ψ10).
pub fn joint_name(i: usize) -> String {
    format!("Theta{}", i + 1)
}

/// The name of cable `i` (0-based) in the paper's order: `DeltaL1` … `DeltaL30`.
pub fn cable_name(i: usize) -> String {
    format!("DeltaL{}", i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_the_model() {
        assert_eq!(joint_name(0), "Theta1");
        assert_eq!(joint_name(bus::ANGLES - 1), "Theta20");
        assert_eq!(cable_name(13), "DeltaL14");
        assert_eq!(cable_name(bus::CABLES - 1), "DeltaL30");
    }

    #[test]
    fn decodes_by_stream_and_refuses_other_sizes() {
        let mut t: JointTarget = bytemuck::Zeroable::zeroed();
        t.seq = 7;
        let d = Decoded::decode(Stream::JointTarget, &bus::cdr_payload(&t)).unwrap();
        assert_eq!(d.seq(), 7);
        assert!(Decoded::decode(Stream::CableCommand, &bus::cdr_payload(&t)).is_err());
        assert!(Decoded::decode(Stream::Status, &[]).is_err());
    }
}
