//! The planner: it owns all of twinplan's learning and decides what the twin evaluates and what the robot does.
//!
//! This crate is the planner's sans-IO core: plain values in, decisions out, no threads, no files, no clocks. The
//! twin and the robot are traits ([`TwinEvaluator`], [`PhysicalTwin`]) that the caller serves: in-process for
//! experiments and tests (crate `planner-experiment`, beside this one), over iceoryx2 in the daemon (crate
//! `planner-daemon`). It knows no physics engine, no IPC and no controller: its dependencies say so, and a test
//! (`tests/cross_process/boundaries.rs`) keeps them that way.
//!
//! What it holds ([`LearningState`], everything a snapshot needs): the PP table of phase 1 (state = assembled
//! bitmask) and the ET table of phase 2 (bitmask and last skill), both sparse ([`tables`]); the evaluation cache
//! (outcome and evidence per cell fingerprint, state and skill, and per transit) and the timing cache (count, mean
//! and variance of the measured durations per motion fingerprint, state, last skill and skill) ([`caches`]); the
//! operator's flags, which feed back into the PP values ([`flags`]); the hyperparameters, Table 2 of the paper by
//! default ([`params`]); and the one seeded generator behind every random choice ([`rng`]).
//!
//! What it does: the paper's agents ([`agents`]: phase 1 in the twin, phase 2a on the robot, phase 2b the twin
//! learning in parallel); twinplan's own learner, which needs far fewer physical episodes ([`model_based`]: the
//! twin's complete map, a timing model with the twin's estimate as prior, exploration by the knowledge gradient over
//! the feasible states' plans, a stopping rule without ground truth); the exact optimum over the feasible states as
//! the yardstick ([`optimum`]); when each part is in its kit, which makes a plan's time its completion time, waits
//! included ([`supply`]); and what the twin's nominal times mean before the robot moves ([`nominal`]).
//!
//! Determinism: a run is a function of its seed and its inputs. Every random choice is drawn from
//! [`LearningState::rng`], maps are ordered (`BTreeMap`), and the agents never depend on when or in which order
//! results arrived, only on what was recorded.

pub mod agents;
pub mod caches;
mod entries;
pub mod error;
pub mod flags;
pub mod learning;
pub mod model_based;
pub mod nominal;
pub mod optimum;
pub mod params;
pub mod phase1;
pub mod physical;
pub mod rng;
pub mod search;
pub mod session;
pub mod stamp;
pub mod supply;
pub mod tables;
pub mod twin;

pub use agents::{ActionSet, DtAgent, PhysicalEpisode, PtAgent, TwinEpisode};
pub use caches::{Evaluated, EvaluationCache, TimingCache, Welford};
pub use error::PlannerError;
pub use flags::OperatorFlags;
pub use learning::{CellKey, LearningState};
pub use model_based::{AfterStop, DurationPrior, ExploreRule, ModelLearner, ModelParams, TwinMap};
pub use params::{Hyperparameters, Phase1Variant, QParams};
pub use physical::{Execution, PhysicalTwin};
pub use rng::{RunSeeds, SeededRng};
pub use session::{Session, Strategy, Variant};
pub use supply::{Supply, SupplyChange};
pub use tables::{EtState, EtTable, PpTable};
pub use twin::{Answered, ReplayTwin, TwinEvaluator};
