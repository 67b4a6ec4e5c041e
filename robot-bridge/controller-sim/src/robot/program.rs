//! A program as the virtual robot runs it: a list of timed steps (a straight move under the trapezoidal profile,
//! a wait, an output, a tool offset, ...), and where a running program is in it.

use ipc_types::PartId;
use ipc_types::cell::Pose;
use ipc_types::trajectory::Trapezoid;
use ur_proto::urscript::{OutputBank, UrPose};

use crate::faults::ProgramFaultKind;

#[derive(Debug, Clone)]
pub(super) enum StepKind {
    Move { target: Pose, speed: f64, acceleration: f64, fixed_time: f64, profile: Trapezoid },
    Wait { seconds: f64 },
    Set { bank: OutputBank, pin: u8, value: bool },
    Tcp { pose: UrPose },
    Payload { mass: f64 },
    Text { text: String },
}

#[derive(Debug, Clone)]
pub(super) struct Step {
    pub(super) kind: StepKind,
    pub(super) line: u32,
    pub(super) column: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum RunState {
    Playing,
    /// `elapsed`: time into the current step when it paused.
    Paused {
        elapsed: f64,
    },
    /// Past its last step, never ending (an injected fault).
    Hanging,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Armed {
    pub(super) kind: ProgramFaultKind,
    /// A `clock-back`'s step, seconds.
    pub(super) by_s: f64,
    /// The step it strikes in (None: at once).
    pub(super) step: Option<usize>,
    pub(super) fraction: f64,
}

#[derive(Debug, Clone)]
pub(super) struct Running {
    pub(super) index: u64,
    pub(super) name: String,
    pub(super) skill: Option<PartId>,
    pub(super) start: f64,
    pub(super) stretch: f64,
    pub(super) steps: Vec<Step>,
    pub(super) pc: usize,
    pub(super) step_start: f64,
    pub(super) from: Pose,
    pub(super) state: RunState,
    pub(super) armed: Vec<Armed>,
    pub(super) never_ends: bool,
    /// Its run record is out already (a protective stop records the run when the robot stops).
    pub(super) recorded: bool,
}

impl Running {
    pub(super) fn duration(&self, step: &Step) -> f64 {
        match &step.kind {
            StepKind::Move { profile, fixed_time, .. } => {
                if *fixed_time > 0.0 {
                    *fixed_time * self.stretch
                } else {
                    profile.duration() * self.stretch
                }
            }
            StepKind::Wait { seconds } => seconds * self.stretch,
            _ => 0.0,
        }
    }

    pub(super) fn pose_at(&self, elapsed: f64) -> Option<Pose> {
        let step = self.steps.get(self.pc)?;
        let StepKind::Move { target, profile, .. } = &step.kind else { return None };
        let duration = self.duration(step);
        let s = if duration > 0.0 { (elapsed / duration).clamp(0.0, 1.0) } else { 1.0 };
        let f = profile.fraction_at(s * profile.duration());
        Some(interpolate(&self.from, target, if profile.duration() > 0.0 { f } else { s }))
    }
}

pub(super) fn interpolate(a: &Pose, b: &Pose, f: f64) -> Pose {
    let t = a.translation.vector.lerp(&b.translation.vector, f);
    let r = a.rotation.try_slerp(&b.rotation, f, 1e-9).unwrap_or(if f < 0.5 { a.rotation } else { b.rotation });
    Pose::from_parts(t.into(), r)
}

/// Each move starts where the one before it ends (moves are absolute): its profile spans that distance.
pub(super) fn profile_moves(steps: &mut [Step], start: Pose) {
    let mut at = start;
    for step in steps {
        if let StepKind::Move { target, speed, acceleration, profile, .. } = &mut step.kind {
            let length = (target.translation.vector - at.translation.vector).norm();
            *profile = Trapezoid::new(length, *speed, *acceleration);
            at = *target;
        }
    }
}
