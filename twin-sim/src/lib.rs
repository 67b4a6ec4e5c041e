//! The headless digital twin: is this skill physically possible in this assembly state, and if not, why?
//!
//! An evaluation builds its world from scratch from the cell and the state: assembled parts fixed at their goals,
//! waiting parts fixed at their initial poses, fixtures, the handled part, and the gripper following the
//! demonstrated waypoints. Collisions are found by exact continuous sweeps of the gripper and the carried part
//! (parry3d-f64), how close they pass to what they must not touch by distance queries along the motion (when the
//! cell asks for a clearance margin), and the moments where contact decides the result (the insertion at release and the settling)
//! are simulated with rapier3d-f64. The twin holds nothing between evaluations, so a simulator process can be
//! killed or replaced at any time, and the same cell, state and skill always give the same outcome, bit for bit,
//! on one build.
//! A cell that declares a placement error (`[uncertainty]`) is also judged in seeded, perturbed copies of itself
//! (`uncertainty.rs`: kit poses off, and placed parts off their goals), and a skill succeeds when enough of them do.
//!
//! This crate does no IO: cells arrive as values, results leave as values.

mod clearance;
mod dynamics;
mod evaluate;
mod failure;
pub mod feasibility;
mod geometry;
mod guard;
pub mod key_map;
pub mod locality;
mod motion;
mod scene;
mod shapes;
mod sweep;
mod transit;
mod uncertainty;
mod walk;

pub use clearance::Clearance;
pub use evaluate::{Accuracy, Evaluation, SampleEvaluation, Twin};
pub use feasibility::{
    FeasibilityMap, MapSummary, NeverSucceeds, NoCompleteSequence, Transit, explore, explore_in_full_scene,
};
pub use guard::TIME_BOUND;
pub use key_map::{KeyMap, explore_by_keys, explore_by_keys_from};
pub use locality::Locality;
pub use shapes::TwinError;
