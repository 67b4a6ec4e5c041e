//! One RTDE connection, as the controller sees it: protocol negotiation, recipes, start and pause, input data,
//! and the data packages it owes the client.
//!
//! Recipes are generic over the documented variables of [`ur_proto::rtde_variables`]: each name is resolved once,
//! at set-up, to where its value comes from; a name the controller does not know is answered `NOT_FOUND` and makes
//! the recipe invalid (recipe id 0, no data is ever sent for it), as is a frequency outside (0, 500] Hz or a name
//! list over [`rtde::MAX_NAMES_LEN`] bytes. An input another connection already writes is answered `IN_USE`.
//! Set-up while started is refused the same way. A client's text messages are accepted and ignored.
//!
//! Packages go out periodically at the recipe's frequency (in wall time, so that a fast time scale does not flood
//! the client; each is stamped with the controller clock) and once more for every program edge, stamped with the
//! edge's own controller time, whatever the time scale.

use std::collections::BTreeMap;

use crate::faults::{StreamFault, StreamFaultKind};
use crate::outgoing::Outgoing;
use crate::robot::{Snapshot, VirtualRobot};
use ur_proto::modes::{SafetyMode, robot_status, safety_status};
use ur_proto::rtde::{self, ControllerVersion, DataPackage, RecipeType, Reply, Request, TextLevel, TextMessage};
use ur_proto::rtde_variables::{self, Register, Side, Value, VarType};
use ur_proto::urscript::OutputBank;

/// The controller version reported (`v`): an e-Series on PolyScope 5.21.
pub const CONTROLLER_VERSION: ControllerVersion = ControllerVersion { major: 5, minor: 21, bugfix: 0, build: 0 };
/// The highest output frequency of an e-Series controller.
pub const MAX_FREQUENCY: f64 = 500.0;
/// Recipes one connection may set up.
pub const MAX_RECIPES: usize = 32;

/// Which connection writes which input variable.
#[derive(Debug, Default)]
pub struct InputOwners(BTreeMap<String, u64>);

impl InputOwners {
    fn holder(&self, name: &str) -> Option<u64> {
        self.0.get(name).copied()
    }

    /// Frees everything connection `conn` held.
    pub fn release(&mut self, conn: u64) {
        self.0.retain(|_, c| *c != conn);
    }
}

#[derive(Debug, Clone, Copy)]
enum Source {
    Timestamp,
    TcpPose,
    TcpSpeed,
    TcpOffset,
    RobotMode,
    SafetyMode,
    RuntimeState,
    RobotStatusBits,
    SafetyStatusBits,
    DigitalOutputBits,
    DigitalInputBits,
    SpeedScaling,
    TargetSpeedFraction,
    ExecutionTime,
    JointMode,
    JointTemperatures,
    Voltage,
    Payload,
    ScriptLine,
    InputRegister(Register),
    Zero(VarType),
}

fn source(name: &str, t: VarType) -> Source {
    if let Some((Side::Input, reg)) = rtde_variables::parse_register(name) {
        return Source::InputRegister(reg);
    }
    match name {
        "timestamp" => Source::Timestamp,
        "actual_TCP_pose" | "target_TCP_pose" => Source::TcpPose,
        "actual_TCP_speed" | "target_TCP_speed" => Source::TcpSpeed,
        "tcp_offset" => Source::TcpOffset,
        "robot_mode" => Source::RobotMode,
        "safety_mode" | "safety_status" => Source::SafetyMode,
        "runtime_state" => Source::RuntimeState,
        "robot_status_bits" => Source::RobotStatusBits,
        "safety_status_bits" => Source::SafetyStatusBits,
        "actual_digital_output_bits" => Source::DigitalOutputBits,
        "actual_digital_input_bits" => Source::DigitalInputBits,
        "speed_scaling" => Source::SpeedScaling,
        "target_speed_fraction" => Source::TargetSpeedFraction,
        "actual_execution_time" | "target_execution_time" => Source::ExecutionTime,
        "joint_mode" => Source::JointMode,
        "joint_temperatures" => Source::JointTemperatures,
        "actual_main_voltage" | "actual_robot_voltage" => Source::Voltage,
        "payload" => Source::Payload,
        "script_control_line" => Source::ScriptLine,
        _ => Source::Zero(t),
    }
}

