//! Watching one program run on a UR controller, sans-IO: what the controller reports in, a verdict out.
//!
//! The time comes from RTDE alone: the `timestamp` of the first sample in which the program plays and of the
//! first in which it has stopped (or was paused by a protective stop) are the controller-clock edges, so PC jitter
//! never enters a measured duration. The reasons come from the primary interface's messages (runtime exceptions,
//! errors that refused the program, its key messages), which travel on another socket and so may arrive a little
//! before or after the RTDE edge: a stopped program is judged once the primary interface has said it stopped too,
//! or after a short grace on the wall clock.
//!
//! Deadlines: the program must start within [`START_GUARD_WALL_S`] of wall time (starting is the PC's and the
//! network's latency, not robot motion); once started it must end within its budget of controller time, with a
//! wall-clock guard in case the controller's clock stops reaching us. Every method takes the wall time elapsed
//! since the program was sent (the time the bridge itself was stopped left out, see the adapter), so the watcher
//! itself never reads a clock.
//!
//! The controller's clock is checked against the bridge's while the program runs: a timestamp below the one
//! before (the clock stepped back: a reboot, a reset, a hostile device), or one that stands still while samples
//! keep arriving for [`STALL_WALL_S`] of the bridge's time, or a run that ends no later than it started, makes the
//! measured duration doubtful. The program is still judged as it ended; a completed one carries the doubt as its
//! detail (a completed result's detail is otherwise empty, docs/wire.md), and the planner learns no time from it.

use ipc_types::ExecOutcome;
use ipc_types::cell::Pose;

use ur_proto::modes::{RuntimeState, robot_status, safety_status};
use ur_proto::primary::ReportLevel;
use ur_proto::skill_program::from_ur_pose;
use ur_proto::urscript::UrPose;

/// Wall seconds a sent program has to start.
pub const START_GUARD_WALL_S: f64 = 5.0;
/// Wall seconds to wait, after the RTDE stop edge, for the primary interface's account of the end.
pub const END_GRACE_WALL_S: f64 = 0.25;
/// Wall seconds added to the controller-time budget for the wall-clock guard.
pub const WALL_GUARD_MARGIN_S: f64 = 5.0;
/// Wall seconds the controller clock may stand still, while samples keep arriving, before its time is doubted.
pub const STALL_WALL_S: f64 = 1.0;
/// How far (metres) from the program's last target the tool may stop and still count as having arrived.
pub const ARRIVED: f64 = 1e-3;

/// The budget of controller time a program gets ([`ipc_types::trajectory::program_budget_s`], the planner's too).
pub fn budget(nominal_s: f64) -> f64 {
    ipc_types::trajectory::program_budget_s(nominal_s)
}

/// One RTDE sample of the recipe the bridge subscribes to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Controller clock, seconds.
    pub t: f64,
    pub runtime: RuntimeState,
    /// The tool pose in the base frame.
    pub tcp: UrPose,
    pub robot_bits: u32,
    pub safety_bits: u32,
    /// `actual_digital_output_bits`.
    pub outputs: u64,
    /// `actual_digital_input_bits`: standard 0-7, configurable 8-15, tool 16-17.
    pub inputs: u64,
}

impl Sample {
    pub fn program_running(&self) -> bool {
        self.runtime == RuntimeState::Playing || self.robot_bits & robot_status::PROGRAM_RUNNING != 0
    }

    pub fn protective_stopped(&self) -> bool {
        self.safety_bits & safety_status::PROTECTIVE_STOPPED != 0
    }

    pub fn emergency_stopped(&self) -> bool {
        self.safety_bits
            & (safety_status::EMERGENCY_STOPPED
                | safety_status::ROBOT_EMERGENCY_STOPPED
                | safety_status::SYSTEM_EMERGENCY_STOPPED)
            != 0
    }

    pub fn powered(&self) -> bool {
        self.robot_bits & robot_status::POWER_ON != 0
    }
}

