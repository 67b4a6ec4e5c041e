//! What every twinplan process agrees on about a cell.
//!
//! The planner, the twin simulators and the robot bridge are separate processes that may be restarted, swapped or
//! written in another language. Here is the *cell model* (the one TOML file in which an integrator describes parts,
//! fixtures, gripper, robot and demonstrated skills, loaded and validated the same way by every process, with the
//! fingerprints that name it), the ids that name parts and assembly states, and the outcomes a skill can have in
//! the twin and on the robot. Nothing here simulates, learns, opens a service or talks to a robot, and nothing here
//! knows the wire: the messages are `ipc-wire`'s, beside this crate, and the services `ipc-services`'. So the
//! learning core, the twin library and the controller simulator depend on this crate alone, and the compiler keeps
//! the transport out of them.
//!
//! Identities are fixed by the cell file (docs/wire.md): a part's id is its position in the cell file, a skill is
//! named and numbered by its part, and an assembly state is a bitmask of assembled parts.

pub mod cell;
pub mod codes;
pub mod execution;
pub mod ids;
pub mod outcome;
pub mod trajectory;

pub use cell::{Cell, CellError, Diagnostic};
pub use execution::{ExecOutcome, ExecutionRecord};
pub use ids::{AssemblyState, PartId};
pub use outcome::{Evidence, EvidenceKind, Outcome, PoseRecord};
