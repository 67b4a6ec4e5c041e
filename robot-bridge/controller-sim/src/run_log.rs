//! The simulator's record of every program it ran: one JSON object per line, written as each program ends.
//!
//! `{"program": 3, "name": "skill_2_17", "skill": 2, "start": 12.5, "end": 16.25, "outcome": "completed"}`, with
//! `start` and `end` on the controller clock (the RTDE `timestamp` of the program's start and stop edges) and an
//! optional `detail` (the runtime exception's text, why a program was refused). Tests compare it with the
//! planner's journal. A refused program has `start == end`, the time it was refused; a protectively stopped one
//! ends when the robot stopped.

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Write};
use std::path::Path;

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunOutcome {
    /// Ran to its end.
    Completed,
    /// A protective stop paused it; it teaches nothing.
    ProtectiveStop,
    EmergencyStop,
    /// Refused at compile time or failed at run time.
    RuntimeException,
    /// Stopped from the Dashboard (or by powering off).
    Stopped,
    /// Replaced by a new program.
    Interrupted,
    /// Not started: local mode, or the robot could not move.
    Rejected,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The program's index: the order in which the controller received it, from 0.
    pub program: u64,
    pub name: String,
    /// The skill, for a program named `skill_K...`.
    pub skill: Option<u8>,
    pub start: f64,
    pub end: f64,
    pub outcome: RunOutcome,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detail: Option<String>,
}

/// An open run log.
#[derive(Debug)]
pub struct RunLog {
    out: BufWriter<File>,
}

impl RunLog {
    /// Creates (or empties) the file.
    pub fn create(path: &Path) -> io::Result<RunLog> {
        Ok(RunLog { out: BufWriter::new(File::create(path)?) })
    }

    /// Appends one record and flushes it, so that a reader sees every finished program.
    pub fn append(&mut self, record: &RunRecord) -> io::Result<()> {
        serde_json::to_writer(&mut self.out, record)?;
        self.out.write_all(b"\n")?;
        self.out.flush()
    }
}

/// Reads a run log back.
pub fn read(path: &Path) -> io::Result<Vec<RunRecord>> {
    BufReader::new(File::open(path)?)
        .lines()
        .filter(|l| l.as_ref().map_or(true, |l| !l.trim().is_empty()))
        .map(|l| serde_json::from_str(&l?).map_err(io::Error::other))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_are_json_lines_that_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("runs.jsonl");
        let mut log = RunLog::create(&path).unwrap();
        let a = RunRecord {
            program: 0,
            name: "skill_2_1".into(),
            skill: Some(2),
            start: 1.5,
            end: 4.25,
            outcome: RunOutcome::Completed,
            detail: None,
        };
        let b = RunRecord { outcome: RunOutcome::RuntimeException, detail: Some("x".into()), program: 1, ..a.clone() };
        log.append(&a).unwrap();
        log.append(&b).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text.lines().next().unwrap(),
            r#"{"program":0,"name":"skill_2_1","skill":2,"start":1.5,"end":4.25,"outcome":"completed"}"#
        );
        assert_eq!(read(&path).unwrap(), vec![a, b]);
    }
}
