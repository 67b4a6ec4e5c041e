//! What the cell's people tell the planner, and what it answers: failed-skill flags, "the cell is reset", and the
//! plan with its per-skill expected times.
//!
//! One request-response service, `twinplan/<cell>/planner/command`, served by the planner. A flag is answered
//! only once it is in the planner's journal (fsynced), so an accepted flag survives any crash.

use super::fingerprints::CellFingerprint;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use ipc_types::coded_enum;

use super::eval::{NO_PREVIOUS, WireState, valid_part, valid_set, valid_state};
use super::text::{read_text, write_text};
use super::{TransportStatus, WireError};
use ipc_types::ids::{AssemblyState, MAX_PARTS, PartId};

/// Bytes of an operator's reason.
pub const REASON_LEN: usize = 120;
/// Bytes of the planner's explanation.
pub const OPERATOR_DETAIL_LEN: usize = 160;
/// Flags per `flag_list` answer; ask again from `offset` for more.
pub const FLAGS_PER_REPLY: usize = 16;

coded_enum! {
    /// What an operator asks of the planner.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum OperatorCommand: u8 {
        FlagFail = 0 as "flag_fail",
        FlagClear = 1 as "flag_clear",
        FlagList = 2 as "flag_list",
        ResetDone = 3 as "reset_done",
        Plan = 4 as "plan",
        SupplyLate = 5 as "supply_late",
        SupplyArrived = 6 as "supply_arrived",
    }
}

/// An operator's request, decoded.
#[derive(Debug, Clone, PartialEq)]
pub enum OperatorQuery {
    /// `exact_state`: the flag covers `state` alone; else every state with the same key (the state masked by the
    /// skill's interaction set, as the twin answered it).
    FlagFail {
        state: AssemblyState,
        skill: PartId,
        reason: String,
        exact_state: bool,
    },
    FlagClear {
        state: AssemblyState,
        skill: PartId,
        reason: String,
    },
    FlagList {
        offset: u32,
    },
    ResetDone,
    Plan,
    /// Part `part` is not in its kit: it is expected `eta_s` seconds (finite, 0 or more) from when the planner takes
    /// the word, between two skills.
    SupplyLate {
        part: PartId,
        eta_s: f64,
    },
    /// Part `part` is in its kit now.
    SupplyArrived {
        part: PartId,
    },
}

/// Operator to planner.
// v2: byte 30, reserved in v1, is `exact_state`; a v1 peer's zero there would have meant "exact" before flags were
// keyed, so the name changes and iceoryx2 refuses the older peer instead. v3 added `eta_s` (the supply commands), v4
// carries states of 128 parts (`WireState`).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("twinplan.OperatorRequest.v4")]
#[repr(C)]
pub struct OperatorRequest {
    pub request_id: u64,
    pub cell_fingerprint: CellFingerprint,
    /// The flagged pair's state (flag commands).
    pub state: WireState,
    /// `flag_list`: the first flag wanted.
    pub offset: u32,
    /// `OperatorCommand` code.
    pub command: u8,
    /// The flagged pair's skill (flag commands), else `NO_PREVIOUS`.
    pub skill: u8,
    /// `flag_fail`: 1, the flag covers `state` alone; 0, every state with the same interaction key.
    pub exact_state: u8,
    pub reserved: [u8; 1],
    pub reason: [u8; REASON_LEN],
    /// `supply_late`: seconds from now until the part is in its kit; else 0.
    pub eta_s: f64,
}

