//! `twinplan bridge`: the robot bridge role (robot_bridge::daemon) on the UR adapter.

use std::time::Duration;

use anyhow::anyhow;
use robot_bridge::daemon::{BridgeDaemonError, BridgeOptions, serve};
use robot_bridge::state::Backoff;
use robot_bridge::ur::adapter::UrController;

use super::exec_skill::parse_address;
use super::load_cell;
use crate::Outcome;
use crate::cli::{BridgeArgs, Global};
use crate::exit::Failure;

pub fn run(global: &Global, args: &BridgeArgs) -> Outcome {
    let (loaded, source) = load_cell(global)?;
    let address = parse_address(&args.controller.address)?;
    let options = BridgeOptions {
        outbox: args.data.join("outbox"),
        ipc_prefix: global.ipc_prefix.clone(),
        ipc_root: args.ipc_root.clone(),
        tick: Duration::from_millis(100),
    };
    // One bridge per prefix, whatever its data folder or controller (the services refuse a second server too, but
    // cannot say who holds them).
    let _prefix_lock = super::hold_prefix_lock(global, args.ipc_root.as_deref(), "bridge", "bridge")?;
    tracing::info!(cell = %source, controller = %address, prefix = %global.ipc_prefix, "starting bridge");
    // Few attempts per round: the daemon retries with its own, longer back-off and keeps serving meanwhile.
    let backoff = Backoff { first: Duration::from_millis(100), max: Duration::from_millis(400), attempts: 3 };
    let controller = UrController::new(address, loaded.cell.clone(), backoff);
    match serve(&loaded.cell, controller, &options) {
        Ok(_) => Ok(()),
        Err(e @ BridgeDaemonError::AlreadyServed { .. }) => Err(Failure::Refused(anyhow!(e))),
        Err(e @ BridgeDaemonError::Locked(ipc_services::data_lock::LockError::Held { .. })) => {
            Err(Failure::Refused(anyhow!(e)))
        }
        Err(e @ BridgeDaemonError::Outbox(_)) => match Failure::unexpected(anyhow!(e)) {
            Failure::Internal(e) => Err(Failure::Failed(e)),
            exhausted => Err(exhausted),
        },
        Err(BridgeDaemonError::Service(e)) => {
            Err(Failure::of_service(&e).unwrap_or_else(|| Failure::Internal(anyhow!(e))))
        }
        Err(e) => Err(Failure::unexpected(anyhow!(e))),
    }
}
