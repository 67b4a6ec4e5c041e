//! The RTDE variables a controller knows: their names, which side may use them, and their wire types.
//!
//! The table, the register rules and where they are checked are in docs/ur-protocols.md, "RTDE variables"; it holds
//! two inputs for the tool's digital outputs because clients write them. Registers are numbered:
//! `output_int_register_N` and `output_double_register_N` for N in 0..=47, `output_bit_register_N` for N in
//! 64..=127, and the same with `input_`; input registers may also be read in an output recipe (the controller echoes
//! their last value).

use crate::cursor::{Cursor, Truncated};

/// A variable's wire type, as named in recipe replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    Bool,
    Uint8,
    Uint32,
    Uint64,
    Int32,
    Double,
    Vector3d,
    Vector6d,
    Vector6Int32,
    Vector6Uint32,
}

impl VarType {
    const NAMES: [(VarType, &'static str); 10] = [
        (VarType::Bool, "BOOL"),
        (VarType::Uint8, "UINT8"),
        (VarType::Uint32, "UINT32"),
        (VarType::Uint64, "UINT64"),
        (VarType::Int32, "INT32"),
        (VarType::Double, "DOUBLE"),
        (VarType::Vector3d, "VECTOR3D"),
        (VarType::Vector6d, "VECTOR6D"),
        (VarType::Vector6Int32, "VECTOR6INT32"),
        (VarType::Vector6Uint32, "VECTOR6UINT32"),
    ];

    pub fn name(self) -> &'static str {
        Self::NAMES.iter().find(|(t, _)| *t == self).map_or("", |(_, n)| n)
    }

    pub fn from_name(name: &str) -> Option<VarType> {
        Self::NAMES.iter().find(|(_, n)| *n == name).map(|(t, _)| *t)
    }

    /// Bytes on the wire.
    pub fn size(self) -> usize {
        match self {
            VarType::Bool | VarType::Uint8 => 1,
            VarType::Uint32 | VarType::Int32 => 4,
            VarType::Uint64 | VarType::Double => 8,
            VarType::Vector3d => 24,
            VarType::Vector6d => 48,
            VarType::Vector6Int32 | VarType::Vector6Uint32 => 24,
        }
    }

    /// The zero of this type.
    pub fn zero(self) -> Value {
        match self {
            VarType::Bool => Value::Bool(false),
            VarType::Uint8 => Value::Uint8(0),
            VarType::Uint32 => Value::Uint32(0),
            VarType::Uint64 => Value::Uint64(0),
            VarType::Int32 => Value::Int32(0),
            VarType::Double => Value::Double(0.0),
            VarType::Vector3d => Value::Vector3d([0.0; 3]),
            VarType::Vector6d => Value::Vector6d([0.0; 6]),
            VarType::Vector6Int32 => Value::Vector6Int32([0; 6]),
            VarType::Vector6Uint32 => Value::Vector6Uint32([0; 6]),
        }
    }
}

/// One variable's value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Bool(bool),
    Uint8(u8),
    Uint32(u32),
    Uint64(u64),
    Int32(i32),
    Double(f64),
    Vector3d([f64; 3]),
    Vector6d([f64; 6]),
    Vector6Int32([i32; 6]),
    Vector6Uint32([u32; 6]),
}

/// A value that does not fit its variable's type, or a BOOL byte that is neither 0 nor 1.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValueError {
    #[error(transparent)]
    Truncated(#[from] Truncated),
    #[error("variable {index} is a BOOL, but its byte at offset {offset} is {value}, neither 0 nor 1")]
    BadBool { index: usize, offset: usize, value: u8 },
    #[error("variable {index} should be {expected} but the value given is a {found}")]
    WrongType { index: usize, expected: &'static str, found: &'static str },
}

impl Value {
    pub fn var_type(&self) -> VarType {
        match self {
            Value::Bool(_) => VarType::Bool,
            Value::Uint8(_) => VarType::Uint8,
            Value::Uint32(_) => VarType::Uint32,
            Value::Uint64(_) => VarType::Uint64,
            Value::Int32(_) => VarType::Int32,
            Value::Double(_) => VarType::Double,
            Value::Vector3d(_) => VarType::Vector3d,
            Value::Vector6d(_) => VarType::Vector6d,
            Value::Vector6Int32(_) => VarType::Vector6Int32,
            Value::Vector6Uint32(_) => VarType::Vector6Uint32,
        }
    }