impl OperatorRequest {
    pub fn new(request_id: u64, cell_fingerprint: CellFingerprint, query: &OperatorQuery) -> OperatorRequest {
        let mut r = OperatorRequest {
            request_id,
            cell_fingerprint,
            state: [0; 2],
            offset: 0,
            command: 0,
            skill: NO_PREVIOUS,
            exact_state: 0,
            reserved: [0; 1],
            reason: [0; REASON_LEN],
            eta_s: 0.0,
        };
        let (command, reason) = match query {
            OperatorQuery::FlagFail { state, skill, reason, exact_state } => {
                r.state = state.words();
                r.skill = skill.0;
                r.exact_state = u8::from(*exact_state);
                (OperatorCommand::FlagFail, reason.as_str())
            }
            OperatorQuery::FlagClear { state, skill, reason } => {
                r.state = state.words();
                r.skill = skill.0;
                (OperatorCommand::FlagClear, reason.as_str())
            }
            OperatorQuery::FlagList { offset } => {
                r.offset = *offset;
                (OperatorCommand::FlagList, "")
            }
            OperatorQuery::ResetDone => (OperatorCommand::ResetDone, ""),
            OperatorQuery::Plan => (OperatorCommand::Plan, ""),
            OperatorQuery::SupplyLate { part, eta_s } => {
                r.skill = part.0;
                r.eta_s = *eta_s;
                (OperatorCommand::SupplyLate, "")
            }
            OperatorQuery::SupplyArrived { part } => {
                r.skill = part.0;
                (OperatorCommand::SupplyArrived, "")
            }
        };
        r.command = command.code();
        write_text(&mut r.reason, reason);
        r
    }

    /// The request in typed form, if every field it uses validates for a cell of `parts` parts.
    pub fn decode(&self, parts: usize) -> Result<OperatorQuery, WireError> {
        let command = OperatorCommand::from_code(self.command)
            .ok_or(WireError::UnknownCode { field: "command", code: self.command })?;
        let pair = || -> Result<(AssemblyState, PartId, String), WireError> {
            let state = valid_state(self.state, parts)?;
            let skill = valid_part(self.skill, "skill", parts)?;
            Ok((state, skill, read_text(&self.reason, "reason")?))
        };
        Ok(match command {
            OperatorCommand::FlagFail => {
                let (state, skill, reason) = pair()?;
                let exact_state = match self.exact_state {
                    0 => false,
                    1 => true,
                    code => return Err(WireError::UnknownCode { field: "exact_state", code }),
                };
                OperatorQuery::FlagFail { state, skill, reason, exact_state }
            }
            OperatorCommand::FlagClear => {
                let (state, skill, reason) = pair()?;
                OperatorQuery::FlagClear { state, skill, reason }
            }
            OperatorCommand::FlagList => OperatorQuery::FlagList { offset: self.offset },
            OperatorCommand::ResetDone => OperatorQuery::ResetDone,
            OperatorCommand::Plan => OperatorQuery::Plan,
            OperatorCommand::SupplyLate => {
                let eta_s = self.eta_s;
                if !eta_s.is_finite() {
                    return Err(WireError::NotFinite { field: "eta_s", value: eta_s });
                }
                if eta_s < 0.0 {
                    return Err(WireError::Negative { field: "eta_s", value: eta_s });
                }
                OperatorQuery::SupplyLate { part: valid_part(self.skill, "part", parts)?, eta_s }
            }
            OperatorCommand::SupplyArrived => {
                OperatorQuery::SupplyArrived { part: valid_part(self.skill, "part", parts)? }
            }
        })
    }
}

/// One flag: the state an operator named, the skill, the parts of its key, and why and when it was set.
// v2 added `interaction_set`, v3 the reason and the time, v4 states of 128 parts, and so each changed
// `OperatorReply`'s size and name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("twinplan.FlagEntry.v4")]
#[repr(C)]
pub struct FlagEntry {
    pub state: WireState,
    /// The flag covers every state that agrees with `state` on these parts; all ones: `state` alone.
    pub interaction_set: WireState,
    /// When the planner took the flag, milliseconds since the Unix epoch; 0 when it does not know (a flag it
    /// read back from its journal after a restart).
    pub set_unix_ms: u64,
    /// Physical episodes the journal held whole when the flag was set.
    pub after_physical_episodes: u32,
    pub skill: u8,
    pub reserved: [u8; 3],
    /// The operator's reason, as journalled (text).
    pub reason: [u8; REASON_LEN],
}

/// Why and when a flag was set, beside its scope in a `flag_list` answer.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct FlagNote {
    pub reason: String,
    /// None: not known (a flag read back from the journal).
    pub set_unix_ms: Option<u64>,
    pub after_physical_episodes: u32,
}

