//! One primary (30001) or secondary (30002) connection, as the controller sees it.
//!
//! Both interfaces greet with a version message, stream robot state (robot mode data and the tool pose) and accept
//! URScript, framed by [`ScriptFramer`]. Only the primary interface sends robot messages: the key messages
//! `PROGRAM_XXX_STARTED` / `PROGRAM_XXX_STOPPED` with the program's name, runtime exceptions, safety mode changes,
//! error codes and `textmsg` texts. Message timestamps are the controller clock in microseconds. A stream fault of
//! the primary interface spoils the N-th package of one connection: `malformed` gives its first sub-package a
//! length that overruns the package, `truncated` sends half of it and closes the connection.

use crate::faults::{StreamFault, StreamFaultKind};
use crate::outgoing::Outgoing;
use crate::robot::{Event, EventKind, Snapshot};
use ur_proto::primary::{
    CartesianInfo, MessageBody, PROGRAM_STARTED, PROGRAM_STOPPED, Package, RobotMessage, RobotModeData, StateItem,
};
use ur_proto::secondary::{Chunk, FrameError, ScriptFramer};

/// The source the simulator gives its robot messages.
pub const MESSAGE_SOURCE: i8 = -2;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Port {
    Primary,
    Secondary,
}

#[derive(Debug)]
pub struct PrimarySession {
    port: Port,
    sent: u64,
    fault: Option<StreamFault>,
    framer: ScriptFramer,
}

fn micros(t: f64) -> u64 {
    // Controller time is never negative; saturating for absurd values.
    (t * 1e6).max(0.0) as u64
}

impl PrimarySession {
    /// A session on `port`; `fault` spoils one of its packages (primary port only).
    pub fn new(port: Port, fault: Option<StreamFault>) -> PrimarySession {
        PrimarySession {
            port,
            sent: 0,
            fault: if port == Port::Primary { fault } else { None },
            framer: ScriptFramer::new(),
        }
    }

