//! A reader that goes away ends a command quietly, by SIGPIPE as `yes | head` ends, never with a panic or status
//! 101. The pipe's read end is closed before the command writes anything, so every run
//! meets the broken pipe, whatever the timing.

use std::os::unix::process::ExitStatusExt;
use std::process::{Command, Stdio};

use crate::TWINPLAN;

/// Runs `twinplan args` with its stdout a pipe nobody reads: the read end is closed at once.
fn with_closed_stdout(args: &[&str]) -> (std::process::ExitStatus, String) {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    let child = Command::new(TWINPLAN)
        .args(args)
        .env_remove("TWINPLAN_CELL")
        .stdin(Stdio::null())
        .stdout(writer)
        .stderr(Stdio::piped())
        .spawn()
        .expect("twinplan starts");
    let out = child.wait_with_output().expect("twinplan ends");
    (out.status, String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn every_printing_command_ends_quietly_on_a_closed_pipe() {
    let bad_cell = std::env::temp_dir().join(format!("twinplan-no-such-cell-{}.toml", std::process::id()));
    let bad_cell = bad_cell.display().to_string();
    let cases: Vec<Vec<&str>> = vec![
        vec!["check"],
        vec!["check", "--format", "json"],
        vec!["feasibility", "--list", "--format", "json", "--jobs", "2"],
        vec!["eval", "--sequence", "demonstrated"],
        vec!["check", "--cell", &bad_cell, "--format", "json"],
    ];
    for args in cases {
        let (status, stderr) = with_closed_stdout(&args);
        assert_eq!(status.signal(), Some(libc::SIGPIPE), "twinplan {args:?} ends by SIGPIPE: {status:?}\n{stderr}");
        assert!(!stderr.contains("panicked"), "twinplan {args:?} does not panic:\n{stderr}");
    }
    // clap's help ignores a failed write: quiet too.
    let (status, stderr) = with_closed_stdout(&["--help"]);
    assert!(status.success() || status.signal() == Some(libc::SIGPIPE), "{status:?}\n{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