/// What the primary interface said that matters to a running program.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerMessage {
    ProgramStarted { name: String },
    ProgramStopped { name: String },
    RuntimeException { line: u32, column: u32, text: String },
    Error { code: i32, level: ReportLevel, text: String },
}

/// How a watched program ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub outcome: ExecOutcome,
    /// Controller clock at the start edge (at the refusal, or at the last sample seen, for a program that never
    /// started).
    pub start_s: f64,
    pub end_s: f64,
    /// The tool pose (base frame) at the end, when a sample showed it.
    pub final_tcp: Option<UrPose>,
    pub detail: String,
    /// The program may still be running or paused on the controller: the caller must stop it.
    pub needs_stop: bool,
}

impl Verdict {
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Sent; the start edge has not come.
    Sent,
    Running {
        start: f64,
    },
    /// The stop edge came at controller time `end`, `wall` seconds after sending; waiting for the primary
    /// interface to confirm.
    Stopped {
        start: f64,
        end: f64,
        wall: f64,
        sample: Sample,
    },
}

/// One program from sending to its verdict.
#[derive(Debug, Clone)]
pub struct Watch {
    program: String,
    target: Pose,
    budget: f64,
    phase: Phase,
    last: Option<Sample>,
    exception: Option<String>,
    refusal: Option<String>,
    stopped_reported: bool,
    /// Why the controller's clock cannot be trusted for this run, once seen.
    clock_doubt: Option<String>,
    /// The controller time that stands still, and the wall time it was first seen.
    standing: Option<(f64, f64)>,
}

impl Watch {
    /// Watches `program`, whose last motion goes to `target` (base frame) and which may take `budget` seconds of
    /// controller time; `last` is the latest sample before it was sent.
    pub fn new(program: String, target: Pose, budget: f64, last: Option<Sample>) -> Watch {
        Watch {
            program,
            target,
            budget,
            phase: Phase::Sent,
            last,
            exception: None,
            refusal: None,
            stopped_reported: false,
            clock_doubt: None,
            standing: None,
        }
    }

    /// Compares one sample of the running program with the one before: the controller's clock must run forward.
    fn check_clock(&mut self, previous: Option<Sample>, sample: &Sample, wall: f64) {
        let Some(previous) = previous else { return };
        if sample.t < previous.t {
            self.clock_doubt.get_or_insert_with(|| {
                format!(
                    "the controller clock stepped back by {:.3} s while the program ran (from {:.3} s to {:.3} s)",
                    previous.t - sample.t,
                    previous.t,
                    sample.t
                )
            });
            self.standing = None;
        } else if sample.t == previous.t {
            let (t, since) = *self.standing.get_or_insert((sample.t, wall));
            if wall - since > STALL_WALL_S {
                self.clock_doubt.get_or_insert_with(|| {
                    format!(
                        "the controller clock stood still at {t:.3} s for {:.2} s of the bridge's time while the program ran",
                        wall - since
                    )
                });
            }
        } else {
            self.standing = None;
        }
    }

    pub fn program(&self) -> &str {
        &self.program
    }

    /// The controller-time deadline of the run, once it has started.
    pub fn deadline(&self) -> Option<f64> {
        match self.phase {
            Phase::Running { start } | Phase::Stopped { start, .. } => Some(start + self.budget),
            Phase::Sent => None,
        }
    }

    pub fn on_message(&mut self, message: &ControllerMessage, wall: f64) -> Option<Verdict> {
        match message {
            ControllerMessage::ProgramStopped { name } if *name == self.program => self.stopped_reported = true,
            ControllerMessage::RuntimeException { line, column, text } => {
                self.exception
                    .get_or_insert_with(|| format!("runtime exception at line {line}, column {column}: {text}"));
            }
            ControllerMessage::Error { code, level, text } if is_refusal(*level) => {
                self.refusal.get_or_insert_with(|| format!("controller error C{code} ({level:?}): {text}"));
            }
            _ => {}
        }
        self.judge(wall)
    }

