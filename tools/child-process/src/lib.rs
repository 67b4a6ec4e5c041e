//! The two things twinplan does to its child processes beyond what `std::process` offers: send them a signal by
//! pid, and have the kernel kill them when their parent dies. The local launcher's supervisor and the cross-process
//! tests' plumbing both use it, so that neither holds `unsafe` code or ignores what a system call returned.
//!
//! It is its own crate because both need it and neither can own it: the tests' crate is only a dev-dependency of
//! the binary, and the binary is not a library.

use std::os::unix::process::CommandExt;
use std::process::Command;

use rustix::io::Errno;
use rustix::process::Pid;
pub use rustix::process::Signal;

/// Why a signal was not sent.
#[derive(Debug, thiserror::Error)]
pub enum SignalError {
    /// No process has this pid: it ended and was reaped (a child that ended but was not yet waited for still has its
    /// pid, and takes the signal without effect). Callers that only wanted the process gone may take this as done.
    #[error("cannot send {signal:?} to pid {pid}: no such process, it is already gone")]
    Gone { pid: u32, signal: Signal },
    /// 0 and numbers beyond `i32::MAX` are not one process's id: `kill(2)` would read them as a process group or as
    /// every process.
    #[error("cannot send {signal:?} to pid {pid}: not the id of one process")]
    NotAProcess { pid: u32, signal: Signal },
    #[error("cannot send {signal:?} to pid {pid}: {source}")]
    Refused {
        pid: u32,
        signal: Signal,
        #[source]
        source: std::io::Error,
    },
}

/// Sends `signal` to the process `pid` (as `std::process::Child::id` and the roles' logs give it).
pub fn send_signal(pid: u32, signal: Signal) -> Result<(), SignalError> {
    let target = i32::try_from(pid).ok().and_then(Pid::from_raw).ok_or(SignalError::NotAProcess { pid, signal })?;
    match rustix::process::kill_process(target, signal) {
        Ok(()) => Ok(()),
        Err(Errno::SRCH) => Err(SignalError::Gone { pid, signal }),
        Err(errno) => Err(SignalError::Refused { pid, signal, source: errno.into() }),
    }
}

/// Makes the child that `command` spawns ask the kernel for SIGKILL when its parent dies (`PR_SET_PDEATHSIG`), so
/// that a killed launcher or a failed test leaves no process behind holding shared memory. A child whose parent
/// died before it could ask (between the fork and the request) exits at once: the spawn fails.
///
/// The kernel sends the signal when the *thread* that spawned the child ends, not only the process: spawn from a
/// thread that lives as long as the child should.
pub fn die_with_parent(command: &mut Command) -> &mut Command {
    let parent = rustix::process::getpid();
    let in_child = move || -> std::io::Result<()> {
        rustix::process::set_parent_process_death_signal(Some(Signal::KILL))?;
        // Our parent died before the request: we were reparented and no signal will ever come.
        if rustix::process::getppid() != Some(parent) {
            return Err(Errno::SRCH.into());
        }
        Ok(())
    };
    #[allow(unsafe_code)]
    // SAFETY: `pre_exec` runs the closure in the forked child before exec, where only async-signal-safe work is
    // sound (another thread of the parent may have held a lock, such as the allocator's, at the fork). The closure
    // makes two system calls through rustix (prctl, getppid), which take no lock and allocate nothing, compares two
    // integers, and builds its error from a raw errno, which does not allocate either.
    unsafe {
        command.pre_exec(in_child)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Child, ExitStatus};
    use std::time::{Duration, Instant};

    fn sleeper() -> Child {
        Command::new("sleep").arg("30").spawn().unwrap()
    }

    /// The child's exit status, or None when it is still running after `limit`.
    fn exit_within(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + limit;
        while Instant::now() < deadline {
            if let Some(status) = child.try_wait().unwrap() {
                return Some(status);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }

    #[test]
    fn a_signalled_child_ends_by_that_signal() {
        for signal in [Signal::TERM, Signal::KILL] {
            let mut child = sleeper();
            send_signal(child.id(), signal).unwrap();
            let status = exit_within(&mut child, Duration::from_secs(10));
            let _ = child.kill();
            assert_eq!(status.and_then(|s| s.signal()), Some(signal.as_raw()), "{signal:?}: {status:?}");
        }
    }

    #[test]
    fn a_reaped_child_is_gone() {
        let mut child = Command::new("true").spawn().unwrap();
        assert!(child.wait().unwrap().success());
        let error = send_signal(child.id(), Signal::TERM).unwrap_err();
        assert!(matches!(error, SignalError::Gone { signal: Signal::TERM, .. }), "{error}");
        assert!(error.to_string().contains(&child.id().to_string()), "{error}");
    }

    #[test]
    fn group_and_broadcast_pids_are_refused() {
        for pid in [0, u32::MAX, 1 << 31] {
            let error = send_signal(pid, Signal::TERM).unwrap_err();
            assert!(matches!(error, SignalError::NotAProcess { .. }), "{pid}: {error}");
        }
    }

    #[test]
    fn a_child_that_dies_with_its_parent_runs_normally() {
        let status = die_with_parent(Command::new("sh").args(["-c", "exit 3"])).status().unwrap();
        assert_eq!(status.code(), Some(3));
    }

    #[test]
    fn a_child_that_dies_with_its_parent_is_killed_when_its_parent_thread_ends() {
        // The death signal follows the spawning thread: a thread that spawns and ends stands in for a parent that
        // dies, without killing the test.
        let mut child =
            std::thread::spawn(|| die_with_parent(Command::new("sleep").arg("30")).spawn().unwrap()).join().unwrap();
        let status = exit_within(&mut child, Duration::from_secs(10));
        let _ = child.kill();
        assert_eq!(status.and_then(|s| s.signal()), Some(Signal::KILL.as_raw()), "{status:?}");

        // Without the request, the same child outlives the thread.
        let mut child = std::thread::spawn(|| Command::new("sleep").arg("30").spawn().unwrap()).join().unwrap();
        let status = exit_within(&mut child, Duration::from_millis(300));
        let _ = child.kill();
        let _ = child.wait();
        assert_eq!(status, None);
    }
}
