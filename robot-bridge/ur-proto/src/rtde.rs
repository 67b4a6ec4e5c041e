//! RTDE (port 30004), protocol version 2: framing, the client's requests, the controller's replies, data packages.
//!
//! Every package is `uint16 size` (big-endian, the whole package including this 3-byte header), `uint8 type`,
//! payload (docs/ur-protocols.md, "RTDE framing" and "RTDE package types"). Types: `V` 86 request protocol version
//! (`uint16` version; reply `uint8` accepted), `v` 118 get URControl version (reply four `uint32`: major, minor,
//! bugfix, build), `O` 79 set up outputs (`double` frequency + comma-separated names; reply `uint8` recipe id +
//! comma-separated types, `NOT_FOUND` for an unknown name), `I` 73 set up inputs (names; reply recipe id + types,
//! `IN_USE` for an input another client holds), `S` 83 start and `P` 80 pause (reply `uint8` accepted), `U` 85 data
//! (`uint8` recipe id + the recipe's fields, big-endian), `M` 77 text message (`uint8` length + message, `uint8`
//! length + source, `uint8` warning level).
//!
//! The same type byte means a request from the client and a reply from the controller, with different payloads, so
//! there are two decoders. A data package is decoded in two steps: [`DataPackage`] keeps the recipe id and the raw
//! fields, and [`DataPackage::values`] reads them against the recipe's types.

use crate::cursor::{Cursor, Truncated};
use crate::framing::Overflow;
use crate::rtde_variables::{Value, ValueError, VarType};

pub const HEADER_LEN: usize = 3;
/// The largest package the 16-bit size can describe.
pub const MAX_PACKAGE_LEN: usize = u16::MAX as usize;
/// The protocol version this codec speaks.
pub const PROTOCOL_VERSION: u16 = 2;
/// The longest variable-name list a controller accepts in one setup request (docs/ur-protocols.md, "RTDE package
/// types").
pub const MAX_NAMES_LEN: usize = 2048;

pub mod package_type {
    pub const REQUEST_PROTOCOL_VERSION: u8 = b'V';
    pub const GET_URCONTROL_VERSION: u8 = b'v';
    pub const TEXT_MESSAGE: u8 = b'M';
    pub const DATA_PACKAGE: u8 = b'U';
    pub const SETUP_OUTPUTS: u8 = b'O';
    pub const SETUP_INPUTS: u8 = b'I';
    pub const START: u8 = b'S';
    pub const PAUSE: u8 = b'P';
}
use package_type as pt;

