//! What the outside world reads of the virtual robot: its registers and outputs, a snapshot of everything the
//! interfaces report, and the events stamped with the controller time at which they happened.

use ur_proto::modes::{RobotMode, RuntimeState, SafetyMode};
use ur_proto::primary::ReportLevel;
use ur_proto::urscript::{OutputBank, UrPose};

use crate::run_log::RunRecord;

/// The input registers RTDE clients write (output registers stay 0: no program of the subset writes them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Registers {
    pub int: [i32; 48],
    pub double: [f64; 48],
    /// Bit registers 0..=127.
    pub bits: u128,
}

impl Default for Registers {
    fn default() -> Registers {
        Registers { int: [0; 48], double: [0.0; 48], bits: 0 }
    }
}

/// The digital outputs, one byte per bank (bit n = output n).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Outputs {
    pub standard: u8,
    pub configurable: u8,
    pub tool: u8,
}

impl Outputs {
    /// RTDE `actual_digital_output_bits`: standard 0-7, configurable 8-15, tool 16-17.
    pub fn bits(&self) -> u64 {
        u64::from(self.standard) | u64::from(self.configurable) << 8 | u64::from(self.tool & 0b11) << 16
    }

    pub(super) fn bank(&mut self, bank: OutputBank) -> &mut u8 {
        match bank {
            OutputBank::Standard => &mut self.standard,
            OutputBank::Configurable => &mut self.configurable,
            OutputBank::Tool => &mut self.tool,
        }
    }
}

/// The robot as the interfaces report it, at one controller time.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// Controller time, seconds (RTDE `timestamp`).
    pub timestamp: f64,
    pub tcp_pose: UrPose,
    pub tcp_speed: [f64; 6],
    pub tcp_offset: UrPose,
    pub robot_mode: RobotMode,
    pub safety_mode: SafetyMode,
    pub runtime_state: RuntimeState,
    pub outputs: Outputs,
    /// RTDE `actual_digital_input_bits`: the kits' presence signals (bit n = input n).
    pub inputs: u64,
    pub speed_slider: f64,
    pub payload: f64,
    /// The line of the statement running (0: none).
    pub script_line: u32,
    pub registers: Registers,
}

impl Snapshot {
    pub fn program_running(&self) -> bool {
        self.runtime_state == RuntimeState::Playing
    }

    pub fn program_paused(&self) -> bool {
        self.runtime_state == RuntimeState::Paused
    }

    pub fn power_on(&self) -> bool {
        !matches!(self.robot_mode, RobotMode::PowerOff | RobotMode::Disconnected | RobotMode::NoController)
    }
}

/// What happened, for the interfaces to tell.
#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    ProgramStarted {
        name: String,
    },
    ProgramStopped {
        name: String,
    },
    ProgramPaused {
        name: String,
    },
    ProgramResumed {
        name: String,
    },
    RuntimeException {
        line: u32,
        column: u32,
        text: String,
    },
    SafetyMode {
        mode: SafetyMode,
        code: i32,
        argument: i32,
    },
    ErrorCode {
        code: i32,
        argument: i32,
        level: ReportLevel,
        text: String,
    },
    Text {
        text: String,
    },
    /// Every client connection is to be closed (an injected network fault).
    DropConnections,
    /// A program's run is over (or it never started): the run log's line.
    Record(RunRecord),
}

impl EventKind {
    /// Whether the program's running state changed: RTDE reports these edges with a package of their own.
    pub fn is_edge(&self) -> bool {
        matches!(
            self,
            EventKind::ProgramStarted { .. }
                | EventKind::ProgramStopped { .. }
                | EventKind::ProgramPaused { .. }
                | EventKind::ProgramResumed { .. }
        )
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Controller time.
    pub at: f64,
    pub kind: EventKind,
    /// The robot just after the event.
    pub snapshot: Snapshot,
}