    /// Appends the big-endian encoding.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        match self {
            Value::Bool(b) => out.push(u8::from(*b)),
            Value::Uint8(v) => out.push(*v),
            Value::Uint32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Uint64(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Int32(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Double(v) => out.extend_from_slice(&v.to_be_bytes()),
            Value::Vector3d(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6d(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Int32(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
            Value::Vector6Uint32(v) => v.iter().for_each(|x| out.extend_from_slice(&x.to_be_bytes())),
        }
    }

    /// Reads one value of type `t`; `index` names the variable in errors.
    pub(crate) fn decode(t: VarType, c: &mut Cursor<'_>, index: usize) -> Result<Value, ValueError> {
        const F: &str = "data package field";
        Ok(match t {
            VarType::Bool => {
                let offset = c.offset();
                match c.u8(F)? {
                    0 => Value::Bool(false),
                    1 => Value::Bool(true),
                    value => return Err(ValueError::BadBool { index, offset, value }),
                }
            }
            VarType::Uint8 => Value::Uint8(c.u8(F)?),
            VarType::Uint32 => Value::Uint32(c.u32(F)?),
            VarType::Uint64 => Value::Uint64(c.u64(F)?),
            VarType::Int32 => Value::Int32(c.i32(F)?),
            VarType::Double => Value::Double(c.f64(F)?),
            VarType::Vector3d => Value::Vector3d([c.f64(F)?, c.f64(F)?, c.f64(F)?]),
            VarType::Vector6d => Value::Vector6d([c.f64(F)?, c.f64(F)?, c.f64(F)?, c.f64(F)?, c.f64(F)?, c.f64(F)?]),
            VarType::Vector6Int32 => {
                Value::Vector6Int32([c.i32(F)?, c.i32(F)?, c.i32(F)?, c.i32(F)?, c.i32(F)?, c.i32(F)?])
            }
            VarType::Vector6Uint32 => {
                Value::Vector6Uint32([c.u32(F)?, c.u32(F)?, c.u32(F)?, c.u32(F)?, c.u32(F)?, c.u32(F)?])
            }
        })
    }
}

/// Which recipe a variable may appear in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Output,
    Input,
}

/// The type of a documented variable on one side, or None if the controller does not know it there (it then
/// answers `NOT_FOUND`).
pub fn lookup(side: Side, name: &str) -> Option<VarType> {
    if let Some(t) = register(name, "input_") {
        return Some(t);
    }
    match side {
        Side::Output => register(name, "output_").or_else(|| OUTPUTS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)),
        Side::Input => INPUTS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t),
    }
}

/// `PREFIX{int,double}_register_N`, `PREFIXbit_register_N`, `PREFIXbit_registers0_to_31` / `32_to_63`.
fn register(name: &str, prefix: &str) -> Option<VarType> {
    let rest = name.strip_prefix(prefix)?;
    if rest == "bit_registers0_to_31" || rest == "bit_registers32_to_63" {
        return Some(VarType::Uint32);
    }
    let number = |tail: &str, range: std::ops::RangeInclusive<u32>| -> bool {
        // Digits only, no sign or leading zeros, so that each register has one name.
        !tail.is_empty()
            && tail.bytes().all(|b| b.is_ascii_digit())
            && (tail == "0" || !tail.starts_with('0'))
            && tail.parse::<u32>().is_ok_and(|n| range.contains(&n))
    };
    if let Some(n) = rest.strip_prefix("int_register_") {
        return number(n, 0..=47).then_some(VarType::Int32);
    }
    if let Some(n) = rest.strip_prefix("double_register_") {
        return number(n, 0..=47).then_some(VarType::Double);
    }
    if let Some(n) = rest.strip_prefix("bit_register_") {
        return number(n, 64..=127).then_some(VarType::Bool);
    }
    None
}

/// A register named by [`lookup`]: which bank and which number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Register {
    Int(usize),
    Double(usize),
    /// 64..=127.
    Bit(usize),
    BitsLow,
    BitsHigh,
}