    pub fn on_sample(&mut self, sample: &Sample, wall: f64) -> Option<Verdict> {
        let previous = self.last.replace(*sample);
        match self.phase {
            Phase::Sent if sample.runtime == RuntimeState::Playing => self.phase = Phase::Running { start: sample.t },
            Phase::Sent => {}
            Phase::Running { start } => {
                self.check_clock(previous, sample, wall);
                if sample.protective_stopped() {
                    let detail = "protective stop: the program is paused; an operator must acknowledge the stop";
                    return Some(self.verdict(ExecOutcome::ProtectiveStop, start, sample, detail.into(), true));
                }
                // A pause that is not a protective stop (the pendant, the Dashboard) is waited out to the deadline.
                if sample.runtime == RuntimeState::Stopped {
                    self.phase = Phase::Stopped { start, end: sample.t, wall, sample: *sample };
                } else if sample.t > start + self.budget {
                    let detail = format!("no end within its budget of {:.2} s of controller time", self.budget);
                    return Some(self.verdict(ExecOutcome::Timeout, start, sample, detail, true));
                }
            }
            Phase::Stopped { .. } => {}
        }
        self.judge(wall)
    }

    /// Nothing arrived; `wall` seconds have passed since sending. Gives the verdict a deadline forces.
    pub fn on_wall(&mut self, wall: f64) -> Option<Verdict> {
        self.judge(wall)
    }

    /// The connection went while the program was out: whether the arm finished is unknown, and the program is
    /// never sent again.
    pub fn on_lost(&self, why: String) -> Verdict {
        if let Phase::Stopped { start, sample, .. } = self.phase {
            // The stop edge came before the connection went: the program's end is known on the controller clock
            // (a bridge stopped for a while finds it among what was queued, the controller having given up on it).
            return self.ended(start, &sample);
        }
        let t = self.last.map_or(0.0, |s| s.t);
        let start_s = match self.phase {
            Phase::Running { start } | Phase::Stopped { start, .. } => start,
            Phase::Sent => t,
        };
        Verdict {
            outcome: ExecOutcome::ConnectionLost,
            start_s,
            end_s: t.max(start_s),
            final_tcp: self.last.map(|s| s.tcp),
            detail: why,
            needs_stop: false,
        }
    }

    fn judge(&mut self, wall: f64) -> Option<Verdict> {
        match self.phase {
            Phase::Sent => {
                let t = self.last.map_or(0.0, |s| s.t);
                let at_last = |outcome, detail: String| Verdict {
                    outcome,
                    start_s: t,
                    end_s: t,
                    final_tcp: self.last.map(|s| s.tcp),
                    detail,
                    needs_stop: false,
                };
                if let Some(e) = &self.exception {
                    return Some(at_last(ExecOutcome::RuntimeException, e.clone()));
                }
                if let Some(r) = &self.refusal {
                    return Some(at_last(ExecOutcome::Rejected, r.clone()));
                }
                (wall > START_GUARD_WALL_S).then(|| {
                    at_last(
                        ExecOutcome::Rejected,
                        format!("the controller did not start the program within {START_GUARD_WALL_S} s"),
                    )
                })
            }
            Phase::Running { start } => (wall > self.budget + WALL_GUARD_MARGIN_S).then(|| {
                let detail = format!(
                    "no end within {:.2} s of wall time (the controller's clock stopped reaching the bridge)",
                    self.budget + WALL_GUARD_MARGIN_S
                );
                let last = self.last.unwrap_or_else(|| empty_sample(start));
                self.verdict(ExecOutcome::Timeout, start, &last, detail, true)
            }),
            Phase::Stopped { start, sample, wall: stopped_at, .. } => {
                if !self.stopped_reported && self.exception.is_none() && wall < stopped_at + END_GRACE_WALL_S {
                    return None;
                }
                Some(self.ended(start, &sample))
            }
        }
    }

