//! The daemon's state directory, and how (c) is injected on it: a full disk
//! (a tmpfs) or, where none can be mounted, a read-only directory.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use crane_core::config::AxisConfig;
use crane_planner::learning::{AxisRestore, StateFile};

use crate::{AXES, TMPFS_SIZE};

/// The daemon's state directory, and how (c) is injected on it.
pub struct StateDir {
    pub path: PathBuf,
    pub tmpfs: bool,
}

impl StateDir {
    pub fn new(path: PathBuf) -> StateDir {
        std::fs::create_dir_all(&path).unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o"])
            .arg(format!("size={TMPFS_SIZE},mode=0755"))
            .arg("tmpfs")
            .arg(&path)
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        StateDir {
            path,
            tmpfs: mounted,
        }
    }

    pub fn how(&self) -> String {
        if self.tmpfs {
            format!("disk full: a tmpfs of size={TMPFS_SIZE} filled by a filler file")
        } else {
            "read-only: chmod 0555 on the state directory (no tmpfs could be mounted)".into()
        }
    }

    pub fn filler(&self) -> PathBuf {
        self.path.join("filler")
    }

    /// Fill the disk (or make it read-only); whether a write now fails.
    pub fn break_it(&self) -> bool {
        if self.tmpfs {
            use std::io::Write;
            let mut f = std::fs::File::create(self.filler()).unwrap();
            let block = vec![0u8; 4096];
            while f.write_all(&block).is_ok() {}
            let _ = f.flush();
        } else {
            set_mode(&self.path, 0o555);
        }
        let probe = self.path.join("probe");
        let ok = std::fs::write(&probe, vec![0u8; 8192]).is_ok();
        let _ = std::fs::remove_file(&probe);
        !ok
    }

    pub fn restore(&self) {
        if self.tmpfs {
            let _ = std::fs::remove_file(self.filler());
        } else {
            set_mode(&self.path, 0o755);
        }
    }
}

pub fn set_mode(p: &Path, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).unwrap();
}

impl Drop for StateDir {
    fn drop(&mut self) {
        self.restore();
        if self.tmpfs {
            let _ = Command::new("umount").arg(&self.path).status();
        }
    }
}

/// What the state file in `dir` holds for each axis (its move count) and
/// what a restarted daemon of these axes would do with it.
pub fn file_decisions(dir: &Path, axes: &[AxisConfig]) -> (Vec<Option<u16>>, Vec<String>) {
    let text = std::fs::read_to_string(dir.join("learned.json")).unwrap_or_default();
    let file = StateFile::parse(&text);
    let file_moves = AXES
        .iter()
        .map(|a| {
            file.as_ref()
                .ok()
                .and_then(|f| f.axes.get(*a).map(|e| e.state.moves))
        })
        .collect();
    let restores = match &file {
        Ok(f) => f
            .decide(axes)
            .iter()
            .map(|r| match r {
                AxisRestore::Restore(s) => format!("restore ({} moves)", s.moves),
                AxisRestore::Missing => "missing".into(),
                AxisRestore::Discard { changed } => format!("discard ({})", changed.join(", ")),
            })
            .collect(),
        Err(e) => vec![format!("unreadable: {e}")],
    };
    (file_moves, restores)
}
