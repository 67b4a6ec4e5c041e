//! Cross-process tests: each starts the real `twinplan` binary, as users and scripts do.

// Test helpers outside #[test] functions may fail the test by panicking.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod bad_input;
mod boundaries;
mod broken_pipe;
mod check;
mod claims;
mod clearance;
mod controller_sim;
mod docs_keys;
mod env_file;
mod eval;
mod exec_skill;
mod feasibility;
mod imports;
mod layout;
mod logging;
mod measured_times;
mod operator;
mod optimum;
mod planner;
mod poison;
mod python;
mod report;
mod run;
mod security;
mod signals;
mod sim;
mod sizes;
mod soak;
mod status;
mod supply;
mod systemd;
mod teach;
mod uncertainty;

/// The binary Cargo built for these tests.
pub const TWINPLAN: &str = env!("CARGO_BIN_EXE_twinplan");
