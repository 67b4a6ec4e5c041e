//! The bridge's connection state machine, sans-IO: which state it is in, which moves are allowed, and how long
//! to wait before the next connection attempt.
//!
//! `Disconnected -> Connecting -> Idle -> Executing -> Idle`, with `Faulted` beside: a protective or emergency
//! stop holds the bridge there until an operator acknowledges it (never automatically: UR forbids automatic
//! resets of protective stops, and a repeated stop means the application is wrong). A lost connection, in any
//! state, goes back to `Disconnected`; reconnection is bounded (a few attempts with exponential back-off) and a
//! motion in flight when the connection went is never sent again.

use std::fmt;
use std::time::Duration;

use ipc_types::{ExecOutcome, PartId};

/// Why the bridge will not run anything until an operator steps in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    ProtectiveStop,
    EmergencyStop,
}

impl Fault {
    /// The execution outcome that put the bridge here.
    pub fn outcome(self) -> ExecOutcome {
        match self {
            Fault::ProtectiveStop => ExecOutcome::ProtectiveStop,
            Fault::EmergencyStop => ExecOutcome::EmergencyStop,
        }
    }
}

/// What a program runs: a skill, or the move home before an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    Skill(PartId),
    Home,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BridgeState {
    Disconnected,
    /// Attempt `attempt` (from 1) is under way.
    Connecting {
        attempt: u32,
    },
    Idle,
    Executing(Motion),
    Faulted(Fault),
}

impl BridgeState {
    /// The state as the wire codes tell it (without the attempt, motion or fault).
    pub fn wire(&self) -> ipc_wire::BridgeState {
        use ipc_wire::BridgeState as Wire;
        match self {
            BridgeState::Disconnected => Wire::Disconnected,
            BridgeState::Connecting { .. } => Wire::Connecting,
            BridgeState::Idle => Wire::Idle,
            BridgeState::Executing(_) => Wire::Executing,
            BridgeState::Faulted(_) => Wire::Faulted,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            BridgeState::Disconnected => "disconnected",
            BridgeState::Connecting { .. } => "connecting",
            BridgeState::Idle => "idle",
            BridgeState::Executing(_) => "executing",
            BridgeState::Faulted(_) => "faulted",
        }
    }
}

impl fmt::Display for BridgeState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BridgeState::Connecting { attempt } => write!(f, "connecting (attempt {attempt})"),
            BridgeState::Executing(Motion::Skill(k)) => write!(f, "executing skill {}", k.0),
            BridgeState::Executing(Motion::Home) => f.write_str("executing the move home"),
            BridgeState::Faulted(Fault::ProtectiveStop) => {
                f.write_str("faulted: a protective stop awaits an operator's acknowledgement")
            }
            BridgeState::Faulted(Fault::EmergencyStop) => {
                f.write_str("faulted: an emergency stop awaits an operator's recovery")
            }
            other => f.write_str(other.name()),
        }
    }
}

/// Exponential back-off between connection attempts, bounded in count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Backoff {
    pub first: Duration,
    pub max: Duration,
    pub attempts: u32,
}

impl Default for Backoff {
    fn default() -> Backoff {
        Backoff { first: Duration::from_millis(100), max: Duration::from_secs(5), attempts: 6 }
    }
}

impl Backoff {
    /// The wait after failed attempt `attempt` (from 1), or None when the attempts are used up.
    pub fn after(&self, attempt: u32) -> Option<Duration> {
        (attempt < self.attempts).then(|| {
            let factor = 1u32.checked_shl(attempt.saturating_sub(1)).unwrap_or(u32::MAX);
            self.first.saturating_mul(factor).min(self.max)
        })
    }
}

/// A move the state machine does not allow; the bridge answers it as a refusal, never by running anything.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("the bridge is {state}: cannot {action}")]
pub struct NotAllowed {
    pub state: String,
    pub action: &'static str,
}

#[derive(Debug, Clone)]
pub struct StateMachine {
    state: BridgeState,
    backoff: Backoff,
}

impl StateMachine {
    pub fn new(backoff: Backoff) -> StateMachine {
        StateMachine { state: BridgeState::Disconnected, backoff }
    }

    pub fn state(&self) -> BridgeState {
        self.state
    }

    fn refuse(&self, action: &'static str) -> NotAllowed {
        NotAllowed { state: self.state.to_string(), action }
    }

    /// A connection attempt starts.
    pub fn connecting(&mut self) -> Result<u32, NotAllowed> {
        let attempt = match self.state {
            BridgeState::Disconnected => 1,
            BridgeState::Connecting { attempt } => attempt + 1,
            _ => return Err(self.refuse("connect")),
        };
        self.state = BridgeState::Connecting { attempt };
        Ok(attempt)
    }

    /// The attempt failed: how long to wait before the next, or None (back to `Disconnected`) when the bounded
    /// attempts are used up.
    pub fn connect_failed(&mut self) -> Option<Duration> {
        let BridgeState::Connecting { attempt } = self.state else { return None };
        let wait = self.backoff.after(attempt);
        if wait.is_none() {
            self.state = BridgeState::Disconnected;
        }
        wait
    }

