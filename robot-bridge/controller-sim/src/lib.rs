//! `twinplan controller-sim`: a simulated Universal Robots e-Series controller that speaks the real protocols.
//!
//! [`robot`] is the sans-IO core, a [`robot::VirtualRobot`] that runs the URScript subset on a virtual controller
//! clock, times it by the model of docs/controller.md ([`pacing`]), injects the faults of [`faults`] and reports every change as
//! a time-stamped event. The interface sessions are sans-IO too: [`rtde_session`] (recipes over the documented
//! variables, data packages, the edge packages), [`primary_session`] (robot state, robot messages, stream faults)
//! and [`dashboard_session`] (the Dashboard's commands). [`server`] is the only IO: TCP listeners on the four ports,
//! a thread per connection, a ticker that advances the clock at `time_scale` times wall time, the run log
//! ([`run_log`]), and a clean stop on a flag (SIGTERM/SIGINT through [`server::stop_on_signals`]).
//!
//! [`timing`] is the simulated robot's timing model (docs/controller.md), a pure function of the cell, the previous
//! skill, the skill and a seed: the in-process robot of `twinplan experiment` takes its times from it too, so the
//! two can never disagree. The protocols come from `ur-proto` through its public API only, as the bridge's adapter
//! uses them.

pub mod dashboard_session;
pub mod faults;
pub mod kits;
pub mod outgoing;
pub mod pacing;
pub mod primary_session;
pub mod robot;
pub mod rtde_session;
pub mod run_log;
pub mod server;
pub mod timing;

pub use faults::Fault;
pub use kits::{Arrivals, Kits};
pub use robot::{RobotConfig, VirtualRobot};
pub use run_log::{RunOutcome, RunRecord};
pub use server::{ControllerSim, ListenAddress, SimConfig, SimError, stop_on_signals};
pub use timing::{HiddenParameters, TimingModel};