    /// The program stopped by itself: why?
    fn ended(&self, start: f64, sample: &Sample) -> Verdict {
        if let Some(e) = &self.exception {
            return self.verdict(ExecOutcome::RuntimeException, start, sample, e.clone(), false);
        }
        if sample.emergency_stopped() || !sample.powered() {
            let detail = "emergency stop: the arm is powered off; an operator must recover it".to_string();
            return self.verdict(ExecOutcome::EmergencyStop, start, sample, detail, false);
        }
        let tool = from_ur_pose(&sample.tcp);
        let off = (tool.translation.vector - self.target.translation.vector).norm();
        if off <= ARRIVED {
            let end = match self.phase {
                Phase::Stopped { end, .. } => end,
                _ => sample.t,
            };
            let doubt = self.clock_doubt.clone().or_else(|| {
                (end <= start).then(|| {
                    format!(
                        "the controller clock did not run forward over the program (start {start:.3} s, end {end:.3} s)"
                    )
                })
            });
            self.verdict(ExecOutcome::Completed, start, sample, doubt.unwrap_or_default(), false)
        } else {
            let detail = format!("the program ended {:.1} mm before its last target (stopped or replaced)", off * 1e3);
            self.verdict(ExecOutcome::Interrupted, start, sample, detail, false)
        }
    }

    fn verdict(&self, outcome: ExecOutcome, start: f64, end: &Sample, detail: String, needs_stop: bool) -> Verdict {
        let end_s = match self.phase {
            Phase::Stopped { end, .. } => end,
            _ => end.t,
        };
        Verdict { outcome, start_s: start, end_s, final_tcp: Some(end.tcp), detail, needs_stop }
    }
}

fn is_refusal(level: ReportLevel) -> bool {
    matches!(level, ReportLevel::Violation | ReportLevel::Fault | ReportLevel::CriticalFault)
}

