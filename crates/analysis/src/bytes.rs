//! Bounds-checked little-endian parsing of MCAP record bodies.
//!
//! Every read checks what is left, so a record body of any content gives a value or a
//! [`Short`]/[`Invalid`] error, never a panic and never an allocation larger than the body.

use std::collections::BTreeMap;

/// Why a field of a record could not be read: the body ended first, or its content is not
/// valid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FieldError {
    /// The body ends inside the field named.
    #[error("the record ends inside its {0}")]
    Short(&'static str),
    /// The field holds something impossible (not UTF-8, a duplicate key, …), in words.
    #[error("{0}")]
    Invalid(String),
}

pub(crate) use FieldError::{Invalid, Short};

/// A read position in one record body.
pub(crate) struct Fields<'a> {
    body: &'a [u8],
    pos: usize,
}

impl<'a> Fields<'a> {
    pub(crate) fn new(body: &'a [u8]) -> Self {
        Fields { body, pos: 0 }
    }

    /// Bytes read so far.
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }

    /// The next `n` bytes.
    pub(crate) fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], FieldError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.body.len())
            .ok_or(Short(field))?;
        let out = &self.body[self.pos..end];
        self.pos = end;
        Ok(out)
    }

    /// The next `N` bytes as an array.
    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], FieldError> {
        let bytes = self.take(N, field)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    pub(crate) fn u16(&mut self, field: &'static str) -> Result<u16, FieldError> {
        self.array(field).map(u16::from_le_bytes)
    }

    pub(crate) fn u32(&mut self, field: &'static str) -> Result<u32, FieldError> {
        self.array(field).map(u32::from_le_bytes)
    }

    pub(crate) fn u64(&mut self, field: &'static str) -> Result<u64, FieldError> {
        self.array(field).map(u64::from_le_bytes)
    }

    /// A length-prefixed (u32) UTF-8 string.
    pub(crate) fn str(&mut self, field: &'static str) -> Result<&'a str, FieldError> {
        let len = self.u32(field)? as usize;
        let bytes = self.take(len, field)?;
        std::str::from_utf8(bytes).map_err(|_| Invalid(format!("its {field} is not UTF-8")))
    }

    /// Length-prefixed (u32) bytes.
    pub(crate) fn bytes32(&mut self, field: &'static str) -> Result<&'a [u8], FieldError> {
        let len = self.u32(field)? as usize;
        self.take(len, field)
    }

    /// A string-to-string map: its length in bytes (u32), then key and value strings.
    pub(crate) fn map(
        &mut self,
        field: &'static str,
    ) -> Result<BTreeMap<String, String>, FieldError> {
        let len = self.u32(field)? as usize;
        let mut inner = Fields::new(self.take(len, field)?);
        let mut out = BTreeMap::new();
        while inner.pos < inner.body.len() {
            let key = inner.str(field)?;
            let value = inner.str(field)?;
            if out.insert(key.to_string(), value.to_string()).is_some() {
                return Err(Invalid(format!("its {field} has the key {key:?} twice")));
            }
        }
        Ok(out)
    }

    /// Everything not read yet.
    pub(crate) fn rest(&mut self) -> &'a [u8] {
        let out = &self.body[self.pos..];
        self.pos = self.body.len();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_fields_and_refuses_short_or_invalid_ones() {
        let mut body = Vec::new();
        body.extend_from_slice(&7u16.to_le_bytes());
        body.extend_from_slice(&3u32.to_le_bytes());
        body.extend_from_slice(b"abc");
        // map: one pair "k" -> "v"
        body.extend_from_slice(&10u32.to_le_bytes());
        body.extend_from_slice(&1u32.to_le_bytes());
        body.push(b'k');
        body.extend_from_slice(&1u32.to_le_bytes());
        body.push(b'v');
        body.push(9);
        let mut f = Fields::new(&body);
        assert_eq!(f.u16("id"), Ok(7));
        assert_eq!(f.str("name"), Ok("abc"));
        assert_eq!(f.map("metadata").unwrap()["k"], "v");
        assert_eq!(f.rest(), &[9]);
        assert_eq!(f.u64("time"), Err(Short("time")));

        let huge = u32::MAX.to_le_bytes();
        assert_eq!(Fields::new(&huge).str("topic"), Err(Short("topic")));
        let bad = [1, 0, 0, 0, 0xff];
        assert!(matches!(Fields::new(&bad).str("topic"), Err(Invalid(_))));
    }
}
