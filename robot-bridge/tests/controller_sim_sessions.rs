//! Scripted sessions of each interface of the controller simulator, over real TCP on 127.0.0.1, through the
//! crate's own codecs: RTDE (negotiation, recipes, start, edge packages stamped with the run log's times), the
//! primary interface (version, robot state, key messages, runtime exceptions), URScript on the secondary interface,
//! the Dashboard, and the faults as a client sees them.

// Test helpers outside #[test] functions may fail the test by panicking.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use controller_sim::RunOutcome;
use controller_sim::TimingModel;
use ipc_types::PartId;
use ipc_types::cell::builtin::cranfield;
use ur_proto::ControllerAddress;
use ur_proto::dashboard::{self, Command, Reply as DashReply};
use ur_proto::framing::FrameBuffer;
use ur_proto::modes::{RuntimeState, SafetyMode, robot_status, safety_status};
use ur_proto::primary::{self, MessageBody, Package, PrimaryError, RobotMessage, StateItem};
use ur_proto::rtde::{self, DataPackage, RecipeType, Reply, Request};
use ur_proto::rtde_variables::{Value, VarType};
use ur_proto::secondary::encode_program;
use ur_proto::skill_program::{program_name, skill_program};

const WAIT: Duration = Duration::from_secs(20);

mod support;
use support::Sim;

fn connect(a: &ControllerAddress, port: u16) -> TcpStream {
    let s = TcpStream::connect(a.socket(port)).unwrap();
    s.set_read_timeout(Some(WAIT)).unwrap();
    s
}

struct Rtde {
    s: TcpStream,
    frames: FrameBuffer,
}

impl Rtde {
    fn connect(a: &ControllerAddress) -> Rtde {
        Rtde { s: connect(a, a.rtde), frames: FrameBuffer::new(1 << 17) }
    }

    fn send(&mut self, r: &Request) {
        self.s.write_all(&r.encode().unwrap()).unwrap();
    }

    fn try_next(&mut self) -> Result<Reply, String> {
        loop {
            match self.frames.next_frame(rtde::frame_len) {
                Ok(Some(f)) => return rtde::decode_reply(&f).map_err(|e| e.to_string()),
                Ok(None) => {}
                Err(e) => return Err(e.to_string()),
            }
            let mut buf = [0u8; 4096];
            let n = self.s.read(&mut buf).map_err(|e| e.to_string())?;
            if n == 0 {
                return Err("closed".into());
            }
            self.frames.push(&buf[..n]).unwrap();
        }
    }

    fn next(&mut self) -> Reply {
        self.try_next().unwrap()
    }

    fn ask(&mut self, r: &Request) -> Reply {
        self.send(r);
        self.next()
    }

    /// Asks while the stream runs: data packages already on the wire arrive before the answer.
    fn ask_while_streaming(&mut self, r: &Request) -> Reply {
        self.send(r);
        loop {
            match self.next() {
                Reply::Data(_) => {}
                other => return other,
            }
        }
    }
}

const RECIPE: [&str; 5] = ["timestamp", "runtime_state", "actual_TCP_pose", "robot_status_bits", "safety_status_bits"];
const TYPES: [VarType; 5] = [VarType::Double, VarType::Uint32, VarType::Vector6d, VarType::Uint32, VarType::Uint32];

#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    runtime: u32,
    pose: [f64; 6],
    status: u32,
    safety: u32,
}

fn sample(d: &DataPackage) -> Sample {
    let v = d.values(&TYPES).unwrap();
    match v.as_slice() {
        [
            Value::Double(t),
            Value::Uint32(runtime),
            Value::Vector6d(pose),
            Value::Uint32(status),
            Value::Uint32(safety),
        ] => Sample { t: *t, runtime: *runtime, pose: *pose, status: *status, safety: *safety },
        other => panic!("unexpected values {other:?}"),
    }
}

/// Negotiates, sets up the test recipe at `hz` and starts.
fn rtde_session(a: &ControllerAddress, hz: f64) -> Rtde {
    let mut r = Rtde::connect(a);
    assert_eq!(r.ask(&Request::RequestProtocolVersion { version: 2 }), Reply::ProtocolVersion { accepted: true });
    let Reply::UrControlVersion(v) = r.ask(&Request::GetUrControlVersion) else { panic!("no version") };
    assert_eq!(v.major, 5, "an e-Series controller");
    let variables = RECIPE.iter().map(|s| s.to_string()).collect();
    let Reply::OutputsSetUp { recipe_id, types } = r.ask(&Request::SetupOutputs { frequency: hz, variables }) else {
        panic!("no recipe")
    };
    assert_eq!(recipe_id, 1);
    assert_eq!(types, TYPES.iter().map(|t| RecipeType::Known(*t)).collect::<Vec<_>>());
    assert_eq!(r.ask(&Request::Start), Reply::Started { accepted: true });
    r
}

