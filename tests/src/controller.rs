//! The controller simulator as a child process: `twinplan controller-sim` on free loopback ports, with its run log,
//! for the tests of everything that talks to a robot.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::process::Daemon;

/// A running `twinplan controller-sim`, killed when dropped.
#[derive(Debug)]
pub struct ControllerSimProcess {
    pub daemon: Daemon,
    /// Its `ur://` address, as it printed it first on stdout.
    pub address: String,
    /// The run log it writes (JSON lines, one per program).
    pub run_log: PathBuf,
}

impl ControllerSimProcess {
    /// Starts the simulator at `time_scale` with `seed` and extra arguments (faults); logs go under `dir`.
    pub fn start(binary: &str, dir: &Path, time_scale: f64, seed: u64, extra: &[&str]) -> ControllerSimProcess {
        let run_log = dir.join("controller-runs.jsonl");
        let (scale, seed) = (time_scale.to_string(), seed.to_string());
        let log = run_log.display().to_string();
        let mut args = vec!["controller-sim", "--listen", "127.0.0.1:0", "--time-scale", &scale, "--seed", &seed];
        args.extend(["--log", &log]);
        args.extend(extra);
        let daemon = Daemon::start("controller-sim", binary, &args, &[], &dir.join("controller-sim.log"));
        assert!(daemon.wait_for_log("ur://", Duration::from_secs(20)), "no address printed:\n{}", daemon.log());
        let address = daemon.log().lines().next().unwrap_or_default().trim().to_string();
        assert!(address.starts_with("ur://"), "the first stdout line is not an address: {address:?}");
        ControllerSimProcess { daemon, address, run_log }
    }

    /// The run log's records once it holds at least `count` of them (within `limit`), else those it holds: a client
    /// may see a program end before the simulator has appended the program's record.
    pub fn runs_at_least(&self, count: usize, limit: Duration) -> Vec<serde_json::Value> {
        let deadline = std::time::Instant::now() + limit;
        loop {
            let runs = self.runs();
            if runs.len() >= count || std::time::Instant::now() >= deadline {
                return runs;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// The run log's records so far, as JSON values.
    pub fn runs(&self) -> Vec<serde_json::Value> {
        std::fs::read_to_string(&self.run_log)
            .unwrap_or_default()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("run log line {l:?}: {e}")))
            .collect()
    }
}
