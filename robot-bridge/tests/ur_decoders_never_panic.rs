//! Every decoder of the UR protocols, fed arbitrary and truncated bytes: errors, never panics, and nothing
//! allocated beyond the frame it was given (lengths announced by a frame are checked against what is there, or
//! against the codec's bound, before any buffer is made for them).

// Test helpers outside #[test] functions may fail the test by panicking.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use controller_sim::Fault;
use proptest::prelude::*;
use ur_proto::ControllerAddress;
use ur_proto::dashboard::{Command, LineFramer, Reply as DashReply};
use ur_proto::framing::FrameBuffer;
use ur_proto::modes::{RobotMode, SafetyMode};
use ur_proto::primary::{self, MessageBody, Package, RobotMessage, RobotModeData, StateItem};
use ur_proto::rtde::{self, ControllerVersion, DataPackage, RecipeType, Reply, Request, TextLevel, TextMessage};
use ur_proto::rtde_variables::VarType;
use ur_proto::secondary::ScriptFramer;
use ur_proto::urscript;

fn var_type() -> impl Strategy<Value = VarType> {
    prop_oneof![
        Just(VarType::Bool),
        Just(VarType::Uint8),
        Just(VarType::Uint32),
        Just(VarType::Uint64),
        Just(VarType::Int32),
        Just(VarType::Double),
        Just(VarType::Vector3d),
        Just(VarType::Vector6d),
        Just(VarType::Vector6Int32),
        Just(VarType::Vector6Uint32),
    ]
}

/// A frame with a valid RTDE header over arbitrary payload, so that decoding gets past the header.
fn rtde_frame() -> impl Strategy<Value = Vec<u8>> {
    (prop::sample::select(b"VvOISPUMX".to_vec()), prop::collection::vec(any::<u8>(), 0..300)).prop_map(|(t, p)| {
        let mut f = ((p.len() + 3) as u16).to_be_bytes().to_vec();
        f.push(t);
        f.extend(p);
        f
    })
}

/// A frame with a valid primary header (robot state, robot message, other) over arbitrary payload.
fn primary_frame() -> impl Strategy<Value = Vec<u8>> {
    (prop::sample::select(vec![16i8, 20, 25, -1]), prop::collection::vec(any::<u8>(), 0..400)).prop_map(|(t, p)| {
        let mut f = ((p.len() + 5) as i32).to_be_bytes().to_vec();
        f.extend(t.to_be_bytes());
        f.extend(p);
        f
    })
}

fn text() -> impl Strategy<Value = String> {
    "[ -~]{0,40}"
}

fn requests() -> impl Strategy<Value = Request> {
    prop_oneof![
        any::<u16>().prop_map(|version| Request::RequestProtocolVersion { version }),
        Just(Request::GetUrControlVersion),
        (1.0..500.0f64, prop::collection::vec("[a-z_]{1,20}", 1..10))
            .prop_map(|(frequency, variables)| Request::SetupOutputs { frequency, variables }),
        prop::collection::vec("[a-z_]{1,20}", 1..10).prop_map(|variables| Request::SetupInputs { variables }),
        Just(Request::Start),
        Just(Request::Pause),
        (any::<u8>(), prop::collection::vec(any::<u8>(), 0..64))
            .prop_map(|(recipe_id, fields)| Request::Data(DataPackage { recipe_id, fields })),
        (text(), text()).prop_map(|(message, source)| Request::Text(TextMessage {
            message,
            source,
            level: TextLevel::Info
        })),
    ]
}

fn replies() -> impl Strategy<Value = Reply> {
    let types = prop::collection::vec(
        prop_oneof![var_type().prop_map(RecipeType::Known), Just(RecipeType::NotFound), Just(RecipeType::InUse)],
        1..10,
    );
    prop_oneof![
        any::<bool>().prop_map(|accepted| Reply::ProtocolVersion { accepted }),
        any::<[u32; 4]>().prop_map(|[major, minor, bugfix, build]| Reply::UrControlVersion(ControllerVersion {
            major,
            minor,
            bugfix,
            build
        })),
        (any::<u8>(), types.clone()).prop_map(|(recipe_id, types)| Reply::OutputsSetUp { recipe_id, types }),
        (any::<u8>(), types).prop_map(|(recipe_id, types)| Reply::InputsSetUp { recipe_id, types }),
        any::<bool>().prop_map(|accepted| Reply::Started { accepted }),
        (any::<u8>(), prop::collection::vec(any::<u8>(), 0..64))
            .prop_map(|(recipe_id, fields)| Reply::Data(DataPackage { recipe_id, fields })),
        (text(), text()).prop_map(|(message, source)| Reply::Text(TextMessage {
            message,
            source,
            level: TextLevel::Error
        })),
    ]
}