fn next_sample(r: &mut Rtde) -> Sample {
    loop {
        if let Reply::Data(d) = r.next() {
            return sample(&d);
        }
    }
}

fn send_script(a: &ControllerAddress, port: u16, text: &str) -> TcpStream {
    let mut s = connect(a, port);
    s.write_all(&encode_program(text)).unwrap();
    s
}

#[test]
fn rtde_reports_program_edges_at_the_run_logs_controller_times() {
    let sim = Sim::start(&[], 20.0, 5);
    let a = sim.address();
    let mut r = rtde_session(&a, 125.0);
    let first = next_sample(&mut r);
    assert_eq!(first.runtime, RuntimeState::Stopped.code());
    assert_eq!(first.status & robot_status::POWER_ON, robot_status::POWER_ON);
    assert_eq!(first.safety, safety_status::NORMAL_MODE);
    let cell = cranfield().unwrap().cell;
    let program = skill_program(&cell, PartId(0), program_name(PartId(0), 1));
    let _secondary = send_script(&a, a.secondary, &program.to_script());
    let mut samples = vec![first];
    let deadline = Instant::now() + WAIT;
    while !samples.iter().skip_while(|s| s.runtime != 2).any(|s| s.runtime == 1) {
        assert!(Instant::now() < deadline, "the program never ended");
        samples.push(next_sample(&mut r));
    }
    let rec = sim.wait_records(1);
    assert_eq!(rec[0].outcome, RunOutcome::Completed);
    assert_eq!(rec[0].skill, Some(0));
    let start = samples.iter().find(|s| s.runtime == RuntimeState::Playing.code()).unwrap();
    let stop = samples.iter().skip_while(|s| s.runtime != 2).find(|s| s.runtime == 1).unwrap();
    // The edges are stamped exactly, whatever the time scale and the sampling rate.
    assert_eq!(start.t, rec[0].start);
    assert_eq!(stop.t, rec[0].end);
    assert_eq!(start.status & robot_status::PROGRAM_RUNNING, robot_status::PROGRAM_RUNNING);
    assert_eq!(stop.status & robot_status::PROGRAM_RUNNING, 0);
    // Timestamps never go back, and the tool ends at the skill's last waypoint.
    assert!(samples.windows(2).all(|w| w[0].t <= w[1].t));
    let last = ur_proto::skill_program::in_base(&cell, &cell.skill(PartId(0)).waypoints.last().unwrap().pose);
    assert!((stop.pose[2] - last.translation.z).abs() < 1e-9);
    // The measured time is the timing model's, within its noise.
    let expected = TimingModel::new(&cell, 5).expected(None, PartId(0));
    let measured = stop.t - start.t;
    assert!((measured / expected - 1.0).abs() < 0.1, "{measured} vs {expected}");
    // Pause stops the stream (packages already sent still arrive before its answer).
    assert_eq!(r.ask_while_streaming(&Request::Pause), Reply::Paused { accepted: true });
}