fn safety_bits(mode: SafetyMode) -> u32 {
    use safety_status as s;
    match mode {
        SafetyMode::Normal => s::NORMAL_MODE,
        SafetyMode::Reduced => s::REDUCED_MODE,
        SafetyMode::ProtectiveStop => s::PROTECTIVE_STOPPED | s::STOPPED_DUE_TO_SAFETY,
        SafetyMode::Recovery => s::RECOVERY_MODE,
        SafetyMode::SafeguardStop | SafetyMode::AutomaticModeSafeguardStop => {
            s::SAFEGUARD_STOPPED | s::STOPPED_DUE_TO_SAFETY
        }
        SafetyMode::SystemEmergencyStop => {
            s::SYSTEM_EMERGENCY_STOPPED | s::EMERGENCY_STOPPED | s::STOPPED_DUE_TO_SAFETY
        }
        SafetyMode::RobotEmergencyStop => s::ROBOT_EMERGENCY_STOPPED | s::EMERGENCY_STOPPED | s::STOPPED_DUE_TO_SAFETY,
        SafetyMode::Violation => s::VIOLATION | s::STOPPED_DUE_TO_SAFETY,
        SafetyMode::Fault => s::FAULT | s::STOPPED_DUE_TO_SAFETY,
        _ => 0,
    }
}

fn value(src: Source, s: &Snapshot) -> Value {
    let powered = s.power_on();
    match src {
        Source::Timestamp => Value::Double(s.timestamp),
        Source::TcpPose => Value::Vector6d(s.tcp_pose),
        Source::TcpSpeed => Value::Vector6d(s.tcp_speed),
        Source::TcpOffset => Value::Vector6d(s.tcp_offset),
        Source::RobotMode => Value::Int32(i32::from(s.robot_mode.code())),
        Source::SafetyMode => Value::Int32(i32::from(s.safety_mode.code())),
        Source::RuntimeState => Value::Uint32(s.runtime_state.code()),
        Source::RobotStatusBits => Value::Uint32(
            if powered { robot_status::POWER_ON } else { 0 }
                | if s.program_running() { robot_status::PROGRAM_RUNNING } else { 0 },
        ),
        Source::SafetyStatusBits => Value::Uint32(safety_bits(s.safety_mode)),
        Source::DigitalOutputBits => Value::Uint64(s.outputs.bits()),
        Source::DigitalInputBits => Value::Uint64(s.inputs),
        Source::SpeedScaling => Value::Double(1.0),
        Source::TargetSpeedFraction => Value::Double(s.speed_slider),
        Source::ExecutionTime => Value::Double(0.3),
        Source::JointMode => Value::Vector6Int32([if powered { 253 } else { 239 }; 6]),
        Source::JointTemperatures => Value::Vector6d([25.0; 6]),
        Source::Voltage => Value::Double(if powered { 48.0 } else { 0.0 }),
        Source::Payload => Value::Double(s.payload),
        Source::ScriptLine => Value::Uint32(s.script_line),
        Source::InputRegister(reg) => {
            let r = &s.registers;
            match reg {
                Register::Int(n) => Value::Int32(r.int.get(n).copied().unwrap_or(0)),
                Register::Double(n) => Value::Double(r.double.get(n).copied().unwrap_or(0.0)),
                Register::Bit(n) => Value::Bool(n < 128 && r.bits >> n & 1 == 1),
                Register::BitsLow => Value::Uint32((r.bits & 0xffff_ffff) as u32),
                Register::BitsHigh => Value::Uint32((r.bits >> 32 & 0xffff_ffff) as u32),
            }
        }
        Source::Zero(t) => t.zero(),
    }
}

#[derive(Debug, Clone)]
struct OutputRecipe {
    id: u8,
    period: f64,
    next_due: f64,
    sources: Vec<Source>,
}

#[derive(Debug, Clone, Copy)]
enum Target {
    Mask(OutputBank),
    Values(OutputBank),
    SpeedSliderMask,
    SpeedSliderFraction,
    Register(Register),
    Ignored,
}

#[derive(Debug, Clone)]
struct InputRecipe {
    id: u8,
    types: Vec<VarType>,
    targets: Vec<Target>,
}

