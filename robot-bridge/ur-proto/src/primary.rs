//! The primary interface's message stream (port 30001; the secondary, 30002, streams the same robot state).
//!
//! A package is `int32 length` (big-endian, the whole package including this 5-byte header), `int8 type`, body.
//! Type 16 `ROBOT_STATE` is a sequence of sub-packages, each `uint32 length` (including its own 5-byte header),
//! `uint8 sub-type`, body: 0 `ROBOT_MODE_DATA` and 4 `CARTESIAN_INFO` are decoded, others are kept as bytes.
//! Type 20 `ROBOT_MESSAGE` is `uint64 timestamp`, `int8 source`, `uint8 message type`, then per message type:
//! 0 text, 3 version, 5 safety mode, 6 error code, 7 key message (program `PROGRAM_XXX_STARTED` / `_STOPPED`, the
//! program's name as text), 10 runtime exception. Strings that end a message run to its end. The layout of each,
//! and where it is checked: docs/ur-protocols.md, "Primary and secondary client packages".
//!
//! The client side of this interface only sends URScript, framed by [`crate::secondary`].

use crate::cursor::{Cursor, Truncated};
use crate::framing::Overflow;
use crate::modes::{RobotMode, SafetyMode};

pub const HEADER_LEN: usize = 5;
/// The largest package accepted. A robot state package of an e-Series controller is about 1.5 kB.
pub const MAX_PACKAGE_LEN: usize = 64 * 1024;

pub mod package_type {
    pub const ROBOT_STATE: i8 = 16;
    pub const ROBOT_MESSAGE: i8 = 20;
}

pub mod state_type {
    pub const ROBOT_MODE_DATA: u8 = 0;
    pub const CARTESIAN_INFO: u8 = 4;
}

pub mod message_type {
    pub const TEXT: u8 = 0;
    pub const VERSION: u8 = 3;
    pub const SAFETY_MODE: u8 = 5;
    pub const ERROR_CODE: u8 = 6;
    pub const KEY: u8 = 7;
    pub const RUNTIME_EXCEPTION: u8 = 10;
}

/// The key message titles that bracket a program's run.
pub const PROGRAM_STARTED: &str = "PROGRAM_XXX_STARTED";
pub const PROGRAM_STOPPED: &str = "PROGRAM_XXX_STOPPED";

