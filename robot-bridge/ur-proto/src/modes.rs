//! The controller's modes, as numbered on the wire (primary interface, RTDE) and named by the Dashboard.
//!
//! The codes, and where they are checked: docs/ur-protocols.md, "Robot and safety modes". A code the controller may
//! send but this enum does not know is kept as `Other(code)` rather than rejected, so that a newer controller does
//! not break the stream; no enum is ever read from raw bytes without this mapping.

/// Declares a controller enumeration with each value once, beside its code (and, in a `named` enum, the name the
/// Dashboard gives it), plus `Other(code)` for a code this enum does not know: `code`, `from_code` (never refuses),
/// and with names `name` (the code's digits for `Other`) and `from_name`.
macro_rules! controller_enum {
    (
        $(#[$meta:meta])*
        pub named enum $name:ident: $repr:ty {
            $( $(#[$value_meta:meta])* $value:ident = $code:literal as $text:literal, )+
        }
    ) => {
        controller_enum! {
            $(#[$meta])*
            pub enum $name: $repr {
                $( $(#[$value_meta])* $value = $code, )+
            }
        }

        impl $name {
            /// The Dashboard's name (`Robotmode: RUNNING`).
            pub fn name(self) -> String {
                match self {
                    $( $name::$value => $text.to_string(), )+
                    $name::Other(code) => code.to_string(),
                }
            }

            pub fn from_name(name: &str) -> Option<$name> {
                match name {
                    $( $text => Some($name::$value), )+
                    _ => None,
                }
            }
        }
    };
    (
        $(#[$meta:meta])*
        pub enum $name:ident: $repr:ty {
            $( $(#[$value_meta:meta])* $value:ident = $code:literal, )+
        }
    ) => {
        $(#[$meta])*
        pub enum $name {
            $( $(#[$value_meta])* $value, )+
            /// A code this enum does not know, as the controller sent it.
            Other($repr),
        }

        impl $name {
            pub fn code(self) -> $repr {
                match self {
                    $( $name::$value => $code, )+
                    $name::Other(code) => code,
                }
            }

            pub fn from_code(code: $repr) -> $name {
                match code {
                    $( $code => $name::$value, )+
                    other => $name::Other(other),
                }
            }
        }
    };
}

controller_enum! {
    /// `robot_mode` (primary robot mode data, RTDE `robot_mode`, Dashboard `robotmode`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub named enum RobotMode: i8 {
        NoController = -1 as "NO_CONTROLLER",
        Disconnected = 0 as "DISCONNECTED",
        ConfirmSafety = 1 as "CONFIRM_SAFETY",
        Booting = 2 as "BOOTING",
        PowerOff = 3 as "POWER_OFF",
        PowerOn = 4 as "POWER_ON",
        Idle = 5 as "IDLE",
        Backdrive = 6 as "BACKDRIVE",
        Running = 7 as "RUNNING",
        UpdatingFirmware = 8 as "UPDATING_FIRMWARE",
    }
}

controller_enum! {
    /// `safety_mode` (primary safety mode message, RTDE `safety_mode`, Dashboard `safetymode` / `safetystatus`).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub named enum SafetyMode: u8 {
        Normal = 1 as "NORMAL",
        Reduced = 2 as "REDUCED",
        ProtectiveStop = 3 as "PROTECTIVE_STOP",
        Recovery = 4 as "RECOVERY",
        SafeguardStop = 5 as "SAFEGUARD_STOP",
        SystemEmergencyStop = 6 as "SYSTEM_EMERGENCY_STOP",
        RobotEmergencyStop = 7 as "ROBOT_EMERGENCY_STOP",
        Violation = 8 as "VIOLATION",
        Fault = 9 as "FAULT",
        ValidateJointId = 10 as "VALIDATE_JOINT_ID",
        Undefined = 11 as "UNDEFINED_SAFETY_MODE",
        AutomaticModeSafeguardStop = 12 as "AUTOMATIC_MODE_SAFEGUARD_STOP",
        SystemThreePositionEnablingStop = 13 as "SYSTEM_THREE_POSITION_ENABLING_STOP",
    }
}

impl SafetyMode {
    /// Whether the robot may move (and so start a program) in this mode.
    pub fn allows_motion(self) -> bool {
        matches!(self, SafetyMode::Normal | SafetyMode::Reduced)
    }

    pub fn is_emergency_stop(self) -> bool {
        matches!(self, SafetyMode::RobotEmergencyStop | SafetyMode::SystemEmergencyStop)
    }
}

controller_enum! {
    /// RTDE `runtime_state`: the program's state.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub enum RuntimeState: u32 {
        Stopping = 0,
        Stopped = 1,
        Playing = 2,
        Pausing = 3,
        Paused = 4,
        Resuming = 5,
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
