//! The Universal Robots e-Series adapter behind [`Controller`]: URScript programs on the secondary interface,
//! the program's edges and the tool pose from RTDE, reasons from the primary interface, recovery through the
//! Dashboard.
//!
//! One motion at a time, watched to its verdict by [`Watch`]. A connection lost while a program is out ends that
//! motion as `connection_lost` and is never followed by sending it again: the next request reconnects (bounded, with
//! back-off) and, if the controller still runs the old program, stops it rather than let the arm move
//! unobserved. A protective stop leaves the program paused and the bridge faulted until [`Controller::clear_fault`].

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use ipc_types::cell::Cell;

use super::link::{Link, LinkError, LinkEvent, Tagged};
use super::watch::{self, Sample, Verdict, Watch};
use crate::controller::{Controller, ControllerError, Execution, Observation};
use crate::state::{Backoff, BridgeState, Fault, Motion, NotAllowed, StateMachine};
use ur_proto::address::ControllerAddress;
use ur_proto::dashboard::Command;
use ur_proto::modes::RuntimeState;
use ur_proto::skill_program::{
    GRIPPER_OUTPUT, final_target, from_ur_pose, home_program, in_base, nominal_duration, program_name, skill_program,
};

/// How often a waiting loop looks at the wall clock when nothing arrives.
const POLL: Duration = Duration::from_millis(20);
/// Wall time to wait for the first sample of a new connection, and for a fresh one in `observe`.
const SAMPLE_TIMEOUT: Duration = Duration::from_secs(3);
/// A turn of the watching loop longer than this means the bridge was not running (it waits at most `POLL`).
const STOPPED_TURN: Duration = Duration::from_secs(1);
/// Wall time a recovery step may take to show on the controller.
const RECOVERY_TIMEOUT: Duration = Duration::from_secs(5);

#[derive(Debug)]
pub struct UrController {
    address: ControllerAddress,
    cell: Cell,
    machine: StateMachine,
    link: Option<Link>,
    events: Receiver<Tagged>,
    sender: Sender<Tagged>,
    generation: u64,
    last: Option<Sample>,
    /// When each digital input rose, controller clock, while high and seen rising on this connection.
    rose_at: [Option<f64>; 64],
}

impl UrController {
    /// An adapter for the controller at `address` running `cell`'s skills; it connects on first use.
    pub fn new(address: ControllerAddress, cell: Cell, backoff: Backoff) -> UrController {
        let (sender, events) = mpsc::channel();
        UrController {
            address,
            cell,
            machine: StateMachine::new(backoff),
            link: None,
            events,
            sender,
            generation: 0,
            last: None,
            rose_at: [None; 64],
        }
    }

    pub fn address(&self) -> &ControllerAddress {
        &self.address
    }

    fn name(&self) -> String {
        self.address.to_string()
    }

    fn drop_link(&mut self) {
        self.link = None;
        self.machine.lost();
    }