fn empty_sample(t: f64) -> Sample {
    Sample {
        t,
        runtime: RuntimeState::Other(u32::MAX),
        tcp: [0.0; 6],
        robot_bits: 0,
        safety_bits: 0,
        outputs: 0,
        inputs: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    const NORMAL: u32 = safety_status::NORMAL_MODE;
    const POWERED: u32 = robot_status::POWER_ON;
    const RUNNING: u32 = robot_status::POWER_ON | robot_status::PROGRAM_RUNNING;

    fn target() -> Pose {
        Pose::from_parts(Translation3::new(0.3, 0.1, 0.2), UnitQuaternion::identity())
    }

    fn sample(t: f64, runtime: RuntimeState, at: [f64; 3], robot_bits: u32, safety_bits: u32) -> Sample {
        Sample { t, runtime, tcp: [at[0], at[1], at[2], 0.0, 0.0, 0.0], robot_bits, safety_bits, outputs: 0, inputs: 0 }
    }

    fn watch() -> Watch {
        let idle = sample(10.0, RuntimeState::Stopped, [0.0, 0.0, 0.5], POWERED, NORMAL);
        Watch::new("skill_2_7".into(), target(), budget(4.0), Some(idle))
    }

    fn stopped_key() -> ControllerMessage {
        ControllerMessage::ProgramStopped { name: "skill_2_7".into() }
    }

    #[test]
    fn a_run_to_its_target_is_completed_between_its_rtde_edges() {
        let mut w = watch();
        assert_eq!(w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01), None);
        assert_eq!(w.deadline(), Some(10.5 + budget(4.0)));
        assert_eq!(w.on_sample(&sample(14.25, RuntimeState::Stopped, [0.3, 0.1, 0.2], POWERED, NORMAL), 0.05), None);
        let v = w.on_message(&stopped_key(), 0.06).expect("judged once the primary interface confirms");
        assert_eq!(v.outcome, ExecOutcome::Completed);
        assert_eq!((v.start_s, v.end_s), (10.5, 14.25));
        assert!((v.duration_s() - 3.75).abs() < 1e-12);
        assert!(!v.needs_stop);
    }

    #[test]
    fn without_the_primary_account_the_end_is_judged_after_the_grace() {
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        assert_eq!(w.on_sample(&sample(14.0, RuntimeState::Stopped, [0.3, 0.1, 0.2], POWERED, NORMAL), 0.05), None);
        assert_eq!(w.on_wall(0.05 + END_GRACE_WALL_S / 2.0), None);
        let v = w.on_wall(0.06 + END_GRACE_WALL_S).expect("grace over");
        assert_eq!(v.outcome, ExecOutcome::Completed);
    }

    #[test]
    fn an_end_away_from_the_target_is_an_interruption() {
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        w.on_sample(&sample(12.0, RuntimeState::Stopped, [0.2, 0.1, 0.2], POWERED, NORMAL), 0.02);
        let v = w.on_message(&stopped_key(), 0.03).expect("judged");
        assert_eq!(v.outcome, ExecOutcome::Interrupted);
        assert!(v.detail.contains("100.0 mm"), "{}", v.detail);
    }

    #[test]
    fn a_protective_stop_is_judged_at_once_and_the_program_must_be_stopped() {
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        let stop = safety_status::PROTECTIVE_STOPPED | safety_status::STOPPED_DUE_TO_SAFETY;
        let v = w.on_sample(&sample(11.0, RuntimeState::Paused, [0.15, 0.0, 0.4], POWERED, stop), 0.02).expect("now");
        assert_eq!(v.outcome, ExecOutcome::ProtectiveStop);
        assert_eq!(v.end_s, 11.0);
        assert!(v.needs_stop);
    }

    #[test]
    fn an_emergency_stop_ends_the_program_unpowered() {
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        let estop = safety_status::ROBOT_EMERGENCY_STOPPED | safety_status::EMERGENCY_STOPPED;
        w.on_sample(&sample(11.0, RuntimeState::Stopped, [0.15, 0.0, 0.4], 0, estop), 0.02);
        let v = w.on_message(&stopped_key(), 0.03).expect("judged");
        assert_eq!(v.outcome, ExecOutcome::EmergencyStop);
    }

    #[test]
    fn a_runtime_exception_names_its_line_whichever_socket_is_first() {
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        let e = ControllerMessage::RuntimeException { line: 4, column: 3, text: "runtime_error:x:".into() };
        assert_eq!(w.on_message(&e, 0.02), None, "the program has not stopped yet");
        let v = w.on_sample(&sample(11.0, RuntimeState::Stopped, [0.1, 0.0, 0.4], POWERED, NORMAL), 0.03).expect("now");
        assert_eq!(v.outcome, ExecOutcome::RuntimeException);
        assert!(v.detail.contains("line 4, column 3"), "{}", v.detail);
    }

    #[test]
    fn a_refused_program_is_rejected_and_a_silent_one_after_the_start_guard() {
        let mut w = watch();
        let refusal = ControllerMessage::Error {
            code: 210,
            level: ReportLevel::Violation,
            text: "URScript refused: local control".into(),
        };
        let v = w.on_message(&refusal, 0.01).expect("refused");
        assert_eq!(v.outcome, ExecOutcome::Rejected);
        assert!(v.detail.contains("C210"), "{}", v.detail);
        assert_eq!(v.duration_s(), 0.0);

        let mut silent = watch();
        assert_eq!(silent.on_wall(START_GUARD_WALL_S - 0.1), None);
        assert_eq!(silent.on_wall(START_GUARD_WALL_S + 0.1).map(|v| v.outcome), Some(ExecOutcome::Rejected));
    }

    #[test]
    fn deadlines_run_on_the_controller_clock_with_a_wall_guard() {
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        let late = 10.5 + budget(4.0) + 0.01;
        let v =
            w.on_sample(&sample(late, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.02).expect("late");
        assert_eq!(v.outcome, ExecOutcome::Timeout);
        assert!(v.needs_stop);

        let mut stalled = watch();
        stalled.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        assert_eq!(stalled.on_wall(budget(4.0)), None);
        let v = stalled.on_wall(budget(4.0) + WALL_GUARD_MARGIN_S + 0.1).expect("guard");
        assert_eq!(v.outcome, ExecOutcome::Timeout);
        assert!(v.detail.contains("wall time"), "{}", v.detail);
    }

    #[test]
    fn a_clock_that_steps_back_or_stands_still_makes_a_completed_time_doubtful() {
        let run = |times: &[(f64, f64)]| {
            let mut w = watch();
            w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
            for (t, wall) in times {
                w.on_sample(&sample(*t, RuntimeState::Playing, [0.2, 0.0, 0.3], RUNNING, NORMAL), *wall);
            }
            let (t, wall) = times.last().copied().unwrap_or((10.5, 0.01));
            let end = t.max(1.0) + 0.5;
            let ended = w.on_sample(&sample(end, RuntimeState::Stopped, [0.3, 0.1, 0.2], POWERED, NORMAL), wall + 0.01);
            ended.or_else(|| w.on_message(&stopped_key(), wall + 0.02)).expect("judged")
        };
        let clean = run(&[(11.0, 0.5), (12.0, 1.5)]);
        assert_eq!((clean.outcome, clean.detail.as_str()), (ExecOutcome::Completed, ""));

        let back = run(&[(11.0, 0.5), (1.8, 1.0)]);
        assert_eq!(back.outcome, ExecOutcome::Completed);
        assert!(back.detail.contains("stepped back by 9.200 s"), "{}", back.detail);
        assert!(back.duration_s() < 0.0);

        let standing: Vec<(f64, f64)> = (0..20).map(|i| (11.0, 0.5 + 0.1 * f64::from(i))).collect();
        let stalled = run(&standing);
        assert!(stalled.detail.contains("stood still"), "{}", stalled.detail);
        // The same reading twice (an edge's package and the periodic one) is no stall.
        assert_eq!(run(&[(11.0, 0.5), (11.0, 0.51), (12.0, 1.0)]).detail, "");

        // Start and end edges on one reading: no time ran on the controller's clock.
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        w.on_sample(&sample(10.5, RuntimeState::Stopped, [0.3, 0.1, 0.2], POWERED, NORMAL), 0.02);
        let zero = w.on_message(&stopped_key(), 0.03).expect("judged");
        assert!(zero.detail.contains("did not run forward"), "{}", zero.detail);
    }

    #[test]
    fn a_stop_edge_seen_before_the_connection_went_is_the_programs_end() {
        let mut w = watch();
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        assert_eq!(w.on_sample(&sample(14.25, RuntimeState::Stopped, [0.3, 0.1, 0.2], POWERED, NORMAL), 0.05), None);
        let v = w.on_lost("the controller dropped a client that did not read".into());
        assert_eq!((v.outcome, v.start_s, v.end_s), (ExecOutcome::Completed, 10.5, 14.25));
        // Without the stop edge the end is unknown.
        let mut running = watch();
        running.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.01);
        assert_eq!(running.on_lost("gone".into()).outcome, ExecOutcome::ConnectionLost);
    }

    #[test]
    fn a_warning_is_not_a_refusal_and_another_programs_stop_is_not_ours() {
        let mut w = watch();
        let warning = ControllerMessage::Error { code: 1, level: ReportLevel::Warning, text: "speed".into() };
        assert_eq!(w.on_message(&warning, 0.01), None);
        w.on_sample(&sample(10.5, RuntimeState::Playing, [0.1, 0.0, 0.4], RUNNING, NORMAL), 0.02);
        w.on_sample(&sample(12.0, RuntimeState::Stopped, [0.3, 0.1, 0.2], POWERED, NORMAL), 0.03);
        assert_eq!(w.on_message(&ControllerMessage::ProgramStopped { name: "skill_1_6".into() }, 0.04), None);
    }
}
