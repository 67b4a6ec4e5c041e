//! What every twinplan process agrees on.
//!
//! The planner, the twin simulators and the robot bridge are separate processes that may be restarted, swapped or
//! written in another language. They agree on two things, and both live here: the *cell model* (the one TOML file
//! in which an integrator describes parts, fixtures, gripper, robot and demonstrated skills, loaded and validated
//! the same way by every process, with the fingerprints that name it) and the *wire messages* that cross iceoryx2
//! services, as fixed layouts. Nothing here simulates, learns, opens a service or talks to a robot: this crate only
//! describes, so the learning core and the twin library can depend on it without the transport (`ipc-services`,
//! beside it, opens the services).
//!
//! Identities are fixed by the cell file (docs/wire.md): a part's id is its position in the cell file, a skill is
//! named and numbered by its part, and an assembly state is a bitmask of assembled parts.

pub mod cell;
pub mod execution;
pub mod ids;
pub mod outcome;
pub mod trajectory;
pub mod wire;

pub use cell::{Cell, CellError, Diagnostic};
pub use execution::{ExecOutcome, ExecutionRecord};
pub use ids::{AssemblyState, PartId};
pub use outcome::{Evidence, EvidenceKind, Outcome, PoseRecord};
