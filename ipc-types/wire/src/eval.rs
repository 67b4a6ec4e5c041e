//! Evaluation requests and results: the planner asks a twin simulator about one skill or one transit.

use super::fingerprints::CellFingerprint;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use ipc_types::coded_enum;

use super::text::{read_text, write_text};
use super::{TransportStatus, WireError};
use ipc_types::ids::{AssemblyState, MAX_PARTS, PartId};
use ipc_types::outcome::{Evidence, EvidenceKind, Outcome, PoseRecord};

/// `previous` of a transit that starts at the robot's home pose.
pub const NO_PREVIOUS: u8 = u8::MAX;

coded_enum! {
    /// What is evaluated.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub enum EvalKind: u8 {
        Skill = 0 as "skill",
        Transit = 1 as "transit",
    }
}

/// A validated request: what the twin is asked, in typed form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
pub enum EvalQuery {
    Skill { state: AssemblyState, skill: PartId },
    Transit { state: AssemblyState, previous: Option<PartId>, skill: PartId },
}

impl EvalQuery {
    pub fn state(&self) -> AssemblyState {
        match self {
            EvalQuery::Skill { state, .. } | EvalQuery::Transit { state, .. } => *state,
        }
    }

    pub fn skill(&self) -> PartId {
        match self {
            EvalQuery::Skill { skill, .. } | EvalQuery::Transit { skill, .. } => *skill,
        }
    }
}

/// Planner to simulator: evaluate one skill (or one transit) in one state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
// v2 carries states of 128 parts (`WireState`, two words).
#[type_name("twinplan.EvalRequest.v2")]
#[repr(C)]
pub struct EvalRequest {
    pub request_id: u64,
    /// The 64-bit cell fingerprint the planner loaded.
    pub cell_fingerprint: CellFingerprint,
    /// Assembled parts, bit i = part i.
    pub state: WireState,
    /// `EvalKind` code: 0 skill, 1 transit.
    pub kind: u8,
    /// The skill (its part id).
    pub skill: u8,
    /// For a transit, the skill before it (`NO_PREVIOUS`: from home); ignored for a skill.
    pub previous: u8,
    pub reserved: [u8; 5],
}

impl EvalRequest {
    pub fn new(request_id: u64, cell_fingerprint: CellFingerprint, query: EvalQuery) -> EvalRequest {
        let (kind, state, skill, previous) = match query {
            EvalQuery::Skill { state, skill } => (EvalKind::Skill, state, skill, NO_PREVIOUS),
            EvalQuery::Transit { state, previous, skill } => {
                (EvalKind::Transit, state, skill, previous.map_or(NO_PREVIOUS, |p| p.0))
            }
        };
        EvalRequest {
            request_id,
            cell_fingerprint,
            state: state.words(),
            kind: kind.code(),
            skill: skill.0,
            previous,
            reserved: [0; 5],
        }
    }

    /// The typed query, if every field makes sense for a cell of `parts` parts.
    pub fn query(&self, parts: usize) -> Result<EvalQuery, WireError> {
        let kind = EvalKind::from_code(self.kind).ok_or(WireError::UnknownCode { field: "kind", code: self.kind })?;
        let state = valid_state(self.state, parts)?;
        let skill = valid_part(self.skill, "skill", parts)?;
        Ok(match kind {
            EvalKind::Skill => EvalQuery::Skill { state, skill },
            EvalKind::Transit => {
                let previous = if self.previous == NO_PREVIOUS {
                    None
                } else {
                    Some(valid_part(self.previous, "previous", parts)?)
                };
                EvalQuery::Transit { state, previous, skill }
            }
        })
    }
}

/// A set of parts as the wire carries it: two words, the low one (parts 0 to 63) first.
pub type WireState = [u64; 2];

pub(super) fn valid_state(words: WireState, parts: usize) -> Result<AssemblyState, WireError> {
    let bits = AssemblyState::from_words(words).0;
    let full = AssemblyState::full(parts).0;
    if bits & !full != 0 {
        return Err(WireError::StateBeyondParts { bits: bits & !full, parts });
    }
    Ok(AssemblyState(bits))
}

