//! Outputs are written beside their path under a temporary name and renamed over it once
//! whole ([`write_replacing`]); [`check_replaceable`] keeps that rename from ever replacing
//! anything but a regular file.

use std::fs::File;
use std::io::{BufWriter, ErrorKind};
use std::path::Path;

use crate::error::one_line;
use crate::AnalysisError;

/// Checks that an output may be renamed over `path`: nothing is there yet, or a regular file.
/// A device, a pipe, a socket, a directory or a symbolic link is refused
/// ([`AnalysisError::NotRegular`]), before anything is written.
pub fn check_replaceable(path: &Path) -> Result<(), AnalysisError> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(AnalysisError::Output(format!(
                "cannot write {}: {}",
                path.display(),
                one_line(&e)
            )))
        }
    };
    let t = meta.file_type();
    if t.is_file() {
        return Ok(());
    }
    let kind = if t.is_dir() {
        "a directory"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        special_kind(&t)
    };
    Err(AnalysisError::NotRegular {
        path: path.display().to_string(),
        kind,
    })
}

/// Writes the file `path` whole or not at all: `write` fills a temporary file beside it
/// (`.NAME.TAG-PID`, buffered), which is flushed, synced and renamed over `path` once `write`
/// has succeeded; after any failure the temporary file is removed and `path` is as it was.
/// What `write` gives besides the file is returned.
pub fn write_replacing<T>(
    path: &Path,
    tag: &str,
    write: impl FnOnce(BufWriter<File>) -> Result<(T, BufWriter<File>), AnalysisError>,
) -> Result<T, AnalysisError> {
    let name = path
        .file_name()
        .ok_or_else(|| AnalysisError::Output(format!("{}: not a file name", path.display())))?;
    let tmp = path.with_file_name(format!(
        ".{}.{tag}-{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let file = File::create(&tmp)
        .map_err(|e| AnalysisError::Output(format!("cannot create {}: {e}", tmp.display())))?;
    let done = write(BufWriter::new(file)).and_then(|(value, out)| {
        let cannot = |e: &dyn std::fmt::Display| {
            AnalysisError::Output(format!("cannot write {}: {e}", tmp.display()))
        };
        let file = out.into_inner().map_err(|e| cannot(e.error()))?;
        file.sync_all().map_err(|e| cannot(&e))?;
        std::fs::rename(&tmp, path)
            .map_err(|e| AnalysisError::Output(format!("cannot write {}: {e}", path.display())))?;
        Ok(value)
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    done
}

#[cfg(unix)]
fn special_kind(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a named pipe"
    } else if t.is_socket() {
        "a socket"
    } else {
        "a special file"
    }
}

#[cfg(not(unix))]
fn special_kind(_: &std::fs::FileType) -> &'static str {
    "a special file"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_regular_file_or_nothing_may_be_replaced() {
        let dir = std::env::temp_dir().join(format!("cablearm-output-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("f.mcap");
        std::fs::write(&file, b"x").unwrap();
        // (An AnalysisError may carry an I/O error: it is matched, not compared.)
        assert!(matches!(check_replaceable(&file), Ok(())));
        assert!(matches!(
            check_replaceable(&dir.join("absent.mcap")),
            Ok(())
        ));
        let e = check_replaceable(&dir).unwrap_err();
        assert!(
            e.to_string().contains("is a directory, not a regular file"),
            "{e}"
        );
        assert!(e.is_input());
        #[cfg(unix)]
        {
            let link = dir.join("link.mcap");
            std::os::unix::fs::symlink(&file, &link).unwrap();
            assert!(matches!(
                check_replaceable(&link),
                Err(AnalysisError::NotRegular {
                    kind: "a symbolic link",
                    ..
                })
            ));
            assert!(matches!(
                check_replaceable(Path::new("/dev/null")),
                Err(AnalysisError::NotRegular {
                    kind: "a character device",
                    ..
                })
            ));
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_file_is_replaced_whole_or_left_as_it_was() {
        use std::io::Write;
        let dir = std::env::temp_dir().join(format!("cablearm-replace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("out.mcap");
        std::fs::write(&path, b"old").unwrap();
        let failed = write_replacing(&path, "writing", |mut out| {
            out.write_all(b"half").unwrap();
            Err::<((), _), _>(AnalysisError::Output("stopped".into()))
        });
        assert!(
            matches!(&failed, Err(AnalysisError::Output(m)) if m == "stopped"),
            "{failed:?}"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        let n = write_replacing(&path, "writing", |mut out| {
            out.write_all(b"new").unwrap();
            Ok((3, out))
        });
        assert!(matches!(n, Ok(3)), "{n:?}");
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        // Nothing is left beside it.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
