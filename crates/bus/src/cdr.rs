//! CDR payloads for MCAP: the 4-byte encapsulation header, then the sample's own bytes.
//!
//! The samples are padding-free `#[repr(C)]` structs whose fields sit at multiples of their own
//! size, so on a little-endian host their bytes are the CDR little-endian body of their schema.

use bytemuck::Pod;

use crate::BusError;

/// The CDR encapsulation header for little-endian plain CDR (`CDR_LE`, options 0).
pub const CDR_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// The MCAP schema encoding of [`crate::Stream::schema_text`].
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The MCAP message encoding of [`cdr_payload`].
pub const MESSAGE_ENCODING: &str = "cdr";

/// The CDR payload of a sample: [`CDR_HEADER`] then the sample's bytes (`4 + size_of::<T>()`).
pub fn cdr_payload<T: Pod>(sample: &T) -> Vec<u8> {
    let body = bytemuck::bytes_of(sample);
    let mut out = Vec::with_capacity(CDR_HEADER.len() + body.len());
    out.extend_from_slice(&CDR_HEADER);
    out.extend_from_slice(body);
    out
}

/// A sample back from its CDR payload. Refuses anything but little-endian CDR (the header's
/// first two bytes `00 01`; the options bytes are ignored) and a body of any other length than
/// `size_of::<T>()`.
pub fn decode<T: Pod>(payload: &[u8]) -> Result<T, BusError> {
    let want = CDR_HEADER.len() + core::mem::size_of::<T>();
    if payload.len() != want {
        return Err(BusError::Decode(format!(
            "payload is {} bytes, expected {want}",
            payload.len()
        )));
    }
    if payload[..2] != CDR_HEADER[..2] {
        return Err(BusError::Decode(format!(
            "encapsulation {:02x} {:02x} is not little-endian CDR (00 01)",
            payload[0], payload[1]
        )));
    }
    Ok(bytemuck::pod_read_unaligned(&payload[CDR_HEADER.len()..]))
}