fn target(name: &str) -> Target {
    if let Some((_, reg)) = rtde_variables::parse_register(name) {
        return Target::Register(reg);
    }
    match name {
        "standard_digital_output_mask" => Target::Mask(OutputBank::Standard),
        "standard_digital_output" => Target::Values(OutputBank::Standard),
        "configurable_digital_output_mask" => Target::Mask(OutputBank::Configurable),
        "configurable_digital_output" => Target::Values(OutputBank::Configurable),
        "tool_digital_output_mask" => Target::Mask(OutputBank::Tool),
        "tool_digital_output" => Target::Values(OutputBank::Tool),
        "speed_slider_mask" => Target::SpeedSliderMask,
        "speed_slider_fraction" => Target::SpeedSliderFraction,
        _ => Target::Ignored,
    }
}

/// One RTDE connection's state.
#[derive(Debug)]
pub struct RtdeSession {
    conn: u64,
    started: bool,
    outputs: Vec<OutputRecipe>,
    inputs: Vec<InputRecipe>,
    next_id: u8,
    sent: u64,
    fault: Option<StreamFault>,
}

fn bytes(reply: &Reply) -> Outgoing {
    // Replies the session builds are bounded well below RTDE's 64 kB (recipes are checked at set-up).
    reply.encode().map_or(Outgoing::Close, Outgoing::Bytes)
}

fn text(message: String) -> Outgoing {
    let mut message = message;
    message.truncate(255);
    bytes(&Reply::Text(TextMessage { message, source: "controller-sim".into(), level: TextLevel::Error }))
}

impl RtdeSession {
    /// The session of connection `conn`, spoiling one of its packages if `fault` says so.
    pub fn new(conn: u64, fault: Option<StreamFault>) -> RtdeSession {
        RtdeSession { conn, started: false, outputs: Vec::new(), inputs: Vec::new(), next_id: 1, sent: 0, fault }
    }

    pub fn is_started(&self) -> bool {
        self.started
    }

    /// Answers one request; `wall` is the server's wall clock in seconds (for the output schedule).
    pub fn on_request(
        &mut self,
        request: Request,
        robot: &mut VirtualRobot,
        owners: &mut InputOwners,
        wall: f64,
    ) -> Vec<Outgoing> {
        match request {
            Request::RequestProtocolVersion { version } => {
                vec![bytes(&Reply::ProtocolVersion { accepted: version == rtde::PROTOCOL_VERSION })]
            }
            Request::GetUrControlVersion => vec![bytes(&Reply::UrControlVersion(CONTROLLER_VERSION))],
            Request::SetupOutputs { frequency, variables } => vec![self.setup_outputs(frequency, &variables)],
            Request::SetupInputs { variables } => vec![self.setup_inputs(&variables, owners)],
            Request::Start => {
                let accepted = !self.outputs.is_empty() || !self.inputs.is_empty();
                self.started = accepted;
                for r in &mut self.outputs {
                    r.next_due = wall;
                }
                vec![bytes(&Reply::Started { accepted })]
            }
            Request::Pause => {
                self.started = false;
                vec![bytes(&Reply::Paused { accepted: true })]
            }
            Request::Data(d) => self.input(&d, robot),
            Request::Text(_) => Vec::new(),
        }
    }

    fn fresh_id(&mut self) -> Option<u8> {
        if self.outputs.len() + self.inputs.len() >= MAX_RECIPES {
            return None;
        }
        let id = self.next_id;
        self.next_id = self.next_id.checked_add(1)?;
        Some(id)
    }

    fn setup_outputs(&mut self, frequency: f64, variables: &[String]) -> Outgoing {
        let types: Vec<RecipeType> = variables
            .iter()
            .map(|n| rtde_variables::lookup(Side::Output, n).map_or(RecipeType::NotFound, RecipeType::Known))
            .collect();
        let size: usize = types.iter().map(|t| if let RecipeType::Known(t) = t { t.size() } else { 0 }).sum();
        let valid = !self.started
            && !variables.is_empty()
            && types.iter().all(|t| matches!(t, RecipeType::Known(_)))
            && frequency.is_finite()
            && frequency > 0.0
            && frequency <= MAX_FREQUENCY
            && variables.join(",").len() <= rtde::MAX_NAMES_LEN
            && size + 1 + rtde::HEADER_LEN <= rtde::MAX_PACKAGE_LEN;
        let id = if valid { self.fresh_id() } else { None };
        if let Some(id) = id {
            let sources = variables.iter().zip(&types).filter_map(|(n, t)| match t {
                RecipeType::Known(t) => Some(source(n, *t)),
                _ => None,
            });
            self.outputs.push(OutputRecipe { id, period: 1.0 / frequency, next_due: 0.0, sources: sources.collect() });
        }
        bytes(&Reply::OutputsSetUp { recipe_id: id.unwrap_or(0), types })
    }

