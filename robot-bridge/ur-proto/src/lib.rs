//! Universal Robots e-Series: the wire protocols, sans-IO.
//!
//! One module per interface: [`rtde`] (port 30004, with the documented variables in [`rtde_variables`]),
//! [`primary`] (the message stream of port 30001 and the robot state of 30002), [`secondary`] (URScript framing),
//! [`dashboard`] (port 29999), and [`address`] for `ur://` addresses. [`urscript`] is the URScript subset that
//! twinplan sends and [`skill_program`] the translation of a cell's skill into it. Each codec turns bytes into typed
//! messages and typed messages into bytes, and does no IO; decoders take one whole frame and never panic or
//! allocate more than the frame they were given (property tests in `robot-bridge/tests/ur_decoders_never_panic.rs`).
//!
//! Both ends of the protocols use this crate through its public API alone: the bridge's UR adapter (crate
//! `robot-bridge`, which owns the sockets) and the controller simulator (crate `controller-sim`), which is the
//! codecs' test oracle and so must not see anything the adapter cannot.

pub mod address;
mod cursor;
pub mod dashboard;
pub mod framing;
pub mod modes;
pub mod primary;
pub mod rtde;
pub mod rtde_variables;
pub mod secondary;
pub mod skill_program;
pub mod urscript;

pub use address::ControllerAddress;
pub use cursor::Truncated;
