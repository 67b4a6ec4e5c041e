//! Plumbing for twinplan's cross-process tests.
//!
//! The tests themselves live in `tests/cross_process/` and are compiled as test targets of the `twinplan` package
//! (so that Cargo builds the binary first and hands its path over as `CARGO_BIN_EXE_twinplan`); this crate holds
//! what they share: running the binary with a clean environment, reading its one JSON document, and finding the
//! workspace's cells.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The outcome of one run of the binary.
#[derive(Debug)]
pub struct Run {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Run {
    /// The one JSON document on stdout; panics (failing the test) with both streams when there is none.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_str(&self.stdout).unwrap_or_else(|e| {
            panic!("stdout is not one JSON document ({e}):\n--- stdout\n{}\n--- stderr\n{}", self.stdout, self.stderr)
        })
    }
}

/// Runs `binary` with `args`, without the caller's `TWINPLAN_*` variables so each test says what it means.
pub fn run(binary: &str, args: &[&str]) -> Run {
    let mut command = Command::new(binary);
    command.args(args).env_remove("TWINPLAN_CELL").env_remove("TWINPLAN_IPC_PREFIX").env_remove("TWINPLAN_LOG");
    let output: Output = command.output().unwrap_or_else(|e| panic!("cannot start {binary}: {e}"));
    Run {
        code: output.status.code(),
        stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
    }
}

/// The workspace root (this crate sits one level below it).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf).unwrap_or_default()
}

/// A program the test command's setup scripts provide (`.config/nextest.toml`, `tests/setup/`): the path they
/// exported in `variable`. No test looks for one on its own, so every run uses the provisioned one; a run without
/// the setup (`cargo test`, or nextest with another configuration) fails here with one line saying how to run.
#[track_caller]
pub fn provisioned(variable: &str) -> String {
    match std::env::var(variable) {
        Ok(path) if !path.is_empty() => path,
        _ => panic!(
            "{variable} is not set: run the tests with the README's command, `cargo nextest run --workspace`, whose \
             setup scripts (tests/setup/) provide it"
        ),
    }
}

/// `cells/<name>/cell.toml` in the workspace, as a string for the command line.
pub fn cell(name: &str) -> String {
    workspace().join("cells").join(name).join("cell.toml").display().to_string()
}

pub mod controller;
pub mod ipc;
pub mod learning;
pub mod process;
pub mod run_process;