    fn setup_inputs(&mut self, variables: &[String], owners: &mut InputOwners) -> Outgoing {
        let types: Vec<RecipeType> = variables
            .iter()
            .map(|n| match rtde_variables::lookup(Side::Input, n) {
                None => RecipeType::NotFound,
                Some(_) if owners.holder(n).is_some_and(|c| c != self.conn) => RecipeType::InUse,
                Some(t) => RecipeType::Known(t),
            })
            .collect();
        let known: Vec<VarType> =
            types.iter().filter_map(|t| if let RecipeType::Known(t) = t { Some(*t) } else { None }).collect();
        let valid = !self.started
            && !variables.is_empty()
            && known.len() == types.len()
            && variables.join(",").len() <= rtde::MAX_NAMES_LEN;
        let id = if valid { self.fresh_id() } else { None };
        if let Some(id) = id {
            for n in variables {
                owners.0.insert(n.clone(), self.conn);
            }
            self.inputs.push(InputRecipe { id, types: known, targets: variables.iter().map(|n| target(n)).collect() });
        }
        bytes(&Reply::InputsSetUp { recipe_id: id.unwrap_or(0), types })
    }

    fn input(&mut self, d: &DataPackage, robot: &mut VirtualRobot) -> Vec<Outgoing> {
        let Some(recipe) = self.inputs.iter().find(|r| r.id == d.recipe_id) else {
            return vec![text(format!("data package for unknown input recipe {}", d.recipe_id))];
        };
        let values = match d.values(&recipe.types) {
            Ok(v) => v,
            Err(e) => return vec![text(format!("input recipe {}: {e}", d.recipe_id))],
        };
        let mut masks = [0xffu8; 3];
        let mut slider_mask = 0u32;
        let bank_index = |b: OutputBank| match b {
            OutputBank::Standard => 0,
            OutputBank::Configurable => 1,
            OutputBank::Tool => 2,
        };
        for (t, v) in recipe.targets.iter().zip(&values) {
            match (t, v) {
                (Target::Mask(b), Value::Uint8(m)) => masks[bank_index(*b)] = *m,
                (Target::SpeedSliderMask, Value::Uint32(m)) => slider_mask = *m,
                _ => {}
            }
        }
        for (t, v) in recipe.targets.iter().zip(values) {
            match (t, v) {
                (Target::Values(b), Value::Uint8(x)) => robot.set_outputs(*b, masks[bank_index(*b)], x),
                (Target::SpeedSliderFraction, Value::Double(f)) if slider_mask & 1 == 1 => robot.set_speed_slider(f),
                (Target::Register(reg), v) => {
                    let r = robot.registers_mut();
                    match (reg, v) {
                        (Register::Int(n), Value::Int32(x)) if *n < 48 => r.int[*n] = x,
                        (Register::Double(n), Value::Double(x)) if *n < 48 => r.double[*n] = x,
                        (Register::Bit(n), Value::Bool(x)) if *n < 128 => {
                            r.bits = (r.bits & !(1u128 << n)) | (u128::from(x) << n);
                        }
                        (Register::BitsLow, Value::Uint32(x)) => r.bits = (r.bits & !0xffff_ffff) | u128::from(x),
                        (Register::BitsHigh, Value::Uint32(x)) => {
                            r.bits = (r.bits & !(0xffff_ffffu128 << 32)) | u128::from(x) << 32;
                        }
                        _ => {}
                    }
                }
                _ => {}
            }
        }
        Vec::new()
    }