#[test]
fn rtde_recipes_answer_not_found_and_inputs_write_outputs() {
    let sim = Sim::start(&[], 1.0, 5);
    let a = sim.address();
    let mut r = Rtde::connect(&a);
    let variables = vec!["timestamp".to_string(), "no_such_thing".to_string()];
    assert_eq!(
        r.ask(&Request::SetupOutputs { frequency: 125.0, variables }),
        Reply::OutputsSetUp { recipe_id: 0, types: vec![RecipeType::Known(VarType::Double), RecipeType::NotFound] }
    );
    assert_eq!(r.ask(&Request::Start), Reply::Started { accepted: false });
    let inputs = vec!["standard_digital_output_mask".to_string(), "standard_digital_output".to_string()];
    let Reply::InputsSetUp { recipe_id: input, .. } = r.ask(&Request::SetupInputs { variables: inputs.clone() }) else {
        panic!("no input recipe")
    };
    assert_eq!(input, 1);
    // A second client cannot write the same inputs.
    let mut other = Rtde::connect(&a);
    assert_eq!(
        other.ask(&Request::SetupInputs { variables: inputs }),
        Reply::InputsSetUp { recipe_id: 0, types: vec![RecipeType::InUse, RecipeType::InUse] }
    );
    let outputs = vec!["actual_digital_output_bits".to_string()];
    let Reply::OutputsSetUp { recipe_id: output, .. } =
        r.ask(&Request::SetupOutputs { frequency: 50.0, variables: outputs })
    else {
        panic!("no output recipe")
    };
    assert_eq!(output, 2);
    assert_eq!(r.ask(&Request::Start), Reply::Started { accepted: true });
    r.send(&Request::Data(DataPackage::from_values(input, &[Value::Uint8(0b100), Value::Uint8(0b100)])));
    let deadline = Instant::now() + WAIT;
    loop {
        if let Reply::Data(d) = r.next() {
            assert_eq!(d.recipe_id, output);
            if d.values(&[VarType::Uint64]).unwrap() == vec![Value::Uint64(0b100)] {
                break;
            }
        }
        assert!(Instant::now() < deadline, "the output never changed");
    }
    // A client's text message is accepted silently; garbage gets a text message back, the connection stays.
    r.send(&Request::Text(rtde::TextMessage {
        message: "hi".into(),
        source: "test".into(),
        level: rtde::TextLevel::Info,
    }));
    r.s.write_all(&[0, 3, b'X']).unwrap();
    let deadline = Instant::now() + WAIT;
    loop {
        if let Reply::Text(t) = r.next() {
            assert!(t.message.contains("unknown package type"), "{}", t.message);
            break;
        }
        assert!(Instant::now() < deadline);
    }
    assert!(matches!(r.ask_while_streaming(&Request::GetUrControlVersion), Reply::UrControlVersion(_)));
}

struct Primary {
    s: TcpStream,
    frames: FrameBuffer,
}

impl Primary {
    /// Connects and reads the greeting, so that the controller knows this client before the test goes on.
    fn connect(a: &ControllerAddress, port: u16) -> Primary {
        let mut p = Primary { s: connect(a, port), frames: FrameBuffer::new(1 << 17) };
        let greeting = p.try_next().unwrap();
        assert!(
            matches!(greeting, Package::RobotMessage(RobotMessage { body: MessageBody::Version { major: 5, .. }, .. })),
            "{greeting:?}"
        );
        p
    }

    fn try_next(&mut self) -> Result<Package, String> {
        loop {
            match self.frames.next_frame(primary::frame_len) {
                Ok(Some(f)) => return primary::decode(&f).map_err(|e: PrimaryError| e.to_string()),
                Ok(None) => {}
                Err(e) => return Err(e.to_string()),
            }
            let mut buf = [0u8; 4096];
            let n = self.s.read(&mut buf).map_err(|e| e.to_string())?;
            if n == 0 {
                return Err("closed".into());
            }
            self.frames.push(&buf[..n]).unwrap();
        }
    }

    /// The next robot message (skipping robot state).
    fn message(&mut self) -> RobotMessage {
        let deadline = Instant::now() + WAIT;
        loop {
            if let Package::RobotMessage(m) = self.try_next().unwrap() {
                return m;
            }
            assert!(Instant::now() < deadline, "no robot message");
        }
    }

    fn key(&mut self) -> (String, String) {
        let deadline = Instant::now() + WAIT;
        loop {
            assert!(Instant::now() < deadline, "no key message");
            if let MessageBody::Key { title, text, .. } = self.message().body {
                return (title, text);
            }
        }
    }
}

#[test]
fn the_primary_interface_greets_streams_state_and_tells_program_runs() {
    let sim = Sim::start(&[], 50.0, 5);
    let a = sim.address();
    let mut p = Primary::connect(&a, a.primary);
    let Package::RobotState(items) = p.try_next().unwrap() else { panic!("no robot state") };
    assert!(matches!(&items[0], StateItem::RobotMode(m) if m.power_on && !m.program_running));
    assert!(matches!(&items[1], StateItem::Cartesian(c) if (c.tcp_pose[2] - 0.4).abs() < 1e-12));
    // A program sent on the primary interface itself.
    p.s.write_all(&encode_program("def probe_1():\n  textmsg(\"hello\")\n  sleep(2)\nend")).unwrap();
    assert_eq!(p.key(), (primary::PROGRAM_STARTED.to_string(), "probe_1".to_string()));
    assert!(matches!(p.message().body, MessageBody::Text { text } if text == "hello"));
    assert_eq!(p.key(), (primary::PROGRAM_STOPPED.to_string(), "probe_1".to_string()));
    // One sent on the secondary interface is reported here too; a program that does not compile is a runtime
    // exception with its line and column.
    let _s = send_script(&a, a.secondary, "def probe_2():\n  sleep(0.1)\n  movej([0,0,0,0,0,0])\nend");
    let m = p.message();
    assert!(
        matches!(&m.body, MessageBody::RuntimeException { line: 3, column: 3, text } if text == "compile_error_name_not_found:movej:"),
        "{m:?}"
    );
    let rec = sim.wait_records(2);
    assert_eq!(rec[0].outcome, RunOutcome::Completed);
    assert!((rec[0].end - rec[0].start - 2.0).abs() < 1e-9, "a program that is not a skill runs at its own time");
    assert_eq!(rec[1].outcome, RunOutcome::RuntimeException);
    // The secondary interface streams state but no robot messages.
    let mut secondary = Primary::connect(&a, a.secondary);
    for _ in 0..3 {
        assert!(matches!(secondary.try_next().unwrap(), Package::RobotState(_)));
    }
}