impl FlagEntry {
    const EMPTY: FlagEntry = FlagEntry {
        state: [0; 2],
        interaction_set: [0; 2],
        set_unix_ms: 0,
        after_physical_episodes: 0,
        skill: 0,
        reserved: [0; 3],
        reason: [0; REASON_LEN],
    };
}

/// One flag as an operator reads it: (the state named, the skill, the interaction set it covers, all ones for the
/// named state alone), as `planner::flags::OperatorFlags::scopes` gives it.
pub type FlagScope = (AssemblyState, PartId, AssemblyState);

/// Planner to operator.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("twinplan.OperatorReply.v5")]
#[repr(C)]
pub struct OperatorReply {
    pub request_id: u64,
    pub cell_fingerprint: CellFingerprint,
    /// `flag_list`: flags in all.
    pub total: u32,
    /// `TransportStatus` code.
    pub status: u8,
    /// 1: done (a flag stored, a reset taken); 0: refused, `detail` says why.
    pub accepted: u8,
    /// The request's command, echoed.
    pub command: u8,
    /// `flag_list`: entries in `flags`; `plan`: skills in `plan`.
    pub count: u8,
    pub flags: [FlagEntry; FLAGS_PER_REPLY],
    /// `plan`: the greedy plan's skills, `count` of them meaningful.
    pub plan: [u8; MAX_PARTS],
    /// `plan`: each step's expected seconds (NaN: not measured yet).
    pub plan_times_s: [f64; MAX_PARTS],
    /// `plan`: no complete plan is faster than this under the planner's estimate, seconds (the plan's own time
    /// when proven); NaN where the planner has no such bound.
    pub plan_lower_bound_s: f64,
    /// `plan`: the plan's own time under that estimate, seconds (what the bound bounds); NaN with the bound.
    pub plan_estimated_s: f64,
    /// `plan`: 1 when the plan is proven the fastest under the planner's estimate, else 0.
    pub plan_proven: u8,
    pub reserved_proof: [u8; 7],
    pub detail: [u8; OPERATOR_DETAIL_LEN],
}

/// An operator reply, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatorAnswer {
    pub status: TransportStatus,
    pub accepted: bool,
    pub total: u32,
    pub flags: Vec<FlagScope>,
    /// `flag_list`: each flag's reason and time, in the order of `flags`.
    pub notes: Vec<FlagNote>,
    pub plan: Vec<(PartId, Option<f64>)>,
    /// `plan`: what the planner proved of it, where it proved a bound.
    pub proof: Option<PlanBound>,
    pub detail: String,
}

/// What a planner proved of its plan: no complete plan is faster than `lower_bound_s` under its estimate, the
/// plan's own time `estimated_s` under the same estimate, and whether the plan itself is the fastest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanBound {
    pub lower_bound_s: f64,
    pub estimated_s: f64,
    pub proven: bool,
}

impl PlanBound {
    /// How far above the fastest complete plan the plan can be at most, percent of its own time.
    pub fn gap_pct(&self) -> f64 {
        let (plan, bound) = (self.estimated_s, self.lower_bound_s);
        if self.proven || plan <= bound { 0.0 } else { 100.0 * (plan - bound) / plan }
    }
}

impl OperatorReply {
    /// An answer to `request`: `accepted` with `detail`, and nothing else yet.
    pub fn new(
        request: &OperatorRequest,
        cell_fingerprint: CellFingerprint,
        status: TransportStatus,
        accepted: bool,
        detail: &str,
    ) -> OperatorReply {
        let mut r = OperatorReply {
            request_id: request.request_id,
            cell_fingerprint,
            total: 0,
            status: status.code(),
            accepted: u8::from(accepted),
            command: request.command,
            count: 0,
            flags: [FlagEntry::EMPTY; FLAGS_PER_REPLY],
            plan: [NO_PREVIOUS; MAX_PARTS],
            plan_times_s: [f64::NAN; MAX_PARTS],
            plan_lower_bound_s: f64::NAN,
            plan_estimated_s: f64::NAN,
            plan_proven: 0,
            reserved_proof: [0; 7],
            detail: [0; OPERATOR_DETAIL_LEN],
        };
        write_text(&mut r.detail, detail);
        r
    }

