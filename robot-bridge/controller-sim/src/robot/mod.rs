//! The virtual robot: a sans-IO controller that runs URScript programs on a virtual clock.
//!
//! The caller owns time: [`VirtualRobot::advance_to`] moves the controller clock forward and runs the program up
//! to that instant; every change the outside world should hear of (a program's start and stop edges, pauses, runtime
//! exceptions, safety modes, error codes, connection drops, the run record of each program) comes out of
//! [`VirtualRobot::drain_events`] stamped with the exact controller time at which it happened and a
//! [`Snapshot`] of the robot at that instant, however coarsely the caller advances the clock. The interfaces
//! (RTDE, primary, Dashboard) read the robot through [`VirtualRobot::snapshot`] and act on it through the methods
//! below; nothing here knows about sockets or wall time.
//!
//! A program is a list of steps: `movel` moves the tool in a straight line (translation under the trapezoidal
//! profile, rotation by slerp with the same fraction), `sleep` waits, the rest take no time. A paused program
//! keeps its place in time: resumed, it goes on where it stopped.

use std::sync::Arc;

use ipc_types::PartId;
use ipc_types::cell::{Cell, Pose};
use ipc_types::trajectory::Trapezoid;
use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};

use crate::faults::{Fault, FaultPlan, ProgramFaultKind};
use crate::kits::{Arrivals, Kits};
use crate::pacing::Pacing;
use crate::run_log::{RunOutcome, RunRecord};
use ur_proto::modes::{RobotMode, RuntimeState, SafetyMode};
use ur_proto::primary::ReportLevel;
use ur_proto::secondary::Chunk;
use ur_proto::skill_program::{from_ur_pose, skill_of, ur_pose};
use ur_proto::urscript::{self, Instruction, ProgramKind, UrPose};

mod controls;
mod program;
mod shown;

use program::{Armed, RunState, Running, Step, StepKind, profile_moves};

pub use shown::{Event, EventKind, Outputs, Registers, Snapshot};

/// The controller time after a protective stop before it may be unlocked (PolyScope refuses earlier).
pub const PROTECTIVE_STOP_HOLD: f64 = 5.0;

/// Error codes the simulator reports on the primary interface (the text says what happened).
pub mod codes {
    /// A program sent while the robot is in local control: the interface does not accept programs
    /// (docs/ur-protocols.md, "Primary and secondary client packages").
    pub const LOCAL_CONTROL: i32 = 210;
    /// A protective stop.
    pub const PROTECTIVE_STOP: i32 = 153;
    /// An emergency stop.
    pub const EMERGENCY_STOP: i32 = 150;
    /// A program sent while the robot cannot move (not RUNNING, or stopped for safety).
    pub const NOT_READY: i32 = 1000;
}

/// Separates the stream of fault positions from the other draws of the seed.
const FAULT_STREAM: u64 = 0x6661_756c_7400_0001;

#[derive(Debug, Clone)]
pub struct RobotConfig {
    pub cell: Arc<Cell>,
    /// The controller's seed: its hidden timing parameters, noise_seed: None, its noise, where faults strike.
    pub seed: u64,
    /// Seeds the timing noise on its own; None derives it from `seed`.
    pub noise_seed: Option<u64>,
    pub noise_sigma: f64,
    pub faults: Vec<Fault>,
    /// When parts with a `present_input` reach their kits.
    pub arrivals: Arrivals,
}

/// A Dashboard action the robot refused, with the reply a controller gives.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused(pub String);

#[derive(Debug)]
pub struct VirtualRobot {
    now: f64,
    pacing: Pacing,
    faults: FaultPlan,
    fault_rng: ChaCha8Rng,
    mode: RobotMode,
    safety: SafetyMode,
    protective_stop_at: Option<f64>,
    pose: Pose,
    tcp_offset: UrPose,
    payload: f64,
    outputs: Outputs,
    kits: Kits,
    speed_slider: f64,
    registers: Registers,
    program: Option<Running>,
    programs_received: u64,
    last_completed_skill: Option<PartId>,
    last_program: Option<String>,
    loaded: Option<String>,
    events: Vec<Event>,
    /// What injected clock faults did to the clock the interfaces report: stepped back by this much, or stood
    /// still at this reading.
    clock_offset: f64,
    clock_frozen: Option<f64>,
}

