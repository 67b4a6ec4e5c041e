//! The bridge's outbox: every execution result is on disk, by request id, before it is sent, and stays there until
//! the planner acknowledges it.
//!
//! A measured time costs a real assembly, so it must survive a bridge that dies between measuring and sending, or a
//! planner that dies before journalling: one small file per result (`<request id>.result`), written aside, fsynced,
//! renamed into place, the folder fsynced. A restarted bridge offers every file still there; a restarted planner
//! collects them before it acts. A file is `[crc32 of the body: u32 LE][body: postcard]`; a damaged one is an error
//! that names it, never silently dropped.

use std::fs::{self, File};
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

const EXTENSION: &str = "result";
const ASIDE: &str = "tmp";

#[derive(Debug, thiserror::Error)]
pub enum OutboxError {
    #[error("outbox {path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("outbox {path}: damaged ({why}); the result in it is kept for an operator to look at")]
    Damaged { path: PathBuf, why: String },
}

/// A folder of unacknowledged results.
#[derive(Debug, Clone)]
pub struct Outbox {
    dir: PathBuf,
}

impl Outbox {
    /// Opens (or creates) the outbox in `dir`. Files left half-written by a crash (never renamed into place, so
    /// never sent) are removed.
    pub fn open(dir: &Path) -> Result<Outbox, OutboxError> {
        let io = |source| OutboxError::Io { path: dir.to_path_buf(), source };
        fs::create_dir_all(dir).map_err(io)?;
        for entry in fs::read_dir(dir).map_err(io)? {
            let path = entry.map_err(io)?.path();
            if path.extension().is_some_and(|e| e == ASIDE) {
                fs::remove_file(&path).map_err(|source| OutboxError::Io { path: path.clone(), source })?;
            }
        }
        Ok(Outbox { dir: dir.to_path_buf() })
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, request_id: u64, extension: &str) -> PathBuf {
        self.dir.join(format!("{request_id:020}.{extension}"))
    }

    /// Stores `result` for `request_id` durably; only then may it be sent.
    pub fn put<T: Serialize>(&self, request_id: u64, result: &T) -> Result<(), OutboxError> {
        let aside = self.path(request_id, ASIDE);
        let path = self.path(request_id, EXTENSION);
        let body = postcard::to_allocvec(result)
            .map_err(|e| OutboxError::Damaged { path: path.clone(), why: e.to_string() })?;
        let io = |source| OutboxError::Io { path: path.clone(), source };
        let mut file = File::create(&aside).map_err(io)?;
        file.write_all(&crc32fast::hash(&body).to_le_bytes())
            .and_then(|()| file.write_all(&body))
            .and_then(|()| file.sync_all())
            .map_err(io)?;
        fs::rename(&aside, &path).map_err(io)?;
        File::open(&self.dir).and_then(|d| d.sync_all()).map_err(io)
    }

    /// The unacknowledged result of `request_id`, if it is there.
    pub fn get<T: DeserializeOwned>(&self, request_id: u64) -> Result<Option<T>, OutboxError> {
        let path = self.path(request_id, EXTENSION);
        match fs::read(&path) {
            Ok(bytes) => decode(&path, &bytes).map(Some),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(OutboxError::Io { path, source }),
        }
    }

    /// How many results wait for an acknowledgement.
    pub fn count(&self) -> Result<usize, OutboxError> {
        let io = |source| OutboxError::Io { path: self.dir.clone(), source };
        let mut n = 0;
        for entry in fs::read_dir(&self.dir).map_err(io)? {
            n += usize::from(entry.map_err(io)?.path().extension().is_some_and(|e| e == EXTENSION));
        }
        Ok(n)
    }

