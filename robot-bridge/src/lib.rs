//! The robot side of twinplan: what a skill costs on a controller, and (later) how it is sent to one.
//!
//! For now this crate holds the simulated robot's timing model of CONTRACT.md (`timing`): a pure function of the
//! cell, the previous skill, the skill and a seed. The controller simulator and the in-process robot of
//! `twinplan experiment` both take their execution times from it, so the two can never disagree; the planner uses
//! its true expected times to compute the exact optimum an experiment is measured against, and the twin's own
//! estimate (the nominal time, without the controller's hidden parameters) as a prior.

pub mod timing;

pub use timing::{HiddenParameters, TimingModel};