impl VirtualRobot {
    /// The controller clock as the interfaces report it at true controller time `t`.
    fn reported(&self, t: f64) -> f64 {
        self.clock_frozen.unwrap_or(t - self.clock_offset)
    }

    /// A robot at home, powered, brakes released, in normal safety mode, at controller time 0.
    pub fn new(config: &RobotConfig) -> VirtualRobot {
        let pacing = Pacing::new(&config.cell, config.seed, config.noise_seed, config.noise_sigma);
        let faults = FaultPlan::new(&config.faults);
        VirtualRobot {
            clock_offset: 0.0,
            clock_frozen: None,
            now: 0.0,
            pose: pacing.home(),
            pacing,
            faults,
            fault_rng: ChaCha8Rng::seed_from_u64(config.seed ^ FAULT_STREAM),
            mode: RobotMode::Running,
            safety: SafetyMode::Normal,
            protective_stop_at: None,
            tcp_offset: [0.0; 6],
            payload: 0.0,
            outputs: Outputs::default(),
            kits: Kits::new(&config.cell, config.arrivals),
            speed_slider: 1.0,
            registers: Registers::default(),
            program: None,
            programs_received: 0,
            last_completed_skill: None,
            last_program: None,
            loaded: None,
            events: Vec::new(),
        }
    }

    pub fn now(&self) -> f64 {
        self.now
    }

    pub fn is_remote(&self) -> bool {
        !self.faults.local_mode
    }

    pub fn robot_mode(&self) -> RobotMode {
        self.mode
    }

    pub fn safety_mode(&self) -> SafetyMode {
        self.safety
    }

    pub fn faults(&self) -> &FaultPlan {
        &self.faults
    }

    pub fn pacing(&self) -> &Pacing {
        &self.pacing
    }

    pub fn kits(&self) -> &Kits {
        &self.kits
    }

