//! `twinplan controller-sim`: a simulated Universal Robots controller (controller_sim) until SIGTERM
//! or SIGINT. The first stdout line is its `ur://` address.

use std::io::Write;
use std::sync::Arc;

use anyhow::anyhow;
use controller_sim::{Arrivals, ControllerSim, Fault, ListenAddress, SimConfig, SimError, stop_on_signals};

use super::load_cell;
use crate::Outcome;
use crate::cli::{ArrivalsName, ControllerSimArgs, Global};
use crate::exit::Failure;

/// The node the controller simulator holds under the set's prefix.
pub const NODE_NAME: &str = "twinplan-controller-sim";

pub fn run(global: &Global, args: &ControllerSimArgs) -> Outcome {
    let (loaded, source) = load_cell(global)?;
    let listen: ListenAddress = args.listen.parse().map_err(|e: SimError| Failure::BadInput(anyhow!(e)))?;
    let faults = args
        .fault
        .iter()
        .map(|f| f.parse::<Fault>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| Failure::BadInput(anyhow!(e)))?;
    if !(args.noise.is_finite() && args.noise >= 0.0) {
        return Err(Failure::BadInput(anyhow!("--noise {}: give a standard deviation of 0 or more", args.noise)));
    }
    let arrivals = arrivals(args.arrivals, args.arrival_seed, args.late_probability, args.late_mean)?;
    let config = SimConfig {
        listen,
        time_scale: args.time_scale,
        seed: args.seed,
        noise_seed: args.noise_seed,
        noise_sigma: args.noise,
        faults,
        log: args.log.clone(),
        cell: Arc::new(loaded.cell),
        arrivals,
    };
    let sim = ControllerSim::start(config).map_err(|e| match e {
        SimError::Bind { .. } | SimError::Log { .. } => Failure::Failed(anyhow!(e)),
        _ => Failure::BadInput(anyhow!(e)),
    })?;
    // Only so that `twinplan status` lists the controller simulator among the set's processes: nothing is served.
    let _node = match ipc_services::open::node(&global.ipc_prefix, args.ipc_root.as_deref(), NODE_NAME) {
        Ok(node) => Some(node),
        Err(e) => {
            tracing::warn!(error = %e, "no iceoryx2 node: `twinplan status` will not list the controller simulator");
            None
        }
    };
    stop_on_signals(&sim.stop_flag()).map_err(|e| Failure::Internal(anyhow!("cannot handle SIGTERM: {e}")))?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}", sim.address()).and_then(|()| out.flush()).map_err(crate::exit::output_error)?;
    drop(out);
    tracing::info!(cell = %source, address = %sim.address(), time_scale = args.time_scale, seed = args.seed,
                   faults = args.fault.len(), arrivals = ?arrivals, "controller simulator listening");
    sim.wait();
    Ok(())
}

/// The simulated supply the options ask for: a probability in [0, 1] and a mean delay of 0 or more seconds.
pub fn arrivals(name: ArrivalsName, seed: u64, p: f64, mean: f64) -> Result<Arrivals, Failure> {
    match name {
        ArrivalsName::Fixed => Ok(Arrivals::Fixed),
        ArrivalsName::Random => {
            if !(0.0..=1.0).contains(&p) {
                return Err(Failure::BadInput(anyhow!("--late-probability {p}: give a probability from 0 to 1")));
            }
            if !(mean.is_finite() && mean >= 0.0) {
                return Err(Failure::BadInput(anyhow!("--late-mean {mean}: give 0 or more seconds")));
            }
            Ok(Arrivals::Random { seed, late_probability: p, late_mean_s: mean })
        }
    }
}
