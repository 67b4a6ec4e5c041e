//! The robot side of twinplan: the bridge between the planner and a controller.
//!
//! `controller` is the trait the rest of twinplan drives a robot through; `ur` is the Universal Robots adapter
//! behind it, over the sans-IO codecs of `ur-proto`; `state` is the bridge's connection state machine. `daemon` is
//! `twinplan bridge`, the one server of the cell's bridge service, and `outbox` keeps every execution result on
//! disk, by request id, from before it is sent until the planner acknowledges it. `teach` turns the observations
//! an operator marks while guiding the robot by hand into a skill in cell-file syntax. The simulated controller and
//! its timing model are a crate of their own (`controller-sim`): the bridge never links the simulator.

pub mod controller;
pub mod daemon;
pub mod outbox;
pub mod state;
pub mod teach;
pub mod ur;
