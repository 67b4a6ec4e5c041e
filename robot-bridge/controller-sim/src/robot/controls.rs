//! What an operator or the Dashboard server does to the robot: pause, play and stop a program, unlock a protective
//! stop, close a safety pop-up, power and brakes, load a program; each refused as PolyScope refuses it.

use ur_proto::modes::{RobotMode, SafetyMode};
use ur_proto::urscript::OutputBank;

use super::{EventKind, PROTECTIVE_STOP_HOLD, Refused, Registers, RunState, VirtualRobot};
use crate::run_log::RunOutcome;

impl VirtualRobot {
    pub fn pause(&mut self) -> Result<(), Refused> {
        let Some(run) = &mut self.program else { return Err(Refused("Failed to execute: pause".into())) };
        if run.state != RunState::Playing {
            return Err(Refused("Failed to execute: pause".into()));
        }
        let elapsed = self.now - run.step_start;
        let name = run.name.clone();
        self.pose = self.live_pose(self.now);
        if let Some(run) = &mut self.program {
            run.state = RunState::Paused { elapsed };
        }
        self.emit(EventKind::ProgramPaused { name });
        Ok(())
    }

    pub fn play(&mut self) -> Result<(), Refused> {
        let failed = || Refused("Failed to execute: play".into());
        let Some(run) = &self.program else { return Err(failed()) };
        let RunState::Paused { elapsed } = run.state else { return Err(failed()) };
        if self.mode != RobotMode::Running || !self.safety.allows_motion() {
            return Err(failed());
        }
        let name = run.name.clone();
        let now = self.now;
        if let Some(run) = &mut self.program {
            run.step_start = now - elapsed;
            run.state = RunState::Playing;
        }
        self.emit(EventKind::ProgramResumed { name });
        Ok(())
    }

    pub fn stop(&mut self) -> Result<(), Refused> {
        if self.program.is_none() {
            return Err(Refused("Failed to execute: stop".into()));
        }
        self.pose = self.live_pose(self.now);
        self.finish(RunOutcome::Stopped, None);
        Ok(())
    }

    pub fn unlock_protective_stop(&mut self) -> Result<(), Refused> {
        if self.safety != SafetyMode::ProtectiveStop {
            return Ok(());
        }
        if self.protective_stop_at.is_some_and(|at| self.now - at < PROTECTIVE_STOP_HOLD) {
            return Err(Refused(
                "Cannot unlock protective stop until 5s after occurrence. Always inspect cause of protective stop \
                 before unlocking"
                    .into(),
            ));
        }
        self.set_safety(SafetyMode::Normal);
        Ok(())
    }

    fn set_safety(&mut self, mode: SafetyMode) {
        if self.safety != mode {
            self.safety = mode;
            self.protective_stop_at = None;
            self.emit(EventKind::SafetyMode { mode, code: 0, argument: 0 });
        }
    }

    /// Confirms a safety pop-up: after an emergency stop, this stands for the operator releasing the button.
    pub fn close_safety_popup(&mut self) {
        if self.safety.is_emergency_stop() {
            self.set_safety(SafetyMode::Normal);
        }
    }

    pub fn restart_safety(&mut self) {
        self.stop().ok();
        self.set_safety(SafetyMode::Normal);
        self.mode = RobotMode::PowerOff;
    }

    pub fn power_on(&mut self) -> Result<(), Refused> {
        if self.safety.is_emergency_stop() {
            return Err(Refused("Failed to execute: power on: the robot is emergency stopped".into()));
        }
        if self.mode == RobotMode::PowerOff {
            self.mode = RobotMode::Idle;
        }
        Ok(())
    }

    pub fn power_off(&mut self) {
        self.stop().ok();
        self.mode = RobotMode::PowerOff;
    }

    pub fn brake_release(&mut self) -> Result<(), Refused> {
        match self.mode {
            RobotMode::Idle | RobotMode::Running => {
                self.mode = RobotMode::Running;
                Ok(())
            }
            _ => Err(Refused("Failed to execute: brake release: the robot is not powered on".into())),
        }
    }

    pub fn load(&mut self, program: &str) {
        self.loaded = Some(program.to_string());
    }

    pub fn loaded(&self) -> Option<&str> {
        self.loaded.as_deref()
    }

    // RTDE inputs.

    /// Writes the outputs of `bank` selected by `mask`.
    pub fn set_outputs(&mut self, bank: OutputBank, mask: u8, values: u8) {
        let byte = self.outputs.bank(bank);
        *byte = (*byte & !mask) | (values & mask);
    }

    pub fn set_speed_slider(&mut self, fraction: f64) {
        if fraction.is_finite() {
            self.speed_slider = fraction.clamp(0.0, 1.0);
        }
    }

    pub fn registers_mut(&mut self) -> &mut Registers {
        &mut self.registers
    }
}
