//! The controller simulator as the robot-bridge tests start it: in this process, on free loopback ports, with its
//! run log in a temporary folder, stopped when dropped.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use controller_sim::{ControllerSim, RunRecord, SimConfig, run_log};
use ipc_types::cell::builtin::cranfield;
use ur_proto::ControllerAddress;

const WAIT: Duration = Duration::from_secs(20);

pub struct Sim {
    sim: Option<ControllerSim>,
    pub log: PathBuf,
    _dir: tempfile::TempDir,
}

impl Sim {
    /// A simulator of the built-in cell with these faults, this time scale and this seed.
    pub fn start(faults: &[&str], time_scale: f64, seed: u64) -> Sim {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("runs.jsonl");
        let sim = ControllerSim::start(SimConfig {
            listen: "127.0.0.1:0".parse().unwrap(),
            time_scale,
            seed,
            noise_seed: None,
            noise_sigma: 0.02,
            faults: faults.iter().map(|f| f.parse().unwrap()).collect(),
            log: Some(log.clone()),
            cell: Arc::new(cranfield().unwrap().cell),
            arrivals: Default::default(),
        })
        .unwrap();
        Sim { sim: Some(sim), log, _dir: dir }
    }

    pub fn address(&self) -> ControllerAddress {
        self.sim.as_ref().unwrap().address().clone()
    }

    /// The controller clock now.
    pub fn controller_time(&self) -> f64 {
        self.sim.as_ref().unwrap().controller_time()
    }

    pub fn records(&self) -> Vec<RunRecord> {
        run_log::read(&self.log).unwrap()
    }

    /// Waits until the run log has `n` records.
    pub fn wait_records(&self, n: usize) -> Vec<RunRecord> {
        let deadline = Instant::now() + WAIT;
        loop {
            let r = self.records();
            if r.len() >= n {
                return r;
            }
            assert!(Instant::now() < deadline, "the run log has {} records, not {n}", r.len());
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        if let Some(sim) = self.sim.take() {
            let t = Instant::now();
            sim.shutdown();
            assert!(t.elapsed() < Duration::from_secs(2), "shutdown took {:?}", t.elapsed());
        }
    }
}
