//! What the bridge needs of a robot controller, whatever its make: run one motion and say how it ended and how
//! long it took on the controller's own clock, show where the tool is, and recover from a stop when an operator
//! says so.
//!
//! The Universal Robots adapter ([`crate::ur::adapter::UrController`]) is the first implementation; the bridge
//! daemon, `exec-skill` and `teach` use only this trait.

use ipc_types::ExecOutcome;
use ipc_types::cell::Pose;

use crate::state::{BridgeState, Motion, NotAllowed};

/// How one motion on the controller ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Execution {
    pub outcome: ExecOutcome,
    /// Controller clock at the program's start and stop edges (for a program that never started, both are the
    /// time it was refused or lost).
    pub start_s: f64,
    pub end_s: f64,
    /// The tool pose in the cell's world frame at the end, when the controller reported it.
    pub final_pose: Option<Pose>,
    /// Why it failed, in the controller's words where it gave any; empty on completion.
    pub detail: String,
}

impl Execution {
    /// The measured duration: meaningful (and learned from) only when the outcome is `completed`.
    pub fn duration_s(&self) -> f64 {
        ipc_types::execution::measured_duration_s(self.start_s, self.end_s)
    }
}

/// The controller's live state, for `teach` and for operators.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// Controller clock.
    pub t: f64,
    /// The tool point in the cell's world frame.
    pub tool: Pose,
    pub gripper_closed: bool,
    pub program_running: bool,
    pub protective_stopped: bool,
    pub emergency_stopped: bool,
    /// The digital inputs (bit n = input n; UR: standard 0-7, configurable 8-15, tool 16-17).
    pub inputs: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// The bridge's state does not allow it (faulted, another motion out); nothing was sent.
    #[error(transparent)]
    NotAllowed(#[from] NotAllowed),
    /// No connection after the bounded attempts; nothing was sent.
    #[error("controller {address} is unreachable after {attempts} attempts: {last}")]
    Unreachable { address: String, attempts: u32, last: String },
    /// The controller is running a program the bridge did not send; nothing was sent.
    #[error("controller {address} is running a program the bridge did not send ({detail}); not interrupting it")]
    Busy { address: String, detail: String },
    /// A recovery step after an operator's acknowledgement failed; the bridge stays faulted.
    #[error("recovering controller {address} failed at {step:?}: {detail}")]
    Recovery { address: String, step: &'static str, detail: String },
    /// The connection went while observing.
    #[error("controller {address}: {detail}")]
    Lost { address: String, detail: String },
}

impl ControllerError {
    /// Whether the controller could not be reached at all (exit status 3, docs/codes.md).
    pub fn is_unreachable(&self) -> bool {
        matches!(self, ControllerError::Unreachable { .. } | ControllerError::Lost { .. })
    }
}

/// A robot controller as the bridge drives it.
pub trait Controller {
    fn state(&self) -> BridgeState;

    /// Connects if not connected (bounded attempts with back-off). A controller that holds a stop leaves the
    /// bridge faulted.
    fn connect(&mut self) -> Result<(), ControllerError>;

    /// Runs one motion and waits for its verdict. `tag` makes the program's name unique (the request id), so the
    /// controller's messages about it are told from any other's. A failed motion is an `Ok` with its outcome; an
    /// `Err` means nothing was sent.
    fn execute(&mut self, motion: Motion, tag: u64) -> Result<Execution, ControllerError>;

    /// A fresh look at the controller (a sample taken after the call).
    fn observe(&mut self) -> Result<Observation, ControllerError>;

    /// An operator acknowledged the stop that holds the bridge: recover the controller and become idle.
    fn clear_fault(&mut self) -> Result<(), ControllerError>;

    /// When digital input `input` last rose, controller clock, if it is high and the rise was seen (None: low, or
    /// high since before the connection).
    fn input_rose_at(&self, input: u8) -> Option<f64>;
}
