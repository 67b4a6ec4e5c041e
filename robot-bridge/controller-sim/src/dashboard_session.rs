//! The Dashboard server's answers: one command line in, one reply line out, acting on the virtual robot.
//!
//! `play` resumes a paused program (the simulator runs URScript sent on the primary and secondary interfaces; it
//! has no `.urp` files, so a `load`ed program is only remembered). In local control mode the commands that would
//! change the robot are refused, as PolyScope refuses them, and queries still answer.

use crate::robot::VirtualRobot;
use ur_proto::dashboard::{Command, ProgramState, Reply};
use ur_proto::modes::RuntimeState;

/// What PolyScope's version answer reads like.
pub const POLYSCOPE_VERSION: &str = "URSoftware 5.21.0.0 (controller-sim)";

/// The reply to one line, and whether the server then closes the connection.
pub fn handle(line: &str, robot: &mut VirtualRobot) -> (Reply, bool) {
    let command = Command::parse(line);
    let text = |s: &str| Reply::Text(s.to_string());
    let changes_robot = matches!(
        command,
        Command::Load(_)
            | Command::Play
            | Command::Pause
            | Command::Stop
            | Command::UnlockProtectiveStop
            | Command::RestartSafety
            | Command::PowerOn
            | Command::PowerOff
            | Command::BrakeRelease
            | Command::Shutdown
    );
    if changes_robot && !robot.is_remote() {
        return (text("Command is not allowed due to safety reasons: the robot is in local control mode"), false);
    }
    let refused = |r: Result<(), crate::robot::Refused>, ok: &str| match r {
        Ok(()) => Reply::Text(ok.to_string()),
        Err(e) => Reply::Text(e.0),
    };
    let reply = match &command {
        Command::Load(p) => {
            robot.load(p);
            Reply::Text(format!("Loading program: {p}"))
        }
        Command::Play => refused(robot.play(), "Starting program"),
        Command::Pause => refused(robot.pause(), "Pausing program"),
        Command::Stop => refused(robot.stop(), "Stopped"),
        Command::Quit => return (text("Disconnected"), true),
        Command::Shutdown => return (text("Shutting down"), true),
        Command::Running => Reply::Running(robot.runtime() == RuntimeState::Playing),
        Command::ProgramState => {
            let state = match robot.runtime() {
                RuntimeState::Playing => ProgramState::Playing,
                RuntimeState::Paused => ProgramState::Paused,
                _ => ProgramState::Stopped,
            };
            let program = robot.program_name().or(robot.loaded()).unwrap_or("null").to_string();
            Reply::ProgramState { state, program }
        }
        Command::RobotMode => Reply::RobotMode(robot.robot_mode()),
        Command::SafetyMode => Reply::SafetyMode(robot.safety_mode()),
        Command::SafetyStatus => Reply::SafetyStatus(robot.safety_mode()),
        Command::UnlockProtectiveStop => refused(robot.unlock_protective_stop(), "Protective stop releasing"),
        Command::ClosePopup => text("closing popup"),
        Command::CloseSafetyPopup => {
            robot.close_safety_popup();
            text("closing safety popup")
        }
        Command::RestartSafety => {
            robot.restart_safety();
            text("Restarting safety")
        }
        Command::PowerOn => refused(robot.power_on(), "Powering on"),
        Command::PowerOff => {
            robot.power_off();
            text("Powering off")
        }
        Command::BrakeRelease => refused(robot.brake_release(), "Brake releasing"),
        Command::IsInRemoteControl => Reply::RemoteControl(robot.is_remote()),
        Command::GetLoadedProgram => Reply::LoadedProgram(robot.loaded().map(str::to_string)),
        Command::PolyscopeVersion => text(POLYSCOPE_VERSION),
        Command::Version => text("5.21.0.0"),
        Command::AddToLog(_) => text("Added log message"),
        Command::Popup(_) => text("showing popup"),
        Command::GetRobotModel => text("UR5"),
        Command::GetSerialNumber => text("20250000000"),
        Command::IsProgramSaved => text(&format!("true {}", robot.loaded().unwrap_or("null"))),
        Command::GetOperationalMode => text("NONE"),
        Command::Unknown(l) => Reply::Text(format!("could not understand: '{l}'")),
    };
    (reply, false)
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::faults::Fault;
    use crate::robot::RobotConfig;
    use ipc_types::cell::builtin::cranfield;
    use ur_proto::modes::{RobotMode, SafetyMode};
    use ur_proto::secondary::Chunk;

    fn robot(faults: &[&str]) -> VirtualRobot {
        VirtualRobot::new(&RobotConfig {
            cell: Arc::new(cranfield().unwrap().cell),
            seed: 1,
            noise_seed: None,
            noise_sigma: 0.0,
            faults: faults.iter().map(|f| f.parse::<Fault>().unwrap()).collect(),
            arrivals: Default::default(),
        })
    }

    fn say(r: &mut VirtualRobot, line: &str) -> String {
        handle(line, r).0.to_line().trim_end().to_string()
    }

    #[test]
    fn queries_report_the_robot() {
        let mut r = robot(&[]);
        assert_eq!(say(&mut r, "robotmode"), "Robotmode: RUNNING");
        assert_eq!(say(&mut r, "safetystatus"), "Safetystatus: NORMAL");
        assert_eq!(say(&mut r, "running"), "Program running: false");
        assert_eq!(say(&mut r, "programState"), "STOPPED null");
        assert_eq!(say(&mut r, "is in remote control"), "true");
        assert_eq!(say(&mut r, "load /p/x.urp"), "Loading program: /p/x.urp");
        assert_eq!(say(&mut r, "get loaded program"), "Loaded program: /p/x.urp");
        assert_eq!(say(&mut r, "bogus"), "could not understand: 'bogus'");
        assert_eq!(handle("quit", &mut r), (Reply::Text("Disconnected".into()), true));
    }

    #[test]
    fn pause_play_and_stop_drive_the_program() {
        let mut r = robot(&[]);
        assert_eq!(say(&mut r, "stop"), "Failed to execute: stop");
        r.submit(Chunk::Program("def skill_0_1():\n  sleep(10)\nend\n".into()));
        assert_eq!(say(&mut r, "programState"), "PLAYING skill_0_1");
        r.advance_to(2.0);
        assert_eq!(say(&mut r, "pause"), "Pausing program");
        assert_eq!(say(&mut r, "programState"), "PAUSED skill_0_1");
        r.advance_to(5.0);
        assert_eq!(say(&mut r, "play"), "Starting program");
        assert_eq!(say(&mut r, "stop"), "Stopped");
        assert_eq!(say(&mut r, "running"), "Program running: false");
    }

    #[test]
    fn a_protective_stop_unlocks_only_after_five_seconds() {
        let mut r = robot(&["protective-stop@program=0,at=0.5"]);
        let cell = cranfield().unwrap().cell;
        let program = ur_proto::skill_program::skill_program(&cell, ipc_types::PartId(0), "skill_0_1".into());
        r.submit(Chunk::Program(program.to_script()));
        r.advance_to(100.0);
        assert_eq!(say(&mut r, "safetymode"), "Safetymode: PROTECTIVE_STOP");
        assert_eq!(say(&mut r, "programState"), "PAUSED skill_0_1");
        let stopped_at = r.drain_events().iter().find(|e| e.kind.is_edge() && e.snapshot.program_paused()).unwrap().at;
        let mut early = robot(&["protective-stop@program=0,at=0.5"]);
        early.submit(Chunk::Program(program.to_script()));
        early.advance_to(stopped_at + 4.0);
        assert!(say(&mut early, "unlock protective stop").starts_with("Cannot unlock protective stop"));
        assert_eq!(say(&mut r, "unlock protective stop"), "Protective stop releasing");
        assert_eq!(say(&mut r, "safetymode"), "Safetymode: NORMAL");
        assert_eq!(say(&mut r, "stop"), "Stopped");
    }

    #[test]
    fn an_emergency_stop_needs_the_popup_power_and_brakes() {
        let mut r = robot(&["estop@program=0"]);
        r.submit(Chunk::Program("def a():\n  movel(p[0,-0.3,0.4,3.14159,0,0])\nend\n".into()));
        r.advance_to(100.0);
        assert_eq!(r.safety_mode(), SafetyMode::RobotEmergencyStop);
        assert_eq!(say(&mut r, "power on"), "Failed to execute: power on: the robot is emergency stopped");
        assert_eq!(say(&mut r, "close safety popup"), "closing safety popup");
        assert_eq!(say(&mut r, "power on"), "Powering on");
        assert_eq!(r.robot_mode(), RobotMode::Idle);
        assert_eq!(say(&mut r, "brake release"), "Brake releasing");
        assert_eq!(say(&mut r, "robotmode"), "Robotmode: RUNNING");
    }

    #[test]
    fn local_mode_refuses_changes_and_answers_queries() {
        let mut r = robot(&["local-mode"]);
        assert_eq!(say(&mut r, "is in remote control"), "false");
        assert!(say(&mut r, "power off").starts_with("Command is not allowed"));
        assert_eq!(say(&mut r, "robotmode"), "Robotmode: RUNNING");
    }
}