/// An interaction set of `skill`: all ones, or parts of the cell only with the skill's own among them.
pub(super) fn valid_set(words: WireState, skill: PartId, parts: usize) -> Result<AssemblyState, WireError> {
    if words == EVERY_PART {
        return Ok(AssemblyState::EVERY_PART);
    }
    let set = AssemblyState::from_words(words).0;
    let beyond = set & !AssemblyState::full(parts).0;
    if beyond != 0 {
        return Err(WireError::SetBeyondParts { bits: beyond, parts });
    }
    if !AssemblyState(set).contains(skill) {
        return Err(WireError::SetWithoutSkill { bits: set, skill: skill.0 });
    }
    Ok(AssemblyState(set))
}

pub(super) fn valid_part(id: u8, field: &'static str, parts: usize) -> Result<PartId, WireError> {
    if usize::from(id) < parts.min(MAX_PARTS) {
        Ok(PartId(id))
    } else {
        Err(WireError::OutOfRange { field, value: u64::from(id), parts })
    }
}

/// Bits of `WireEvidence::present`: which optional evidence fields carry a value.
pub mod present {
    pub const TIME_OF_IMPACT: u32 = 1 << 0;
    pub const DEPTH: u32 = 1 << 1;
    pub const GRIPPER_OPENING: u32 = 1 << 2;
    pub const POSITION_ERROR: u32 = 1 << 3;
    pub const ANGLE_ERROR: u32 = 1 << 4;
    pub const GRIPPER_POSE: u32 = 1 << 5;
    pub const PART_POSE: u32 = 1 << 6;
    pub const SEGMENT: u32 = 1 << 7;
    pub const WAYPOINT: u32 = 1 << 8;
    pub const PAIR: u32 = 1 << 9;
    pub const SEGMENT_LABEL: u32 = 1 << 10;
    pub const CLEARANCE: u32 = 1 << 11;
    pub const ALL: u32 = (1 << 12) - 1;
}

/// The evidence of an evaluation in fixed-size form (`Evidence` on the wire).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
// v2 appended `clearance`: a v1 peer's 632 bytes are refused by name and size, never read as 640.
#[type_name("twinplan.WireEvidence.v2")]
#[repr(C)]
pub struct WireEvidence {
    pub time_of_impact: f64,
    pub depth: f64,
    pub gripper_opening: f64,
    pub position_error: f64,
    pub angle_error: f64,
    /// x, y, z, qw, qx, qy, qz.
    pub gripper_pose: [f64; 7],
    pub part_pose: [f64; 7],
    /// `present` bits.
    pub present: u32,
    pub segment: u16,
    pub waypoint: u16,
    /// `EvidenceKind` code.
    pub kind: u8,
    pub reserved: [u8; 7],
    pub pair_first: [u8; 48],
    pub pair_second: [u8; 48],
    pub segment_label: [u8; 48],
    pub message: [u8; 320],
    /// The smallest distance under the clearance margin, metres (`tight`).
    pub clearance: f64,
}

impl WireEvidence {
    pub fn from_evidence(e: &Evidence) -> WireEvidence {
        let mut w = WireEvidence {
            time_of_impact: 0.0,
            depth: 0.0,
            gripper_opening: 0.0,
            position_error: 0.0,
            angle_error: 0.0,
            gripper_pose: [0.0; 7],
            part_pose: [0.0; 7],
            present: 0,
            segment: 0,
            waypoint: 0,
            kind: e.kind.code(),
            reserved: [0; 7],
            pair_first: [0; 48],
            pair_second: [0; 48],
            segment_label: [0; 48],
            message: [0; 320],
            clearance: 0.0,
        };
        let mut put = |bit: u32, value: Option<f64>, slot: &mut f64| {
            if let Some(v) = value {
                *slot = v;
                w.present |= bit;
            }
        };
        put(present::TIME_OF_IMPACT, e.time_of_impact, &mut w.time_of_impact);
        put(present::DEPTH, e.depth, &mut w.depth);
        put(present::GRIPPER_OPENING, e.gripper_opening, &mut w.gripper_opening);
        put(present::POSITION_ERROR, e.position_error, &mut w.position_error);
        put(present::ANGLE_ERROR, e.angle_error, &mut w.angle_error);
        put(present::CLEARANCE, e.clearance, &mut w.clearance);
        if let Some(p) = e.gripper_pose {
            w.gripper_pose = pose_array(&p);
            w.present |= present::GRIPPER_POSE;
        }
        if let Some(p) = e.part_pose {
            w.part_pose = pose_array(&p);
            w.present |= present::PART_POSE;
        }
        if let Some(s) = e.segment.and_then(|s| u16::try_from(s).ok()) {
            w.segment = s;
            w.present |= present::SEGMENT;
        }
        if let Some(s) = e.waypoint.and_then(|s| u16::try_from(s).ok()) {
            w.waypoint = s;
            w.present |= present::WAYPOINT;
        }
        if let Some([a, b]) = &e.pair {
            write_text(&mut w.pair_first, a);
            write_text(&mut w.pair_second, b);
            w.present |= present::PAIR;
        }
        if let Some(label) = &e.segment_label {
            write_text(&mut w.segment_label, label);
            w.present |= present::SEGMENT_LABEL;
        }
        write_text(&mut w.message, &e.message);
        w
    }