fn packages() -> impl Strategy<Value = Package> {
    let mode = (any::<u64>(), any::<[bool; 7]>(), any::<i8>(), any::<f64>()).prop_map(|(ts, b, m, x)| {
        StateItem::RobotMode(RobotModeData {
            timestamp: ts,
            real_robot_connected: b[0],
            real_robot_enabled: b[1],
            power_on: b[2],
            emergency_stopped: b[3],
            protective_stopped: b[4],
            program_running: b[5],
            program_paused: b[6],
            robot_mode: RobotMode::from_code(m),
            control_mode: 0,
            target_speed_fraction: x,
            speed_scaling: 1.0,
            target_speed_fraction_limit: 1.0,
            reserved: vec![0],
        })
    });
    let body = prop_oneof![
        text().prop_map(|text| MessageBody::Text { text }),
        (text(), text()).prop_map(|(title, text)| MessageBody::Key { code: 0, argument: 0, title, text }),
        (any::<u32>(), any::<u32>(), text()).prop_map(|(line, column, text)| MessageBody::RuntimeException {
            line,
            column,
            text
        }),
        any::<u8>().prop_map(|m| MessageBody::SafetyMode {
            code: 1,
            argument: 2,
            mode: SafetyMode::from_code(m),
            report_data_type: 0,
            report_data: 0
        }),
    ];
    prop_oneof![
        prop::collection::vec(mode, 0..3).prop_map(Package::RobotState),
        (any::<u64>(), body).prop_map(|(timestamp, body)| Package::RobotMessage(RobotMessage {
            timestamp,
            source: -2,
            body
        })),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn rtde_decoders_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300), frame in rtde_frame()) {
        let _ = rtde::frame_len(&bytes);
        for f in [&bytes, &frame] {
            let _ = rtde::decode_request(f);
            let _ = rtde::decode_reply(f);
        }
    }

    #[test]
    fn data_packages_never_panic(types in prop::collection::vec(var_type(), 0..20), fields in prop::collection::vec(any::<u8>(), 0..200)) {
        let d = DataPackage { recipe_id: 1, fields };
        if let Ok(values) = d.values(&types) {
            prop_assert_eq!(values.len(), types.len());
            prop_assert_eq!(DataPackage::from_values(1, &values), d);
        }
    }

    #[test]
    fn truncated_rtde_requests_are_errors(req in requests()) {
        let bytes = req.encode().unwrap();
        prop_assert_eq!(rtde::decode_request(&bytes).unwrap(), req);
        for cut in 0..bytes.len() {
            prop_assert!(rtde::decode_request(&bytes[..cut]).is_err(), "cut at {}", cut);
        }
    }

    #[test]
    fn truncated_rtde_replies_are_errors(reply in replies()) {
        let bytes = reply.encode().unwrap();
        prop_assert_eq!(rtde::decode_reply(&bytes).unwrap(), reply);
        for cut in 0..bytes.len() {
            prop_assert!(rtde::decode_reply(&bytes[..cut]).is_err(), "cut at {}", cut);
        }
    }

    #[test]
    fn primary_decoder_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..400), frame in primary_frame()) {
        let _ = primary::frame_len(&bytes);
        let _ = primary::decode(&bytes);
        let _ = primary::decode(&frame);
    }

    #[test]
    fn truncated_primary_packages_are_errors(p in packages()) {
        let bytes = p.encode().unwrap();
        prop_assert_eq!(primary::decode(&bytes).unwrap(), p);
        for cut in 0..bytes.len() {
            prop_assert!(primary::decode(&bytes[..cut]).is_err(), "cut at {}", cut);
        }
    }

    #[test]
    fn frame_buffers_stay_bounded(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..100), 0..20)) {
        let mut rtde_buf = FrameBuffer::new(1024);
        let mut primary_buf = FrameBuffer::new(1024);
        for c in &chunks {
            if rtde_buf.push(c).is_ok() {
                while let Ok(Some(f)) = rtde_buf.next_frame(rtde::frame_len) {
                    let _ = rtde::decode_request(&f);
                }
            }
            if primary_buf.push(c).is_ok() {
                while let Ok(Some(f)) = primary_buf.next_frame(primary::frame_len) {
                    let _ = primary::decode(&f);
                }
            }
            prop_assert!(rtde_buf.pending() <= 1024 && primary_buf.pending() <= 1024);
        }
    }

    #[test]
    fn script_and_dashboard_readers_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..600), s in "\\PC{0,200}") {
        let mut f = ScriptFramer::new();
        for chunk in f.push(&bytes).into_iter().chain(f.push(s.as_bytes())).flatten() {
            let _ = match chunk {
                ur_proto::secondary::Chunk::Program(p) | ur_proto::secondary::Chunk::Statement(p) => urscript::parse(&p),
            };
        }
        let _ = urscript::parse(&s);
        let _ = urscript::parse(&format!("def a():\n  {s}\nend\n"));
        let mut lines = LineFramer::new();
        for line in lines.push(&bytes).into_iter().flatten() {
            let c = Command::parse(&line);
            let _ = DashReply::parse(&c, &line);
        }
        let _ = DashReply::parse(&Command::parse(&s), &s);
        let _ = s.parse::<ControllerAddress>();
        let _ = s.parse::<Fault>();
    }

    #[test]
    fn movel_programs_round_trip(xs in prop::array::uniform6(-10.0..10.0f64), a in 0.01..10.0f64, v in 0.01..3.0f64) {
        let text = format!("def p():\n  movel(p[{}, {}, {}, {}, {}, {}], a={a}, v={v})\nend\n", xs[0], xs[1], xs[2], xs[3], xs[4], xs[5]);
        let program = urscript::parse(&text).unwrap();
        let again = urscript::parse(&program.to_script()).unwrap();
        prop_assert_eq!(&program.statements[0].instruction, &again.statements[0].instruction);
        prop_assert_eq!(&program.statements[0].instruction, &urscript::Instruction::MoveL { pose: xs, a, v, t: 0.0, r: 0.0 });
    }
}