    /// Connected; `holding` is a stop the controller reported at once (a bridge restarted during a protective
    /// stop comes up faulted, not idle).
    pub fn connected(&mut self, holding: Option<Fault>) {
        self.state = holding.map_or(BridgeState::Idle, BridgeState::Faulted);
    }

    /// A program is about to be sent.
    pub fn begin(&mut self, motion: Motion) -> Result<(), NotAllowed> {
        if self.state != BridgeState::Idle {
            return Err(self.refuse("run a motion"));
        }
        self.state = BridgeState::Executing(motion);
        Ok(())
    }

    /// The program's verdict.
    pub fn finished(&mut self, outcome: ExecOutcome) {
        self.state = match outcome {
            ExecOutcome::ProtectiveStop => BridgeState::Faulted(Fault::ProtectiveStop),
            ExecOutcome::EmergencyStop => BridgeState::Faulted(Fault::EmergencyStop),
            ExecOutcome::ConnectionLost => BridgeState::Disconnected,
            _ => BridgeState::Idle,
        };
    }

    /// The controller reported a stop outside any program (an emergency stop button pressed while idle).
    pub fn stopped_outside_a_program(&mut self, fault: Fault) {
        if matches!(self.state, BridgeState::Idle) {
            self.state = BridgeState::Faulted(fault);
        }
    }

    /// Any connection to the controller was lost.
    pub fn lost(&mut self) {
        self.state = BridgeState::Disconnected;
    }

    /// The fault holding the bridge, if any.
    pub fn fault(&self) -> Option<Fault> {
        match self.state {
            BridgeState::Faulted(f) => Some(f),
            _ => None,
        }
    }

    /// An operator acknowledged the stop and the controller's recovery succeeded.
    pub fn fault_cleared(&mut self) -> Result<(), NotAllowed> {
        if self.fault().is_none() {
            return Err(self.refuse("clear a fault"));
        }
        self.state = BridgeState::Idle;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn connected() -> StateMachine {
        let mut m = StateMachine::new(Backoff::default());
        m.connecting().expect("from disconnected");
        m.connected(None);
        m
    }

    #[test]
    fn a_skill_runs_only_from_idle() {
        let mut m = StateMachine::new(Backoff::default());
        assert!(m.begin(Motion::Home).is_err(), "not while disconnected");
        let mut m = connected();
        m.begin(Motion::Skill(PartId(2))).expect("idle");
        assert_eq!(m.state(), BridgeState::Executing(Motion::Skill(PartId(2))));
        let refused = m.begin(Motion::Home).expect_err("one motion at a time");
        assert!(refused.to_string().contains("executing skill 2"), "{refused}");
        m.finished(ExecOutcome::Completed);
        assert_eq!(m.state(), BridgeState::Idle);
        for state in [BridgeState::Disconnected, BridgeState::Connecting { attempt: 2 }, BridgeState::Idle] {
            assert_eq!(state.wire().name(), state.name());
        }
    }

    #[test]
    fn stops_hold_the_bridge_until_cleared() {
        for (outcome, fault) in
            [(ExecOutcome::ProtectiveStop, Fault::ProtectiveStop), (ExecOutcome::EmergencyStop, Fault::EmergencyStop)]
        {
            let mut m = connected();
            m.begin(Motion::Skill(PartId(0))).expect("idle");
            m.finished(outcome);
            assert_eq!(m.fault(), Some(fault));
            assert!(m.begin(Motion::Home).is_err(), "nothing runs while faulted");
            m.fault_cleared().expect("faulted");
            assert_eq!(m.state(), BridgeState::Idle);
            assert!(m.fault_cleared().is_err(), "nothing to clear");
        }
    }

    #[test]
    fn other_failures_leave_the_bridge_ready_and_a_lost_connection_disconnected() {
        for outcome in [ExecOutcome::RuntimeException, ExecOutcome::Timeout, ExecOutcome::Rejected] {
            let mut m = connected();
            m.begin(Motion::Home).expect("idle");
            m.finished(outcome);
            assert_eq!(m.state(), BridgeState::Idle, "{outcome}");
        }
        let mut m = connected();
        m.begin(Motion::Home).expect("idle");
        m.finished(ExecOutcome::ConnectionLost);
        assert_eq!(m.state(), BridgeState::Disconnected);
    }

    #[test]
    fn a_bridge_restarted_during_a_stop_comes_up_faulted() {
        let mut m = StateMachine::new(Backoff::default());
        m.connecting().expect("from disconnected");
        m.connected(Some(Fault::ProtectiveStop));
        assert_eq!(m.fault(), Some(Fault::ProtectiveStop));
    }

    #[test]
    fn reconnection_backs_off_and_gives_up() {
        let backoff = Backoff { first: Duration::from_millis(100), max: Duration::from_millis(350), attempts: 4 };
        let mut m = StateMachine::new(backoff);
        let mut waits = Vec::new();
        loop {
            m.connecting().expect("allowed while disconnected or connecting");
            match m.connect_failed() {
                Some(w) => waits.push(w.as_millis()),
                None => break,
            }
        }
        assert_eq!(waits, vec![100, 200, 350]);
        assert_eq!(m.state(), BridgeState::Disconnected);
        assert!(m.connecting().is_ok(), "a later request may try again");
    }
}
