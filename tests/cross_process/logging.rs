//! Logs as the operator meets them (docs/commands.md, "Logs"): under systemd, whose journal gives stderr a
//! stream named in `JOURNAL_STREAM`, every line carries the journal's priority and no timestamp of its own, so
//! that `journalctl -p warning` filters them; elsewhere lines are plain; a malformed `TWINPLAN_LOG` is refused.

use std::os::unix::fs::MetadataExt;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use planner_daemon::journal::{self, Journal};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::Daemon;

use crate::TWINPLAN;

/// A data folder whose journal ends in a torn record: the planner warns when it opens it.
fn torn_journal(dir: &Path) {
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    drop(Journal::open(dir, &cell).unwrap());
    let path = dir.join(journal::FILE_NAME);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.extend_from_slice(&[40, 0, 0, 0, 1, 2]);
    std::fs::write(&path, bytes).unwrap();
}

/// The planner's stderr after it opened a torn journal, with `JOURNAL_STREAM` naming that file or another one.
fn planner_log(world: &IpcWorld, name: &str, journal_stream: Option<bool>, verbose: bool) -> String {
    let data = world.path(&format!("{name}-data"));
    torn_journal(&data);
    let log = world.path(&format!("{name}.log"));
    std::fs::File::create(&log).unwrap();
    let meta = std::fs::metadata(&log).unwrap();
    let stream = match journal_stream {
        Some(true) => format!("{}:{}", meta.dev(), meta.ino()),
        Some(false) => format!("{}:{}", meta.dev(), meta.ino() + 1),
        None => String::new(),
    };
    let mut env = world.env();
    if journal_stream.is_some() {
        env.push(("JOURNAL_STREAM", stream));
    }
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let data_arg = data.display().to_string();
    let mut args = vec!["planner", "--data", &data_arg, "--episodes", "0"];
    if verbose {
        args.push("-v");
    }
    let daemon = Daemon::start_split(name, TWINPLAN, &args, &env, &world.path(&format!("{name}.out")), &log);
    assert!(
        daemon.wait_for_log("torn", Duration::from_secs(20)),
        "the planner warns of the torn record:\n{}",
        daemon.log()
    );
    if verbose {
        assert!(daemon.wait_for_log("planner started", Duration::from_secs(20)), "{}", daemon.log());
    }
    let text = daemon.log();
    drop(daemon);
    text
}

#[test]
fn under_the_journal_every_line_carries_its_priority_and_no_timestamp() {
    let world = IpcWorld::new("journald");
    let log = planner_log(&world, "journal", Some(true), true);
    let warning = log.lines().find(|l| l.contains("torn")).unwrap();
    assert!(warning.starts_with("<4>"), "a warning is priority 4: {warning:?}");
    let info = log.lines().find(|l| l.contains("planner started")).unwrap();
    assert!(info.starts_with("<6>"), "an info line is priority 6: {info:?}");
    for line in log.lines().filter(|l| !l.is_empty()) {
        assert!(line.starts_with('<'), "every line has a priority: {line:?}");
        assert!(!line.contains("Z "), "no timestamp of its own (the journal stamps lines): {line:?}");
    }
    // What `journalctl -p warning` keeps: priorities 0 to 4.
    let kept: Vec<&str> = log.lines().filter(|l| l.get(1..2).is_some_and(|p| p <= "4")).collect();
    assert!(kept.iter().any(|l| l.contains("torn")) && !kept.iter().any(|l| l.contains("planner started")));
}

#[test]
fn elsewhere_lines_are_plain_and_the_level_follows_the_flags() {
    let world = IpcWorld::new("plain-logs");
    // A JOURNAL_STREAM inherited by a process whose stderr is another file is not the journal.
    for stream in [None, Some(false)] {
        let log = planner_log(&world, if stream.is_none() { "none" } else { "other" }, stream, false);
        let warning = log.lines().find(|l| l.contains("torn")).unwrap();
        assert!(warning.contains("WARN") && !warning.starts_with('<'), "{warning:?}");
        assert!(!log.contains("planner started"), "info lines only with -v:\n{log}");
    }
}

#[test]
fn a_malformed_log_filter_is_refused_not_replaced() {
    let out = Command::new(TWINPLAN).args(["check"]).env("TWINPLAN_LOG", "twinplan=loud[").output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("TWINPLAN_LOG") && err.lines().count() == 1, "{err}");
    let out = Command::new(TWINPLAN).args(["check", "-v", "-q"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "-v and -q together are bad arguments");
}
