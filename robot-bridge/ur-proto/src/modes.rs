//! The controller's modes, as numbered on the wire (primary interface, RTDE) and named by the Dashboard.
//!
//! The codes, and where they are checked: docs/ur-protocols.md, "Robot and safety modes". A code the controller may
//! send but this enum does not know is kept as `Other(code)` rather than rejected, so that a newer controller does
//! not break the stream; no enum is ever read from raw bytes without this mapping.

/// `robot_mode` (primary robot mode data, RTDE `robot_mode`, Dashboard `robotmode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RobotMode {
    NoController,
    Disconnected,
    ConfirmSafety,
    Booting,
    PowerOff,
    PowerOn,
    Idle,
    Backdrive,
    Running,
    UpdatingFirmware,
    Other(i8),
}

impl RobotMode {
    const TABLE: [(RobotMode, i8, &'static str); 10] = [
        (RobotMode::NoController, -1, "NO_CONTROLLER"),
        (RobotMode::Disconnected, 0, "DISCONNECTED"),
        (RobotMode::ConfirmSafety, 1, "CONFIRM_SAFETY"),
        (RobotMode::Booting, 2, "BOOTING"),
        (RobotMode::PowerOff, 3, "POWER_OFF"),
        (RobotMode::PowerOn, 4, "POWER_ON"),
        (RobotMode::Idle, 5, "IDLE"),
        (RobotMode::Backdrive, 6, "BACKDRIVE"),
        (RobotMode::Running, 7, "RUNNING"),
        (RobotMode::UpdatingFirmware, 8, "UPDATING_FIRMWARE"),
    ];

    pub fn code(self) -> i8 {
        match self {
            RobotMode::Other(c) => c,
            known => Self::TABLE.iter().find(|(m, _, _)| *m == known).map_or(0, |(_, c, _)| *c),
        }
    }

    pub fn from_code(code: i8) -> RobotMode {
        Self::TABLE.iter().find(|(_, c, _)| *c == code).map_or(RobotMode::Other(code), |(m, _, _)| *m)
    }

    /// The Dashboard's name (`Robotmode: RUNNING`).
    pub fn name(self) -> String {
        Self::TABLE
            .iter()
            .find(|(m, _, _)| *m == self)
            .map_or_else(|| self.code().to_string(), |(_, _, n)| n.to_string())
    }

    pub fn from_name(name: &str) -> Option<RobotMode> {
        Self::TABLE.iter().find(|(_, _, n)| *n == name).map(|(m, _, _)| *m)
    }
}

/// `safety_mode` (primary safety mode message, RTDE `safety_mode`, Dashboard `safetymode` / `safetystatus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SafetyMode {
    Normal,
    Reduced,
    ProtectiveStop,
    Recovery,
    SafeguardStop,
    SystemEmergencyStop,
    RobotEmergencyStop,
    Violation,
    Fault,
    ValidateJointId,
    Undefined,
    AutomaticModeSafeguardStop,
    SystemThreePositionEnablingStop,
    Other(u8),
}