    /// Fills a `flag_list` answer: `flags` from the request's offset on, at most [`FLAGS_PER_REPLY`].
    pub fn with_flags(mut self, all: &[(FlagScope, FlagNote)], offset: usize) -> OperatorReply {
        self.total = u32::try_from(all.len()).unwrap_or(u32::MAX);
        let page = all.iter().skip(offset).take(FLAGS_PER_REPLY);
        let mut n = 0u8;
        for (slot, ((state, skill, set), note)) in self.flags.iter_mut().zip(page) {
            *slot = FlagEntry {
                state: state.words(),
                interaction_set: set.words(),
                set_unix_ms: note.set_unix_ms.unwrap_or(0),
                after_physical_episodes: note.after_physical_episodes,
                skill: skill.0,
                reserved: [0; 3],
                reason: [0; REASON_LEN],
            };
            write_text(&mut slot.reason, &note.reason);
            n += 1;
        }
        self.count = n;
        self
    }

    /// Adds to a `plan` answer what the planner proved of it.
    pub fn with_proof(mut self, proof: Option<PlanBound>) -> OperatorReply {
        if let Some(p) = proof {
            self.plan_lower_bound_s = p.lower_bound_s;
            self.plan_estimated_s = p.estimated_s;
            self.plan_proven = u8::from(p.proven);
        }
        self
    }

    /// Fills a `plan` answer.
    pub fn with_plan(mut self, plan: &[(PartId, Option<f64>)]) -> OperatorReply {
        let mut n = 0u8;
        for ((slot, time), (k, t)) in self.plan.iter_mut().zip(self.plan_times_s.iter_mut()).zip(plan) {
            *slot = k.0;
            *time = t.unwrap_or(f64::NAN);
            n += 1;
        }
        self.count = n;
        self
    }