/// What is wrong with an RTDE package, and where.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RtdeError {
    #[error(transparent)]
    Truncated(#[from] Truncated),
    #[error(transparent)]
    Overflow(#[from] Overflow),
    #[error("the package header gives a size of {size}, less than the 3-byte header itself")]
    SizeTooSmall { size: u16 },
    #[error("the header gives a size of {size} but the frame holds {actual} bytes")]
    SizeMismatch { size: usize, actual: usize },
    #[error("unknown package type {0} (not one of V v O I S P U M)")]
    UnknownType(u8),
    #[error("{count} unexpected bytes after the {what} payload, from offset {offset}")]
    TrailingBytes { what: &'static str, offset: usize, count: usize },
    #[error("{field} at offset {offset} is not UTF-8")]
    NotUtf8 { field: &'static str, offset: usize },
    #[error("{field} at offset {offset} is {value}, but only 0 and 1 mean false and true")]
    BadBool { field: &'static str, offset: usize, value: u8 },
    #[error("unknown variable type {name:?} at position {index} of the recipe reply")]
    UnknownTypeName { index: usize, name: String },
    #[error("warning level {0} is not one of 0 (exception), 1 (error), 2 (warning), 3 (info)")]
    BadLevel(u8),
    #[error("the package would be {0} bytes, more than RTDE's 65535")]
    TooLong(usize),
    #[error("{field} is {len} bytes, more than the 255 its length byte can count")]
    StringTooLong { field: &'static str, len: usize },
    #[error("the data package does not fit its recipe: {0}")]
    Data(#[from] ValueError),
    #[error("the data package has {count} bytes after its recipe's fields, from offset {offset}")]
    DataTooLong { offset: usize, count: usize },
}

/// The length of the package at the start of `buf`, once its header is there.
pub fn frame_len(buf: &[u8]) -> Result<Option<usize>, RtdeError> {
    if buf.len() < 2 {
        return Ok(None);
    }
    let size = u16::from_be_bytes([buf[0], buf[1]]);
    if usize::from(size) < HEADER_LEN {
        return Err(RtdeError::SizeTooSmall { size });
    }
    Ok(Some(usize::from(size)))
}

/// The level of a text message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TextLevel {
    Exception,
    Error,
    Warning,
    Info,
}

impl TextLevel {
    pub fn code(self) -> u8 {
        match self {
            TextLevel::Exception => 0,
            TextLevel::Error => 1,
            TextLevel::Warning => 2,
            TextLevel::Info => 3,
        }
    }

    pub fn from_code(code: u8) -> Result<TextLevel, RtdeError> {
        Ok(match code {
            0 => TextLevel::Exception,
            1 => TextLevel::Error,
            2 => TextLevel::Warning,
            3 => TextLevel::Info,
            other => return Err(RtdeError::BadLevel(other)),
        })
    }
}

/// `M`, either way.
#[derive(Debug, Clone, PartialEq)]
pub struct TextMessage {
    pub message: String,
    pub source: String,
    pub level: TextLevel,
}

/// The controller's software version (`v` reply).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerVersion {
    pub major: u32,
    pub minor: u32,
    pub bugfix: u32,
    pub build: u32,
}

/// A recipe's type for one variable, as the controller answers it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RecipeType {
    Known(VarType),
    NotFound,
    /// An input another client already writes.
    InUse,
}

impl RecipeType {
    pub fn name(self) -> &'static str {
        match self {
            RecipeType::Known(t) => t.name(),
            RecipeType::NotFound => "NOT_FOUND",
            RecipeType::InUse => "IN_USE",
        }
    }

    fn from_name(index: usize, name: &str) -> Result<RecipeType, RtdeError> {
        match name {
            "NOT_FOUND" => Ok(RecipeType::NotFound),
            "IN_USE" => Ok(RecipeType::InUse),
            n => VarType::from_name(n)
                .map(RecipeType::Known)
                .ok_or_else(|| RtdeError::UnknownTypeName { index, name: n.to_string() }),
        }
    }
}

/// `U`, either way: a recipe id and that recipe's fields, still encoded.
#[derive(Debug, Clone, PartialEq)]
pub struct DataPackage {
    pub recipe_id: u8,
    pub fields: Vec<u8>,
}

impl DataPackage {
    /// Encodes `values` for recipe `recipe_id`.
    pub fn from_values(recipe_id: u8, values: &[Value]) -> DataPackage {
        let mut fields = Vec::with_capacity(values.iter().map(|v| v.var_type().size()).sum());
        values.iter().for_each(|v| v.encode_into(&mut fields));
        DataPackage { recipe_id, fields }
    }

    /// Reads the fields against the recipe's types; every byte must belong to a field.
    pub fn values(&self, types: &[VarType]) -> Result<Vec<Value>, RtdeError> {
        let mut c = Cursor::new(&self.fields);
        // At most one value per field byte (the smallest type is one byte): the allocation is bounded by the frame.
        let mut out = Vec::with_capacity(types.len().min(self.fields.len()));
        for (index, t) in types.iter().enumerate() {
            out.push(Value::decode(*t, &mut c, index)?);
        }
        if !c.is_empty() {
            return Err(RtdeError::DataTooLong { offset: c.offset(), count: c.remaining() });
        }
        Ok(out)
    }
}

/// What a client sends.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    RequestProtocolVersion { version: u16 },
    GetUrControlVersion,
    SetupOutputs { frequency: f64, variables: Vec<String> },
    SetupInputs { variables: Vec<String> },
    Start,
    Pause,
    Data(DataPackage),
    Text(TextMessage),
}

/// What a controller sends.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    ProtocolVersion { accepted: bool },
    UrControlVersion(ControllerVersion),
    OutputsSetUp { recipe_id: u8, types: Vec<RecipeType> },
    InputsSetUp { recipe_id: u8, types: Vec<RecipeType> },
    Started { accepted: bool },
    Paused { accepted: bool },
    Data(DataPackage),
    Text(TextMessage),
}