    /// The evidence, if every field validates.
    pub fn to_evidence(&self) -> Result<Evidence, WireError> {
        let kind = EvidenceKind::from_code(self.kind)
            .ok_or(WireError::UnknownCode { field: "evidence.kind", code: self.kind })?;
        if self.present & !present::ALL != 0 {
            return Err(WireError::UnknownCode { field: "evidence.present", code: 0 });
        }
        let has = |bit: u32| self.present & bit != 0;
        let number = |bit: u32, value: f64, field: &'static str| -> Result<Option<f64>, WireError> {
            if !has(bit) {
                return Ok(None);
            }
            if value.is_finite() { Ok(Some(value)) } else { Err(WireError::NotFinite { field, value }) }
        };
        let pose = |bit: u32, p: &[f64; 7], field: &'static str| -> Result<Option<PoseRecord>, WireError> {
            if !has(bit) {
                return Ok(None);
            }
            if let Some(v) = p.iter().find(|v| !v.is_finite()) {
                return Err(WireError::NotFinite { field, value: *v });
            }
            Ok(Some(PoseRecord { position: [p[0], p[1], p[2]], quaternion_wxyz: [p[3], p[4], p[5], p[6]] }))
        };
        let mut e = Evidence::new(kind, read_text(&self.message, "evidence.message")?);
        e.time_of_impact = number(present::TIME_OF_IMPACT, self.time_of_impact, "evidence.time_of_impact")?;
        e.depth = number(present::DEPTH, self.depth, "evidence.depth")?;
        e.gripper_opening = number(present::GRIPPER_OPENING, self.gripper_opening, "evidence.gripper_opening")?;
        e.position_error = number(present::POSITION_ERROR, self.position_error, "evidence.position_error")?;
        e.angle_error = number(present::ANGLE_ERROR, self.angle_error, "evidence.angle_error")?;
        e.clearance = number(present::CLEARANCE, self.clearance, "evidence.clearance")?;
        e.gripper_pose = pose(present::GRIPPER_POSE, &self.gripper_pose, "evidence.gripper_pose")?;
        e.part_pose = pose(present::PART_POSE, &self.part_pose, "evidence.part_pose")?;
        e.segment = has(present::SEGMENT).then_some(usize::from(self.segment));
        e.waypoint = has(present::WAYPOINT).then_some(usize::from(self.waypoint));
        if has(present::PAIR) {
            e.pair = Some([
                read_text(&self.pair_first, "evidence.pair_first")?,
                read_text(&self.pair_second, "evidence.pair_second")?,
            ]);
        }
        if has(present::SEGMENT_LABEL) {
            e.segment_label = Some(read_text(&self.segment_label, "evidence.segment_label")?);
        }
        Ok(e)
    }
}

fn pose_array(p: &PoseRecord) -> [f64; 7] {
    let [x, y, z] = p.position;
    let [w, i, j, k] = p.quaternion_wxyz;
    [x, y, z, w, i, j, k]
}