/// What is wrong with a primary package, and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PrimaryError {
    #[error(transparent)]
    Truncated(#[from] Truncated),
    #[error(transparent)]
    Overflow(#[from] Overflow),
    #[error("the package length {length} is outside 5..={max}")]
    BadLength { length: i64, max: usize },
    #[error("the header gives a length of {length} but the frame holds {actual} bytes")]
    LengthMismatch { length: usize, actual: usize },
    #[error("sub-package at offset {offset} gives a length of {length}, outside 5..={remaining}")]
    BadSubLength { offset: usize, length: u32, remaining: usize },
    #[error("{field} at offset {offset} is {value}, but only 0 and 1 mean false and true")]
    BadBool { field: &'static str, offset: usize, value: u8 },
    #[error("{count} unexpected bytes after {what}, from offset {offset}")]
    TrailingBytes { what: &'static str, offset: usize, count: usize },
    #[error("{field} is {len} bytes, more than its length byte can count ({max})")]
    StringTooLong { field: &'static str, len: usize, max: usize },
    #[error("the package would be {0} bytes, more than the bound of {MAX_PACKAGE_LEN}")]
    TooLong(usize),
    #[error("the version message's project name length {0} is negative")]
    NegativeNameLength(i8),
}

/// The length of the package at the start of `buf`, once its header is there.
pub fn frame_len(buf: &[u8]) -> Result<Option<usize>, PrimaryError> {
    let Some(head) = buf.get(..4) else { return Ok(None) };
    let length = i32::from_be_bytes([head[0], head[1], head[2], head[3]]);
    match usize::try_from(length) {
        Ok(n) if (HEADER_LEN..=MAX_PACKAGE_LEN).contains(&n) => Ok(Some(n)),
        _ => Err(PrimaryError::BadLength { length: i64::from(length), max: MAX_PACKAGE_LEN }),
    }
}

/// `ROBOT_MODE_DATA` (e-Series layout: the CB3 fields, then one reserved byte).
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModeData {
    pub timestamp: u64,
    pub real_robot_connected: bool,
    pub real_robot_enabled: bool,
    pub power_on: bool,
    pub emergency_stopped: bool,
    pub protective_stopped: bool,
    pub program_running: bool,
    pub program_paused: bool,
    pub robot_mode: RobotMode,
    pub control_mode: u8,
    pub target_speed_fraction: f64,
    pub speed_scaling: f64,
    pub target_speed_fraction_limit: f64,
    /// Whatever follows (e-Series: one reserved byte).
    pub reserved: Vec<u8>,
}

/// `CARTESIAN_INFO`: the tool pose (base frame, m and rotation vector) and the TCP offset (flange frame).
#[derive(Debug, Clone, PartialEq)]
pub struct CartesianInfo {
    pub tcp_pose: [f64; 6],
    pub tcp_offset: [f64; 6],
}

/// One sub-package of a robot state package.
#[derive(Debug, Clone, PartialEq)]
pub enum StateItem {
    RobotMode(RobotModeData),
    Cartesian(CartesianInfo),
    Other { sub_type: u8, body: Vec<u8> },
}

/// Report levels of error code messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReportLevel {
    Debug,
    Info,
    Warning,
    Violation,
    Fault,
    CriticalFault,
    Other(i32),
}

impl ReportLevel {
    pub fn code(self) -> i32 {
        match self {
            ReportLevel::Debug => 0,
            ReportLevel::Info => 1,
            ReportLevel::Warning => 2,
            ReportLevel::Violation => 3,
            ReportLevel::Fault => 4,
            ReportLevel::CriticalFault => 5,
            ReportLevel::Other(c) => c,
        }
    }

    pub fn from_code(code: i32) -> ReportLevel {
        match code {
            0 => ReportLevel::Debug,
            1 => ReportLevel::Info,
            2 => ReportLevel::Warning,
            3 => ReportLevel::Violation,
            4 => ReportLevel::Fault,
            5 => ReportLevel::CriticalFault,
            c => ReportLevel::Other(c),
        }
    }
}

/// A robot message's content.
#[derive(Debug, Clone, PartialEq)]
pub enum MessageBody {
    Text { text: String },
    Version { project_name: String, major: u8, minor: u8, svn_revision: i32, build_number: i32, build_date: String },
    SafetyMode { code: i32, argument: i32, mode: SafetyMode, report_data_type: u32, report_data: u32 },
    ErrorCode { code: i32, argument: i32, level: ReportLevel, data_type: u32, data: u32, text: String },
    Key { code: i32, argument: i32, title: String, text: String },
    RuntimeException { line: u32, column: u32, text: String },
    Other { message_type: u8, body: Vec<u8> },
}

/// `ROBOT_MESSAGE`.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotMessage {
    pub timestamp: u64,
    pub source: i8,
    pub body: MessageBody,
}

/// One primary package.
#[derive(Debug, Clone, PartialEq)]
pub enum Package {
    RobotState(Vec<StateItem>),
    RobotMessage(RobotMessage),
    Other { package_type: i8, body: Vec<u8> },
}

fn put_f64s(out: &mut Vec<u8>, xs: &[f64]) {
    xs.iter().for_each(|x| out.extend_from_slice(&x.to_be_bytes()));
}

impl StateItem {
    fn encode_into(&self, out: &mut Vec<u8>) {
        let mut body = Vec::new();
        let sub_type = match self {
            StateItem::RobotMode(m) => {
                body.extend_from_slice(&m.timestamp.to_be_bytes());
                for b in [
                    m.real_robot_connected,
                    m.real_robot_enabled,
                    m.power_on,
                    m.emergency_stopped,
                    m.protective_stopped,
                    m.program_running,
                    m.program_paused,
                ] {
                    body.push(u8::from(b));
                }
                body.extend_from_slice(&m.robot_mode.code().to_be_bytes());
                body.push(m.control_mode);
                put_f64s(&mut body, &[m.target_speed_fraction, m.speed_scaling, m.target_speed_fraction_limit]);
                body.extend_from_slice(&m.reserved);
                state_type::ROBOT_MODE_DATA
            }
            StateItem::Cartesian(c) => {
                put_f64s(&mut body, &c.tcp_pose);
                put_f64s(&mut body, &c.tcp_offset);
                state_type::CARTESIAN_INFO
            }
            StateItem::Other { sub_type, body: b } => {
                body.extend_from_slice(b);
                *sub_type
            }
        };
        // Bounded by the package's own bound, checked in `Package::encode`.
        let len = (5 + body.len()) as u32;
        out.extend_from_slice(&len.to_be_bytes());
        out.push(sub_type);
        out.extend_from_slice(&body);
    }
}

fn short_string(out: &mut Vec<u8>, field: &'static str, s: &str, max: usize) -> Result<(), PrimaryError> {
    if s.len() > max {
        return Err(PrimaryError::StringTooLong { field, len: s.len(), max });
    }
    out.push(s.len() as u8);
    out.extend_from_slice(s.as_bytes());
    Ok(())
}

impl MessageBody {
    fn message_type(&self) -> u8 {
        match self {
            MessageBody::Text { .. } => message_type::TEXT,
            MessageBody::Version { .. } => message_type::VERSION,
            MessageBody::SafetyMode { .. } => message_type::SAFETY_MODE,
            MessageBody::ErrorCode { .. } => message_type::ERROR_CODE,
            MessageBody::Key { .. } => message_type::KEY,
            MessageBody::RuntimeException { .. } => message_type::RUNTIME_EXCEPTION,
            MessageBody::Other { message_type, .. } => *message_type,
        }
    }

    fn encode_into(&self, out: &mut Vec<u8>) -> Result<(), PrimaryError> {
        match self {
            MessageBody::Text { text } => out.extend_from_slice(text.as_bytes()),
            MessageBody::Version { project_name, major, minor, svn_revision, build_number, build_date } => {
                short_string(out, "project name", project_name, 127)?;
                out.push(*major);
                out.push(*minor);
                out.extend_from_slice(&svn_revision.to_be_bytes());
                out.extend_from_slice(&build_number.to_be_bytes());
                out.extend_from_slice(build_date.as_bytes());
            }
            MessageBody::SafetyMode { code, argument, mode, report_data_type, report_data } => {
                out.extend_from_slice(&code.to_be_bytes());
                out.extend_from_slice(&argument.to_be_bytes());
                out.push(mode.code());
                out.extend_from_slice(&report_data_type.to_be_bytes());
                out.extend_from_slice(&report_data.to_be_bytes());
            }
            MessageBody::ErrorCode { code, argument, level, data_type, data, text } => {
                out.extend_from_slice(&code.to_be_bytes());
                out.extend_from_slice(&argument.to_be_bytes());
                out.extend_from_slice(&level.code().to_be_bytes());
                out.extend_from_slice(&data_type.to_be_bytes());
                out.extend_from_slice(&data.to_be_bytes());
                out.extend_from_slice(text.as_bytes());
            }
            MessageBody::Key { code, argument, title, text } => {
                out.extend_from_slice(&code.to_be_bytes());
                out.extend_from_slice(&argument.to_be_bytes());
                short_string(out, "key message title", title, 255)?;
                out.extend_from_slice(text.as_bytes());
            }
            MessageBody::RuntimeException { line, column, text } => {
                out.extend_from_slice(&line.to_be_bytes());
                out.extend_from_slice(&column.to_be_bytes());
                out.extend_from_slice(text.as_bytes());
            }
            MessageBody::Other { body, .. } => out.extend_from_slice(body),
        }
        Ok(())
    }
}

impl Package {
    pub fn encode(&self) -> Result<Vec<u8>, PrimaryError> {
        let mut body = Vec::new();
        let kind = match self {
            Package::RobotState(items) => {
                items.iter().for_each(|i| i.encode_into(&mut body));
                package_type::ROBOT_STATE
            }
            Package::RobotMessage(m) => {
                body.extend_from_slice(&m.timestamp.to_be_bytes());
                body.extend_from_slice(&m.source.to_be_bytes());
                body.push(m.body.message_type());
                m.body.encode_into(&mut body)?;
                package_type::ROBOT_MESSAGE
            }
            Package::Other { package_type, body: b } => {
                body.extend_from_slice(b);
                *package_type
            }
        };
        let len = HEADER_LEN + body.len();
        if len > MAX_PACKAGE_LEN {
            return Err(PrimaryError::TooLong(len));
        }
        let mut out = Vec::with_capacity(len);
        out.extend_from_slice(&(len as i32).to_be_bytes());
        out.extend_from_slice(&kind.to_be_bytes());
        out.extend_from_slice(&body);
        Ok(out)
    }
}

fn boolean(c: &mut Cursor<'_>, field: &'static str) -> Result<bool, PrimaryError> {
    let offset = c.offset();
    match c.u8(field)? {
        0 => Ok(false),
        1 => Ok(true),
        value => Err(PrimaryError::BadBool { field, offset, value }),
    }
}

fn lossy(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn robot_mode_data(c: &mut Cursor<'_>) -> Result<RobotModeData, PrimaryError> {
    Ok(RobotModeData {
        timestamp: c.u64("robot mode timestamp")?,
        real_robot_connected: boolean(c, "is_real_robot_connected")?,
        real_robot_enabled: boolean(c, "is_real_robot_enabled")?,
        power_on: boolean(c, "is_robot_power_on")?,
        emergency_stopped: boolean(c, "is_emergency_stopped")?,
        protective_stopped: boolean(c, "is_protective_stopped")?,
        program_running: boolean(c, "is_program_running")?,
        program_paused: boolean(c, "is_program_paused")?,
        robot_mode: RobotMode::from_code(c.i8("robot_mode")?),
        control_mode: c.u8("control_mode")?,
        target_speed_fraction: c.f64("target_speed_fraction")?,
        speed_scaling: c.f64("speed_scaling")?,
        target_speed_fraction_limit: c.f64("target_speed_fraction_limit")?,
        reserved: c.rest().to_vec(),
    })
}

fn six(c: &mut Cursor<'_>, field: &'static str) -> Result<[f64; 6], PrimaryError> {
    Ok([c.f64(field)?, c.f64(field)?, c.f64(field)?, c.f64(field)?, c.f64(field)?, c.f64(field)?])
}

fn state_items(c: &mut Cursor<'_>) -> Result<Vec<StateItem>, PrimaryError> {
    let mut items = Vec::new();
    while !c.is_empty() {
        let offset = c.offset();
        let remaining = c.remaining();
        let length = c.u32("sub-package length")?;
        let bad = PrimaryError::BadSubLength { offset, length, remaining };
        let len = usize::try_from(length).map_err(|_| bad.clone())?;
        if !(5..=remaining).contains(&len) {
            return Err(bad);
        }
        let sub_type = c.u8("sub-package type")?;
        let body = c.bytes(len - 5, "sub-package body")?;
        let mut sc = Cursor::new(body);
        let item = match sub_type {
            state_type::ROBOT_MODE_DATA => StateItem::RobotMode(robot_mode_data(&mut sc)?),
            state_type::CARTESIAN_INFO => {
                let item = StateItem::Cartesian(CartesianInfo {
                    tcp_pose: six(&mut sc, "tcp pose")?,
                    tcp_offset: six(&mut sc, "tcp offset")?,
                });
                if !sc.is_empty() {
                    return Err(PrimaryError::TrailingBytes {
                        what: "cartesian info",
                        offset: offset + 5 + sc.offset(),
                        count: sc.remaining(),
                    });
                }
                item
            }
            other => StateItem::Other { sub_type: other, body: body.to_vec() },
        };
        items.push(item);
    }
    Ok(items)
}

fn message(c: &mut Cursor<'_>) -> Result<RobotMessage, PrimaryError> {
    let timestamp = c.u64("message timestamp")?;
    let source = c.i8("message source")?;
    let kind = c.u8("message type")?;
    let body = match kind {
        message_type::TEXT => MessageBody::Text { text: lossy(c.rest()) },
        message_type::VERSION => {
            let len = c.i8("project name length")?;
            let n = usize::try_from(len).map_err(|_| PrimaryError::NegativeNameLength(len))?;
            MessageBody::Version {
                project_name: lossy(c.bytes(n, "project name")?),
                major: c.u8("major version")?,
                minor: c.u8("minor version")?,
                svn_revision: c.i32("svn revision")?,
                build_number: c.i32("build number")?,
                build_date: lossy(c.rest()),
            }
        }
        message_type::SAFETY_MODE => {
            let m = MessageBody::SafetyMode {
                code: c.i32("message code")?,
                argument: c.i32("message argument")?,
                mode: SafetyMode::from_code(c.u8("safety mode")?),
                report_data_type: c.u32("report data type")?,
                report_data: c.u32("report data")?,
            };
            if !c.is_empty() {
                return Err(PrimaryError::TrailingBytes {
                    what: "safety mode message",
                    offset: c.offset(),
                    count: c.remaining(),
                });
            }
            m
        }
        message_type::ERROR_CODE => MessageBody::ErrorCode {
            code: c.i32("message code")?,
            argument: c.i32("message argument")?,
            level: ReportLevel::from_code(c.i32("report level")?),
            data_type: c.u32("data type")?,
            data: c.u32("data")?,
            text: lossy(c.rest()),
        },
        message_type::KEY => {
            let code = c.i32("message code")?;
            let argument = c.i32("message argument")?;
            let len = c.u8("title length")?;
            let title = lossy(c.bytes(usize::from(len), "title")?);
            MessageBody::Key { code, argument, title, text: lossy(c.rest()) }
        }
        message_type::RUNTIME_EXCEPTION => MessageBody::RuntimeException {
            line: c.u32("line number")?,
            column: c.u32("column number")?,
            text: lossy(c.rest()),
        },
        other => MessageBody::Other { message_type: other, body: c.rest().to_vec() },
    };
    Ok(RobotMessage { timestamp, source, body })
}

/// Decodes one whole package.
pub fn decode(frame: &[u8]) -> Result<Package, PrimaryError> {
    let mut c = Cursor::new(frame);
    let length = c.i32("package length")?;
    let kind = c.i8("package type")?;
    match usize::try_from(length) {
        Ok(n) if (HEADER_LEN..=MAX_PACKAGE_LEN).contains(&n) => {
            if n != frame.len() {
                return Err(PrimaryError::LengthMismatch { length: n, actual: frame.len() });
            }
        }
        _ => return Err(PrimaryError::BadLength { length: i64::from(length), max: MAX_PACKAGE_LEN }),
    }
    Ok(match kind {
        package_type::ROBOT_STATE => Package::RobotState(state_items(&mut c)?),
        package_type::ROBOT_MESSAGE => Package::RobotMessage(message(&mut c)?),
        other => Package::Other { package_type: other, body: c.rest().to_vec() },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        let s: String = s.split_whitespace().collect();
        (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
    }

    fn message_bytes(kind: &str, payload: &[u8]) -> Vec<u8> {
        // timestamp 1000, source -2.
        let mut body = hex(&format!("00000000000003e8 fe {kind}"));
        body.extend_from_slice(payload);
        let mut out = ((5 + body.len()) as i32).to_be_bytes().to_vec();
        out.push(20);
        out.extend_from_slice(&body);
        out
    }

    fn round_trip(p: &Package, bytes: &[u8]) {
        assert_eq!(&p.encode().unwrap(), bytes);
        assert_eq!(&decode(bytes).unwrap(), p);
    }

    #[test]
    fn key_messages_carry_the_title_and_the_program_name() {
        let p = Package::RobotMessage(RobotMessage {
            timestamp: 1000,
            source: -2,
            body: MessageBody::Key { code: 0, argument: 0, title: PROGRAM_STARTED.into(), text: "skill_3".into() },
        });
        let mut payload = hex("00000000 00000000 13");
        payload.extend_from_slice(b"PROGRAM_XXX_STARTEDskill_3");
        let bytes = message_bytes("07", &payload);
        assert_eq!(&bytes[..5], &hex("00000032 14"));
        round_trip(&p, &bytes);
    }

    #[test]
    fn runtime_exceptions_carry_line_and_column() {
        let p = Package::RobotMessage(RobotMessage {
            timestamp: 1000,
            source: -2,
            body: MessageBody::RuntimeException {
                line: 12,
                column: 5,
                text: "compile_error_name_not_found:foo:".into(),
            },
        });
        let mut payload = hex("0000000c 00000005");
        payload.extend_from_slice(b"compile_error_name_not_found:foo:");
        round_trip(&p, &message_bytes("0a", &payload));
    }

    #[test]
    fn error_codes_and_safety_modes() {
        let p = Package::RobotMessage(RobotMessage {
            timestamp: 1000,
            source: -2,
            body: MessageBody::ErrorCode {
                code: 210,
                argument: 0,
                level: ReportLevel::Violation,
                data_type: 0,
                data: 0,
                text: "x".into(),
            },
        });
        round_trip(&p, &message_bytes("06", &hex("000000d2 00000000 00000003 00000000 00000000 78")));
        let p = Package::RobotMessage(RobotMessage {
            timestamp: 1000,
            source: -2,
            body: MessageBody::SafetyMode {
                code: 7,
                argument: 8,
                mode: SafetyMode::ProtectiveStop,
                report_data_type: 0,
                report_data: 1,
            },
        });
        round_trip(&p, &message_bytes("05", &hex("00000007 00000008 03 00000000 00000001")));
    }

    #[test]
    fn version_and_text_messages() {
        let p = Package::RobotMessage(RobotMessage {
            timestamp: 1000,
            source: -2,
            body: MessageBody::Version {
                project_name: "URControl".into(),
                major: 5,
                minor: 21,
                svn_revision: 3,
                build_number: 7,
                build_date: "01-01-2026".into(),
            },
        });
        let mut payload = vec![9];
        payload.extend_from_slice(b"URControl");
        payload.extend_from_slice(&hex("05 15 00000003 00000007"));
        payload.extend_from_slice(b"01-01-2026");
        round_trip(&p, &message_bytes("03", &payload));
        let p = Package::RobotMessage(RobotMessage {
            timestamp: 1000,
            source: -2,
            body: MessageBody::Text { text: "hello".into() },
        });
        round_trip(&p, &message_bytes("00", b"hello"));
    }

    #[test]
    fn robot_state_has_robot_mode_and_cartesian_sub_packages() {
        let mode = RobotModeData {
            timestamp: 5,
            real_robot_connected: true,
            real_robot_enabled: true,
            power_on: true,
            emergency_stopped: false,
            protective_stopped: true,
            program_running: false,
            program_paused: true,
            robot_mode: RobotMode::Running,
            control_mode: 0,
            target_speed_fraction: 1.0,
            speed_scaling: 1.0,
            target_speed_fraction_limit: 1.0,
            reserved: vec![0],
        };
        let cart = CartesianInfo { tcp_pose: [0.5, 0.0, 0.0, 0.0, 0.0, 0.0], tcp_offset: [0.0; 6] };
        let p = Package::RobotState(vec![StateItem::RobotMode(mode), StateItem::Cartesian(cart)]);
        let mut expected = hex("00000099 10 \
             0000002f 00 0000000000000005 01 01 01 00 01 00 01 07 00 \
             3ff0000000000000 3ff0000000000000 3ff0000000000000 00 \
             00000065 04 3fe0000000000000");
        expected.extend_from_slice(&[0; 88]);
        round_trip(&p, &expected);
    }

    #[test]
    fn unknown_sub_packages_and_messages_are_kept() {
        let p = Package::RobotState(vec![StateItem::Other { sub_type: 1, body: vec![1, 2, 3] }]);
        round_trip(&p, &hex("0000000d 10 00000008 01 010203"));
        let p = Package::Other { package_type: 25, body: vec![9] };
        round_trip(&p, &hex("00000006 19 09"));
    }

    #[test]
    fn bad_packages_say_what_is_wrong() {
        assert_eq!(frame_len(&hex("000000")), Ok(None));
        assert!(matches!(frame_len(&hex("00000004")), Err(PrimaryError::BadLength { length: 4, .. })));
        assert!(matches!(frame_len(&hex("ffffffff")), Err(PrimaryError::BadLength { length: -1, .. })));
        assert!(matches!(frame_len(&hex("7fffffff")), Err(PrimaryError::BadLength { .. })));
        assert_eq!(decode(&hex("00000007 10 00")), Err(PrimaryError::LengthMismatch { length: 7, actual: 6 }));
        // A sub-package longer than what is left of the package.
        assert_eq!(
            decode(&hex("0000000d 10 00000009 01 010203")),
            Err(PrimaryError::BadSubLength { offset: 5, length: 9, remaining: 8 })
        );
        // A robot mode with a bool of 2.
        let mut bad = hex("00000017 10 00000012 00 0000000000000005 02");
        bad.extend_from_slice(&[0; 4]);
        assert!(matches!(decode(&bad), Err(PrimaryError::BadBool { value: 2, .. })));
        // A key message whose title runs past the end.
        assert!(matches!(
            decode(&message_bytes("07", &hex("00000000 00000000 09 41"))),
            Err(PrimaryError::Truncated(_))
        ));
    }
}
