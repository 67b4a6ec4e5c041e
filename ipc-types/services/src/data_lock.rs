//! One role per data folder: a planner (or a bridge) holds an exclusive lock on its lock file in the folder for
//! its whole life, with its pid written in it, so that a second one started on the same folder is refused and told
//! who holds it, instead of two journals (or two outboxes) being written at once.
//!
//! The lock is the kernel's (`flock`): it goes with the process however it ends, SIGKILL included, so a killed role
//! never leaves a stale lock for its restart to trip over; the pid in the file is only for the message.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// A held lock: released when dropped, or when the process ends.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
    pub path: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds it (exit status 4, docs/codes.md).
    #[error("{folder} is in use by {role} process {}: one {role} per data folder", holder.map_or("(pid not yet written)".to_string(), |p| p.to_string()))]
    Held { folder: PathBuf, role: &'static str, holder: Option<u32> },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// Takes the `role`'s lock file `path` (created with its folder if missing), or says who holds it.
pub fn lock(path: &Path, role: &'static str) -> Result<FolderLock, LockError> {
    let io = |source| LockError::Io { path: path.to_path_buf(), source };
    if let Some(folder) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(folder).map_err(io)?;
    }
    // Not truncated on open: until the lock is ours, the pid in it is the holder's.
    let mut file = OpenOptions::new().read(true).write(true).create(true).truncate(false).open(path).map_err(io)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut text = String::new();
            let holder = file.read_to_string(&mut text).ok().and_then(|_| text.trim().parse::<u32>().ok());
            let folder = path.parent().map_or_else(|| path.to_path_buf(), Path::to_path_buf);
            return Err(LockError::Held { folder, role, holder });
        }
        Err(TryLockError::Error(e)) => return Err(io(e)),
    }
    file.set_len(0).map_err(io)?;
    file.rewind().map_err(io)?;
    writeln!(file, "{}", std::process::id()).map_err(io)?;
    Ok(FolderLock { _file: file, path: path.to_path_buf() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid_until_it_lets_go() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join("data").join("planner.lock");
        let first = lock(&path, "planner").unwrap_or_else(|e| panic!("{e}"));
        match lock(&path, "planner") {
            Err(LockError::Held { holder, role, .. }) => {
                assert_eq!(holder, Some(std::process::id()));
                assert_eq!(role, "planner");
            }
            other => panic!("refused, not {other:?}"),
        }
        drop(first);
        assert!(lock(&path, "planner").is_ok(), "free again once the holder is gone");
    }
}