/// Simulator to planner: the answer to one `EvalRequest`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
// v2 added `interaction_set`: iceoryx2 matches a service's types by name and size, so a v1 peer's open is refused
// (ipc_services::open says so) rather than its 680 bytes read as 688. v3 carries `WireEvidence.v2` (its
// `clearance`) and the outcome `tight`: 696 bytes.
// v4: states and sets of 128 parts (`WireState`), 712 bytes.
#[type_name("twinplan.EvalResult.v4")]
#[repr(C)]
pub struct EvalResult {
    pub request_id: u64,
    /// The fingerprint of the cell the simulator loaded (so a mismatch says which cell it has).
    pub cell_fingerprint: CellFingerprint,
    pub state: WireState,
    pub server_pid: u32,
    pub server_instance: u32,
    pub sim_time_s: f64,
    pub evidence: WireEvidence,
    pub kind: u8,
    pub skill: u8,
    pub previous: u8,
    /// `TransportStatus` code; the outcome means something only when it is `ok`.
    pub status: u8,
    /// `Outcome` code.
    pub outcome: u8,
    pub reserved: [u8; 3],
    /// The parts whose presence the answer depends on: it holds for every state that agrees with `state` on
    /// these bits (the skill's own part among them). [`EVERY_PART`]: for `state` alone.
    pub interaction_set: WireState,
}

/// `EvalResult::interaction_set` of an answer that holds for the request's exact state only: all ones.
pub const EVERY_PART: WireState = [u64::MAX; 2];

impl EvalResult {
    /// An answer to `request` that carries no result, only a transport status.
    pub fn refusal(
        request: &EvalRequest,
        status: TransportStatus,
        cell_fingerprint: CellFingerprint,
        server: (u32, u32),
    ) -> EvalResult {
        EvalResult {
            request_id: request.request_id,
            cell_fingerprint,
            state: request.state,
            server_pid: server.0,
            server_instance: server.1,
            sim_time_s: 0.0,
            evidence: WireEvidence::from_evidence(&Evidence::none()),
            kind: request.kind,
            skill: request.skill,
            previous: request.previous,
            status: status.code(),
            outcome: Outcome::Error.code(),
            reserved: [0; 3],
            interaction_set: EVERY_PART,
        }
    }

    /// A result for `request`, holding for every state that agrees with the request's on `interaction_set`.
    pub fn answer(
        request: &EvalRequest,
        outcome: Outcome,
        evidence: &Evidence,
        sim_time_s: f64,
        interaction_set: AssemblyState,
        server: (u32, u32),
    ) -> EvalResult {
        EvalResult {
            status: TransportStatus::Ok.code(),
            outcome: outcome.code(),
            evidence: WireEvidence::from_evidence(evidence),
            sim_time_s,
            interaction_set: interaction_set.words(),
            ..EvalResult::refusal(request, TransportStatus::Ok, request.cell_fingerprint, server)
        }
    }

    pub fn status(&self) -> Result<TransportStatus, WireError> {
        TransportStatus::from_code(self.status).ok_or(WireError::UnknownCode { field: "status", code: self.status })
    }

    /// The outcome, evidence and simulated time, when the status is `ok` and every field validates.
    pub fn result(&self) -> Result<(Outcome, Evidence, f64), WireError> {
        let outcome =
            Outcome::from_code(self.outcome).ok_or(WireError::UnknownCode { field: "outcome", code: self.outcome })?;
        if !self.sim_time_s.is_finite() {
            return Err(WireError::NotFinite { field: "sim_time_s", value: self.sim_time_s });
        }
        Ok((outcome, self.evidence.to_evidence()?, self.sim_time_s))
    }

    /// The interaction set, if it makes sense for an answer about `skill` in a cell of `parts` parts: all ones, or
    /// parts of the cell only and the skill's own among them (a set without it would let the answer for "the part
    /// is already in place" stand for a state where it is not).
    pub fn interaction_set(&self, skill: PartId, parts: usize) -> Result<AssemblyState, WireError> {
        valid_set(self.interaction_set, skill, parts)
    }

