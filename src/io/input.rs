//! Opening input files: only regular files are opened, so a FIFO, a folder
//! or a device named as an input is refused by what it is (opening a FIFO
//! would block until a writer comes).

use std::fs::File;
use std::os::unix::fs::FileTypeExt;
use std::path::Path;

use crate::{Error, Result};

/// What a non-regular file system entry is, for messages.
fn kind(ft: &std::fs::FileType) -> &'static str {
    if ft.is_dir() {
        "a folder"
    } else if ft.is_fifo() {
        "a FIFO (named pipe)"
    } else if ft.is_char_device() || ft.is_block_device() {
        "a device"
    } else if ft.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Check that `path` names a regular file (links followed); the error says
/// what it is instead ("no such file", "a folder", "a FIFO", "a device").
pub fn check_regular(path: &Path) -> Result<()> {
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::io(path, "no such file"),
        _ => Error::io(path, e),
    })?;
    let ft = meta.file_type();
    if ft.is_file() {
        Ok(())
    } else {
        Err(Error::io(
            path,
            format!("is {}, not a regular file", kind(&ft)),
        ))
    }
}

/// Open the regular file `path` for reading ([`check_regular`] first).
pub fn open_regular(path: &Path) -> Result<File> {
    check_regular(path)?;
    File::open(path).map_err(|e| Error::io(path, e))
}

/// Read the regular file `path` as UTF-8 text.
pub fn read_regular_to_string(path: &Path) -> Result<String> {
    use std::io::Read;
    let mut text = String::new();
    open_regular(path)?
        .read_to_string(&mut text)
        .map_err(|e| Error::io(path, e))?;
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_devices_and_missing_files_are_named() {
        let dir = tempfile::TempDir::new().unwrap();
        let e = open_regular(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is a folder, not a regular file"), "{e}");
        let e = open_regular(Path::new("/dev/null"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("is a device"), "{e}");
        let e = open_regular(&dir.path().join("nope"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no such file"), "{e}");
        std::fs::write(dir.path().join("f"), "x").unwrap();
        assert_eq!(read_regular_to_string(&dir.path().join("f")).unwrap(), "x");
    }
}