    /// Every unacknowledged result, by ascending request id.
    pub fn pending<T: DeserializeOwned>(&self) -> Result<Vec<(u64, T)>, OutboxError> {
        let io = |source| OutboxError::Io { path: self.dir.clone(), source };
        let mut found = Vec::new();
        for entry in fs::read_dir(&self.dir).map_err(io)? {
            let path = entry.map_err(io)?.path();
            if path.extension().is_none_or(|e| e != EXTENSION) {
                continue;
            }
            let damaged = |why: &str| OutboxError::Damaged { path: path.clone(), why: why.to_string() };
            let id: u64 = path
                .file_stem()
                .and_then(|s| s.to_str())
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| damaged("the file name is not a request id"))?;
            let mut bytes = Vec::new();
            File::open(&path)
                .and_then(|mut f| f.read_to_end(&mut bytes))
                .map_err(|source| OutboxError::Io { path: path.clone(), source })?;
            found.push((id, decode(&path, &bytes)?));
        }
        found.sort_by_key(|(id, _)| *id);
        Ok(found)
    }

    /// The planner has journalled `request_id`'s result: forget it. False if it was not (or no longer) there.
    pub fn acknowledge(&self, request_id: u64) -> Result<bool, OutboxError> {
        let path = self.path(request_id, EXTENSION);
        match fs::remove_file(&path) {
            Ok(()) => {
                File::open(&self.dir).and_then(|d| d.sync_all()).map_err(|source| OutboxError::Io { path, source })?;
                Ok(true)
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(false),
            Err(source) => Err(OutboxError::Io { path, source }),
        }
    }
}

fn decode<T: DeserializeOwned>(path: &Path, bytes: &[u8]) -> Result<T, OutboxError> {
    let damaged = |why: &str| OutboxError::Damaged { path: path.to_path_buf(), why: why.to_string() };
    let (crc, body) = bytes.split_at_checked(4).ok_or_else(|| damaged("shorter than its checksum"))?;
    if crc32fast::hash(body).to_le_bytes() != crc {
        return Err(damaged("checksum mismatch"));
    }
    postcard::from_bytes(body).map_err(|e| damaged(&e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Measured {
        skill: u8,
        seconds: f64,
    }

    #[test]
    fn results_survive_a_restart_until_acknowledged() {
        let dir = tempfile::tempdir().expect("temp dir");
        let outbox = Outbox::open(dir.path()).expect("open");
        outbox.put(12, &Measured { skill: 3, seconds: 8.25 }).expect("put");
        outbox.put(7, &Measured { skill: 1, seconds: 6.5 }).expect("put");

        let again = Outbox::open(dir.path()).expect("reopen after a restart");
        assert_eq!(again.count().expect("count"), 2);
        assert_eq!(again.get::<Measured>(7).expect("get"), Some(Measured { skill: 1, seconds: 6.5 }));
        assert_eq!(again.get::<Measured>(8).expect("get"), None);
        let pending: Vec<(u64, Measured)> = again.pending().expect("pending");
        assert_eq!(pending, vec![(7, Measured { skill: 1, seconds: 6.5 }), (12, Measured { skill: 3, seconds: 8.25 })]);

        assert!(again.acknowledge(7).expect("ack"));
        assert!(!again.acknowledge(7).expect("a second ack finds nothing"));
        let left: Vec<(u64, Measured)> = again.pending().expect("pending");
        assert_eq!(left.iter().map(|(id, _)| *id).collect::<Vec<_>>(), vec![12]);
    }

    #[test]
    fn a_half_written_result_is_removed_and_a_damaged_one_is_named() {
        let dir = tempfile::tempdir().expect("temp dir");
        let outbox = Outbox::open(dir.path()).expect("open");
        outbox.put(1, &Measured { skill: 0, seconds: 1.0 }).expect("put");
        fs::write(dir.path().join(format!("{:020}.tmp", 2)), b"half").expect("a crash mid-write");
        let outbox = Outbox::open(dir.path()).expect("reopen");
        let pending: Vec<(u64, Measured)> = outbox.pending().expect("the torn one was never sent");
        assert_eq!(pending.len(), 1);

        let path = dir.path().join(format!("{:020}.result", 1));
        let mut bytes = fs::read(&path).expect("read");
        let last = bytes.len() - 1;
        bytes[last] ^= 0xff;
        fs::write(&path, bytes).expect("damage");
        match outbox.pending::<Measured>() {
            Err(OutboxError::Damaged { path: named, .. }) => assert_eq!(named, path),
            other => panic!("expected a damaged result, got {other:?}"),
        }
    }
}
