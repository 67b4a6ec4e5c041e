//! The robot side of twinplan: what a skill costs on a controller, and (later) how it is sent to one.
//!
//! For now this crate holds the simulated robot's timing model of docs/controller.md (`timing`): a pure function of the
//! cell, the previous skill, the skill and a seed. The controller simulator and the in-process robot of
//! `twinplan experiment` both take their execution times from it, so the two can never disagree; the planner uses
//! its true expected times to compute the exact optimum an experiment is measured against, and the twin's own
//! estimate (the nominal time, without the controller's hidden parameters) as a prior.
//!
//! `ur` speaks Universal Robots e-Series: sans-IO codecs of RTDE, the primary interface's message stream, URScript
//! framing and the Dashboard, the `ur://` addresses, and the URScript program of a skill. It is the only place that
//! knows the controller's wire formats. `controller_sim` is `twinplan controller-sim`: a virtual UR controller (a
//! sans-IO robot on a virtual clock timed by `timing`, with injectable faults) served over those protocols on TCP,
//! so that the bridge and UR's own client libraries are tested through the real code path. `outbox` keeps every
//! execution result on disk, by request id, from before it is sent until the planner acknowledges it. `teach` turns
//! the observations an operator marks while guiding the robot by hand into a skill in cell-file syntax.

pub mod controller;
pub mod controller_sim;
pub mod daemon;
pub mod outbox;
pub mod state;
pub mod teach;
pub mod timing;
pub mod ur;

pub use timing::{HiddenParameters, TimingModel};
