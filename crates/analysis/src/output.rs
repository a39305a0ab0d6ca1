//! Outputs are written beside their path under a temporary name and renamed over it once
//! whole; [`check_replaceable`] keeps that rename from ever replacing anything but a regular
//! file.

use std::io::ErrorKind;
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
        assert_eq!(check_replaceable(&file), Ok(()));
        assert_eq!(check_replaceable(&dir.join("absent.mcap")), Ok(()));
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
}