    fn package(&mut self, recipe: usize, snapshot: &Snapshot) -> Outgoing {
        let Some(r) = self.outputs.get(recipe) else { return Outgoing::Bytes(Vec::new()) };
        let values: Vec<Value> = r.sources.iter().map(|s| value(*s, snapshot)).collect();
        let package = DataPackage::from_values(r.id, &values);
        let Ok(mut bytes) = Reply::Data(package).encode() else { return Outgoing::Close };
        self.sent += 1;
        match self.fault {
            Some(f) if f.n == self.sent => match f.kind {
                StreamFaultKind::Malformed => {
                    // One byte short of the recipe, the header still consistent with the frame.
                    bytes.pop();
                    let size = u16::try_from(bytes.len()).unwrap_or(u16::MAX).to_be_bytes();
                    bytes[..2].copy_from_slice(&size);
                    Outgoing::Bytes(bytes)
                }
                StreamFaultKind::Truncated => {
                    bytes.truncate(bytes.len() / 2);
                    Outgoing::BytesThenClose(bytes)
                }
            },
            _ => Outgoing::Bytes(bytes),
        }
    }

    /// The periodic packages due at wall time `wall`.
    pub fn due(&mut self, wall: f64, snapshot: &Snapshot) -> Vec<Outgoing> {
        if !self.started {
            return Vec::new();
        }
        let mut out = Vec::new();
        for i in 0..self.outputs.len() {
            let r = &mut self.outputs[i];
            if r.next_due > wall {
                continue;
            }
            // At most one package per recipe per call: a late server does not burst.
            r.next_due = if r.next_due + r.period < wall { wall + r.period } else { r.next_due + r.period };
            out.push(self.package(i, snapshot));
        }
        out
    }

    /// One package per output recipe for a program edge, with the robot as it was at the edge.
    pub fn edge(&mut self, snapshot: &Snapshot) -> Vec<Outgoing> {
        if !self.started {
            return Vec::new();
        }
        (0..self.outputs.len()).map(|i| self.package(i, snapshot)).collect()
    }