    /// Everything that happened since the last call, in order.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    fn runtime_state(&self) -> RuntimeState {
        match self.program.as_ref().map(|r| r.state) {
            None => RuntimeState::Stopped,
            Some(RunState::Paused { .. }) => RuntimeState::Paused,
            Some(RunState::Playing | RunState::Hanging) => RuntimeState::Playing,
        }
    }

    fn live_pose(&self, t: f64) -> Pose {
        match &self.program {
            Some(run) if run.state == RunState::Playing => run.pose_at(t - run.step_start).unwrap_or(self.pose),
            _ => self.pose,
        }
    }

    /// The robot now.
    pub fn snapshot(&self) -> Snapshot {
        let t = self.now;
        let pose = self.live_pose(t);
        // The tool's velocity, by a central difference over a millisecond of controller time.
        let h = 5e-4;
        let (a, b) = (self.live_pose((t - h).max(0.0)), self.live_pose(t + h));
        let dt = t + h - (t - h).max(0.0);
        let v = (b.translation.vector - a.translation.vector) / dt;
        let w = (b.rotation * a.rotation.inverse()).scaled_axis() / dt;
        Snapshot {
            timestamp: self.reported(t),
            tcp_pose: ur_pose(&pose),
            tcp_speed: [v.x, v.y, v.z, w.x, w.y, w.z],
            tcp_offset: self.tcp_offset,
            robot_mode: self.mode,
            safety_mode: self.safety,
            runtime_state: self.runtime_state(),
            outputs: self.outputs,
            inputs: self.kits.inputs(t),
            speed_slider: self.speed_slider,
            payload: self.payload,
            script_line: self.program.as_ref().and_then(|r| r.steps.get(r.pc)).map_or(0, |s| s.line),
            registers: self.registers,
        }
    }

    fn emit(&mut self, kind: EventKind) {
        let snapshot = self.snapshot();
        self.events.push(Event { at: self.now, kind, snapshot });
    }

    fn record(&mut self, run: &Running, end: f64, outcome: RunOutcome, detail: Option<String>) {
        self.emit(EventKind::Record(RunRecord {
            program: run.index,
            name: run.name.clone(),
            skill: run.skill.map(|k| k.0),
            start: run.start,
            end,
            outcome,
            detail,
        }));
    }

    /// Moves the controller clock to `t` (never backwards), running the program up to it.
    pub fn advance_to(&mut self, t: f64) {
        let t = t.max(self.now);
        while let Some(run) = &self.program {
            if run.state != RunState::Playing {
                break;
            }
            let Some(step) = run.steps.get(run.pc) else {
                if run.never_ends {
                    if let Some(run) = &mut self.program {
                        run.state = RunState::Hanging;
                    }
                    break;
                }
                let end = run.step_start;
                self.now = end;
                self.finish(RunOutcome::Completed, None);
                continue;
            };
            let duration = run.duration(step);
            let end = run.step_start + duration;
            let strike = run
                .armed
                .iter()
                .enumerate()
                .filter(|(_, a)| a.step.is_none_or(|s| s == run.pc))
                .map(|(i, a)| (i, run.step_start + a.fraction * duration))
                .find(|(_, at)| *at <= t);
            if let Some((i, at)) = strike {
                self.now = at;
                self.pose = self.live_pose(at);
                if let Some(run) = &mut self.program {
                    let armed = run.armed.remove(i);
                    self.strike(armed.kind, armed.by_s);
                }
                continue;
            }
            if end > t {
                break;
            }
            self.now = end;
            self.complete_step();
        }
        self.now = t;
    }

    fn complete_step(&mut self) {
        let Some(run) = &mut self.program else { return };
        let Some(step) = run.steps.get(run.pc).cloned() else { return };
        let end = self.now;
        run.pc += 1;
        run.step_start = end;
        match step.kind {
            StepKind::Move { target, .. } => {
                self.pose = target;
                run.from = target;
            }
            StepKind::Wait { .. } => {}
            StepKind::Set { bank, pin, value } => {
                let byte = self.outputs.bank(bank);
                if value {
                    *byte |= 1 << pin;
                } else {
                    *byte &= !(1 << pin);
                }
            }
            StepKind::Tcp { pose } => self.tcp_offset = pose,
            StepKind::Payload { mass } => self.payload = mass,
            StepKind::Text { text } => self.emit(EventKind::Text { text }),
        }
    }

    /// Ends the running program now.
    fn finish(&mut self, outcome: RunOutcome, detail: Option<String>) {
        let Some(run) = self.program.take() else { return };
        if outcome == RunOutcome::Completed {
            self.last_completed_skill = run.skill;
            match run.skill {
                Some(k) => self.kits.picked(k),
                None if run.name.starts_with("home_") => self.kits.new_cycle(self.now),
                None => {}
            }
        }
        self.emit(EventKind::ProgramStopped { name: run.name.clone() });
        if !run.recorded {
            self.record(&run, self.now, outcome, detail);
        }
    }

    fn strike(&mut self, kind: ProgramFaultKind, by_s: f64) {
        let Some(run) = &self.program else { return };
        let name = run.name.clone();
        let (line, column) = run.steps.get(run.pc).map_or((0, 0), |s| (s.line, s.column));
        match kind {
            ProgramFaultKind::ProtectiveStop => {
                let elapsed = self.now - run.step_start;
                self.safety = SafetyMode::ProtectiveStop;
                self.protective_stop_at = Some(self.now);
                if let Some(run) = &mut self.program {
                    run.state = RunState::Paused { elapsed };
                }
                self.emit(EventKind::SafetyMode {
                    mode: SafetyMode::ProtectiveStop,
                    code: codes::PROTECTIVE_STOP,
                    argument: 0,
                });
                self.emit(EventKind::ErrorCode {
                    code: codes::PROTECTIVE_STOP,
                    argument: 0,
                    level: ReportLevel::Warning,
                    text: "Protective stop: injected by controller-sim --fault protective-stop".into(),
                });
                self.emit(EventKind::ProgramPaused { name });
                if let Some(run) = self.program.take() {
                    self.record(&run, self.now, RunOutcome::ProtectiveStop, None);
                    self.program = Some(Running { recorded: true, ..run });
                }
            }
            ProgramFaultKind::EmergencyStop => {
                self.safety = SafetyMode::RobotEmergencyStop;
                self.mode = RobotMode::PowerOff;
                self.emit(EventKind::SafetyMode {
                    mode: SafetyMode::RobotEmergencyStop,
                    code: codes::EMERGENCY_STOP,
                    argument: 0,
                });
                self.emit(EventKind::ErrorCode {
                    code: codes::EMERGENCY_STOP,
                    argument: 0,
                    level: ReportLevel::Fault,
                    text: "Emergency stop: injected by controller-sim --fault estop".into(),
                });
                self.finish(RunOutcome::EmergencyStop, None);
            }
            ProgramFaultKind::RuntimeException => {
                let text = "runtime_error:injected by controller-sim --fault runtime-exception:".to_string();
                self.emit(EventKind::RuntimeException { line, column, text: text.clone() });
                self.finish(RunOutcome::RuntimeException, Some(text));
            }
            ProgramFaultKind::Drop => self.emit(EventKind::DropConnections),
            ProgramFaultKind::NeverEnds => {}
            // Only the clock the interfaces report changes: what the program does, and when, does not.
            ProgramFaultKind::ClockBack => self.clock_offset += by_s,
            ProgramFaultKind::ClockFreeze => self.clock_frozen = Some(self.reported(self.now)),
        }
    }

    fn refuse(&mut self, index: u64, name: String, outcome: RunOutcome, detail: String) {
        let skill = skill_of(&name).map(|k| k.0);
        let now = self.now;
        self.emit(EventKind::Record(RunRecord {
            program: index,
            name,
            skill,
            start: now,
            end: now,
            outcome,
            detail: Some(detail),
        }));
    }

    /// Receives one unit of URScript (from the primary or secondary interface) at the current controller time.
    pub fn submit(&mut self, chunk: Chunk) {
        let index = self.programs_received;
        self.programs_received += 1;
        let text = match chunk {
            Chunk::Program(t) => t,
            Chunk::Statement(s) => s,
        };
        let header_name = text.lines().next().and_then(|l| {
            let l = l.trim().strip_prefix("def ").or_else(|| l.trim().strip_prefix("sec "))?;
            l.split('(').next().map(|n| n.trim().to_string())
        });
        if !self.is_remote() {
            let text = "URScript refused: the robot is in local control mode".to_string();
            self.emit(EventKind::ErrorCode {
                code: codes::LOCAL_CONTROL,
                argument: 0,
                level: ReportLevel::Violation,
                text: text.clone(),
            });
            self.refuse(index, header_name.unwrap_or_default(), RunOutcome::Rejected, text);
            return;
        }
        let program = match urscript::parse(&text) {
            Ok(p) => p,
            Err(e) => {
                let text = e.controller_text();
                self.emit(EventKind::RuntimeException { line: e.line, column: e.column, text: text.clone() });
                self.refuse(index, header_name.unwrap_or_default(), RunOutcome::RuntimeException, text);
                return;
            }
        };
        if program.kind == ProgramKind::Sec {
            self.run_secondary(index, program);
            return;
        }
        if self.mode != RobotMode::Running || !self.safety.allows_motion() {
            let text = format!(
                "Cannot start program {}: robot mode {}, safety mode {}",
                program.name,
                self.mode.name(),
                self.safety.name()
            );
            self.emit(EventKind::ErrorCode {
                code: codes::NOT_READY,
                argument: 0,
                level: ReportLevel::Violation,
                text: text.clone(),
            });
            self.refuse(index, program.name, RunOutcome::Rejected, text);
            return;
        }
        if self.program.is_some() {
            // The new program starts where the old one leaves the tool.
            self.pose = self.live_pose(self.now);
            self.finish(RunOutcome::Interrupted, None);
        }
        let skill = skill_of(&program.name);
        let previous = self.pacing.previous(&self.pose, self.last_completed_skill);
        let stretch = self.pacing.stretch(skill, previous);
        let mut steps: Vec<Step> = program
            .statements
            .iter()
            .map(|s| Step { kind: self.step_of(&s.instruction), line: s.line, column: s.column })
            .collect();
        profile_moves(&mut steps, self.pose);
        let mut run = Running {
            index,
            name: program.name.clone(),
            skill,
            start: self.now,
            stretch,
            pc: 0,
            step_start: self.now,
            from: self.pose,
            state: RunState::Playing,
            armed: Vec::new(),
            never_ends: false,
            recorded: false,
            steps,
        };
        let moves: Vec<usize> = run
            .steps
            .iter()
            .enumerate()
            .filter(|(_, s)| matches!(s.kind, StepKind::Move { .. }))
            .map(|(i, _)| i)
            .collect();
        for f in self.faults.take_for_program(index, skill.map(|k| k.0)) {
            if f.kind == ProgramFaultKind::NeverEnds {
                run.never_ends = true;
                continue;
            }
            // A segment past the program's last move strikes in the last move.
            let step = moves.get(f.segment.min(moves.len().saturating_sub(1))).copied();
            let fraction = f.at.unwrap_or_else(|| 0.25 + 0.5 * unit(&mut self.fault_rng));
            run.armed.push(Armed { kind: f.kind, by_s: f.by_s, step, fraction });
        }
        self.last_program = Some(program.name.clone());
        self.program = Some(run);
        self.emit(EventKind::ProgramStarted { name: program.name });
        self.advance_to(self.now);
    }

    /// One statement as a step; a move's profile is set by [`profile_moves`] once its start is known. Speeds and
    /// accelerations are clamped to the robot's limits, as the timing model clamps them.
    fn step_of(&self, instruction: &Instruction) -> StepKind {
        match instruction {
            Instruction::MoveL { pose, a, v, t, .. } => {
                let (speed, acceleration) =
                    (v.min(self.pacing.max_tool_speed), a.min(self.pacing.max_tool_acceleration));
                StepKind::Move {
                    target: from_ur_pose(pose),
                    speed,
                    acceleration,
                    fixed_time: *t,
                    profile: Trapezoid::new(0.0, speed, acceleration),
                }
            }
            Instruction::Sleep { seconds } => StepKind::Wait { seconds: *seconds },
            Instruction::SetDigitalOut { bank, pin, value } => StepKind::Set { bank: *bank, pin: *pin, value: *value },
            Instruction::SetTcp { pose } => StepKind::Tcp { pose: *pose },
            Instruction::SetPayload { mass } => StepKind::Payload { mass: *mass },
            Instruction::TextMsg { text } => StepKind::Text { text: text.clone() },
        }
    }

    /// A `sec` program: its output writes happen at once; motion or waiting is refused (secondary programs may
    /// not move the robot).
    fn run_secondary(&mut self, index: u64, program: urscript::Program) {
        if let Some(s) = program
            .statements
            .iter()
            .find(|s| matches!(s.instruction, Instruction::MoveL { .. } | Instruction::Sleep { .. }))
        {
            let text = "compile_error_unsupported:sec:a secondary program may not move or sleep:".to_string();
            self.emit(EventKind::RuntimeException { line: s.line, column: s.column, text: text.clone() });
            self.refuse(index, program.name, RunOutcome::RuntimeException, text);
            return;
        }
        for s in &program.statements {
            match &s.instruction {
                Instruction::SetDigitalOut { bank, pin, value } => {
                    let byte = self.outputs.bank(*bank);
                    if *value {
                        *byte |= 1 << pin;
                    } else {
                        *byte &= !(1 << pin);
                    }
                }
                Instruction::TextMsg { text } => self.emit(EventKind::Text { text: text.clone() }),
                _ => {}
            }
        }
    }

    /// Script bytes that could not be framed into a program (too long, not UTF-8): reported as a runtime
    /// exception, as a controller reports a script it cannot read.
    pub fn garbled(&mut self, reason: &str) {
        self.emit(EventKind::RuntimeException {
            line: 0,
            column: 0,
            text: format!("syntax_error_on_line:0:{reason}:"),
        });
    }

    // Dashboard actions.

    pub fn program_name(&self) -> Option<&str> {
        self.program.as_ref().map(|r| r.name.as_str()).or(self.last_program.as_deref())
    }

    pub fn runtime(&self) -> RuntimeState {
        self.runtime_state()
    }
}