impl SafetyMode {
    const TABLE: [(SafetyMode, u8, &'static str); 13] = [
        (SafetyMode::Normal, 1, "NORMAL"),
        (SafetyMode::Reduced, 2, "REDUCED"),
        (SafetyMode::ProtectiveStop, 3, "PROTECTIVE_STOP"),
        (SafetyMode::Recovery, 4, "RECOVERY"),
        (SafetyMode::SafeguardStop, 5, "SAFEGUARD_STOP"),
        (SafetyMode::SystemEmergencyStop, 6, "SYSTEM_EMERGENCY_STOP"),
        (SafetyMode::RobotEmergencyStop, 7, "ROBOT_EMERGENCY_STOP"),
        (SafetyMode::Violation, 8, "VIOLATION"),
        (SafetyMode::Fault, 9, "FAULT"),
        (SafetyMode::ValidateJointId, 10, "VALIDATE_JOINT_ID"),
        (SafetyMode::Undefined, 11, "UNDEFINED_SAFETY_MODE"),
        (SafetyMode::AutomaticModeSafeguardStop, 12, "AUTOMATIC_MODE_SAFEGUARD_STOP"),
        (SafetyMode::SystemThreePositionEnablingStop, 13, "SYSTEM_THREE_POSITION_ENABLING_STOP"),
    ];

    pub fn code(self) -> u8 {
        match self {
            SafetyMode::Other(c) => c,
            known => Self::TABLE.iter().find(|(m, _, _)| *m == known).map_or(0, |(_, c, _)| *c),
        }
    }

    pub fn from_code(code: u8) -> SafetyMode {
        Self::TABLE.iter().find(|(_, c, _)| *c == code).map_or(SafetyMode::Other(code), |(m, _, _)| *m)
    }

    pub fn name(self) -> String {
        Self::TABLE
            .iter()
            .find(|(m, _, _)| *m == self)
            .map_or_else(|| self.code().to_string(), |(_, _, n)| n.to_string())
    }

    pub fn from_name(name: &str) -> Option<SafetyMode> {
        Self::TABLE.iter().find(|(_, _, n)| *n == name).map(|(m, _, _)| *m)
    }

    /// Whether the robot may move (and so start a program) in this mode.
    pub fn allows_motion(self) -> bool {
        matches!(self, SafetyMode::Normal | SafetyMode::Reduced)
    }

    pub fn is_emergency_stop(self) -> bool {
        matches!(self, SafetyMode::RobotEmergencyStop | SafetyMode::SystemEmergencyStop)
    }
}

/// RTDE `runtime_state`: the program's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RuntimeState {
    Stopping,
    Stopped,
    Playing,
    Pausing,
    Paused,
    Resuming,
    Other(u32),
}

impl RuntimeState {
    pub fn code(self) -> u32 {
        match self {
            RuntimeState::Stopping => 0,
            RuntimeState::Stopped => 1,
            RuntimeState::Playing => 2,
            RuntimeState::Pausing => 3,
            RuntimeState::Paused => 4,
            RuntimeState::Resuming => 5,
            RuntimeState::Other(c) => c,
        }
    }

    pub fn from_code(code: u32) -> RuntimeState {
        match code {
            0 => RuntimeState::Stopping,
            1 => RuntimeState::Stopped,
            2 => RuntimeState::Playing,
            3 => RuntimeState::Pausing,
            4 => RuntimeState::Paused,
            5 => RuntimeState::Resuming,
            c => RuntimeState::Other(c),
        }
    }
}

/// Bits of RTDE `robot_status_bits`.
pub mod robot_status {
    pub const POWER_ON: u32 = 1 << 0;
    pub const PROGRAM_RUNNING: u32 = 1 << 1;
    pub const TEACH_BUTTON_PRESSED: u32 = 1 << 2;
    pub const POWER_BUTTON_PRESSED: u32 = 1 << 3;
}

/// Bits of RTDE `safety_status_bits`.
pub mod safety_status {
    pub const NORMAL_MODE: u32 = 1 << 0;
    pub const REDUCED_MODE: u32 = 1 << 1;
    pub const PROTECTIVE_STOPPED: u32 = 1 << 2;
    pub const RECOVERY_MODE: u32 = 1 << 3;
    pub const SAFEGUARD_STOPPED: u32 = 1 << 4;
    pub const SYSTEM_EMERGENCY_STOPPED: u32 = 1 << 5;
    pub const ROBOT_EMERGENCY_STOPPED: u32 = 1 << 6;
    pub const EMERGENCY_STOPPED: u32 = 1 << 7;
    pub const VIOLATION: u32 = 1 << 8;
    pub const FAULT: u32 = 1 << 9;
    pub const STOPPED_DUE_TO_SAFETY: u32 = 1 << 10;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_and_names_round_trip() {
        for code in -1..=8 {
            let m = RobotMode::from_code(code);
            assert_eq!(m.code(), code);
            assert_eq!(RobotMode::from_name(&m.name()), Some(m));
        }
        assert_eq!(RobotMode::from_code(42), RobotMode::Other(42));
        assert_eq!(RobotMode::Running.code(), 7);
        for code in 1..=13 {
            let m = SafetyMode::from_code(code);
            assert_eq!(m.code(), code);
            assert_eq!(SafetyMode::from_name(&m.name()), Some(m));
        }
        assert_eq!(SafetyMode::ProtectiveStop.code(), 3);
        assert_eq!(SafetyMode::from_code(0), SafetyMode::Other(0));
        for code in 0..=6 {
            assert_eq!(RuntimeState::from_code(code).code(), code);
        }
    }
}