    pub fn decode(&self, parts: usize) -> Result<OperatorAnswer, WireError> {
        let status = TransportStatus::from_code(self.status)
            .ok_or(WireError::UnknownCode { field: "status", code: self.status })?;
        let accepted = match self.accepted {
            0 => false,
            1 => true,
            code => return Err(WireError::UnknownCode { field: "accepted", code }),
        };
        // The command is the request's, echoed: the refusal of an unknown one must still be readable.
        let command = OperatorCommand::from_code(self.command);
        let count = usize::from(self.count);
        let mut flags = Vec::new();
        let mut notes = Vec::new();
        let mut plan = Vec::new();
        match command {
            Some(OperatorCommand::FlagList) => {
                for f in self.flags.iter().take(count.min(FLAGS_PER_REPLY)) {
                    let skill = valid_part(f.skill, "flags.skill", parts)?;
                    flags.push((valid_state(f.state, parts)?, skill, valid_set(f.interaction_set, skill, parts)?));
                    notes.push(FlagNote {
                        reason: read_text(&f.reason, "flags.reason")?,
                        set_unix_ms: (f.set_unix_ms > 0).then_some(f.set_unix_ms),
                        after_physical_episodes: f.after_physical_episodes,
                    });
                }
            }
            Some(OperatorCommand::Plan) => {
                for (k, t) in self.plan.iter().zip(&self.plan_times_s).take(count.min(MAX_PARTS)) {
                    let time = if t.is_nan() {
                        None
                    } else if t.is_finite() {
                        Some(*t)
                    } else {
                        return Err(WireError::NotFinite { field: "plan_times_s", value: *t });
                    };
                    plan.push((valid_part(*k, "plan", parts)?, time));
                }
            }
            _ => {}
        }
        let proof = match (command, self.plan_proven) {
            (Some(OperatorCommand::Plan), proven @ (0 | 1)) if !self.plan_lower_bound_s.is_nan() => {
                let (lower_bound_s, estimated_s) = (self.plan_lower_bound_s, self.plan_estimated_s);
                if !lower_bound_s.is_finite() {
                    return Err(WireError::NotFinite { field: "plan_lower_bound_s", value: lower_bound_s });
                }
                if !estimated_s.is_finite() {
                    return Err(WireError::NotFinite { field: "plan_estimated_s", value: estimated_s });
                }
                Some(PlanBound { lower_bound_s, estimated_s, proven: proven == 1 })
            }
            (_, 0 | 1) => None,
            (_, code) => return Err(WireError::UnknownCode { field: "plan_proven", code }),
        };
        Ok(OperatorAnswer {
            status,
            accepted,
            total: self.total,
            flags,
            notes,
            plan,
            proof,
            detail: read_text(&self.detail, "detail")?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CELL: CellFingerprint = CellFingerprint(9);

    #[test]
    fn requests_and_answers_round_trip_and_bad_fields_are_refused() {
        let q = OperatorQuery::FlagFail {
            state: AssemblyState(5),
            skill: PartId(6),
            reason: "finger hit".into(),
            exact_state: true,
        };
        let r = OperatorRequest::new(1, CELL, &q);
        assert_eq!(r.exact_state, 1);
        assert_eq!(r.decode(9), Ok(q));
        assert_eq!(
            OperatorRequest { exact_state: 2, ..r }.decode(9),
            Err(WireError::UnknownCode { field: "exact_state", code: 2 })
        );
        assert_eq!(r.decode(6), Err(WireError::OutOfRange { field: "skill", value: 6, parts: 6 }));
        assert!(OperatorRequest { command: 9, ..r }.decode(9).is_err());
        assert!(OperatorRequest { state: [1 << 20, 0], ..r }.decode(9).is_err());

        let list = OperatorRequest::new(2, CELL, &OperatorQuery::FlagList { offset: 1 });
        let note = |i: u64| FlagNote {
            reason: format!("cable {i}"),
            set_unix_ms: (i % 2 == 1).then_some(1_000 + i),
            after_physical_episodes: i as u32,
        };
        let flags: Vec<(FlagScope, FlagNote)> = (0..20)
            .map(|i| ((AssemblyState(u128::from(i)), PartId(1), AssemblyState(0b11 | u128::from(i))), note(i)))
            .collect();
        let a = OperatorReply::new(&list, CELL, TransportStatus::Ok, true, "").with_flags(&flags, 1).decode(9).unwrap();
        assert_eq!((a.total, a.flags.len(), a.notes.len()), (20, FLAGS_PER_REPLY, FLAGS_PER_REPLY));
        assert_eq!(a.flags[0], (AssemblyState(1), PartId(1), AssemblyState(0b11)));
        assert_eq!((a.notes[0].clone(), a.notes[1].set_unix_ms), (note(1), None));
        let exact = [((AssemblyState(1), PartId(1), AssemblyState::EVERY_PART), FlagNote::default())];
        let a = OperatorReply::new(&list, CELL, TransportStatus::Ok, true, "").with_flags(&exact, 0).decode(9).unwrap();
        assert_eq!(a.flags, vec![exact[0].0]);
        let mut broken = OperatorReply::new(&list, CELL, TransportStatus::Ok, true, "").with_flags(&exact, 0);
        broken.flags[0].reason[0] = 0xff;
        assert_eq!(broken.decode(9), Err(WireError::NotText { field: "flags.reason" }));

        let late = OperatorQuery::SupplyLate { part: PartId(2), eta_s: 40.0 };
        assert_eq!(OperatorRequest::new(4, CELL, &late).decode(9), Ok(late.clone()));
        let r = OperatorRequest::new(4, CELL, &late);
        assert_eq!(
            OperatorRequest { eta_s: -1.0, ..r }.decode(9),
            Err(WireError::Negative { field: "eta_s", value: -1.0 })
        );
        assert!(matches!(
            OperatorRequest { eta_s: f64::NAN, ..r }.decode(9),
            Err(WireError::NotFinite { field: "eta_s", .. })
        ));
        assert_eq!(r.decode(2), Err(WireError::OutOfRange { field: "part", value: 2, parts: 2 }));
        let arrived = OperatorQuery::SupplyArrived { part: PartId(8) };
        assert_eq!(OperatorRequest::new(5, CELL, &arrived).decode(9), Ok(arrived));

        let plan = OperatorRequest::new(3, CELL, &OperatorQuery::Plan);
        let steps = [(PartId(0), Some(9.5)), (PartId(5), None)];
        let a = OperatorReply::new(&plan, CELL, TransportStatus::Ok, true, "").with_plan(&steps).decode(9).unwrap();
        assert_eq!(a.plan, steps.to_vec());
    }
}
