//! A chunk opened in place: its header parsed, its records decompressed (or taken from the
//! pool), their size and CRC checked, the chunk counted.

use std::io::Read;

use mcap::records::op;

use super::event::ChunkStats;
use super::records::field_error;
use super::{corrupt, damaged, McapReader};
use crate::bytes::Fields;
use crate::error::Damage;
use crate::AnalysisError;

/// A chunk record's header, and its compressed records (borrowed from the record's body).
struct ChunkHeader<'a> {
    /// Uncompressed size, as the header says (bytes).
    uncompressed: u64,
    /// The same, within the reader's limit.
    size: usize,
    /// CRC of the uncompressed records, 0 for none.
    crc: u32,
    /// `zstd`, `lz4` or empty for none.
    compression: &'a str,
    /// Compressed size (bytes).
    compressed: u64,
    /// The compressed records.
    data: &'a [u8],
}

impl<'a> ChunkHeader<'a> {
    /// Parses the chunk record `body` that starts at byte `at`; sizes beyond what the record
    /// holds, or an uncompressed size beyond `limit`, are corrupt.
    fn parse(body: &'a [u8], at: u64, limit: usize) -> Result<Self, AnalysisError> {
        let err = field_error(at, op::CHUNK);
        let mut f = Fields::new(body);
        let _start_time = f.u64("message start time").map_err(err)?;
        let _end_time = f.u64("message end time").map_err(err)?;
        let uncompressed = f.u64("uncompressed size").map_err(err)?;
        let crc = f.u32("uncompressed CRC").map_err(err)?;
        let compression = f.str("compression").map_err(err)?;
        let compressed = f.u64("compressed size").map_err(err)?;
        let data = usize::try_from(compressed)
            .ok()
            .and_then(|n| f.take(n, "records").ok())
            .ok_or_else(|| {
                corrupt(
                    at,
                    format!(
                        "the chunk claims {compressed} compressed bytes, its record holds {}",
                        f.rest().len()
                    ),
                )
            })?;
        let size = usize::try_from(uncompressed)
            .ok()
            .filter(|&n| n <= limit)
            .ok_or_else(|| {
                corrupt(
                    at,
                    format!(
                        "the chunk claims {uncompressed} uncompressed bytes, more than the {} \
                         this reader accepts",
                        limit
                    ),
                )
            })?;
        Ok(ChunkHeader {
            uncompressed,
            size,
            crc,
            compression,
            compressed,
            data,
        })
    }
}

impl<R: Read> McapReader<R> {
    /// Decompresses the chunk in `scratch` into `chunk` (or takes what the pool decompressed
    /// for it, in `ready`) and checks its size and CRC.
    pub(super) fn open_chunk(&mut self, at: u64) -> Result<(), AnalysisError> {
        let h = ChunkHeader::parse(&self.scratch, at, self.limit)?;
        self.chunk_pos = 0;
        let mut calculated = None;
        if let Some(ready) = self.ready.take() {
            let (buf, crc) = ready.map_err(|cause| undecodable(at, "zstd", cause))?;
            let old = std::mem::replace(&mut self.chunk, buf);
            self.spare.push(old);
            calculated = Some(crc);
        } else {
            self.chunk.clear();
            decompress(&mut self.zstd, &mut self.chunk, &h, at)?;
        }
        check(&mut self.chunk, &h, calculated, at)?;
        count(&mut self.chunk_stats, &h);
        Ok(())
    }
}

/// Decompresses the records of `h` into `out` (empty), with the zstd context in `z` (made the
/// first time).
fn decompress(
    z: &mut Option<zstd::bulk::Decompressor<'static>>,
    out: &mut Vec<u8>,
    h: &ChunkHeader<'_>,
    at: u64,
) -> Result<(), AnalysisError> {
    match h.compression {
        "" => out.extend_from_slice(h.data),
        "zstd" => {
            if z.is_none() {
                let setup = |step| move |cause| damaged(at, Damage::ZstdSetup { step, cause });
                let mut d = zstd::bulk::Decompressor::new().map_err(setup("start"))?;
                // The chunk's own CRC is checked after: hashing each frame a second time
                // (zstd's content checksum) only costs time.
                d.set_parameter(zstd::zstd_safe::DParameter::ForceIgnoreChecksum(true))
                    .map_err(setup("set up"))?;
                *z = Some(d);
            }
            if let Some(d) = z.as_mut() {
                // Into the spare capacity: zstd refuses to write past it.
                out.reserve_exact(h.size);
                d.decompress_to_buffer(h.data, out)
                    .map_err(|cause| undecodable(at, "zstd", cause))?;
            }
        }
        "lz4" => {
            let res = lz4::Decoder::new(h.data)
                .and_then(|dec| dec.take(h.uncompressed.saturating_add(1)).read_to_end(out));
            res.map_err(|cause| undecodable(at, "lz4", cause))?;
        }
        other => {
            return Err(corrupt(
                at,
                format!("the chunk's compression {other:?} is not supported"),
            ))
        }
    }
    Ok(())
}

/// The chunk at `at` does not decompress with `compression`, as `cause` says.
fn undecodable(at: u64, compression: &'static str, cause: std::io::Error) -> AnalysisError {
    damaged(at, Damage::Decompress { compression, cause })
}

/// Checks the records in `chunk` against the size and CRC of `h` (`calculated`: their CRC, if
/// the pool computed it already); on a mismatch they are dropped.
fn check(
    chunk: &mut Vec<u8>,
    h: &ChunkHeader<'_>,
    calculated: Option<u32>,
    at: u64,
) -> Result<(), AnalysisError> {
    let (size, crc) = (h.size, h.crc);
    if chunk.len() != size {
        let got = chunk.len();
        chunk.clear();
        return Err(corrupt(
            at,
            format!("the chunk holds {got} bytes uncompressed, its header says {size}"),
        ));
    }
    if crc != 0 {
        let calculated = calculated.unwrap_or_else(|| crc32fast::hash(chunk));
        if calculated != crc {
            chunk.clear();
            return Err(corrupt(
                at,
                format!("chunk CRC {calculated:08x}, its header says {crc:08x}"),
            ));
        }
    }
    Ok(())
}

/// Counts the chunk `h` under its compression.
fn count(chunk_stats: &mut Vec<ChunkStats>, h: &ChunkHeader<'_>) {
    let compression = h.compression.to_string();
    let stats = match chunk_stats
        .iter_mut()
        .position(|s| s.compression == compression)
    {
        Some(i) => &mut chunk_stats[i],
        None => {
            chunk_stats.push(ChunkStats {
                compression,
                ..ChunkStats::default()
            });
            let last = chunk_stats.len() - 1;
            &mut chunk_stats[last]
        }
    };
    stats.chunks += 1;
    stats.compressed_bytes += h.compressed;
    stats.uncompressed_bytes += h.uncompressed;
}