    /// The next event of the current link, or None after `timeout`. A lost connection drops the link.
    fn next_event(&mut self, timeout: Duration) -> Option<LinkEvent> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let tagged = match self.events.recv_timeout(left) {
                Ok(t) => t,
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => return None,
            };
            if tagged.generation != self.generation || self.link.is_none() {
                continue;
            }
            match &tagged.event {
                LinkEvent::Sample(s) => {
                    let before = self.last.map_or(s.inputs, |l| l.inputs);
                    for (bit, rose) in self.rose_at.iter_mut().enumerate() {
                        match (before >> bit & 1, s.inputs >> bit & 1) {
                            (0, 1) => *rose = Some(s.t),
                            (_, 0) => *rose = None,
                            _ => {}
                        }
                    }
                    self.last = Some(*s);
                }
                LinkEvent::Lost { interface, why } => {
                    tracing::warn!(controller = %self.address, interface, why = %why, "connection lost");
                    self.drop_link();
                }
                LinkEvent::Message(_) => {}
            }
            return Some(tagged.event);
        }
    }

    /// Takes in everything already received, so that `last` is current.
    fn drain(&mut self) {
        while self.link.is_some() && self.next_event(Duration::ZERO).is_some() {}
    }

    /// Waits for a sample that satisfies `done`, taking in events as they come.
    fn wait_for(&mut self, timeout: Duration, done: impl Fn(&Sample) -> bool) -> Option<Sample> {
        let deadline = Instant::now() + timeout;
        while self.link.is_some() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return None;
            }
            if let Some(LinkEvent::Sample(s)) = self.next_event(left.min(POLL))
                && done(&s)
            {
                return Some(s);
            }
        }
        None
    }

    fn link(&mut self) -> Result<&mut Link, ControllerError> {
        let address = self.name();
        self.link.as_mut().ok_or(ControllerError::Lost { address, detail: "not connected".into() })
    }

    fn dashboard(&mut self, step: &'static str, command: &Command) -> Result<(), ControllerError> {
        let address = self.name();
        let result = self.link()?.dashboard_action(command);
        result.map_err(|e| {
            if matches!(e, LinkError::Io { .. }) {
                self.drop_link();
            }
            ControllerError::Recovery { address, step, detail: e.to_string() }
        })
    }

    /// Stops whatever program the controller runs or holds paused.
    fn stop_program(&mut self) -> Result<(), ControllerError> {
        self.dashboard("stop", &Command::Stop)?;
        self.wait_for(RECOVERY_TIMEOUT, |s| s.runtime == RuntimeState::Stopped)
            .map(|_| ())
            .ok_or(ControllerError::Recovery { address: self.name(), step: "stop", detail: "still running".into() })
    }

    fn open(&mut self) -> Result<(), String> {
        self.generation += 1;
        let link = Link::open(&self.address, self.generation, &self.sender).map_err(|e| e.to_string())?;
        self.link = Some(link);
        // A rise is known only if seen: what is high on connecting rose at a time no sample showed.
        self.last = None;
        self.rose_at = [None; 64];
        let first =
            self.wait_for(SAMPLE_TIMEOUT, |_| true).ok_or_else(|| "no RTDE data after connecting".to_string())?;
        let holding = if first.protective_stopped() {
            Some(Fault::ProtectiveStop)
        } else if first.emergency_stopped() {
            Some(Fault::EmergencyStop)
        } else {
            None
        };
        if holding.is_none() && matches!(first.runtime, RuntimeState::Playing | RuntimeState::Paused) {
            // Left running from before this connection (a lost one, or another client's): the bridge never lets
            // the arm move on a program it is not watching.
            tracing::warn!(controller = %self.address, "stopping a program found running on connecting");
            self.stop_program().map_err(|e| e.to_string())?;
        }
        self.machine.connected(holding);
        if let Some(fault) = holding {
            tracing::warn!(controller = %self.address, fault = ?fault, "connected to a controller that holds a stop");
        }
        Ok(())
    }

    fn ensure_connected(&mut self) -> Result<(), ControllerError> {
        if matches!(self.machine.state(), BridgeState::Disconnected | BridgeState::Connecting { .. }) {
            self.connect()?;
        }
        Ok(())
    }

    fn execution(&self, v: Verdict) -> Execution {
        let base = self.cell.robot.base;
        Execution {
            outcome: v.outcome,
            start_s: v.start_s,
            end_s: v.end_s,
            final_pose: v.final_tcp.map(|p| base * from_ur_pose(&p)),
            detail: v.detail,
        }
    }

    fn watch(&mut self, mut watch: Watch, sent: Instant) -> Verdict {
        // The wall-clock guards count only the time this process ran: a bridge stopped (SIGSTOP, a suspended
        // machine) and continued finds the program's edges queued with their controller times, and judges them by
        // those, not by a deadline that passed while it could not look.
        let mut stopped = Duration::ZERO;
        let mut last_turn = Instant::now();
        loop {
            let event = self.next_event(POLL);
            let now = Instant::now();
            let turn = now - last_turn;
            last_turn = now;
            if turn > STOPPED_TURN {
                tracing::warn!(controller = %self.address, program = %watch.program(), stopped_s = turn.as_secs_f64(),
                    "the bridge did not run for a while: that time does not count against the program's deadlines");
                stopped += turn - POLL;
            }
            let wall = now.saturating_duration_since(sent).saturating_sub(stopped).as_secs_f64();
            let verdict = match event {
                Some(LinkEvent::Sample(s)) => watch.on_sample(&s, wall),
                Some(LinkEvent::Message(m)) => watch.on_message(&m, wall),
                Some(LinkEvent::Lost { interface, why }) => {
                    Some(watch.on_lost(format!("lost the {interface} connection while the program ran: {why}")))
                }
                None if self.link.is_none() => Some(watch.on_lost("not connected".into())),
                None => watch.on_wall(wall),
            };
            if let Some(v) = verdict {
                return v;
            }
        }
    }
}

impl Controller for UrController {
    fn state(&self) -> BridgeState {
        self.machine.state()
    }

    fn connect(&mut self) -> Result<(), ControllerError> {
        if !matches!(self.machine.state(), BridgeState::Disconnected | BridgeState::Connecting { .. }) {
            return Ok(());
        }
        loop {
            let attempt = self.machine.connecting()?;
            match self.open() {
                Ok(()) => {
                    tracing::info!(controller = %self.address, attempt, state = %self.machine.state(), "connected");
                    return Ok(());
                }
                Err(last) => {
                    self.link = None;
                    tracing::warn!(controller = %self.address, attempt, error = %last, "connection attempt failed");
                    match self.machine.connect_failed() {
                        Some(wait) => std::thread::sleep(wait),
                        None => {
                            return Err(ControllerError::Unreachable { address: self.name(), attempts: attempt, last });
                        }
                    }
                }
            }
        }
    }