/// Splits a register's name into input/output and the register, if it is one.
pub fn parse_register(name: &str) -> Option<(Side, Register)> {
    let (side, rest) = if let Some(r) = name.strip_prefix("input_") {
        (Side::Input, r)
    } else {
        (Side::Output, name.strip_prefix("output_")?)
    };
    register(name, if side == Side::Input { "input_" } else { "output_" })?;
    let reg = match rest {
        "bit_registers0_to_31" => Register::BitsLow,
        "bit_registers32_to_63" => Register::BitsHigh,
        _ => {
            let (bank, n) = rest.rsplit_once('_')?;
            let n: usize = n.parse().ok()?;
            match bank {
                "int_register" => Register::Int(n),
                "double_register" => Register::Double(n),
                "bit_register" => Register::Bit(n),
                _ => return None,
            }
        }
    };
    Some((side, reg))
}

const INPUTS: &[(&str, VarType)] = &[
    ("speed_slider_mask", VarType::Uint32),
    ("speed_slider_fraction", VarType::Double),
    ("standard_digital_output_mask", VarType::Uint8),
    ("standard_digital_output", VarType::Uint8),
    ("configurable_digital_output_mask", VarType::Uint8),
    ("configurable_digital_output", VarType::Uint8),
    ("standard_analog_output_mask", VarType::Uint8),
    ("standard_analog_output_type", VarType::Uint8),
    ("standard_analog_output_0", VarType::Double),
    ("standard_analog_output_1", VarType::Double),
    ("external_force_torque", VarType::Vector6d),
    // Clients write these two, so a recipe that names them must not fail (docs/ur-protocols.md, "RTDE variables").
    ("tool_digital_output_mask", VarType::Uint8),
    ("tool_digital_output", VarType::Uint8),
];

