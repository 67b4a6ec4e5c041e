//! What processes say about themselves: a simulator's announcement and the planner's status.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// The longest plan the status carries: one skill per part.
pub const MAX_PLAN: usize = crate::ids::MAX_PARTS;

/// A twin simulator says it serves `twinplan/<cell>/twin/<instance>/eval` for this cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("twinplan.SimAnnouncement.v1")]
#[repr(C)]
pub struct SimAnnouncement {
    pub cell_fingerprint: u64,
    /// Wall-clock start, nanoseconds since the Unix epoch (for operators; nothing is ordered by it).
    pub started_unix_ns: u64,
    pub pid: u32,
    pub instance: u32,
}

/// The planner's view of the run, published with history 1 so a late subscriber sees the latest.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("twinplan.PlannerStatus.v1")]
#[repr(C)]
pub struct PlannerStatus {
    pub cell_fingerprint: u64,
    /// Increases with every status the planner publishes.
    pub sequence: u64,
    pub twin_episodes: u64,
    pub physical_episodes: u64,
    /// Evaluations recorded in the journal.
    pub evaluations: u64,
    /// Expected time of the best plan, seconds; meaningful when `plan_len > 0`.
    pub plan_expected_time_s: f64,
    /// The best plan's skills in order; `plan_len` of them are meaningful.
    pub plan: [u8; MAX_PLAN],
    pub plan_len: u8,
    /// 0 starting, 1 phase 1 (the twin learns feasibility), 2 phase 2 (the robot learns times), 3 finished.
    pub phase: u8,
    /// Simulators the planner heard from and considers alive.
    pub simulators_alive: u8,
    /// 1 once phase 1 has found a complete valid sequence.
    pub valid_sequence_known: u8,
    /// Skill pairs journalled `error`: the simulation could not run them (a panic inside the twin, a simulator that
    /// died twice on them); they count as infeasible.
    pub simulation_errors: u16,
    pub reserved: [u8; 2],
}