struct Dashboard {
    w: TcpStream,
    r: BufReader<TcpStream>,
}

impl Dashboard {
    fn connect(a: &ControllerAddress) -> Dashboard {
        let s = connect(a, a.dashboard);
        let mut d = Dashboard { w: s.try_clone().unwrap(), r: BufReader::new(s) };
        assert_eq!(d.line(), dashboard::GREETING);
        d
    }

    fn line(&mut self) -> String {
        let mut l = String::new();
        self.r.read_line(&mut l).unwrap();
        l.trim_end().to_string()
    }

    fn say(&mut self, c: &Command) -> DashReply {
        self.w.write_all(c.to_line().as_bytes()).unwrap();
        let l = self.line();
        DashReply::parse(c, &l).unwrap()
    }

    fn text(&mut self, c: &Command) -> String {
        match self.say(c) {
            DashReply::Text(t) => t,
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn the_dashboard_pauses_resumes_and_stops_programs() {
    let sim = Sim::start(&[], 10.0, 5);
    let a = sim.address();
    let mut d = Dashboard::connect(&a);
    assert_eq!(d.say(&Command::RobotMode), DashReply::RobotMode(ur_proto::modes::RobotMode::Running));
    assert_eq!(d.say(&Command::SafetyStatus), DashReply::SafetyStatus(SafetyMode::Normal));
    assert_eq!(d.say(&Command::IsInRemoteControl), DashReply::RemoteControl(true));
    assert_eq!(d.say(&Command::Running), DashReply::Running(false));
    let _s = send_script(&a, a.secondary, "def probe_3():\n  sleep(1000)\nend");
    let deadline = Instant::now() + WAIT;
    while d.say(&Command::Running) != DashReply::Running(true) {
        assert!(Instant::now() < deadline);
    }
    assert_eq!(d.text(&Command::Pause), "Pausing program");
    assert_eq!(
        d.say(&Command::ProgramState),
        DashReply::ProgramState { state: dashboard::ProgramState::Paused, program: "probe_3".into() }
    );
    assert_eq!(d.text(&Command::Play), "Starting program");
    assert_eq!(d.text(&Command::Stop), "Stopped");
    assert_eq!(d.text(&Command::Unknown("frobnicate".into())), "could not understand: 'frobnicate'");
    let rec = sim.wait_records(1);
    assert_eq!(rec[0].outcome, RunOutcome::Stopped);
    assert_eq!(d.text(&Command::Quit), "Disconnected");
}

#[test]
fn a_protective_stop_is_told_everywhere_and_unlocked_from_the_dashboard() {
    let sim = Sim::start(&["protective-stop@skill=0,segment=1"], 20.0, 5);
    let a = sim.address();
    let mut p = Primary::connect(&a, a.primary);
    let mut d = Dashboard::connect(&a);
    let cell = cranfield().unwrap().cell;
    let _s = send_script(&a, a.secondary, &skill_program(&cell, PartId(0), "skill_0_9".into()).to_script());
    assert_eq!(p.key().0, primary::PROGRAM_STARTED);
    let mode = loop {
        if let MessageBody::SafetyMode { mode, .. } = p.message().body {
            break mode;
        }
    };
    assert_eq!(mode, SafetyMode::ProtectiveStop);
    let rec = sim.wait_records(1);
    assert_eq!(rec[0].outcome, RunOutcome::ProtectiveStop);
    assert_eq!(d.say(&Command::SafetyMode), DashReply::SafetyMode(SafetyMode::ProtectiveStop));
    // Programs are refused until the stop is cleared, and it is not cleared before 5 s of controller time.
    let deadline = Instant::now() + WAIT;
    loop {
        let reply = d.text(&Command::UnlockProtectiveStop);
        if reply == "Protective stop releasing" {
            break;
        }
        assert!(reply.starts_with("Cannot unlock protective stop until 5s"), "{reply}");
        assert!(Instant::now() < deadline);
        std::thread::sleep(Duration::from_millis(20));
    }
    let unlocked = sim.controller_time();
    assert!(unlocked - rec[0].end >= 5.0);
    assert_eq!(d.text(&Command::Stop), "Stopped");
    assert_eq!(p.key(), (primary::PROGRAM_STOPPED.to_string(), "skill_0_9".to_string()));
    assert_eq!(sim.records().len(), 1, "the stopped program was recorded once, when it stopped");
}

#[test]
fn a_connection_drop_closes_every_client_and_the_program_goes_on() {
    let sim = Sim::start(&["drop@skill=1"], 20.0, 5);
    let a = sim.address();
    let mut r = rtde_session(&a, 125.0);
    let mut p = Primary::connect(&a, a.primary);
    let cell = cranfield().unwrap().cell;
    let _s = send_script(&a, a.secondary, &skill_program(&cell, PartId(1), "skill_1_2".into()).to_script());
    let deadline = Instant::now() + WAIT;
    while r.try_next().is_ok() {
        assert!(Instant::now() < deadline, "the RTDE connection was never dropped");
    }
    while p.try_next().is_ok() {
        assert!(Instant::now() < deadline, "the primary connection was never dropped");
    }
    // The controller is still there: a new client sees the program finish.
    let rec = sim.wait_records(1);
    assert_eq!(rec[0].outcome, RunOutcome::Completed);
    let mut again = rtde_session(&a, 125.0);
    assert_eq!(next_sample(&mut again).runtime, RuntimeState::Stopped.code());
}

#[test]
fn local_mode_refuses_programs_with_c210() {
    let sim = Sim::start(&["local-mode"], 1.0, 5);
    let a = sim.address();
    let mut p = Primary::connect(&a, a.primary);
    let _s = send_script(&a, a.secondary, "def probe():\n  sleep(1)\nend");
    let code = loop {
        if let MessageBody::ErrorCode { code, .. } = p.message().body {
            break code;
        }
    };
    assert_eq!(code, 210);
    assert_eq!(sim.wait_records(1)[0].outcome, RunOutcome::Rejected);
    let mut d = Dashboard::connect(&a);
    assert_eq!(d.say(&Command::IsInRemoteControl), DashReply::RemoteControl(false));
}

#[test]
fn spoiled_packages_reach_the_client_as_decode_errors() {
    let sim = Sim::start(&["malformed-rtde@n=3", "truncated-primary@n=2", "malformed-primary@n=3,conn=2"], 1.0, 5);
    let a = sim.address();
    let mut r = rtde_session(&a, 250.0);
    let results: Vec<Result<Reply, String>> = (0..5).map(|_| r.try_next()).collect();
    let bad: Vec<usize> = results
        .iter()
        .enumerate()
        .filter(|(_, x)| match x {
            Ok(Reply::Data(d)) => d.values(&TYPES).is_err(),
            _ => true,
        })
        .map(|(i, _)| i)
        .collect();
    assert_eq!(bad, vec![2], "only the third data package is spoiled: {results:?}");
    // Truncated: the second primary package stops half-way and the connection closes.
    let mut p = Primary::connect(&a, a.primary);
    assert!(p.try_next().is_err());
    // Malformed, on the second primary connection: the third package does not decode, the stream goes on.
    let mut q = Primary::connect(&a, a.primary);
    assert!(q.try_next().is_ok());
    assert!(q.try_next().unwrap_err().contains("sub-package"));
    assert!(q.try_next().is_ok());
}

#[test]
fn faults_and_times_are_reproducible_from_flags_and_seed() {
    let run = || {
        let sim = Sim::start(&["protective-stop@skill=2"], 50.0, 5);
        let a = sim.address();
        let cell = cranfield().unwrap().cell;
        let _s = send_script(&a, a.secondary, &skill_program(&cell, PartId(2), "skill_2_1".into()).to_script());
        let rec = sim.wait_records(1);
        rec[0].end - rec[0].start
    };
    let (x, y) = (run(), run());
    assert!((x - y).abs() < 1e-9, "{x} vs {y}");
}
