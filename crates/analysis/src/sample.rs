//! The streams' samples decoded from MCAP payloads ([`Decoded`], generated with the streams'
//! declarations in `bus`), and the names of joints and cables.

pub use bus::Decoded;

/// The names of joint angles and cables, as the model defines them: `Theta1` … `Theta20`
/// (α1, ψ1, …, α10, ψ10) and `DeltaL1` … `DeltaL30`.
pub use bus::{angle_name as joint_name, cable_name};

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
        use bus::{JointTarget, Stream};
        let mut t: JointTarget = bytemuck::Zeroable::zeroed();
        t.seq = 7;
        let d = Decoded::decode(Stream::JointTarget, &bus::cdr_payload(&t)).unwrap();
        assert_eq!(d.seq(), 7);
        assert!(Decoded::decode(Stream::CableCommand, &bus::cdr_payload(&t)).is_err());
        assert!(Decoded::decode(Stream::Status, &[]).is_err());
    }
}