fn package(kind: u8, payload: &[u8]) -> Result<Vec<u8>, RtdeError> {
    let len = HEADER_LEN + payload.len();
    let size = u16::try_from(len).map_err(|_| RtdeError::TooLong(len))?;
    let mut out = Vec::with_capacity(len);
    out.extend_from_slice(&size.to_be_bytes());
    out.push(kind);
    out.extend_from_slice(payload);
    Ok(out)
}

fn short_string(out: &mut Vec<u8>, field: &'static str, s: &str) -> Result<(), RtdeError> {
    let len = u8::try_from(s.len()).map_err(|_| RtdeError::StringTooLong { field, len: s.len() })?;
    out.push(len);
    out.extend_from_slice(s.as_bytes());
    Ok(())
}

fn text_payload(t: &TextMessage) -> Result<Vec<u8>, RtdeError> {
    let mut p = Vec::new();
    short_string(&mut p, "text message", &t.message)?;
    short_string(&mut p, "text source", &t.source)?;
    p.push(t.level.code());
    Ok(p)
}

fn names(variables: &[String]) -> String {
    variables.join(",")
}

impl Request {
    pub fn encode(&self) -> Result<Vec<u8>, RtdeError> {
        match self {
            Request::RequestProtocolVersion { version } => {
                package(pt::REQUEST_PROTOCOL_VERSION, &version.to_be_bytes())
            }
            Request::GetUrControlVersion => package(pt::GET_URCONTROL_VERSION, &[]),
            Request::SetupOutputs { frequency, variables } => {
                let mut p = frequency.to_be_bytes().to_vec();
                p.extend_from_slice(names(variables).as_bytes());
                package(pt::SETUP_OUTPUTS, &p)
            }
            Request::SetupInputs { variables } => package(pt::SETUP_INPUTS, names(variables).as_bytes()),
            Request::Start => package(pt::START, &[]),
            Request::Pause => package(pt::PAUSE, &[]),
            Request::Data(d) => data_package(d),
            Request::Text(t) => package(pt::TEXT_MESSAGE, &text_payload(t)?),
        }
    }
}

fn data_package(d: &DataPackage) -> Result<Vec<u8>, RtdeError> {
    let mut p = Vec::with_capacity(1 + d.fields.len());
    p.push(d.recipe_id);
    p.extend_from_slice(&d.fields);
    package(pt::DATA_PACKAGE, &p)
}

fn types_string(types: &[RecipeType]) -> String {
    types.iter().map(|t| t.name()).collect::<Vec<_>>().join(",")
}

impl Reply {
    pub fn encode(&self) -> Result<Vec<u8>, RtdeError> {
        match self {
            Reply::ProtocolVersion { accepted } => package(pt::REQUEST_PROTOCOL_VERSION, &[u8::from(*accepted)]),
            Reply::UrControlVersion(v) => {
                let mut p = Vec::with_capacity(16);
                for x in [v.major, v.minor, v.bugfix, v.build] {
                    p.extend_from_slice(&x.to_be_bytes());
                }
                package(pt::GET_URCONTROL_VERSION, &p)
            }
            Reply::OutputsSetUp { recipe_id, types } | Reply::InputsSetUp { recipe_id, types } => {
                let mut p = vec![*recipe_id];
                p.extend_from_slice(types_string(types).as_bytes());
                let kind =
                    if matches!(self, Reply::OutputsSetUp { .. }) { pt::SETUP_OUTPUTS } else { pt::SETUP_INPUTS };
                package(kind, &p)
            }
            Reply::Started { accepted } => package(pt::START, &[u8::from(*accepted)]),
            Reply::Paused { accepted } => package(pt::PAUSE, &[u8::from(*accepted)]),
            Reply::Data(d) => data_package(d),
            Reply::Text(t) => package(pt::TEXT_MESSAGE, &text_payload(t)?),
        }
    }
}