    fn send(&mut self, p: Package) -> Outgoing {
        let Ok(mut bytes) = p.encode() else { return Outgoing::Close };
        self.sent += 1;
        match self.fault {
            Some(f) if f.n == self.sent => match f.kind {
                StreamFaultKind::Malformed => {
                    // The first sub-package (or message timestamp) claims the whole package and more.
                    if bytes.len() >= 9 {
                        let overrun = u32::try_from(bytes.len()).unwrap_or(u32::MAX).to_be_bytes();
                        bytes[5..9].copy_from_slice(&overrun);
                    }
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

    /// What the controller sends on connect.
    pub fn greeting(&mut self, now: f64) -> Outgoing {
        self.send(Package::RobotMessage(RobotMessage {
            timestamp: micros(now),
            source: MESSAGE_SOURCE,
            body: MessageBody::Version {
                project_name: "URControl".into(),
                major: 5,
                minor: 21,
                svn_revision: 0,
                build_number: 0,
                build_date: "controller-sim".into(),
            },
        }))
    }

    /// One robot state package.
    pub fn state(&mut self, s: &Snapshot) -> Outgoing {
        let mode = RobotModeData {
            timestamp: micros(s.timestamp),
            real_robot_connected: true,
            real_robot_enabled: true,
            power_on: s.power_on(),
            emergency_stopped: s.safety_mode.is_emergency_stop(),
            protective_stopped: s.safety_mode == ur_proto::modes::SafetyMode::ProtectiveStop,
            program_running: s.program_running(),
            program_paused: s.program_paused(),
            robot_mode: s.robot_mode,
            control_mode: 0,
            target_speed_fraction: s.speed_slider,
            speed_scaling: 1.0,
            target_speed_fraction_limit: 1.0,
            reserved: vec![0],
        };
        let cart = CartesianInfo { tcp_pose: s.tcp_pose, tcp_offset: s.tcp_offset };
        self.send(Package::RobotState(vec![StateItem::RobotMode(mode), StateItem::Cartesian(cart)]))
    }

    /// The robot message an event is told with, if this interface tells it.
    pub fn event(&mut self, e: &Event) -> Option<Outgoing> {
        if self.port != Port::Primary {
            return None;
        }
        let body = match &e.kind {
            EventKind::ProgramStarted { name } => {
                MessageBody::Key { code: 0, argument: 0, title: PROGRAM_STARTED.into(), text: name.clone() }
            }
            EventKind::ProgramStopped { name } => {
                MessageBody::Key { code: 0, argument: 0, title: PROGRAM_STOPPED.into(), text: name.clone() }
            }
            EventKind::RuntimeException { line, column, text } => {
                MessageBody::RuntimeException { line: *line, column: *column, text: text.clone() }
            }
            EventKind::SafetyMode { mode, code, argument } => MessageBody::SafetyMode {
                code: *code,
                argument: *argument,
                mode: *mode,
                report_data_type: 0,
                report_data: 0,
            },
            EventKind::ErrorCode { code, argument, level, text } => MessageBody::ErrorCode {
                code: *code,
                argument: *argument,
                level: *level,
                data_type: 0,
                data: 0,
                text: text.clone(),
            },
            EventKind::Text { text } => MessageBody::Text { text: text.clone() },
            EventKind::ProgramPaused { .. }
            | EventKind::ProgramResumed { .. }
            | EventKind::DropConnections
            | EventKind::Record(_) => return None,
        };
        Some(self.send(Package::RobotMessage(RobotMessage { timestamp: micros(e.at), source: MESSAGE_SOURCE, body })))
    }

    /// Bytes the client sent: the URScript units they complete.
    pub fn on_bytes(&mut self, bytes: &[u8]) -> Vec<Result<Chunk, FrameError>> {
        self.framer.push(bytes)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::faults::Interface;
    use crate::robot::{RobotConfig, VirtualRobot};
    use ipc_types::cell::builtin::cranfield;
    use ur_proto::primary::{PrimaryError, decode};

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

    fn bytes(o: Outgoing) -> Vec<u8> {
        match o {
            Outgoing::Bytes(b) | Outgoing::BytesThenClose(b) => b,
            Outgoing::Close => panic!("closed"),
        }
    }

    #[test]
    fn a_program_run_is_told_as_key_messages_on_the_primary_port_only() {
        let mut r = robot();
        r.submit(Chunk::Program("def probe_5():\n  sleep(1)\nend\n".into()));
        r.advance_to(2.0);
        let events = r.drain_events();
        let mut primary = PrimarySession::new(Port::Primary, None);
        let mut secondary = PrimarySession::new(Port::Secondary, None);
        let told: Vec<Package> =
            events.iter().filter_map(|e| primary.event(e)).map(|o| decode(&bytes(o)).unwrap()).collect();
        let titles: Vec<(String, String, u64)> = told
            .iter()
            .filter_map(|p| match p {
                Package::RobotMessage(RobotMessage {
                    timestamp, body: MessageBody::Key { title, text, .. }, ..
                }) => Some((title.clone(), text.clone(), *timestamp)),
                _ => None,
            })
            .collect();
        assert_eq!(
            titles,
            vec![
                (PROGRAM_STARTED.to_string(), "probe_5".to_string(), 0),
                (PROGRAM_STOPPED.to_string(), "probe_5".to_string(), 1_000_000),
            ]
        );
        assert!(events.iter().all(|e| secondary.event(e).is_none()));
    }

    #[test]
    fn robot_state_reports_the_pose_and_the_program() {
        let r = robot();
        let mut s = PrimarySession::new(Port::Secondary, None);
        let Package::RobotState(items) = decode(&bytes(s.state(&r.snapshot()))).unwrap() else { panic!("no state") };
        assert!(matches!(&items[0], StateItem::RobotMode(m) if m.power_on && !m.program_running));
        assert!(matches!(&items[1], StateItem::Cartesian(c) if c.tcp_pose == r.snapshot().tcp_pose));
    }

    #[test]
    fn stream_faults_spoil_the_nth_package_of_the_primary_port() {
        let r = robot();
        let f = StreamFault { kind: StreamFaultKind::Malformed, interface: Interface::Primary, n: 2, connection: 1 };
        let mut s = PrimarySession::new(Port::Primary, Some(f));
        assert!(decode(&bytes(s.greeting(0.0))).is_ok());
        assert!(matches!(decode(&bytes(s.state(&r.snapshot()))), Err(PrimaryError::BadSubLength { .. })));
        assert!(decode(&bytes(s.state(&r.snapshot()))).is_ok());
        let t = StreamFault { kind: StreamFaultKind::Truncated, n: 1, ..f };
        let mut s = PrimarySession::new(Port::Primary, Some(t));
        assert!(matches!(s.greeting(0.0), Outgoing::BytesThenClose(_)));
        let mut s = PrimarySession::new(Port::Secondary, Some(t));
        assert!(matches!(s.greeting(0.0), Outgoing::Bytes(_)));
    }
}
