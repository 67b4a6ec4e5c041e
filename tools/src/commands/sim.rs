//! `twinplan sim`: the twin simulator role.

use std::time::Duration;

use anyhow::anyhow;
use twin_sim_daemon::{DaemonError, SimOptions, serve};

use super::load_cell;
use crate::Outcome;
use crate::cli::{Global, SimArgs};
use crate::exit::Failure;

pub fn run(global: &Global, args: &SimArgs) -> Outcome {
    let (loaded, source) = load_cell(global)?;
    let options = SimOptions {
        instance: args.instance,
        ipc_prefix: global.ipc_prefix.clone(),
        ipc_root: args.ipc_root.clone(),
        tick: Duration::from_millis(250),
    };
    // One simulator per instance and prefix: two would both take the instance's requests (a unit and a copy
    // started by hand, say), each costing the other's work.
    let lock = format!("sim-{}", args.instance);
    let _instance_lock = super::hold_prefix_lock(global, args.ipc_root.as_deref(), &lock, "simulator")?;
    tracing::info!(cell = %source, instance = args.instance, prefix = %global.ipc_prefix, "starting simulator");
    match serve(&loaded.cell, &options) {
        Ok(_) => Ok(()),
        Err(DaemonError::Instance(n)) => Err(Failure::BadInput(anyhow!("--instance {n} is out of range"))),
        Err(DaemonError::Service(e)) => Err(Failure::of_service(&e).unwrap_or_else(|| Failure::Internal(anyhow!(e)))),
        Err(e) => Err(Failure::unexpected(anyhow!(e))),
    }
}