/// The header of one whole frame: its type and a cursor over its payload.
fn open(frame: &[u8]) -> Result<(u8, Cursor<'_>), RtdeError> {
    let mut c = Cursor::new(frame);
    let size = c.u16("package size")?;
    let kind = c.u8("package type")?;
    if usize::from(size) < HEADER_LEN {
        return Err(RtdeError::SizeTooSmall { size });
    }
    if usize::from(size) != frame.len() {
        return Err(RtdeError::SizeMismatch { size: usize::from(size), actual: frame.len() });
    }
    Ok((kind, c))
}

fn done(c: &Cursor<'_>, what: &'static str) -> Result<(), RtdeError> {
    if c.is_empty() { Ok(()) } else { Err(RtdeError::TrailingBytes { what, offset: c.offset(), count: c.remaining() }) }
}

fn utf8<'a>(bytes: &'a [u8], field: &'static str, offset: usize) -> Result<&'a str, RtdeError> {
    std::str::from_utf8(bytes).map_err(|_| RtdeError::NotUtf8 { field, offset })
}

fn boolean(c: &mut Cursor<'_>, field: &'static str) -> Result<bool, RtdeError> {
    let offset = c.offset();
    match c.u8(field)? {
        0 => Ok(false),
        1 => Ok(true),
        value => Err(RtdeError::BadBool { field, offset, value }),
    }
}

/// Splits a comma-separated name list. A trailing comma (ur_rtde sends one) adds no name.
fn split_names(s: &str) -> Vec<String> {
    let s = s.strip_suffix(',').unwrap_or(s);
    if s.is_empty() { Vec::new() } else { s.split(',').map(str::to_string).collect() }
}

fn text(c: &mut Cursor<'_>) -> Result<TextMessage, RtdeError> {
    let len = c.u8("text message length")?;
    let at = c.offset();
    let message = utf8(c.bytes(usize::from(len), "text message")?, "text message", at)?.to_string();
    let len = c.u8("text source length")?;
    let at = c.offset();
    let source = utf8(c.bytes(usize::from(len), "text source")?, "text source", at)?.to_string();
    let level = TextLevel::from_code(c.u8("text warning level")?)?;
    Ok(TextMessage { message, source, level })
}

fn data(c: &mut Cursor<'_>) -> Result<DataPackage, RtdeError> {
    let recipe_id = c.u8("recipe id")?;
    Ok(DataPackage { recipe_id, fields: c.rest().to_vec() })
}

/// Decodes one whole frame sent by a client.
pub fn decode_request(frame: &[u8]) -> Result<Request, RtdeError> {
    let (kind, mut c) = open(frame)?;
    let req = match kind {
        pt::REQUEST_PROTOCOL_VERSION => Request::RequestProtocolVersion { version: c.u16("protocol version")? },
        pt::GET_URCONTROL_VERSION => Request::GetUrControlVersion,
        pt::SETUP_OUTPUTS => {
            let frequency = c.f64("output frequency")?;
            let at = c.offset();
            Request::SetupOutputs { frequency, variables: split_names(utf8(c.rest(), "variable names", at)?) }
        }
        pt::SETUP_INPUTS => {
            let at = c.offset();
            Request::SetupInputs { variables: split_names(utf8(c.rest(), "variable names", at)?) }
        }
        pt::START => Request::Start,
        pt::PAUSE => Request::Pause,
        pt::DATA_PACKAGE => Request::Data(data(&mut c)?),
        pt::TEXT_MESSAGE => Request::Text(text(&mut c)?),
        other => return Err(RtdeError::UnknownType(other)),
    };
    done(&c, "request")?;
    Ok(req)
}

fn recipe_types(c: &mut Cursor<'_>) -> Result<(u8, Vec<RecipeType>), RtdeError> {
    let recipe_id = c.u8("recipe id")?;
    let at = c.offset();
    let list = utf8(c.rest(), "variable types", at)?;
    let types =
        split_names(list).iter().enumerate().map(|(i, n)| RecipeType::from_name(i, n)).collect::<Result<_, _>>()?;
    Ok((recipe_id, types))
}

