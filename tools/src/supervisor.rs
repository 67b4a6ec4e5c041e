//! The local launcher's process supervision, the way systemd does it on the cell PC: each role a child process of
//! the real binary, logging to its own file; a child that dies is started again after a back-off that doubles up to
//! a limit, and counted; a stop ends the children by their pids, gently first.
//!
//! Children are asked to die with the launcher (`PR_SET_PDEATHSIG`, through `child_process::die_with_parent`), so a
//! killed launcher leaves no role behind holding shared memory.

use std::ffi::OsString;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use child_process::{Signal, SignalError, die_with_parent, send_signal};

use crate::exit::EXHAUSTED;

const FIRST_BACKOFF: Duration = Duration::from_millis(250);
const MAX_BACKOFF: Duration = Duration::from_secs(10);
/// How long a child has to end after SIGTERM before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(10);

/// One supervised role.
#[derive(Debug)]
struct Role {
    name: String,
    args: Vec<OsString>,
    log: PathBuf,
    stdout: Option<PathBuf>,
    restart: Restart,
    child: Option<Child>,
    restarts: u32,
    backoff: Duration,
    start_at: Option<Instant>,
    last_exit: Option<ExitStatus>,
}

/// When a role that ended is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Restart {
    /// Whatever its exit (simulators, the bridge: they only end when asked), but for a refusal (status 4: another
    /// process holds its service) and a resource that ran out (status 5).
    Always,
    /// Unless it succeeded or exited with a status that says starting again cannot help (2 bad input, 4 refused,
    /// 5 a resource ran out),
    /// as systemd's `Restart=on-failure` with `RestartPreventExitStatus=`.
    OnFailure,
    Never,
}

impl Restart {
    fn after(self, status: ExitStatus) -> bool {
        match self {
            // A role out of a resource (a full disk) would only fail again, in a loop that never says why.
            // A role refused (4: another live process holds its service) would be refused again.
            Restart::Always => !matches!(status.code(), Some(4)) && status.code() != Some(i32::from(EXHAUSTED)),
            Restart::OnFailure => {
                !status.success()
                    && !matches!(status.code(), Some(1 | 2 | 4))
                    && status.code() != Some(i32::from(EXHAUSTED))
            }
            Restart::Never => false,
        }
    }
}

#[derive(Debug)]
pub struct Supervisor {
    binary: PathBuf,
    env: Vec<(String, String)>,
    roles: Vec<Role>,
}

/// What changed at one look.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A role that is restarted ended; it starts again after its back-off.
    Died { role: String, status: String },
    /// A role that is not restarted ended.
    Ended { role: String, status: ExitStatus },
}

impl Supervisor {
    pub fn new(binary: PathBuf, env: Vec<(String, String)>) -> Supervisor {
        Supervisor { binary, env, roles: Vec::new() }
    }

    /// Starts `name` with `args`, its stderr (and stdout, unless `stdout` names another file) to `log`.
    pub fn start(
        &mut self,
        name: &str,
        args: Vec<OsString>,
        log: PathBuf,
        stdout: Option<PathBuf>,
        restart: Restart,
    ) -> anyhow::Result<()> {
        let mut role = Role {
            name: name.to_string(),
            args,
            log,
            stdout,
            restart,
            child: None,
            restarts: 0,
            backoff: FIRST_BACKOFF,
            start_at: None,
            last_exit: None,
        };
        role.child = Some(self.spawn(&role)?);
        self.roles.push(role);
        Ok(())
    }

    fn spawn(&self, role: &Role) -> anyhow::Result<Child> {
        let err = |source: std::io::Error| {
            anyhow::anyhow!("cannot start {} ({}): {source}", role.name, self.binary.display())
        };
        let log = File::options().create(true).append(true).open(&role.log).map_err(err)?;
        let out = match &role.stdout {
            Some(path) => File::create(path).map_err(err)?,
            None => log.try_clone().map_err(err)?,
        };
        let mut command = Command::new(&self.binary);
        command.args(&role.args).stdin(Stdio::null()).stdout(out).stderr(log);
        for (k, v) in &self.env {
            command.env(k, v);
        }
        die_with_parent(&mut command).spawn().map_err(err)
    }

    /// Restarts counted for roles whose name starts with `prefix`.
    pub fn restarts(&self, prefix: &str) -> u32 {
        self.roles.iter().filter(|r| r.name.starts_with(prefix)).map(|r| r.restarts).sum()
    }