fn unit(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timing::TimingModel;
    use ipc_types::cell::builtin::cranfield;
    use ur_proto::skill_program::{home_program, program_name, skill_program};

    fn cell() -> Arc<Cell> {
        Arc::new(cranfield().unwrap().cell)
    }

    fn robot_with(cell: &Arc<Cell>, noise: f64, faults: &[&str]) -> VirtualRobot {
        VirtualRobot::new(&RobotConfig {
            cell: Arc::clone(cell),
            seed: 7,
            noise_seed: None,
            noise_sigma: noise,
            faults: faults.iter().map(|f| f.parse().unwrap()).collect(),
            arrivals: Default::default(),
        })
    }

    fn send(r: &mut VirtualRobot, cell: &Cell, k: u8, tag: u64) {
        let p = skill_program(cell, PartId(k), program_name(PartId(k), tag));
        r.submit(Chunk::Program(p.to_script()));
    }

    fn records(events: &[Event]) -> Vec<RunRecord> {
        events.iter().filter_map(|e| if let EventKind::Record(r) = &e.kind { Some(r.clone()) } else { None }).collect()
    }

    #[test]
    fn a_skill_lasts_the_timing_models_time_on_the_controller_clock() {
        let cell = cell();
        let mut r = robot_with(&cell, 0.0, &[]);
        let model = TimingModel::new(&cell, 7);
        send(&mut r, &cell, 0, 1);
        r.advance_to(1000.0);
        send(&mut r, &cell, 1, 2);
        r.advance_to(2000.0);
        let rec = records(&r.drain_events());
        assert_eq!(rec.len(), 2);
        assert!(rec.iter().all(|x| x.outcome == RunOutcome::Completed));
        let first = rec[0].end - rec[0].start;
        let second = rec[1].end - rec[1].start;
        // The model's time, measured to the controller clock's microsecond.
        assert!((first - model.expected(None, PartId(0))).abs() < 1e-6, "{first}");
        assert!((second - model.expected(Some(PartId(0)), PartId(1))).abs() < 1e-6, "{second}");
        assert_eq!(rec[1].start, 1000.0);
        // With noise, the sequence of durations is the model's sample sequence for the seed.
        let mut noisy = robot_with(&cell, 0.02, &[]);
        let mut pacing = Pacing::new(&cell, 7, None, 0.02);
        send(&mut noisy, &cell, 0, 1);
        noisy.advance_to(1000.0);
        let rec = records(&noisy.drain_events());
        let stretch = pacing.stretch(Some(PartId(0)), None);
        let expected = stretch * pacing.model().nominal(None, PartId(0));
        assert!((rec[0].end - rec[0].start - expected).abs() < 1e-9);
    }

    #[test]
    fn start_and_stop_edges_carry_their_own_controller_time() {
        let cell = cell();
        let mut r = robot_with(&cell, 0.0, &[]);
        r.advance_to(3.0);
        send(&mut r, &cell, 2, 1);
        // One coarse step of the clock covers the whole program.
        r.advance_to(500.0);
        let events = r.drain_events();
        let edges: Vec<&Event> = events.iter().filter(|e| e.kind.is_edge()).collect();
        assert_eq!(edges.len(), 2);
        assert_eq!(edges[0].at, 3.0);
        assert_eq!(edges[0].snapshot.timestamp, 3.0);
        assert_eq!(edges[0].snapshot.runtime_state, RuntimeState::Playing);
        let rec = &records(&events)[0];
        assert_eq!(edges[1].at, rec.end);
        assert_eq!(edges[1].snapshot.timestamp, rec.end);
        assert_eq!(edges[1].snapshot.runtime_state, RuntimeState::Stopped);
        // The tool ends at the skill's last waypoint, in the base frame.
        let last = ur_proto::skill_program::in_base(&cell, &cell.skill(PartId(2)).waypoints.last().unwrap().pose);
        let end = from_ur_pose(&edges[1].snapshot.tcp_pose);
        assert!((end.translation.vector - last.translation.vector).norm() < 1e-12);
        assert_eq!(r.snapshot().timestamp, 500.0);
    }

    #[test]
    fn a_move_follows_the_trapezoid() {
        let cell = cell();
        let mut r = robot_with(&cell, 0.0, &[]);
        let start = from_ur_pose(&r.snapshot().tcp_pose);
        let target = [start.translation.x + 0.3, start.translation.y, start.translation.z, 0.0, 0.0, 0.0];
        let text = format!(
            "def probe():\n  movel(p[{}, {}, {}, 0, 0, 0], a=1.0, v=0.5)\nend\n",
            target[0], target[1], target[2]
        );
        r.submit(Chunk::Program(text));
        let profile = Trapezoid::new(0.3, 0.5, 1.0);
        for t in [0.1, 0.4, 0.55, 0.8] {
            r.advance_to(t);
            let x = r.snapshot().tcp_pose[0] - start.translation.x;
            assert!((x - 0.3 * profile.fraction_at(t)).abs() < 1e-9, "t={t}: {x}");
            if t == 0.55 {
                // Cruising at 0.5 m/s along x.
                assert!((r.snapshot().tcp_speed[0] - 0.5).abs() < 1e-6);
            }
        }
        r.advance_to(10.0);
        let rec = records(&r.drain_events());
        assert!((rec[0].end - profile.duration()).abs() < 1e-12);
        assert_eq!(r.snapshot().tcp_speed[0], 0.0);
    }

    #[test]
    fn gripper_outputs_and_sleeps_take_effect_in_order() {
        let cell = cell();
        let mut r = robot_with(&cell, 0.0, &[]);
        r.submit(Chunk::Program(
            "def probe():\n  set_standard_digital_out(0, True)\n  sleep(0.5)\n  set_tool_digital_out(1, True)\nend\n"
                .into(),
        ));
        assert_eq!(r.snapshot().outputs.standard, 1);
        r.advance_to(0.25);
        assert_eq!(r.snapshot().outputs.tool, 0);
        r.advance_to(1.0);
        assert_eq!(r.snapshot().outputs, Outputs { standard: 1, configurable: 0, tool: 2 });
        assert_eq!(r.snapshot().outputs.bits(), 1 | 1 << 17);
    }

    #[test]
    fn a_protective_stop_pauses_the_program_where_the_fault_says() {
        let cell = cell();
        let mut r = robot_with(&cell, 0.0, &["protective-stop@skill=0,segment=2,at=0.5"]);
        let mut clean = robot_with(&cell, 0.0, &[]);
        send(&mut r, &cell, 0, 1);
        send(&mut clean, &cell, 0, 1);
        r.advance_to(100.0);
        let events = r.drain_events();
        let rec = records(&events);
        assert_eq!(rec.len(), 1);
        assert_eq!(rec[0].outcome, RunOutcome::ProtectiveStop);
        assert_eq!(r.runtime(), RuntimeState::Paused);
        assert_eq!(r.safety_mode(), SafetyMode::ProtectiveStop);
        let paused = events.iter().find(|e| matches!(e.kind, EventKind::ProgramPaused { .. })).unwrap();
        assert_eq!(paused.at, rec[0].end);
        assert!(!paused.snapshot.program_running());
        // The stop is half-way through the third move: compare with the undisturbed robot.
        let run = clean.program.as_ref().unwrap();
        let moves: Vec<usize> = run
            .steps
            .iter()
            .enumerate()
            .filter(|(_, s)| matches!(s.kind, StepKind::Move { .. }))
            .map(|(i, _)| i)
            .collect();
        let before: f64 = run.steps[..moves[2]].iter().map(|s| run.duration(s)).sum();
        let third = run.duration(&run.steps[moves[2]]);
        assert!((rec[0].end - (before + 0.5 * third)).abs() < 1e-9);
        // The program stays paused, and nothing else runs until the stop is cleared.
        r.submit(Chunk::Program("def probe():\n  sleep(1)\nend\n".into()));
        let refused = records(&r.drain_events());
        assert_eq!(refused[0].outcome, RunOutcome::Rejected);
        assert!(r.unlock_protective_stop().is_ok());
        r.stop().unwrap();
        let stopped = r.drain_events();
        assert!(stopped.iter().any(|e| matches!(e.kind, EventKind::ProgramStopped { .. })));
        assert!(records(&stopped).is_empty(), "the run was recorded when the robot stopped");
    }

    #[test]
    fn runtime_exceptions_estops_drops_and_programs_that_never_end() {
        let cell = cell();
        let mut r = robot_with(
            &cell,
            0.0,
            &["runtime-exception@program=0", "drop@program=1", "never-ends@program=2", "estop@program=3"],
        );
        for k in 0..4 {
            send(&mut r, &cell, k, u64::from(k));
            r.advance_to(f64::from(k + 1) * 100.0);
        }
        let events = r.drain_events();
        let rec = records(&events);
        let outcomes: Vec<RunOutcome> = rec.iter().map(|x| x.outcome).collect();
        // Program 2 never ended: program 3 interrupted it, then stopped on the emergency stop.
        assert_eq!(
            outcomes,
            vec![
                RunOutcome::RuntimeException,
                RunOutcome::Completed,
                RunOutcome::Interrupted,
                RunOutcome::EmergencyStop
            ]
        );
        assert_eq!(rec[2].end, 300.0);
        let exception = events.iter().find_map(|e| match &e.kind {
            EventKind::RuntimeException { line, column, .. } => Some((*line, *column)),
            _ => None,
        });
        assert_eq!(exception, Some((3, 3)), "the transit movel, the program's third line");
        assert_eq!(events.iter().filter(|e| e.kind == EventKind::DropConnections).count(), 1);
        assert_eq!(r.safety_mode(), SafetyMode::RobotEmergencyStop);
        assert_eq!(r.robot_mode(), RobotMode::PowerOff);
    }

    #[test]
    fn refused_programs_are_runtime_exceptions_or_rejections() {
        let cell = cell();
        let mut r = robot_with(&cell, 0.0, &[]);
        r.advance_to(2.0);
        r.submit(Chunk::Program("def probe():\n  movej([0,0,0,0,0,0])\nend\n".into()));
        let events = r.drain_events();
        assert!(events.iter().any(|e| matches!(&e.kind, EventKind::RuntimeException { line: 2, column: 3, text } if text == "compile_error_name_not_found:movej:")));
        let rec = records(&events);
        assert_eq!(
            (rec[0].outcome, rec[0].start, rec[0].end, rec[0].name.as_str()),
            (RunOutcome::RuntimeException, 2.0, 2.0, "probe")
        );
        assert!(events.iter().all(|e| !e.kind.is_edge()), "a program that does not compile never starts");
        let mut local = robot_with(&cell, 0.0, &["local-mode"]);
        send(&mut local, &cell, 0, 1);
        let events = local.drain_events();
        assert!(events.iter().any(|e| matches!(e.kind, EventKind::ErrorCode { code: codes::LOCAL_CONTROL, .. })));
        assert_eq!(records(&events)[0].outcome, RunOutcome::Rejected);
    }

    #[test]
    fn a_new_program_interrupts_the_running_one_where_the_tool_is() {
        let cell = cell();
        let mut r = robot_with(&cell, 0.0, &[]);
        let start = r.snapshot().tcp_pose;
        r.submit(Chunk::Program(format!(
            "def probe_1():\n  movel(p[{}, {}, {}, {}, {}, {}], a=1.0, v=0.1)\nend\n",
            start[0] + 1.0,
            start[1],
            start[2],
            start[3],
            start[4],
            start[5]
        )));
        r.advance_to(2.0);
        let there = r.snapshot().tcp_pose;
        r.submit(Chunk::Program("def probe_2():\n  sleep(1)\nend\n".into()));
        assert_eq!(r.snapshot().tcp_pose, there);
        r.advance_to(10.0);
        let rec = records(&r.drain_events());
        assert_eq!((rec[0].outcome, rec[0].end), (RunOutcome::Interrupted, 2.0));
        assert_eq!((rec[1].outcome, rec[1].start, rec[1].end), (RunOutcome::Completed, 2.0, 3.0));
        assert_eq!(r.snapshot().tcp_pose, there);
    }

    #[test]
    fn the_same_seed_and_faults_give_the_same_run() {
        let cell = cell();
        let run = || {
            let mut r = robot_with(&cell, 0.02, &["protective-stop@skill=1"]);
            send(&mut r, &cell, 0, 1);
            r.advance_to(100.0);
            send(&mut r, &cell, 1, 2);
            r.advance_to(200.0);
            records(&r.drain_events())
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn the_previous_skill_comes_from_where_the_tool_is() {
        let cell = cell();
        let model = TimingModel::new(&cell, 7);
        let mut r = robot_with(&cell, 0.0, &[]);
        send(&mut r, &cell, 0, 1);
        r.advance_to(100.0);
        r.submit(Chunk::Program(home_program(&cell, "home_1".into()).to_script()));
        r.advance_to(200.0);
        send(&mut r, &cell, 1, 2);
        r.advance_to(300.0);
        let rec = records(&r.drain_events());
        assert!((rec[2].end - rec[2].start - model.expected(None, PartId(1))).abs() < 1e-6, "from home again");
    }
}