    /// The earliest wall time a periodic package is due.
    pub fn next_due(&self) -> Option<f64> {
        self.started.then(|| self.outputs.iter().map(|r| r.next_due).fold(f64::INFINITY, f64::min))
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::robot::RobotConfig;
    use ipc_types::cell::builtin::cranfield;
    use ur_proto::rtde::decode_reply;

    fn robot() -> VirtualRobot {
        VirtualRobot::new(&RobotConfig {
            cell: Arc::new(cranfield().unwrap().cell),
            seed: 1,
            noise_seed: None,
            noise_sigma: 0.0,
            faults: Vec::new(),
            arrivals: Default::default(),
        })
    }

    fn reply(o: &Outgoing) -> Reply {
        let Outgoing::Bytes(b) = o else { panic!("not bytes: {o:?}") };
        decode_reply(b).unwrap()
    }

    fn names(ns: &[&str]) -> Vec<String> {
        ns.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_recipe_of_documented_variables_gets_an_id_and_its_types() {
        let (mut r, mut owners, mut s) = (robot(), InputOwners::default(), RtdeSession::new(1, None));
        let out = s.on_request(
            Request::SetupOutputs {
                frequency: 500.0,
                variables: names(&["timestamp", "actual_TCP_pose", "runtime_state"]),
            },
            &mut r,
            &mut owners,
            0.0,
        );
        assert_eq!(
            reply(&out[0]),
            Reply::OutputsSetUp {
                recipe_id: 1,
                types: vec![
                    RecipeType::Known(VarType::Double),
                    RecipeType::Known(VarType::Vector6d),
                    RecipeType::Known(VarType::Uint32)
                ]
            }
        );
        let out = s.on_request(Request::Start, &mut r, &mut owners, 0.0);
        assert_eq!(reply(&out[0]), Reply::Started { accepted: true });
        let snap = r.snapshot();
        let pkgs = s.due(0.0, &snap);
        let Reply::Data(d) = reply(&pkgs[0]) else { panic!("no data") };
        let v = d.values(&[VarType::Double, VarType::Vector6d, VarType::Uint32]).unwrap();
        assert_eq!(v[0], Value::Double(0.0));
        assert_eq!(v[1], Value::Vector6d(snap.tcp_pose));
        assert_eq!(v[2], Value::Uint32(1));
        // Not due again until a period later.
        assert!(s.due(0.001, &snap).is_empty());
        assert_eq!(s.due(0.002, &snap).len(), 1);
    }

    #[test]
    fn unknown_names_are_not_found_and_invalidate_the_recipe() {
        let (mut r, mut owners, mut s) = (robot(), InputOwners::default(), RtdeSession::new(1, None));
        let out = s.on_request(
            Request::SetupOutputs { frequency: 125.0, variables: names(&["timestamp", "warp_drive"]) },
            &mut r,
            &mut owners,
            0.0,
        );
        assert_eq!(
            reply(&out[0]),
            Reply::OutputsSetUp { recipe_id: 0, types: vec![RecipeType::Known(VarType::Double), RecipeType::NotFound] }
        );
        let out = s.on_request(
            Request::SetupOutputs { frequency: 900.0, variables: names(&["timestamp"]) },
            &mut r,
            &mut owners,
            0.0,
        );
        assert!(matches!(reply(&out[0]), Reply::OutputsSetUp { recipe_id: 0, .. }));
        assert_eq!(
            reply(&s.on_request(Request::Start, &mut r, &mut owners, 0.0)[0]),
            Reply::Started { accepted: false }
        );
    }

    #[test]
    fn inputs_write_the_robot_and_are_held_by_one_connection() {
        let (mut r, mut owners) = (robot(), InputOwners::default());
        let mut a = RtdeSession::new(1, None);
        let mut b = RtdeSession::new(2, None);
        let vars = names(&["standard_digital_output_mask", "standard_digital_output", "input_int_register_24"]);
        let out = a.on_request(Request::SetupInputs { variables: vars.clone() }, &mut r, &mut owners, 0.0);
        assert!(matches!(reply(&out[0]), Reply::InputsSetUp { recipe_id: 1, .. }));
        let out = b.on_request(Request::SetupInputs { variables: vars[..1].to_vec() }, &mut r, &mut owners, 0.0);
        assert_eq!(reply(&out[0]), Reply::InputsSetUp { recipe_id: 0, types: vec![RecipeType::InUse] });
        let data =
            DataPackage::from_values(1, &[Value::Uint8(0b0000_0011), Value::Uint8(0b0000_0001), Value::Int32(-7)]);
        assert!(a.on_request(Request::Data(data), &mut r, &mut owners, 0.0).is_empty());
        let snap = r.snapshot();
        assert_eq!(snap.outputs.standard, 0b01);
        assert_eq!(snap.registers.int[24], -7);
        let bad = DataPackage { recipe_id: 9, fields: vec![] };
        assert!(matches!(reply(&a.on_request(Request::Data(bad), &mut r, &mut owners, 0.0)[0]), Reply::Text(_)));
        owners.release(1);
        let out = b.on_request(Request::SetupInputs { variables: vars[..1].to_vec() }, &mut r, &mut owners, 0.0);
        assert!(matches!(reply(&out[0]), Reply::InputsSetUp { recipe_id: 1, .. }));
    }

    #[test]
    fn stream_faults_spoil_the_nth_package() {
        let (mut r, mut owners) = (robot(), InputOwners::default());
        let fault = StreamFault {
            kind: StreamFaultKind::Malformed,
            interface: crate::faults::Interface::Rtde,
            n: 2,
            connection: 1,
        };
        let mut s = RtdeSession::new(1, Some(fault));
        s.on_request(
            Request::SetupOutputs { frequency: 10.0, variables: names(&["timestamp"]) },
            &mut r,
            &mut owners,
            0.0,
        );
        s.on_request(Request::Start, &mut r, &mut owners, 0.0);
        let snap = r.snapshot();
        let first = s.edge(&snap);
        let Reply::Data(d) = reply(&first[0]) else { panic!("no data") };
        assert!(d.values(&[VarType::Double]).is_ok());
        let second = s.edge(&snap);
        let Reply::Data(d) = reply(&second[0]) else { panic!("no data") };
        assert!(d.values(&[VarType::Double]).is_err(), "one byte short of its recipe");
        let truncated = StreamFault { kind: StreamFaultKind::Truncated, n: 1, ..fault };
        let mut t = RtdeSession::new(1, Some(truncated));
        t.on_request(
            Request::SetupOutputs { frequency: 10.0, variables: names(&["timestamp"]) },
            &mut r,
            &mut owners,
            0.0,
        );
        t.on_request(Request::Start, &mut r, &mut owners, 0.0);
        assert!(matches!(&t.edge(&snap)[0], Outgoing::BytesThenClose(b) if b.len() == 6));
    }
}