    /// Reaps the children that ended and starts again those whose back-off is over.
    pub fn poll(&mut self) -> anyhow::Result<Vec<Event>> {
        let mut events = Vec::new();
        let now = Instant::now();
        for i in 0..self.roles.len() {
            let ended = match self.roles[i].child.as_mut().map(Child::try_wait) {
                Some(Ok(Some(status))) => Some(status),
                _ => None,
            };
            if let Some(status) = ended {
                let role = &mut self.roles[i];
                role.child = None;
                role.last_exit = Some(status);
                if role.restart.after(status) {
                    role.start_at = Some(now + role.backoff);
                    tracing::warn!(role = %role.name, %status, restart_in_s = role.backoff.as_secs_f64(), "role died");
                    events.push(Event::Died { role: role.name.clone(), status: status.to_string() });
                    role.backoff = (role.backoff * 2).min(MAX_BACKOFF);
                } else {
                    events.push(Event::Ended { role: role.name.clone(), status });
                }
            }
            if self.roles[i].child.is_none() && self.roles[i].start_at.is_some_and(|t| t <= now) {
                let child = self.spawn(&self.roles[i])?;
                let role = &mut self.roles[i];
                role.start_at = None;
                role.restarts += 1;
                tracing::info!(role = %role.name, pid = child.id(), restarts = role.restarts, "role restarted");
                role.child = Some(child);
            }
        }
        Ok(events)
    }

    /// Stops the roles in `order` (then any other), each with SIGTERM and, after a grace, SIGKILL.
    pub fn stop(&mut self, order: &[&str]) {
        let mut names: Vec<String> = order.iter().map(|s| s.to_string()).collect();
        names.extend(self.roles.iter().map(|r| r.name.clone()).filter(|n| !order.contains(&n.as_str())));
        for name in names {
            let Some(role) = self.roles.iter_mut().find(|r| r.name == name) else { continue };
            role.restart = Restart::Never;
            role.start_at = None;
            let Some(child) = role.child.as_mut() else { continue };
            let deadline = match send_signal(child.id(), Signal::TERM) {
                Ok(()) => Instant::now() + STOP_GRACE,
                // Not reaped yet, so not expected; whatever ended it, the wait below collects its status.
                Err(gone @ SignalError::Gone { .. }) => {
                    tracing::debug!(role = %role.name, "{gone}");
                    Instant::now() + STOP_GRACE
                }
                // A child that cannot be asked gets no grace.
                Err(error) => {
                    tracing::warn!(role = %role.name, "{error}");
                    Instant::now()
                }
            };
            loop {
                match child.try_wait() {
                    Ok(Some(status)) => {
                        role.last_exit = Some(status);
                        break;
                    }
                    Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
                    _ => {
                        tracing::warn!(role = %role.name, "did not stop on SIGTERM: killed");
                        if let Err(error) = child.kill() {
                            tracing::warn!(role = %role.name, "cannot kill: {error}");
                        }
                        role.last_exit = child.wait().ok();
                        break;
                    }
                }
            }
            role.child = None;
        }
    }
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        for role in &mut self.roles {
            if let Some(child) = role.child.as_mut() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// Where a role's log goes.
pub fn log_path(dir: &Path, role: &str) -> PathBuf {
    dir.join(format!("{role}.log"))
}

#[cfg(test)]
mod tests {
    use std::os::unix::process::ExitStatusExt;
    use std::process::ExitStatus;

    use super::Restart;

    fn exited(code: i32) -> ExitStatus {
        ExitStatus::from_raw(code << 8)
    }

    #[test]
    fn a_role_out_of_a_resource_is_not_restarted() {
        assert!(!Restart::Always.after(exited(5)), "a full disk is not retried in a loop");
        assert!(!Restart::OnFailure.after(exited(5)));
        assert!(!Restart::Always.after(exited(4)), "nor a refusal");
        assert!(Restart::Always.after(exited(70)) && Restart::Always.after(exited(0)));
        assert!(Restart::OnFailure.after(exited(70)) && Restart::OnFailure.after(ExitStatus::from_raw(9)));
        assert!(!Restart::OnFailure.after(exited(2)) && !Restart::OnFailure.after(exited(0)));
    }
}
