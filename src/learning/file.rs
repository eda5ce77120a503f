//! The state file on disk: atomic replace and read. Called from the daemon's
//! start-up and from the writer thread, never from the control thread.
//!
//! Atomic write: the new content goes to a temporary file in the same
//! directory (same filesystem), which is fsynced, renamed over the old file
//! (atomic on POSIX), and then the directory is fsynced so the rename itself
//! survives a power cut. A crash at any point leaves the old or the new file,
//! never a mix; at worst a stale `.tmp` file, which the next write replaces.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use super::store::FILE_NAME;

/// `<dir>/learned.json`.
pub fn state_path(dir: &Path) -> PathBuf {
    dir.join(FILE_NAME)
}

fn temp_path(dir: &Path) -> PathBuf {
    dir.join(format!("{FILE_NAME}.tmp"))
}

/// Where a file that could not be used is kept for diagnosis.
pub fn rejected_path(dir: &Path) -> PathBuf {
    dir.join(format!("{FILE_NAME}.rejected"))
}

/// Replace `<dir>/learned.json` with `text` atomically. Creates `dir` if missing.
pub fn write_atomic(dir: &Path, text: &str) -> io::Result<()> {
    fs::create_dir_all(dir)?;
    let tmp = temp_path(dir);
    {
        let mut f = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
    }
    fs::rename(&tmp, state_path(dir))?;
    // fsync the directory so the rename is durable.
    sync_dir(dir)
}

/// fsync `dir` itself, so a rename or removal in it survives a power cut.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

/// A state file is a few hundred bytes per axis; anything this large is not one.
pub const MAX_FILE_BYTES: u64 = 1 << 20;

/// The file's text; `Ok(None)` when it does not exist. Not UTF-8, or larger
/// than [`MAX_FILE_BYTES`]: `InvalidData`.
pub fn read(dir: &Path) -> io::Result<Option<String>> {
    let f = match File::open(state_path(dir)) {
        Ok(f) => f,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e),
    };
    let mut bytes = Vec::new();
    f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than {MAX_FILE_BYTES} bytes"),
        ));
    }
    String::from_utf8(bytes)
        .map(Some)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))
}

/// Move an unusable file aside (`learned.json.rejected`, replacing an older one).
pub fn set_aside(dir: &Path) -> io::Result<PathBuf> {
    let to = rejected_path(dir);
    fs::rename(state_path(dir), &to)?;
    Ok(to)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_replaces_atomically_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let sub = dir.path().join("made");
        assert_eq!(read(&sub).unwrap(), None);
        write_atomic(&sub, "one\n").unwrap();
        assert_eq!(read(&sub).unwrap().as_deref(), Some("one\n"));
        write_atomic(&sub, "two\n").unwrap();
        assert_eq!(read(&sub).unwrap().as_deref(), Some("two\n"));
        assert!(!temp_path(&sub).exists(), "temp file left behind");
    }

    #[test]
    fn a_stale_temp_file_does_not_matter() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(temp_path(dir.path()), "half a fi").unwrap();
        write_atomic(dir.path(), "whole\n").unwrap();
        assert_eq!(read(dir.path()).unwrap().as_deref(), Some("whole\n"));
    }

    #[test]
    fn non_utf8_is_invalid_data_and_set_aside_keeps_it() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(state_path(dir.path()), [0xff, 0xfe, 0x00]).unwrap();
        let e = read(dir.path()).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        let kept = set_aside(dir.path()).unwrap();
        assert_eq!(fs::read(kept).unwrap(), vec![0xff, 0xfe, 0x00]);
        assert_eq!(read(dir.path()).unwrap(), None);
    }

    #[test]
    fn an_oversized_file_is_invalid_data() {
        let dir = tempfile::tempdir().unwrap();
        fs::write(
            state_path(dir.path()),
            vec![b' '; MAX_FILE_BYTES as usize + 1],
        )
        .unwrap();
        assert_eq!(
            read(dir.path()).unwrap_err().kind(),
            io::ErrorKind::InvalidData
        );
    }

    #[test]
    fn an_unwritable_directory_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let file_not_dir = dir.path().join("f");
        fs::write(&file_not_dir, "x").unwrap();
        assert!(write_atomic(&file_not_dir, "y").is_err());
    }
}
