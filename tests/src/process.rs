//! Child processes that cannot outlive their test.
//!
//! A test that fails (panics) must not leave daemons behind holding shared memory: each child asks the kernel to
//! kill it when its parent dies (`PR_SET_PDEATHSIG`, through `child_process::die_with_parent`), and is killed by its
//! own pid when its handle drops.

use child_process::{SignalError, die_with_parent, send_signal};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

pub use child_process::Signal;

/// A running child process, killed (by its pid) when dropped.
#[derive(Debug)]
pub struct Daemon {
    child: Child,
    pub name: String,
    log: std::path::PathBuf,
}

impl Daemon {
    /// Starts `binary args`, with stdout and stderr going to `log`.
    pub fn start(name: &str, binary: &str, args: &[&str], env: &[(&str, &str)], log: &std::path::Path) -> Daemon {
        let file = std::fs::File::create(log).unwrap_or_else(|e| panic!("cannot create {}: {e}", log.display()));
        let err = file.try_clone().unwrap_or_else(|e| panic!("cannot share {}: {e}", log.display()));
        let mut command = Command::new(binary);
        command.args(args).stdin(Stdio::null()).stdout(file).stderr(err);
        for (k, v) in env {
            command.env(k, v);
        }
        let child =
            die_with_parent(&mut command).spawn().unwrap_or_else(|e| panic!("cannot start {name} ({binary}): {e}"));
        Daemon { child, name: name.to_string(), log: log.to_path_buf() }
    }

    /// Starts `binary args` with stdout going to `stdout` and stderr to `log`.
    pub fn start_split(
        name: &str,
        binary: &str,
        args: &[&str],
        env: &[(&str, &str)],
        stdout: &std::path::Path,
        log: &std::path::Path,
    ) -> Daemon {
        let open = |p: &std::path::Path| {
            std::fs::File::create(p).unwrap_or_else(|e| panic!("cannot create {}: {e}", p.display()))
        };
        let mut command = Command::new(binary);
        command.args(args).stdin(Stdio::null()).stdout(open(stdout)).stderr(open(log));
        for (k, v) in env {
            command.env(k, v);
        }
        let child =
            die_with_parent(&mut command).spawn().unwrap_or_else(|e| panic!("cannot start {name} ({binary}): {e}"));
        Daemon { child, name: name.to_string(), log: log.to_path_buf() }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal` to this child, by its pid; panics (failing the test) when it cannot be sent, which includes a
    /// child already waited for: a test signals a child it expects to be running.
    pub fn signal(&self, signal: Signal) {
        if let Err(error) = send_signal(self.child.id(), signal) {
            panic!("{}: {error}", self.name);
        }
    }

    /// Waits up to `limit` for the child to exit.
    pub fn wait_for_exit(&mut self, limit: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + limit;
        loop {
            if let Ok(Some(status)) = self.child.try_wait() {
                return Some(status);
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Everything the child wrote so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits up to `limit` until the child's log contains `needle`.
    pub fn wait_for_log(&self, needle: &str, limit: Duration) -> bool {
        let deadline = Instant::now() + limit;
        while Instant::now() < deadline {
            if let Ok(file) = std::fs::File::open(&self.log)
                && BufReader::new(file).lines().map_while(Result::ok).any(|l| l.contains(needle))
            {
                return true;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        false
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

/// The pid a role logged (`pid=N`) on its last line containing `marker`: the last, since a role may have restarted.
pub fn logged_pid(log: &std::path::Path, marker: &str) -> Option<u32> {
    let text = std::fs::read_to_string(log).ok()?;
    let line = text.lines().rev().find(|l| l.contains(marker))?;
    let at = line.find("pid=")? + 4;
    line[at..].chars().take_while(char::is_ascii_digit).collect::<String>().parse().ok()
}

/// SIGKILLs `pid`: a role of a run under test, which logged that pid itself. A role that is already gone (it ended
/// and its launcher reaped it) is told on stderr and passed over: what the test then checks says whether that matters.
pub fn kill(pid: u32) {
    match send_signal(pid, Signal::KILL) {
        Ok(()) => {}
        Err(gone @ SignalError::Gone { .. }) => eprintln!("{gone}"),
        Err(error) => panic!("{error}"),
    }
}
