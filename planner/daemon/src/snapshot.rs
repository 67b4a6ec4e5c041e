//! Snapshots: the whole learning state at an episode boundary, written atomically, so that a restart does not
//! replay the journal from the beginning.
//!
//! A snapshot says how many journal records it covers; restart = snapshot + the journal records after it. A
//! snapshot that does not fit the journal (another cell, more records than the journal has) is an error, never
//! silently ignored: the data folder is not what the planner left. A snapshot of an older format is only derived
//! data (the journal is the truth): it is set aside with a warning and the state is rebuilt from the journal.

use std::fs::File;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::journal::sync_dir;
use planner::learning::LearningState;

pub const FILE_NAME: &str = "snapshot.bin";
/// 2: the evaluation cache and the flags are keyed by interaction set (`planner::caches`, `planner::flags`).
/// 3: the evidence of a cached answer carries its clearance (the outcome `tight`).
const VERSION: u32 = 3;

/// What every version of the file begins with, so that an older layout is recognised before its state is read.
#[derive(Deserialize)]
struct VersionOnly {
    version: u32,
}

#[derive(Debug, Serialize, Deserialize)]
struct SnapshotFile {
    version: u32,
    cell_fingerprint: [u8; 32],
    journal_records: u64,
    state: LearningState,
}

#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    #[error("snapshot {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("snapshot {path}: unreadable ({why})")]
    Unreadable { path: PathBuf, why: String },
    #[error("snapshot {path}: format version {found}, this twinplan reads version {VERSION}")]
    Version { path: PathBuf, found: u32 },
}

/// A loaded snapshot.
#[derive(Debug)]
pub struct Snapshot {
    pub cell_fingerprint: [u8; 32],
    pub journal_records: u64,
    pub state: LearningState,
}

/// Writes `state`, covering the first `journal_records` records, to `dir` (aside, fsync, rename, fsync the folder).
pub fn write(
    dir: &Path,
    cell: &ipc_types::Cell,
    journal_records: u64,
    state: &LearningState,
) -> Result<(), SnapshotError> {
    let path = dir.join(FILE_NAME);
    let aside = dir.join("snapshot.bin.new");
    let io = |source| SnapshotError::Io { path: path.clone(), source };
    let file =
        SnapshotFile { version: VERSION, cell_fingerprint: cell.fingerprint.0, journal_records, state: state.clone() };
    let bytes = postcard::to_allocvec(&file)
        .map_err(|e| SnapshotError::Unreadable { path: path.clone(), why: e.to_string() })?;
    let mut out = File::create(&aside).map_err(io)?;
    out.write_all(&bytes).and_then(|()| out.sync_all()).map_err(io)?;
    std::fs::rename(&aside, &path).map_err(io)?;
    sync_dir(&path).map_err(io)
}

/// The snapshot in `dir`, if there is one.
pub fn read(dir: &Path) -> Result<Option<Snapshot>, SnapshotError> {
    let path = dir.join(FILE_NAME);
    if !path.exists() {
        return Ok(None);
    }
    let mut bytes = Vec::new();
    File::open(&path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|source| SnapshotError::Io { path: path.clone(), source })?;
    let unreadable = |e: postcard::Error| SnapshotError::Unreadable { path: path.clone(), why: e.to_string() };
    let (VersionOnly { version }, _) = postcard::take_from_bytes::<VersionOnly>(&bytes).map_err(unreadable)?;
    if version < VERSION {
        tracing::warn!(snapshot = %path.display(), found = version, reads = VERSION,
            "a snapshot of an older format: rebuilding the learning state from the journal");
        return Ok(None);
    }
    if version != VERSION {
        return Err(SnapshotError::Version { path, found: version });
    }
    let file: SnapshotFile = postcard::from_bytes(&bytes).map_err(unreadable)?;
    Ok(Some(Snapshot {
        cell_fingerprint: file.cell_fingerprint,
        journal_records: file.journal_records,
        state: file.state,
    }))
}

/// Removes the snapshot (the journal was rewritten for a changed cell: phase 1 starts again).
pub fn remove(dir: &Path) -> Result<(), SnapshotError> {
    let path = dir.join(FILE_NAME);
    match std::fs::remove_file(&path) {
        Ok(()) => sync_dir(&path).map_err(|source| SnapshotError::Io { path, source }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(SnapshotError::Io { path, source }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use planner::learning::CellKey;

    fn cell() -> ipc_types::Cell {
        ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn a_snapshot_reads_back_and_an_older_format_is_set_aside_for_the_journal() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let cell = cell();
        let state = LearningState::new(CellKey::of(&cell), planner::Hyperparameters::default(), 3);
        write(dir.path(), &cell, 12, &state).unwrap_or_else(|e| panic!("{e}"));
        let back = read(dir.path()).unwrap_or_else(|e| panic!("{e}")).unwrap_or_else(|| panic!("a snapshot"));
        assert_eq!((back.journal_records, back.state.rng), (12, state.rng));

        // Version 1 held the caches by exact state: its bytes after the version are not today's state.
        #[derive(Serialize)]
        struct Older {
            version: u32,
            cell_fingerprint: [u8; 32],
            journal_records: u64,
            stale: Vec<u8>,
        }
        let older = Older { version: 1, cell_fingerprint: cell.fingerprint.0, journal_records: 12, stale: vec![7; 9] };
        let bytes = postcard::to_allocvec(&older).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(dir.path().join(FILE_NAME), bytes).unwrap_or_else(|e| panic!("{e}"));
        assert!(read(dir.path()).unwrap_or_else(|e| panic!("an older snapshot is no error: {e}")).is_none());

        let newer = Older { version: VERSION + 1, ..older };
        let bytes = postcard::to_allocvec(&newer).unwrap_or_else(|e| panic!("{e}"));
        std::fs::write(dir.path().join(FILE_NAME), bytes).unwrap_or_else(|e| panic!("{e}"));
        assert!(matches!(read(dir.path()), Err(SnapshotError::Version { found, .. }) if found == VERSION + 1));

        std::fs::write(dir.path().join(FILE_NAME), b"").unwrap_or_else(|e| panic!("{e}"));
        assert!(matches!(read(dir.path()), Err(SnapshotError::Unreadable { .. })));
    }
}