/// Decodes one whole frame sent by a controller.
pub fn decode_reply(frame: &[u8]) -> Result<Reply, RtdeError> {
    let (kind, mut c) = open(frame)?;
    let reply = match kind {
        pt::REQUEST_PROTOCOL_VERSION => Reply::ProtocolVersion { accepted: boolean(&mut c, "accepted")? },
        pt::GET_URCONTROL_VERSION => Reply::UrControlVersion(ControllerVersion {
            major: c.u32("major version")?,
            minor: c.u32("minor version")?,
            bugfix: c.u32("bugfix version")?,
            build: c.u32("build number")?,
        }),
        pt::SETUP_OUTPUTS => {
            let (recipe_id, types) = recipe_types(&mut c)?;
            Reply::OutputsSetUp { recipe_id, types }
        }
        pt::SETUP_INPUTS => {
            let (recipe_id, types) = recipe_types(&mut c)?;
            Reply::InputsSetUp { recipe_id, types }
        }
        pt::START => Reply::Started { accepted: boolean(&mut c, "accepted")? },
        pt::PAUSE => Reply::Paused { accepted: boolean(&mut c, "accepted")? },
        pt::DATA_PACKAGE => Reply::Data(data(&mut c)?),
        pt::TEXT_MESSAGE => Reply::Text(text(&mut c)?),
        other => return Err(RtdeError::UnknownType(other)),
    };
    done(&c, "reply")?;
    Ok(reply)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        let s: String = s.split_whitespace().collect();
        (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
    }

    #[test]
    fn protocol_version_request_and_reply_bytes() {
        // size 5 = header + uint16 2; the reply is header + one byte.
        let req = Request::RequestProtocolVersion { version: 2 };
        assert_eq!(req.encode().unwrap(), hex("0005 56 0002"));
        assert_eq!(decode_request(&hex("0005 56 0002")).unwrap(), req);
        let reply = Reply::ProtocolVersion { accepted: true };
        assert_eq!(reply.encode().unwrap(), hex("0004 56 01"));
        assert_eq!(decode_reply(&hex("0004 56 01")).unwrap(), reply);
    }

    #[test]
    fn controller_version_bytes() {
        assert_eq!(Request::GetUrControlVersion.encode().unwrap(), hex("0003 76"));
        let v = Reply::UrControlVersion(ControllerVersion { major: 5, minor: 21, bugfix: 3, build: 1234 });
        let bytes = hex("0013 76 00000005 00000015 00000003 000004d2");
        assert_eq!(v.encode().unwrap(), bytes);
        assert_eq!(decode_reply(&bytes).unwrap(), v);
    }

    #[test]
    fn output_setup_carries_a_double_frequency_and_names() {
        let req =
            Request::SetupOutputs { frequency: 125.0, variables: vec!["timestamp".into(), "actual_TCP_pose".into()] };
        // 125.0 as an IEEE double is 0x405F400000000000.
        let mut expected = hex("0024 4f 405f400000000000");
        expected.extend_from_slice(b"timestamp,actual_TCP_pose");
        assert_eq!(req.encode().unwrap(), expected);
        assert_eq!(decode_request(&expected).unwrap(), req);
        // ur_rtde ends its list with a comma: the same recipe.
        let mut trailing = hex("0025 4f 405f400000000000");
        trailing.extend_from_slice(b"timestamp,actual_TCP_pose,");
        assert_eq!(decode_request(&trailing).unwrap(), req);
    }

    #[test]
    fn recipe_replies_name_types_and_not_found() {
        let reply = Reply::OutputsSetUp {
            recipe_id: 1,
            types: vec![RecipeType::Known(VarType::Double), RecipeType::NotFound, RecipeType::Known(VarType::Vector6d)],
        };
        let mut expected = hex("001d 4f 01");
        expected.extend_from_slice(b"DOUBLE,NOT_FOUND,VECTOR6D");
        assert_eq!(reply.encode().unwrap(), expected);
        assert_eq!(decode_reply(&expected).unwrap(), reply);
        let inputs =
            Reply::InputsSetUp { recipe_id: 2, types: vec![RecipeType::Known(VarType::Uint8), RecipeType::InUse] };
        let mut expected = hex("0010 49 02");
        expected.extend_from_slice(b"UINT8,IN_USE");
        assert_eq!(inputs.encode().unwrap(), expected);
        assert_eq!(decode_reply(&expected).unwrap(), inputs);
        let req = Request::SetupInputs { variables: vec!["standard_digital_output_mask".into()] };
        let mut expected = hex("001f 49");
        expected.extend_from_slice(b"standard_digital_output_mask");
        assert_eq!(req.encode().unwrap(), expected);
        assert_eq!(decode_request(&expected).unwrap(), req);
    }

    #[test]
    fn start_and_pause_bytes() {
        assert_eq!(Request::Start.encode().unwrap(), hex("0003 53"));
        assert_eq!(Request::Pause.encode().unwrap(), hex("0003 50"));
        assert_eq!(decode_reply(&hex("0004 53 01")).unwrap(), Reply::Started { accepted: true });
        assert_eq!(decode_reply(&hex("0004 50 00")).unwrap(), Reply::Paused { accepted: false });
        assert_eq!(Reply::Started { accepted: false }.encode().unwrap(), hex("0004 53 00"));
    }

    #[test]
    fn data_packages_are_recipe_id_then_big_endian_fields() {
        let values = [Value::Double(1.5), Value::Uint32(2), Value::Vector3d([1.0, -1.0, 0.0]), Value::Bool(true)];
        let pkg = DataPackage::from_values(7, &values);
        let bytes = Reply::Data(pkg.clone()).encode().unwrap();
        let expected =
            hex("0029 55 07 3ff8000000000000 00000002 3ff0000000000000 bff0000000000000 0000000000000000 01");
        assert_eq!(bytes, expected);
        let Reply::Data(back) = decode_reply(&bytes).unwrap() else { panic!("not data") };
        let types = [VarType::Double, VarType::Uint32, VarType::Vector3d, VarType::Bool];
        assert_eq!(back.values(&types).unwrap(), values);
        // One type too many, one too few, a bad BOOL.
        assert!(matches!(back.values(&[types.as_slice(), &[VarType::Uint8]].concat()), Err(RtdeError::Data(_))));
        assert!(matches!(back.values(&types[..3]), Err(RtdeError::DataTooLong { offset: 36, count: 1 })));
        let bad = DataPackage { recipe_id: 1, fields: vec![2] };
        assert!(matches!(bad.values(&[VarType::Bool]), Err(RtdeError::Data(ValueError::BadBool { value: 2, .. }))));
    }

    #[test]
    fn text_messages_have_two_short_strings_and_a_level() {
        let t = TextMessage { message: "hi".into(), source: "sim".into(), level: TextLevel::Warning };
        let mut expected = hex("000b 4d 02");
        expected.extend_from_slice(b"hi");
        expected.push(3);
        expected.extend_from_slice(b"sim");
        expected.push(2);
        assert_eq!(Reply::Text(t.clone()).encode().unwrap(), expected);
        assert_eq!(decode_reply(&expected).unwrap(), Reply::Text(t.clone()));
        assert_eq!(decode_request(&expected).unwrap(), Request::Text(t));
    }

    #[test]
    fn bad_frames_say_what_is_wrong() {
        assert_eq!(frame_len(&hex("00")), Ok(None));
        assert_eq!(frame_len(&hex("0002 56")), Err(RtdeError::SizeTooSmall { size: 2 }));
        assert_eq!(frame_len(&hex("0005")), Ok(Some(5)));
        assert_eq!(
            decode_request(&hex("0004 56 00")),
            Err(RtdeError::Truncated(Truncated { field: "protocol version", offset: 3, needed: 2, available: 1 }))
        );
        assert_eq!(decode_request(&hex("0006 56 0002")), Err(RtdeError::SizeMismatch { size: 6, actual: 5 }));
        assert_eq!(decode_request(&hex("0003 58")), Err(RtdeError::UnknownType(b'X')));
        assert_eq!(
            decode_request(&hex("0006 53 000000")),
            Err(RtdeError::TrailingBytes { what: "request", offset: 3, count: 3 })
        );
        assert!(matches!(decode_reply(&hex("0004 53 07")), Err(RtdeError::BadBool { value: 7, .. })));
        assert!(matches!(decode_reply(&hex("0006 4f 01 4142")), Err(RtdeError::UnknownTypeName { .. })));
        assert!(matches!(
            Reply::Data(DataPackage { recipe_id: 1, fields: vec![0; 70_000] }).encode(),
            Err(RtdeError::TooLong(70_004))
        ));
    }
}