    /// The query this answers, validated like a request.
    pub fn query(&self, parts: usize) -> Result<EvalQuery, WireError> {
        EvalRequest {
            request_id: self.request_id,
            cell_fingerprint: self.cell_fingerprint,
            state: self.state,
            kind: self.kind,
            skill: self.skill,
            previous: self.previous,
            reserved: [0; 5],
        }
        .query(parts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_validate_every_field() {
        let q = EvalQuery::Transit { state: AssemblyState(0b101), previous: Some(PartId(2)), skill: PartId(1) };
        let r = EvalRequest::new(7, CellFingerprint(42), q);
        assert_eq!(r.query(9), Ok(q));
        let from_home = EvalQuery::Transit { state: AssemblyState(0b101), previous: None, skill: PartId(1) };
        assert_eq!(EvalRequest::new(7, CellFingerprint(42), from_home).query(9), Ok(from_home));
        assert!(matches!(EvalRequest { kind: 9, ..r }.query(9), Err(WireError::UnknownCode { field: "kind", .. })));
        assert!(matches!(EvalRequest { skill: 9, ..r }.query(9), Err(WireError::OutOfRange { field: "skill", .. })));
        assert!(matches!(EvalRequest { previous: 30, ..r }.query(9), Err(WireError::OutOfRange { .. })));
        assert!(matches!(EvalRequest { state: [1 << 9, 0], ..r }.query(9), Err(WireError::StateBeyondParts { .. })));
    }

    #[test]
    fn evidence_round_trips_through_the_wire() {
        let mut e = Evidence::new(EvidenceKind::Contact, "pendulum: finger_left hits round_peg_left");
        e.pair = Some(["finger_left".into(), "round_peg_left".into()]);
        e.segment = Some(5);
        e.segment_label = Some("descend to goal".into());
        e.depth = Some(0.005);
        e.time_of_impact = Some(0.25);
        e.clearance = Some(0.0005);
        e.gripper_pose = Some(PoseRecord { position: [0.1, 0.2, 0.3], quaternion_wxyz: [0.0, 1.0, 0.0, 0.0] });
        let w = WireEvidence::from_evidence(&e);
        assert_eq!(w.to_evidence(), Ok(e));
        assert_eq!(WireEvidence::from_evidence(&Evidence::none()).to_evidence(), Ok(Evidence::none()));
    }

    #[test]
    fn bad_results_are_refused() {
        let request =
            EvalRequest::new(1, CellFingerprint(2), EvalQuery::Skill { state: AssemblyState::EMPTY, skill: PartId(0) });
        let good =
            EvalResult::answer(&request, Outcome::Collision, &Evidence::none(), 1.5, AssemblyState(0b11), (1, 0));
        assert_eq!(good.result().map(|r| r.0), Ok(Outcome::Collision));
        assert_eq!(good.interaction_set(PartId(0), 9), Ok(AssemblyState(0b11)));
        assert_eq!(
            EvalResult { interaction_set: EVERY_PART, ..good }.interaction_set(PartId(0), 9),
            Ok(AssemblyState::EVERY_PART)
        );
        assert_eq!(
            EvalResult { interaction_set: [0b10, 0], ..good }.interaction_set(PartId(0), 9),
            Err(WireError::SetWithoutSkill { bits: 0b10, skill: 0 })
        );
        assert_eq!(
            EvalResult { interaction_set: [1 | 1 << 9, 0], ..good }.interaction_set(PartId(0), 9),
            Err(WireError::SetBeyondParts { bits: 1 << 9, parts: 9 })
        );
        // A set of all ones in the low word only is no "every part": it names parts past the cell's.
        assert_eq!(
            EvalResult { interaction_set: [u64::MAX, 0], ..good }.interaction_set(PartId(0), 9),
            Err(WireError::SetBeyondParts { bits: u128::from(u64::MAX) & !0x1ff, parts: 9 })
        );
        assert_eq!(
            EvalResult { interaction_set: [1, 1 << 36], ..good }.interaction_set(PartId(0), 120),
            Ok(AssemblyState(1 | 1 << 100))
        );
        assert_eq!(EvalResult { outcome: 6, ..good }.result().map(|r| r.0), Ok(Outcome::Tight));
        assert!(EvalResult { outcome: 7, ..good }.result().is_err());
        assert!(EvalResult { status: 4, ..good }.status().is_err());
        assert!(EvalResult { sim_time_s: f64::NAN, ..good }.result().is_err());
        let mut bad_text = good;
        bad_text.evidence.message[0] = 0xff;
        assert!(bad_text.result().is_err());
    }
}
