//! `twinplan run` as the cross-process tests start it: the whole process set in the background with its data
//! folder, stdout and log in the test's world, and its end with the one JSON document it prints, every failure
//! shown with the tails of the roles' logs (the supervisor's own log says little of why a role failed).

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::ipc::IpcWorld;
use crate::process::Daemon;

/// A `twinplan run` started by a test.
#[derive(Debug)]
pub struct RunProcess {
    pub daemon: Daemon,
    /// Where its stdout (the JSON document) goes.
    pub stdout: PathBuf,
    /// Its data folder (journal, outbox, logs, `phase2.jsonl`).
    pub data: PathBuf,
}

impl RunProcess {
    /// `BINARY run --data WORLD/NAME-data --format json ARGS` with the world's environment and `env` beside it
    /// (test hooks, which the run's children inherit).
    pub fn start(
        world: &IpcWorld,
        binary: &str,
        name: &str,
        args: &[&str],
        env: &[(&'static str, String)],
    ) -> RunProcess {
        let data = world.path(&format!("{name}-data"));
        let data_arg = data.display().to_string();
        let mut all = vec!["run", "--data", &data_arg, "--format", "json"];
        all.extend(args);
        let mut vars = world.env();
        vars.extend(env.iter().cloned());
        let vars: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let stdout = world.path(&format!("{name}.json"));
        let daemon = Daemon::start_split(name, binary, &all, &vars, &stdout, &world.path(&format!("{name}.log")));
        RunProcess { daemon, stdout, data }
    }

    /// Waits up to `limit` for the run to end, asserts that it succeeded, and returns its JSON document.
    pub fn finish(&mut self, limit: Duration) -> serde_json::Value {
        let status = self.daemon.wait_for_exit(limit).unwrap_or_else(|| panic!("run finishes:\n{}", self.daemon.log()));
        let stdout = std::fs::read_to_string(&self.stdout).unwrap_or_default();
        assert!(
            status.success(),
            "run succeeds: {status:?}\n{stdout}\n{}\n{}",
            self.daemon.log(),
            role_logs(&self.data)
        );
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("run prints one JSON document ({e}):\n{stdout}"))
    }
}

/// The last lines of the planner's, the bridge's and the controller simulator's logs in `data`.
pub fn role_logs(data: &Path) -> String {
    let mut out = String::new();
    for role in ["planner", "bridge", "controller-sim"] {
        let text = std::fs::read_to_string(data.join("logs").join(format!("{role}.log"))).unwrap_or_default();
        let tail: Vec<&str> = text.lines().rev().take(20).collect();
        out += &format!("--- {role}\n{}\n", tail.into_iter().rev().collect::<Vec<_>>().join("\n"));
    }
    out
}