const OUTPUTS: &[(&str, VarType)] = &[
    ("timestamp", VarType::Double),
    ("target_q", VarType::Vector6d),
    ("target_qd", VarType::Vector6d),
    ("target_qdd", VarType::Vector6d),
    ("target_current", VarType::Vector6d),
    ("target_moment", VarType::Vector6d),
    ("actual_q", VarType::Vector6d),
    ("actual_qd", VarType::Vector6d),
    ("actual_current", VarType::Vector6d),
    ("actual_current_window", VarType::Vector6d),
    ("actual_current_as_torque", VarType::Vector6d),
    ("joint_control_output", VarType::Vector6d),
    ("actual_TCP_pose", VarType::Vector6d),
    ("actual_TCP_speed", VarType::Vector6d),
    ("actual_TCP_force", VarType::Vector6d),
    ("target_TCP_pose", VarType::Vector6d),
    ("target_TCP_speed", VarType::Vector6d),
    ("tcp_offset", VarType::Vector6d),
    ("actual_TCP_acceleration", VarType::Vector6d),
    ("target_TCP_acceleration", VarType::Vector6d),
    ("actual_digital_input_bits", VarType::Uint64),
    ("actual_configurable_digital_input_bits", VarType::Uint64),
    ("joint_temperatures", VarType::Vector6d),
    ("actual_execution_time", VarType::Double),
    ("target_execution_time", VarType::Double),
    ("robot_mode", VarType::Int32),
    ("joint_mode", VarType::Vector6Int32),
    ("safety_mode", VarType::Int32),
    ("safety_status", VarType::Int32),
    ("actual_tool_accelerometer", VarType::Vector3d),
    ("speed_scaling", VarType::Double),
    ("target_speed_fraction", VarType::Double),
    ("actual_momentum", VarType::Double),
    ("actual_main_voltage", VarType::Double),
    ("actual_robot_voltage", VarType::Double),
    ("actual_robot_current", VarType::Double),
    ("actual_joint_voltage", VarType::Vector6d),
    ("actual_digital_output_bits", VarType::Uint64),
    ("actual_configurable_digital_output_bits", VarType::Uint64),
    ("runtime_state", VarType::Uint32),
    ("elbow_position", VarType::Vector3d),
    ("elbow_velocity", VarType::Vector3d),
    ("robot_status_bits", VarType::Uint32),
    ("safety_status_bits", VarType::Uint32),
    ("analog_io_types", VarType::Uint32),
    ("standard_analog_input0", VarType::Double),
    ("standard_analog_input1", VarType::Double),
    ("standard_analog_output0", VarType::Double),
    ("standard_analog_output1", VarType::Double),
    ("io_current", VarType::Double),
    ("actual_robot_energy_consumed", VarType::Double),
    ("actual_robot_braking_energy_dissipated", VarType::Double),
    ("encoder0_raw", VarType::Int32),
    ("encoder1_raw", VarType::Int32),
    ("euromap67_input_bits", VarType::Uint32),
    ("euromap67_output_bits", VarType::Uint32),
    ("euromap67_24V_voltage", VarType::Double),
    ("euromap67_24V_current", VarType::Double),
    ("tool_mode", VarType::Uint32),
    ("tool_analog_input_types", VarType::Uint32),
    ("tool_analog_input0", VarType::Double),
    ("tool_analog_input1", VarType::Double),
    ("tool_output_voltage", VarType::Int32),
    ("tool_output_current", VarType::Double),
    ("tool_temperature", VarType::Double),
    ("tool_output_mode", VarType::Uint8),
    ("tool_digital_output0_mode", VarType::Uint8),
    ("tool_digital_output1_mode", VarType::Uint8),
    ("tcp_force_scalar", VarType::Double),
    ("joint_position_deviation_ratio", VarType::Double),
    ("collision_detection_ratio", VarType::Double),
    ("ft_raw_wrench", VarType::Vector6d),
    ("wrench_calc_from_currents", VarType::Vector6d),
    ("payload", VarType::Double),
    ("payload_cog", VarType::Vector3d),
    ("payload_inertia", VarType::Vector6d),
    ("script_control_line", VarType::Uint32),
    ("time_scale_source", VarType::Int32),
    ("target_gravity", VarType::Vector3d),
    ("target_base_acceleration", VarType::Vector6d),
    ("control_step", VarType::Uint64),
    ("target_base_wrench", VarType::Vector6d),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn documented_variables_have_their_documented_types() {
        assert_eq!(lookup(Side::Output, "timestamp"), Some(VarType::Double));
        assert_eq!(lookup(Side::Output, "actual_TCP_pose"), Some(VarType::Vector6d));
        assert_eq!(lookup(Side::Output, "runtime_state"), Some(VarType::Uint32));
        assert_eq!(lookup(Side::Output, "joint_mode"), Some(VarType::Vector6Int32));
        assert_eq!(lookup(Side::Output, "output_int_register_47"), Some(VarType::Int32));
        assert_eq!(lookup(Side::Output, "input_double_register_0"), Some(VarType::Double));
        assert_eq!(lookup(Side::Output, "output_bit_register_64"), Some(VarType::Bool));
        assert_eq!(lookup(Side::Input, "standard_digital_output_mask"), Some(VarType::Uint8));
        assert_eq!(lookup(Side::Input, "input_int_register_24"), Some(VarType::Int32));
    }

    #[test]
    fn unknown_and_wrong_side_names_are_not_found() {
        for name in
            ["actual_tcp_pose", "", "output_int_register_48", "output_int_register_01", "output_bit_register_63"]
        {
            assert_eq!(lookup(Side::Output, name), None, "{name}");
        }
        assert_eq!(lookup(Side::Input, "timestamp"), None);
        assert_eq!(lookup(Side::Input, "output_int_register_0"), None);
        assert_eq!(lookup(Side::Output, "speed_slider_mask"), None);
    }

    #[test]
    fn registers_split_into_bank_and_number() {
        assert_eq!(parse_register("input_int_register_7"), Some((Side::Input, Register::Int(7))));
        assert_eq!(parse_register("output_bit_register_100"), Some((Side::Output, Register::Bit(100))));
        assert_eq!(parse_register("output_bit_registers32_to_63"), Some((Side::Output, Register::BitsHigh)));
        assert_eq!(parse_register("output_int_register_99"), None);
        assert_eq!(parse_register("timestamp"), None);
    }

    #[test]
    fn type_names_round_trip_and_sizes_match_the_encodings() {
        for (t, n) in VarType::NAMES {
            assert_eq!(VarType::from_name(n), Some(t));
            let mut bytes = Vec::new();
            t.zero().encode_into(&mut bytes);
            assert_eq!(bytes.len(), t.size());
        }
    }
}