    fn execute(&mut self, motion: Motion, tag: u64) -> Result<Execution, ControllerError> {
        self.ensure_connected()?;
        self.drain();
        self.ensure_connected()?;
        if let Some(s) = self.last.filter(|s| s.runtime != RuntimeState::Stopped && self.machine.fault().is_none()) {
            return Err(ControllerError::Busy {
                address: self.name(),
                detail: format!("runtime state {:?}", s.runtime),
            });
        }
        let program = match motion {
            Motion::Skill(k) => skill_program(&self.cell, k, program_name(k, tag)),
            Motion::Home => home_program(&self.cell, format!("home_{tag}")),
        };
        let from = self.last.map_or_else(|| in_base(&self.cell, &self.cell.robot.home), |s| from_ur_pose(&s.tcp));
        let budget = watch::budget(nominal_duration(&self.cell, &program, &from));
        let target = final_target(&program).unwrap_or(from);
        self.machine.begin(motion)?;
        let watch = Watch::new(program.name.clone(), target, budget, self.last);
        let sent = Instant::now();
        let verdict = match self.link()?.send_script(&program.to_script()) {
            Ok(()) => self.watch(watch, sent),
            Err(e) => {
                self.drop_link();
                watch.on_lost(format!("the program could not be sent: {e}"))
            }
        };
        if verdict.needs_stop && verdict.outcome != ipc_types::ExecOutcome::ProtectiveStop {
            // A timed-out program is stopped; a protectively stopped one stays paused for the operator to see.
            if let Err(e) = self.stop_program() {
                tracing::error!(controller = %self.address, error = %e, "could not stop a timed-out program");
            }
        }
        tracing::info!(
            controller = %self.address,
            program = %program.name,
            outcome = %verdict.outcome,
            duration_s = verdict.duration_s(),
            detail = %verdict.detail,
            "motion ended"
        );
        self.machine.finished(verdict.outcome);
        if verdict.outcome == ipc_types::ExecOutcome::ConnectionLost {
            self.link = None;
        }
        Ok(self.execution(verdict))
    }

    fn observe(&mut self) -> Result<Observation, ControllerError> {
        self.ensure_connected()?;
        self.drain();
        let s = self
            .wait_for(SAMPLE_TIMEOUT, |_| true)
            .ok_or(ControllerError::Lost { address: self.name(), detail: "no RTDE data".into() })?;
        Ok(Observation {
            t: s.t,
            tool: self.cell.robot.base * from_ur_pose(&s.tcp),
            // The standard digital outputs are the low byte of `actual_digital_output_bits`.
            gripper_closed: s.outputs >> GRIPPER_OUTPUT & 1 == 1,
            program_running: s.runtime == RuntimeState::Playing,
            protective_stopped: s.protective_stopped(),
            emergency_stopped: s.emergency_stopped(),
            inputs: s.inputs,
        })
    }

    fn input_rose_at(&self, input: u8) -> Option<f64> {
        self.rose_at.get(usize::from(input)).copied().flatten()
    }

    fn clear_fault(&mut self) -> Result<(), ControllerError> {
        self.ensure_connected()?;
        let Some(fault) = self.machine.fault() else {
            let state = self.machine.state().to_string();
            return Err(NotAllowed { state, action: "clear a fault" }.into());
        };
        let address = self.name();
        let failed =
            |step, detail: &str| ControllerError::Recovery { address: address.clone(), step, detail: detail.into() };
        match fault {
            Fault::ProtectiveStop => {
                self.dashboard("unlock protective stop", &Command::UnlockProtectiveStop)?;
                self.wait_for(RECOVERY_TIMEOUT, |s| !s.protective_stopped())
                    .ok_or_else(|| failed("unlock protective stop", "the controller still reports the stop"))?;
            }
            Fault::EmergencyStop => {
                self.dashboard("close safety popup", &Command::CloseSafetyPopup)?;
                self.dashboard("power on", &Command::PowerOn)?;
                self.dashboard("brake release", &Command::BrakeRelease)?;
                self.wait_for(RECOVERY_TIMEOUT, |s| s.powered() && !s.emergency_stopped())
                    .ok_or_else(|| failed("brake release", "the arm is not powered"))?;
            }
        }
        self.drain();
        if self.last.is_some_and(|s| s.runtime != RuntimeState::Stopped) {
            // Resuming would continue the old motion from where it stopped: the program is ended instead.
            self.stop_program()?;
        }
        self.machine.fault_cleared()?;
        tracing::info!(controller = %self.address, fault = ?fault, "fault cleared by an operator");
        Ok(())
    }
}
