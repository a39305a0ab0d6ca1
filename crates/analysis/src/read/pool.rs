//! The decompression pool: threads that decompress zstd chunks (and check nothing yet: the
//! reader compares their CRC) while the reader parses the chunk before them.

use crate::bytes::Fields;

/// Decompressed bytes and their CRC, or why they could not be had (zstd's error).
pub(super) type Decompressed = Result<(Vec<u8>, u32), std::io::Error>;

/// A chunk for a decompression thread: the record's body, a buffer to decompress into, the
/// compressed bytes' range in the body, the uncompressed size.
type Job = (Vec<u8>, Vec<u8>, std::ops::Range<usize>, usize);

/// Decompression threads, handed chunks in turn. They end when the reader is
/// dropped (their queues close).
pub(super) struct Workers {
    jobs: Vec<std::sync::mpsc::Sender<Job>>,
    results: Vec<std::sync::mpsc::Receiver<(Vec<u8>, Decompressed)>>,
    next: usize,
}

impl Workers {
    pub(super) fn start(threads: usize) -> Workers {
        let (mut jobs, mut results) = (Vec::new(), Vec::new());
        for _ in 0..threads {
            let (job_tx, job_rx) = std::sync::mpsc::channel::<Job>();
            let (res_tx, res_rx) = std::sync::mpsc::channel();
            let spawned = std::thread::Builder::new()
                .name("mcap-unzstd".into())
                .spawn(move || {
                    let mut z = None;
                    for (body, out, range, size) in job_rx {
                        let result = decompress(&mut z, &body[range], out, size);
                        if res_tx.send((body, result)).is_err() {
                            break;
                        }
                    }
                });
            if spawned.is_ok() {
                jobs.push(job_tx);
                results.push(res_rx);
            }
        }
        Workers {
            jobs,
            results,
            next: 0,
        }
    }

    /// Hands a chunk to the next thread; which one, or the body back if none runs.
    pub(super) fn submit(
        &mut self,
        body: Vec<u8>,
        out: Vec<u8>,
        range: std::ops::Range<usize>,
        size: usize,
    ) -> Result<usize, Vec<u8>> {
        if self.jobs.is_empty() {
            return Err(body);
        }
        let w = self.next % self.jobs.len();
        self.next += 1;
        self.jobs[w]
            .send((body, out, range, size))
            .map(|()| w)
            .map_err(|e| e.0 .0)
    }

    /// The next result of thread `w`.
    pub(super) fn take(&self, w: usize) -> Option<(Vec<u8>, Decompressed)> {
        self.results.get(w)?.recv().ok()
    }
}

/// Decompresses one zstd chunk of `size` bytes into `out` (reusing the context in `z`); the
/// bytes and their CRC.
fn decompress(
    z: &mut Option<zstd::bulk::Decompressor<'static>>,
    data: &[u8],
    mut out: Vec<u8>,
    size: usize,
) -> Decompressed {
    if z.is_none() {
        let mut d = zstd::bulk::Decompressor::new()?;
        // The chunk's own CRC is checked: zstd's content checksum would hash it twice.
        d.set_parameter(zstd::zstd_safe::DParameter::ForceIgnoreChecksum(true))?;
        *z = Some(d);
    }
    let Some(d) = z.as_mut() else {
        return Err(std::io::Error::other("no zstd context"));
    };
    out.clear();
    // Into the spare capacity: zstd refuses to write past it.
    out.reserve_exact(size);
    d.decompress_to_buffer(data, &mut out)?;
    let crc = crc32fast::hash(&out);
    Ok((out, crc))
}

/// For a zstd chunk record whose header parses and whose size is within `limit`: the range of
/// its compressed bytes in `body` and its uncompressed size.
pub(super) fn zstd_chunk(body: &[u8], limit: usize) -> Option<(std::ops::Range<usize>, usize)> {
    let mut f = Fields::new(body);
    f.u64("message start time").ok()?;
    f.u64("message end time").ok()?;
    let uncompressed = f.u64("uncompressed size").ok()?;
    f.u32("uncompressed CRC").ok()?;
    if f.str("compression").ok()? != "zstd" {
        return None;
    }
    let compressed = usize::try_from(f.u64("compressed size").ok()?).ok()?;
    let rest = f.rest().len();
    let start = body.len() - rest;
    let size = usize::try_from(uncompressed).ok().filter(|&n| n <= limit)?;
    // Lazily: a `compressed` beyond `rest` may overflow the sum.
    (compressed <= rest).then(|| (start..start + compressed, size))
}
