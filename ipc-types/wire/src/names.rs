//! Service names: one root per cell, so runs of different cells never meet (and `--ipc-prefix` separates runs of
//! the same cell).

/// The service names of one cell's process set.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    root: String,
}

impl ServiceNames {
    pub fn new(cell_name: &str) -> ServiceNames {
        ServiceNames { root: format!("twinplan/{cell_name}") }
    }

    /// Request-response `EvalRequest` -> `EvalResult`, served by simulator `instance` alone.
    pub fn eval(&self, instance: u32) -> String {
        format!("{}/twin/{instance}/eval", self.root)
    }

    /// Event: the planner notifies simulator `instance` that a request is waiting (event id `EVENT_REQUEST`).
    pub fn eval_requested(&self, instance: u32) -> String {
        format!("{}/twin/{instance}/eval/requested", self.root)
    }

    /// Event: a simulator notifies the planner that an answer is waiting (event id = the simulator's instance + 1).
    pub fn eval_answered(&self) -> String {
        format!("{}/twin/answered", self.root)
    }

    /// Publish-subscribe `SimAnnouncement`: simulators say they are there.
    pub fn announcements(&self) -> String {
        format!("{}/twin/announce", self.root)
    }

    /// Event paired with `announcements` (event id = the simulator's instance + 1).
    pub fn announced(&self) -> String {
        format!("{}/twin/announced", self.root)
    }

    /// Request-response `OperatorRequest` -> `OperatorReply`, served by the planner.
    pub fn planner_command(&self) -> String {
        format!("{}/planner/command", self.root)
    }

    /// Publish-subscribe `PlannerStatus`, history 1.
    pub fn status(&self) -> String {
        format!("{}/planner/status", self.root)
    }

    /// Request-response `BridgeRequest` -> `BridgeReply`, served by the cell's one bridge.
    pub fn bridge_exec(&self) -> String {
        format!("{}/bridge/exec", self.root)
    }

    /// Event: a caller notifies the bridge that a request is waiting (event id `EVENT_REQUEST`).
    pub fn bridge_requested(&self) -> String {
        format!("{}/bridge/exec/requested", self.root)
    }

    /// Event: the bridge notifies its callers that a reply is waiting (event id `EVENT_BRIDGE_ANSWER`).
    pub fn bridge_answered(&self) -> String {
        format!("{}/bridge/answered", self.root)
    }

    /// Publish-subscribe `TimingSample`: completed runs' times, for observers.
    pub fn timing(&self) -> String {
        format!("{}/bridge/timing", self.root)
    }

    /// Publish-subscribe `BridgeStatus`, history 1.
    pub fn bridge_status(&self) -> String {
        format!("{}/bridge/status", self.root)
    }
}

/// Event id of "a request is waiting".
pub const EVENT_REQUEST: usize = 1;

/// Event id of "the bridge has answered" (there is one bridge per cell).
pub const EVENT_BRIDGE_ANSWER: usize = 1;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_share_one_root_per_cell() {
        let n = ServiceNames::new("cranfield");
        assert_eq!(n.eval(3), "twinplan/cranfield/twin/3/eval");
        assert!(n.status().starts_with("twinplan/cranfield/"));
        assert_ne!(ServiceNames::new("other").eval(3), n.eval(3));
        assert_eq!(n.bridge_exec(), "twinplan/cranfield/bridge/exec");
        assert_eq!(n.bridge_requested(), "twinplan/cranfield/bridge/exec/requested");
        assert_eq!(n.bridge_answered(), "twinplan/cranfield/bridge/answered");
        assert_eq!(n.timing(), "twinplan/cranfield/bridge/timing");
        assert_eq!(n.bridge_status(), "twinplan/cranfield/bridge/status");
        assert_ne!(ServiceNames::new("other").bridge_exec(), n.bridge_exec());
    }
}
