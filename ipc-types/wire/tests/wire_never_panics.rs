//! Every wire message's validating decoder, fed arbitrary field values as another process (or a bug, or a stray
//! writer of shared memory) could leave them: it never panics, accepts exactly what `docs/wire.md` allows, and
//! refuses the rest with the `WireError` that names the field. A valid value round-trips.
//!
//! Each decoder is checked against an oracle written from `docs/wire.md`: every rule an input breaks is listed,
//! and the decoder must refuse with one of them (which one when several are broken is its own business), or
//! accept with exactly the value the fields spell when none is broken.

// Test helpers outside #[test] functions may fail the test by panicking.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fmt::Debug;

use ipc_types::ids::MAX_PARTS;
use ipc_types::{AssemblyState, Evidence, EvidenceKind, ExecOutcome, ExecutionRecord, Outcome, PartId, PoseRecord};
use ipc_wire::{
    BridgeAnswer, BridgeCommand, BridgeInfo, BridgeQuery, BridgeReply, BridgeReport, BridgeRequest, BridgeState,
    BridgeStatus, CellFingerprint, DETAIL_LEN, EvalQuery, EvalRequest, EvalResult, FLAGS_PER_REPLY, FlagEntry,
    FlagNote, MotionFingerprint, NO_OUTCOME, NO_PREVIOUS, NO_SKILL, OPERATOR_DETAIL_LEN, OperatorAnswer,
    OperatorCommand, OperatorQuery, OperatorReply, OperatorRequest, PlanBound, REASON_LEN, SkillTiming, TimingSample,
    TransportStatus, WireError, WireEvidence, write_text,
};
use proptest::prelude::*;

// ---- The rules of docs/wire.md, written out again -------------------------------------------------------------

/// `WireEvidence.present` bits (docs/wire.md): 0 time_of_impact ... 10 segment_label, 11 clearance.
const TIME_OF_IMPACT: u32 = 1 << 0;
const DEPTH: u32 = 1 << 1;
const GRIPPER_OPENING: u32 = 1 << 2;
const POSITION_ERROR: u32 = 1 << 3;
const ANGLE_ERROR: u32 = 1 << 4;
const GRIPPER_POSE: u32 = 1 << 5;
const PART_POSE: u32 = 1 << 6;
const SEGMENT: u32 = 1 << 7;
const WAYPOINT: u32 = 1 << 8;
const PAIR: u32 = 1 << 9;
const SEGMENT_LABEL: u32 = 1 << 10;
const CLEARANCE: u32 = 1 << 11;
const ALL_PRESENT: u32 = (1 << 12) - 1;

/// Collects what an input breaks while the expected value is built.
#[derive(Default)]
struct Oracle {
    broken: Vec<WireError>,
}

impl Oracle {
    fn code<T>(&mut self, field: &'static str, code: u8, decode: impl Fn(u8) -> Option<T>) -> Option<T> {
        let v = decode(code);
        if v.is_none() {
            self.broken.push(WireError::UnknownCode { field, code });
        }
        v
    }

    fn flag(&mut self, field: &'static str, code: u8) -> Option<bool> {
        self.code(field, code, |c| match c {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        })
    }

    fn state(&mut self, words: [u64; 2], parts: usize) -> Option<AssemblyState> {
        let bits = u128::from(words[0]) | u128::from(words[1]) << 64;
        let beyond = if parts >= 128 { 0 } else { bits >> parts << parts };
        if beyond != 0 {
            self.broken.push(WireError::StateBeyondParts { bits: beyond, parts });
            return None;
        }
        Some(AssemblyState(bits))
    }

    fn part(&mut self, field: &'static str, id: u8, parts: usize) -> Option<PartId> {
        if usize::from(id) < parts.min(MAX_PARTS) {
            Some(PartId(id))
        } else {
            self.broken.push(WireError::OutOfRange { field, value: u64::from(id), parts });
            None
        }
    }

    /// 255 as "none", any other id checked.
    fn optional_part(&mut self, field: &'static str, id: u8, parts: usize) -> Option<Option<PartId>> {
        if id == u8::MAX { Some(None) } else { self.part(field, id, parts).map(Some) }
    }

    fn finite(&mut self, field: &'static str, value: f64) -> Option<f64> {
        if value.is_finite() {
            Some(value)
        } else {
            self.broken.push(WireError::NotFinite { field, value });
            None
        }
    }

    /// A number of seconds that is NaN ("not said"), or finite and 0 or more.
    fn seconds_or_nan(&mut self, field: &'static str, value: f64) -> Option<Option<f64>> {
        if value.is_nan() {
            return Some(None);
        }
        let value = self.finite(field, value)?;
        if value < 0.0 {
            self.broken.push(WireError::Negative { field, value });
            return None;
        }
        Some(Some(value))
    }

    /// Every non-finite value of an array is a reason the decoder may give.
    fn finite_array<const N: usize>(&mut self, field: &'static str, values: &[f64; N]) -> Option<[f64; N]> {
        let mut ok = true;
        for v in values {
            ok &= self.finite(field, *v).is_some();
        }
        ok.then_some(*values)
    }

    /// The text up to the first NUL, which must be UTF-8.
    fn text(&mut self, field: &'static str, bytes: &[u8]) -> Option<String> {
        let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
        match std::str::from_utf8(&bytes[..end]) {
            Ok(t) => Some(t.to_string()),
            Err(_) => {
                self.broken.push(WireError::NotText { field });
                None
            }
        }
    }

    /// The expected outcome: the value when nothing is broken, else every broken rule.
    fn verdict<T>(self, value: Option<T>) -> Result<T, Vec<WireError>> {
        match value {
            Some(v) if self.broken.is_empty() => Ok(v),
            Some(_) => Err(self.broken),
            None => {
                assert!(!self.broken.is_empty(), "the oracle lost a value without a reason");
                Err(self.broken)
            }
        }
    }
}

/// NaN-tolerant comparison of two errors.
fn same(a: &WireError, b: &WireError) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// The decoder's answer against the oracle's.
fn check<T: PartialEq + Debug>(
    got: Result<T, WireError>,
    expected: Result<T, Vec<WireError>>,
) -> Result<(), TestCaseError> {
    match (got, expected) {
        (Ok(got), Ok(expected)) => prop_assert_eq!(got, expected),
        (Err(got), Err(broken)) => {
            prop_assert!(
                broken.iter().any(|b| same(b, &got)),
                "refused with {:?}, which is not one of {:?}",
                got,
                broken
            );
            let message = got.to_string();
            prop_assert!(message.starts_with("field "), "the message names the field: {}", message);
        }
        (Ok(got), Err(broken)) => prop_assert!(false, "accepted {:?} although it breaks {:?}", got, broken),
        (Err(got), Ok(expected)) => prop_assert!(false, "refused {:?} with {:?}", expected, got),
    }
    Ok(())
}

/// What `write_text` keeps of `text` in a field of `len` bytes: cut at a character boundary.
fn fitted(text: &str, len: usize) -> String {
    let mut end = text.len().min(len);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    text[..end].to_string()
}

// ---- Strategies -----------------------------------------------------------------------------------------------

fn parts() -> impl Strategy<Value = usize> {
    prop_oneof![6 => 1usize..=12, 1 => Just(MAX_PARTS), 2 => 0usize..=80]
}

/// A code field of `count` known codes: mostly one of them, sometimes the first unknown one, 255 or anything.
fn code(count: u8) -> impl Strategy<Value = u8> {
    prop_oneof![12 => 0..count, 1 => Just(count), 1 => Just(u8::MAX), 1 => any::<u8>()]
}

/// A part id for a cell of `parts` parts: mostly one of its parts, sometimes 255, just beyond it, or anything.
fn id(parts: usize) -> impl Strategy<Value = u8> {
    let n = parts.clamp(1, 200) as u8;
    prop_oneof![12 => 0..n, 1 => Just(u8::MAX), 1 => n..=n + 2, 1 => any::<u8>()]
}

/// A state for a cell of `parts` parts, as the wire's two words: mostly within it, sometimes with a bit at or beyond
/// its part count (in either word).
fn state_bits(parts: usize) -> impl Strategy<Value = [u64; 2]> {
    let full = AssemblyState::full(parts).0;
    let beyond = parts.min(127) as u32;
    prop_oneof![
        12 => any::<u128>().prop_map(move |b| AssemblyState(b & full).words()),
        2 => (beyond..128).prop_map(|b| AssemblyState(1u128 << b).words()),
        1 => Just([u64::MAX; 2]),
        1 => Just([u64::MAX, 0]),
        1 => any::<[u64; 2]>(),
    ]
}

fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        40 => -1e4..1e4f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        2 => any::<f64>(),
    ]
}

/// A text field: text as a sender writes it, anything at all, or text with one stray byte of a multi-byte sequence.
fn text_field<const N: usize>() -> impl Strategy<Value = [u8; N]> {
    let written = |t: &str| {
        let mut f = [0u8; N];
        write_text(&mut f, t);
        f
    };
    prop_oneof![
        16 => "\\PC{0,60}".prop_map(move |t| written(&t)),
        1 => prop::collection::vec(any::<u8>(), N).prop_map(|v| v.try_into().unwrap()),
        2 => ("[a-z ]{0,30}", any::<prop::sample::Index>(), 0x80u8..=0xff).prop_map(move |(t, at, b)| {
            let mut f = written(&t);
            f[at.index(t.len() + 1)] = b;
            f
        }),
    ]
}

/// Text that fits nowhere in particular (cut by the field it is written to).
fn text() -> impl Strategy<Value = String> {
    "\\PC{0,80}"
}

fn wire_evidence() -> impl Strategy<Value = WireEvidence> {
    (
        prop::array::uniform6(number()),
        prop::array::uniform7(number()),
        prop::array::uniform7(number()),
        prop_oneof![12 => 0..=ALL_PRESENT, 1 => any::<u32>()],
        (any::<u16>(), any::<u16>(), code(12), any::<[u8; 7]>()),
        (text_field::<48>(), text_field::<48>(), text_field::<48>(), text_field::<320>()),
    )
        .prop_map(|(n, gripper_pose, part_pose, present, (segment, waypoint, kind, reserved), texts)| {
            let (pair_first, pair_second, segment_label, message) = texts;
            WireEvidence {
                time_of_impact: n[0],
                depth: n[1],
                gripper_opening: n[2],
                position_error: n[3],
                angle_error: n[4],
                gripper_pose,
                part_pose,
                present,
                segment,
                waypoint,
                kind,
                reserved,
                pair_first,
                pair_second,
                segment_label,
                message,
                clearance: n[5],
            }
        })
}

fn eval_request(parts: usize) -> impl Strategy<Value = EvalRequest> {
    (any::<u64>(), any::<u64>(), state_bits(parts), code(2), id(parts), id(parts), any::<[u8; 5]>()).prop_map(
        |(request_id, cell_fingerprint, state, kind, skill, previous, reserved)| EvalRequest {
            request_id,
            cell_fingerprint: CellFingerprint(cell_fingerprint),
            state,
            kind,
            skill,
            previous,
            reserved,
        },
    )
}

fn eval_result(parts: usize) -> impl Strategy<Value = EvalResult> {
    (
        (any::<u64>(), any::<u64>(), state_bits(parts), any::<u32>(), any::<u32>(), number()),
        wire_evidence(),
        (code(2), id(parts), id(parts), code(4), code(7), any::<[u8; 3]>()),
        state_bits(parts),
    )
        .prop_map(
            |(
                (request_id, cell_fingerprint, state, server_pid, server_instance, sim_time_s),
                evidence,
                (kind, skill, previous, status, outcome, reserved),
                interaction_set,
            )| EvalResult {
                request_id,
                cell_fingerprint: CellFingerprint(cell_fingerprint),
                state,
                server_pid,
                server_instance,
                sim_time_s,
                evidence,
                kind,
                skill,
                previous,
                status,
                outcome,
                reserved,
                interaction_set,
            },
        )
}

fn bridge_request(parts: usize) -> impl Strategy<Value = BridgeRequest> {
    (
        (any::<u64>(), any::<u64>(), any::<u64>(), any::<u64>(), state_bits(parts), any::<u64>()),
        (code(5), id(parts), id(parts), any::<[u8; 5]>(), number()),
    )
        .prop_map(
            |(
                (request_id, cell_fingerprint, motion_fingerprint, episode, assembled, subject),
                (command, skill, previous, reserved, part_arrival_s),
            )| BridgeRequest {
                request_id,
                cell_fingerprint: CellFingerprint(cell_fingerprint),
                motion_fingerprint: MotionFingerprint(motion_fingerprint),
                episode,
                assembled,
                subject,
                command,
                skill,
                previous,
                reserved,
                part_arrival_s,
            },
        )
}

fn bridge_reply(parts: usize) -> impl Strategy<Value = BridgeReply> {
    (
        (any::<u64>(), any::<u64>(), any::<u64>(), any::<u64>(), state_bits(parts)),
        (number(), number(), number(), prop::array::uniform6(number())),
        (any::<u32>(), any::<u32>()),
        // A result is read only with status ok and has_result 1: make that common.
        (prop_oneof![3 => Just(0u8), 1 => code(4)], code(8), code(5), id(parts), id(parts)),
        (prop_oneof![3 => Just(1u8), 1 => code(2)], code(5), code(2), id(parts), any::<[u8; 7]>(), number()),
        (number(), text_field::<DETAIL_LEN>()),
    )
        .prop_map(
            |(
                (request_id, cell_fingerprint, result_request_id, episode, assembled),
                (start_s, end_s, duration_s, final_pose),
                (pending, bridge_pid),
                (status, outcome, command, skill, previous),
                (has_result, bridge_state, found, waiting_for_part, reserved, assembly_elapsed_s),
                (part_arrived_s, detail),
            )| BridgeReply {
                request_id,
                cell_fingerprint: CellFingerprint(cell_fingerprint),
                result_request_id,
                episode,
                assembled,
                start_s,
                end_s,
                duration_s,
                final_pose,
                pending,
                bridge_pid,
                status,
                outcome,
                command,
                skill,
                previous,
                has_result,
                bridge_state,
                found,
                waiting_for_part,
                reserved,
                assembly_elapsed_s,
                part_arrived_s,
                detail,
            },
        )
}

fn timing_sample(parts: usize) -> impl Strategy<Value = TimingSample> {
    (
        (any::<u64>(), any::<u64>(), any::<u64>(), any::<u64>(), state_bits(parts)),
        (number(), number(), number()),
        (id(parts), id(parts), any::<[u8; 6]>()),
    )
        .prop_map(
            |(
                (cell_fingerprint, motion_fingerprint, request_id, episode, assembled),
                (duration_s, start_s, end_s),
                (skill, previous, reserved),
            )| TimingSample {
                cell_fingerprint: CellFingerprint(cell_fingerprint),
                motion_fingerprint: MotionFingerprint(motion_fingerprint),
                request_id,
                episode,
                assembled,
                duration_s,
                start_s,
                end_s,
                skill,
                previous,
                reserved,
            },
        )
}

fn bridge_status() -> impl Strategy<Value = BridgeStatus> {
    (
        (any::<u64>(), any::<u64>(), any::<u64>(), any::<u64>(), any::<u32>(), any::<u32>()),
        (code(5), code(8), any::<[u8; 6]>()),
    )
        .prop_map(
            |((cell_fingerprint, sequence, executed, started_unix_ns, pid, pending), (state, fault, reserved))| {
                BridgeStatus {
                    cell_fingerprint: CellFingerprint(cell_fingerprint),
                    sequence,
                    executed,
                    started_unix_ns,
                    pid,
                    pending,
                    state,
                    fault,
                    reserved,
                }
            },
        )
}

fn operator_request(parts: usize) -> impl Strategy<Value = OperatorRequest> {
    (
        (any::<u64>(), any::<u64>(), state_bits(parts), any::<u32>()),
        (code(7), id(parts), code(2), any::<[u8; 1]>(), text_field::<REASON_LEN>(), number()),
    )
        .prop_map(
            |(
                (request_id, cell_fingerprint, state, offset),
                (command, skill, exact_state, reserved, reason, eta_s),
            )| {
                OperatorRequest {
                    request_id,
                    cell_fingerprint: CellFingerprint(cell_fingerprint),
                    state,
                    offset,
                    command,
                    skill,
                    exact_state,
                    reserved,
                    reason,
                    eta_s,
                }
            },
        )
}

fn operator_reply(parts: usize) -> impl Strategy<Value = OperatorReply> {
    let flag = (
        (state_bits(parts), state_bits(parts), any::<u64>(), any::<u32>()),
        (id(parts), any::<[u8; 3]>(), text_field::<REASON_LEN>()),
    )
        .prop_map(|((state, interaction_set, set_unix_ms, after_physical_episodes), (skill, reserved, reason))| {
            FlagEntry { state, interaction_set, set_unix_ms, after_physical_episodes, skill, reserved, reason }
        });
    // Plan times: measured, not measured yet (NaN), or infinite.
    let time =
        prop_oneof![40 => 0.0..100.0f64, 8 => Just(f64::NAN), 1 => Just(f64::INFINITY), 1 => Just(f64::NEG_INFINITY)];
    (
        (any::<u64>(), any::<u64>(), any::<u32>()),
        (code(4), code(2), code(5), prop_oneof![6 => 0u8..=4, 2 => 0u8..=20, 1 => 0u8..=70, 1 => any::<u8>()]),
        prop::collection::vec(flag, FLAGS_PER_REPLY),
        prop::collection::vec(id(parts), MAX_PARTS),
        prop::collection::vec(time.clone(), MAX_PARTS),
        (time.clone(), time, code(2)),
        text_field::<OPERATOR_DETAIL_LEN>(),
    )
        .prop_map(
            |(
                (request_id, cell_fingerprint, total),
                (status, accepted, command, count),
                flags,
                plan,
                times,
                (plan_lower_bound_s, plan_estimated_s, plan_proven),
                detail,
            )| {
                OperatorReply {
                    request_id,
                    cell_fingerprint: CellFingerprint(cell_fingerprint),
                    total,
                    status,
                    accepted,
                    command,
                    count,
                    flags: flags.try_into().unwrap(),
                    plan: plan.try_into().unwrap(),
                    plan_times_s: times.try_into().unwrap(),
                    plan_lower_bound_s,
                    plan_estimated_s,
                    plan_proven,
                    reserved_proof: [0; 7],
                    detail,
                }
            },
        )
}

// ---- The oracles ----------------------------------------------------------------------------------------------

fn expected_query(
    kind: u8,
    bits: [u64; 2],
    skill: u8,
    previous: u8,
    parts: usize,
) -> Result<EvalQuery, Vec<WireError>> {
    let mut o = Oracle::default();
    let transit = o.code("kind", kind, |c| match c {
        0 => Some(false),
        1 => Some(true),
        _ => None,
    });
    let state = o.state(bits, parts);
    let skill = o.part("skill", skill, parts);
    let previous = if transit == Some(true) { o.optional_part("previous", previous, parts) } else { Some(None) };
    let value = match (transit, state, skill, previous) {
        (Some(false), Some(state), Some(skill), _) => Some(EvalQuery::Skill { state, skill }),
        (Some(true), Some(state), Some(skill), Some(previous)) => Some(EvalQuery::Transit { state, previous, skill }),
        _ => None,
    };
    o.verdict(value)
}

fn expected_evidence(w: &WireEvidence, o: &mut Oracle) -> Option<Evidence> {
    let kind = o.code("evidence.kind", w.kind, EvidenceKind::from_code);
    if w.present & !ALL_PRESENT != 0 {
        o.broken.push(WireError::UnknownCode { field: "evidence.present", code: 0 });
    }
    let has = |bit: u32| w.present & bit != 0;
    let message = o.text("evidence.message", &w.message);
    let number = |o: &mut Oracle, bit: u32, value: f64, field: &'static str| -> Option<Option<f64>> {
        if has(bit) { o.finite(field, value).map(Some) } else { Some(None) }
    };
    let time_of_impact = number(o, TIME_OF_IMPACT, w.time_of_impact, "evidence.time_of_impact");
    let depth = number(o, DEPTH, w.depth, "evidence.depth");
    let gripper_opening = number(o, GRIPPER_OPENING, w.gripper_opening, "evidence.gripper_opening");
    let position_error = number(o, POSITION_ERROR, w.position_error, "evidence.position_error");
    let angle_error = number(o, ANGLE_ERROR, w.angle_error, "evidence.angle_error");
    let clearance = number(o, CLEARANCE, w.clearance, "evidence.clearance");
    let pose = |o: &mut Oracle, bit: u32, p: &[f64; 7], field: &'static str| -> Option<Option<PoseRecord>> {
        if !has(bit) {
            return Some(None);
        }
        o.finite_array(field, p)
            .map(|p| Some(PoseRecord { position: [p[0], p[1], p[2]], quaternion_wxyz: [p[3], p[4], p[5], p[6]] }))
    };
    let gripper_pose = pose(o, GRIPPER_POSE, &w.gripper_pose, "evidence.gripper_pose");
    let part_pose = pose(o, PART_POSE, &w.part_pose, "evidence.part_pose");
    let pair = if has(PAIR) {
        let first = o.text("evidence.pair_first", &w.pair_first);
        let second = o.text("evidence.pair_second", &w.pair_second);
        first.zip(second).map(|(a, b)| Some([a, b]))
    } else {
        Some(None)
    };
    let segment_label =
        if has(SEGMENT_LABEL) { o.text("evidence.segment_label", &w.segment_label).map(Some) } else { Some(None) };
    let mut e = Evidence::new(kind?, message?);
    e.time_of_impact = time_of_impact?;
    e.depth = depth?;
    e.gripper_opening = gripper_opening?;
    e.position_error = position_error?;
    e.angle_error = angle_error?;
    e.clearance = clearance?;
    e.gripper_pose = gripper_pose?;
    e.part_pose = part_pose?;
    e.segment = has(SEGMENT).then_some(usize::from(w.segment));
    e.waypoint = has(WAYPOINT).then_some(usize::from(w.waypoint));
    e.pair = pair?;
    e.segment_label = segment_label?;
    Some(e)
}

fn expected_result(r: &EvalResult) -> Result<(Outcome, Evidence, f64), Vec<WireError>> {
    let mut o = Oracle::default();
    let outcome = o.code("outcome", r.outcome, Outcome::from_code);
    let time = o.finite("sim_time_s", r.sim_time_s);
    let evidence = expected_evidence(&r.evidence, &mut o);
    let value = match (outcome, evidence, time) {
        (Some(outcome), Some(evidence), Some(time)) => Some((outcome, evidence, time)),
        _ => None,
    };
    o.verdict(value)
}

/// All ones, or parts of the cell only with the skill's own among them.
fn expected_set(words: [u64; 2], skill: u8, parts: usize) -> Result<AssemblyState, Vec<WireError>> {
    let full = AssemblyState::full(parts).0;
    let bits = u128::from(words[0]) | u128::from(words[1]) << 64;
    if bits == u128::MAX {
        Ok(AssemblyState::EVERY_PART)
    } else if bits & !full != 0 {
        Err(vec![WireError::SetBeyondParts { bits: bits & !full, parts }])
    } else if skill >= 128 || bits & (1u128 << skill) == 0 {
        Err(vec![WireError::SetWithoutSkill { bits, skill }])
    } else {
        Ok(AssemblyState(bits))
    }
}

fn expected_bridge_query(r: &BridgeRequest, parts: usize) -> Result<BridgeQuery, Vec<WireError>> {
    let mut o = Oracle::default();
    let value = match o.code("command", r.command, BridgeCommand::from_code) {
        None => None,
        Some(BridgeCommand::Execute) => {
            let arrival = o.seconds_or_nan("part_arrival_s", r.part_arrival_s);
            let skill = o.part("skill", r.skill, parts);
            let previous = o.optional_part("previous", r.previous, parts);
            let assembled = o.state(r.assembled, parts);
            match (skill, previous, assembled, arrival) {
                (Some(skill), Some(previous), Some(assembled), Some(_)) => {
                    Some(BridgeQuery::Execute { skill, previous, assembled })
                }
                _ => None,
            }
        }
        Some(BridgeCommand::Home) => Some(BridgeQuery::Home),
        Some(BridgeCommand::Acknowledge) => Some(BridgeQuery::Acknowledge { request_id: r.subject }),
        Some(BridgeCommand::Collect) => Some(BridgeQuery::Collect),
        Some(BridgeCommand::ClearFault) => Some(BridgeQuery::ClearFault),
    };
    o.verdict(value)
}

fn expected_bridge_answer(r: &BridgeReply, parts: usize) -> Result<BridgeAnswer, Vec<WireError>> {
    let mut o = Oracle::default();
    let status = o.code("status", r.status, TransportStatus::from_code);
    let state = o.code("bridge_state", r.bridge_state, BridgeState::from_code);
    let has_result = o.flag("has_result", r.has_result);
    let found = o.flag("found", r.found);
    let waiting_for = match o.optional_part("waiting_for_part", r.waiting_for_part, parts) {
        Some(Some(part)) => o.finite("assembly_elapsed_s", r.assembly_elapsed_s).map(|t| Some((part, t))),
        Some(None) => Some(None),
        None => None,
    };
    let detail = o.text("detail", &r.detail);
    let result = if status == Some(TransportStatus::Ok) && has_result == Some(true) {
        let outcome = o.code("outcome", r.outcome, ExecOutcome::from_code);
        let final_pose = o.finite_array("final_pose", &r.final_pose);
        let assembled = o.state(r.assembled, parts);
        let skill = o.optional_part("skill", r.skill, parts);
        let previous = o.optional_part("previous", r.previous, parts);
        let start_s = o.finite("start_s", r.start_s);
        let end_s = o.finite("end_s", r.end_s);
        let duration_s = o.finite("duration_s", r.duration_s);
        (|| {
            Some(Some(ExecutionRecord {
                request_id: r.result_request_id,
                episode: r.episode,
                assembled: assembled?,
                skill: skill?,
                previous: previous?,
                outcome: outcome?,
                start_s: start_s?,
                end_s: end_s?,
                duration_s: duration_s?,
                final_pose: final_pose?,
            }))
        })()
    } else {
        Some(None)
    };
    let part_arrived_s =
        if matches!(result, Some(Some(_))) { o.seconds_or_nan("part_arrived_s", r.part_arrived_s) } else { Some(None) };
    let value = (|| {
        Some(BridgeAnswer {
            status: status?,
            result: result?,
            pending: r.pending,
            state: state?,
            found: found?,
            waiting_for: waiting_for?,
            part_arrived_s: part_arrived_s?,
            detail: detail?,
        })
    })();
    o.verdict(value)
}

fn expected_timing(s: &TimingSample, parts: usize) -> Result<SkillTiming, Vec<WireError>> {
    let mut o = Oracle::default();
    let assembled = o.state(s.assembled, parts);
    let skill = o.optional_part("skill", s.skill, parts);
    let previous = o.optional_part("previous", s.previous, parts);
    let duration_s = o.finite("duration_s", s.duration_s);
    let start_s = o.finite("start_s", s.start_s);
    let end_s = o.finite("end_s", s.end_s);
    let value = (|| {
        Some(SkillTiming {
            request_id: s.request_id,
            episode: s.episode,
            assembled: assembled?,
            skill: skill?,
            previous: previous?,
            duration_s: duration_s?,
            start_s: start_s?,
            end_s: end_s?,
        })
    })();
    o.verdict(value)
}

fn expected_report(s: &BridgeStatus) -> Result<BridgeReport, Vec<WireError>> {
    let mut o = Oracle::default();
    let state = o.code("state", s.state, BridgeState::from_code);
    let fault =
        if s.fault == NO_OUTCOME { Some(None) } else { o.code("fault", s.fault, ExecOutcome::from_code).map(Some) };
    let value = (|| {
        Some(BridgeReport {
            cell_fingerprint: s.cell_fingerprint,
            sequence: s.sequence,
            executed: s.executed,
            started_unix_ns: s.started_unix_ns,
            pid: s.pid,
            pending: s.pending,
            state: state?,
            fault: fault?,
        })
    })();
    o.verdict(value)
}

fn expected_operator_query(r: &OperatorRequest, parts: usize) -> Result<OperatorQuery, Vec<WireError>> {
    let mut o = Oracle::default();
    let value = match o.code("command", r.command, OperatorCommand::from_code) {
        None => None,
        Some(c @ (OperatorCommand::FlagFail | OperatorCommand::FlagClear)) => {
            let state = o.state(r.state, parts);
            let skill = o.part("skill", r.skill, parts);
            let reason = o.text("reason", &r.reason);
            // Read only by `flag_fail`.
            let exact_state = if c == OperatorCommand::FlagFail { o.flag("exact_state", r.exact_state) } else { None };
            match (state, skill, reason) {
                (Some(state), Some(skill), Some(reason)) if c == OperatorCommand::FlagFail => {
                    exact_state.map(|exact_state| OperatorQuery::FlagFail { state, skill, reason, exact_state })
                }
                (Some(state), Some(skill), Some(reason)) => Some(OperatorQuery::FlagClear { state, skill, reason }),
                _ => None,
            }
        }
        Some(OperatorCommand::FlagList) => Some(OperatorQuery::FlagList { offset: r.offset }),
        Some(OperatorCommand::ResetDone) => Some(OperatorQuery::ResetDone),
        Some(OperatorCommand::Plan) => Some(OperatorQuery::Plan),
        Some(OperatorCommand::SupplyLate) => {
            let eta = o.seconds_or_nan("eta_s", r.eta_s);
            let part = o.part("part", r.skill, parts);
            match (eta, part) {
                (Some(Some(eta_s)), Some(part)) => Some(OperatorQuery::SupplyLate { part, eta_s }),
                (Some(None), _) => {
                    o.broken.push(WireError::NotFinite { field: "eta_s", value: r.eta_s });
                    None
                }
                _ => None,
            }
        }
        Some(OperatorCommand::SupplyArrived) => {
            o.part("part", r.skill, parts).map(|part| OperatorQuery::SupplyArrived { part })
        }
    };
    o.verdict(value)
}

fn expected_operator_answer(r: &OperatorReply, parts: usize) -> Result<OperatorAnswer, Vec<WireError>> {
    let mut o = Oracle::default();
    let status = o.code("status", r.status, TransportStatus::from_code);
    let accepted = o.flag("accepted", r.accepted);
    // The command is an echo of the request's: a refusal of an unknown one must still be readable.
    let command = OperatorCommand::from_code(r.command);
    let count = usize::from(r.count);
    let mut flags = Some(Vec::new());
    let mut notes = Some(Vec::new());
    let mut plan = Some(Vec::new());
    match command {
        Some(OperatorCommand::FlagList) => {
            for f in r.flags.iter().take(count) {
                // The reason is text; the time is 0 when unknown, and every count of episodes is one.
                match (o.text("flags.reason", &f.reason), notes.as_mut()) {
                    (Some(reason), Some(all)) => all.push(FlagNote {
                        reason,
                        set_unix_ms: (f.set_unix_ms > 0).then_some(f.set_unix_ms),
                        after_physical_episodes: f.after_physical_episodes,
                    }),
                    _ => notes = None,
                }
                let skill = o.part("flags.skill", f.skill, parts);
                let state = o.state(f.state, parts);
                let set = skill.and_then(|k| match expected_set(f.interaction_set, k.0, parts) {
                    Ok(set) => Some(set),
                    Err(broken) => {
                        o.broken.extend(broken);
                        None
                    }
                });
                match (state, skill, set, flags.as_mut()) {
                    (Some(s), Some(k), Some(set), Some(all)) => all.push((s, k, set)),
                    _ => flags = None,
                }
            }
        }
        Some(OperatorCommand::Plan) => {
            for (k, t) in r.plan.iter().zip(&r.plan_times_s).take(count) {
                let time = if t.is_nan() { Some(None) } else { o.finite("plan_times_s", *t).map(Some) };
                let skill = o.part("plan", *k, parts);
                match (skill, time, plan.as_mut()) {
                    (Some(k), Some(t), Some(all)) => all.push((k, t)),
                    _ => plan = None,
                }
            }
        }
        _ => {}
    }
    // The proof is read with a plan: a bound (NaN: none) that must be finite, and whether it is proven; its flag
    // is checked whatever the command.
    let proven = o.flag("plan_proven", r.plan_proven);
    let proof = match (command, r.plan_lower_bound_s) {
        (Some(OperatorCommand::Plan), b) if !b.is_nan() => {
            let bound = o.finite("plan_lower_bound_s", b);
            let estimated = o.finite("plan_estimated_s", r.plan_estimated_s);
            match (bound, estimated, proven) {
                (Some(lower_bound_s), Some(estimated_s), Some(proven)) => {
                    Some(Some(PlanBound { lower_bound_s, estimated_s, proven }))
                }
                _ => None,
            }
        }
        _ => proven.map(|_| None),
    };
    let detail = o.text("detail", &r.detail);
    let value = (|| {
        Some(OperatorAnswer {
            status: status?,
            accepted: accepted?,
            total: r.total,
            flags: flags?,
            notes: notes?,
            plan: plan?,
            proof: proof?,
            detail: detail?,
        })
    })();
    o.verdict(value)
}

// ---- Valid values, for round trips ----------------------------------------------------------------------------

/// A cell size with an id and a state that fit it.
fn valid_parts() -> impl Strategy<Value = usize> {
    prop_oneof![4 => 1usize..=12, 1 => 13usize..=MAX_PARTS]
}

fn part_below(parts: usize) -> impl Strategy<Value = PartId> {
    (0..parts as u8).prop_map(PartId)
}

fn state_within(parts: usize) -> impl Strategy<Value = AssemblyState> {
    any::<u128>().prop_map(move |b| AssemblyState(b & AssemblyState::full(parts).0))
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![-1e6..1e6f64, Just(0.0), Just(-0.0), Just(f64::MAX), Just(f64::MIN_POSITIVE)]
}

fn valid_query(parts: usize) -> impl Strategy<Value = EvalQuery> {
    let previous = prop::option::of(part_below(parts));
    prop_oneof![
        (state_within(parts), part_below(parts)).prop_map(|(state, skill)| EvalQuery::Skill { state, skill }),
        (state_within(parts), previous, part_below(parts)).prop_map(|(state, previous, skill)| EvalQuery::Transit {
            state,
            previous,
            skill
        }),
    ]
}

fn pose() -> impl Strategy<Value = PoseRecord> {
    (prop::array::uniform3(finite()), prop::array::uniform4(finite()))
        .prop_map(|(position, quaternion_wxyz)| PoseRecord { position, quaternion_wxyz })
}

fn evidence() -> impl Strategy<Value = Evidence> {
    (
        (0..EvidenceKind::ALL.len()).prop_map(|i| EvidenceKind::ALL[i]),
        text(),
        prop::option::of((text(), text())),
        (prop::option::of(0usize..70_000), prop::option::of(0usize..70_000), prop::option::of(text())),
        prop::array::uniform6(prop::option::of(finite())),
        (prop::option::of(pose()), prop::option::of(pose())),
    )
        .prop_map(|(kind, message, pair, (segment, waypoint, label), n, (gripper_pose, part_pose))| {
            let mut e = Evidence::new(kind, message);
            e.pair = pair.map(|(a, b)| [a, b]);
            e.segment = segment;
            e.waypoint = waypoint;
            e.segment_label = label;
            [e.time_of_impact, e.depth, e.gripper_opening, e.position_error, e.angle_error, e.clearance] = n;
            e.gripper_pose = gripper_pose;
            e.part_pose = part_pose;
            e
        })
}

/// What the evidence looks like after the wire: texts cut to their fields, segments and waypoints beyond a u16 lost.
fn through_the_wire(e: &Evidence) -> Evidence {
    let mut w = e.clone();
    w.message = fitted(&e.message, 320);
    w.pair = e.pair.as_ref().map(|[a, b]| [fitted(a, 48), fitted(b, 48)]);
    w.segment_label = e.segment_label.as_ref().map(|l| fitted(l, 48));
    w.segment = e.segment.filter(|s| *s <= usize::from(u16::MAX));
    w.waypoint = e.waypoint.filter(|s| *s <= usize::from(u16::MAX));
    w
}

fn exec_outcome() -> impl Strategy<Value = ExecOutcome> {
    (0..ExecOutcome::ALL.len()).prop_map(|i| ExecOutcome::ALL[i])
}

fn record(parts: usize) -> impl Strategy<Value = ExecutionRecord> {
    (
        (any::<u64>(), any::<u64>(), state_within(parts)),
        (prop::option::of(part_below(parts)), prop::option::of(part_below(parts)), exec_outcome()),
        (finite(), finite(), finite(), prop::array::uniform6(finite())),
    )
        .prop_map(
            |(
                (request_id, episode, assembled),
                (skill, previous, outcome),
                (start_s, end_s, duration_s, final_pose),
            )| {
                ExecutionRecord {
                    request_id,
                    episode,
                    assembled,
                    skill,
                    previous,
                    outcome,
                    start_s,
                    end_s,
                    duration_s,
                    final_pose,
                }
            },
        )
}

fn bridge_query(parts: usize) -> impl Strategy<Value = BridgeQuery> {
    prop_oneof![
        (part_below(parts), prop::option::of(part_below(parts)), state_within(parts))
            .prop_map(|(skill, previous, assembled)| BridgeQuery::Execute { skill, previous, assembled }),
        Just(BridgeQuery::Home),
        any::<u64>().prop_map(|request_id| BridgeQuery::Acknowledge { request_id }),
        Just(BridgeQuery::Collect),
        Just(BridgeQuery::ClearFault),
    ]
}

fn bridge_info() -> impl Strategy<Value = BridgeInfo> {
    (any::<u64>(), any::<u32>(), (0..BridgeState::ALL.len()).prop_map(|i| BridgeState::ALL[i]), any::<u32>()).prop_map(
        |(cell_fingerprint, pid, state, pending)| BridgeInfo {
            cell_fingerprint: CellFingerprint(cell_fingerprint),
            pid,
            state,
            pending,
        },
    )
}

fn transport_status() -> impl Strategy<Value = TransportStatus> {
    prop_oneof![
        Just(TransportStatus::Ok),
        Just(TransportStatus::CellMismatch),
        Just(TransportStatus::Busy),
        Just(TransportStatus::Malformed),
    ]
}

fn operator_query(parts: usize) -> impl Strategy<Value = OperatorQuery> {
    prop_oneof![
        (state_within(parts), part_below(parts), text(), any::<bool>()).prop_map(
            |(state, skill, reason, exact_state)| OperatorQuery::FlagFail { state, skill, reason, exact_state }
        ),
        (state_within(parts), part_below(parts), text()).prop_map(|(state, skill, reason)| OperatorQuery::FlagClear {
            state,
            skill,
            reason
        }),
        any::<u32>().prop_map(|offset| OperatorQuery::FlagList { offset }),
        Just(OperatorQuery::ResetDone),
        Just(OperatorQuery::Plan),
        (part_below(parts), 0.0..1e5f64).prop_map(|(part, eta_s)| OperatorQuery::SupplyLate { part, eta_s }),
        part_below(parts).prop_map(|part| OperatorQuery::SupplyArrived { part }),
    ]
}

// ---- Properties -----------------------------------------------------------------------------------------------

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn eval_requests_are_validated((parts, r) in parts().prop_flat_map(|n| (Just(n), eval_request(n)))) {
        check(r.query(parts), expected_query(r.kind, r.state, r.skill, r.previous, parts))?;
    }

    #[test]
    fn eval_results_are_validated((parts, r) in parts().prop_flat_map(|n| (Just(n), eval_result(n)))) {
        let status = TransportStatus::from_code(r.status)
            .ok_or_else(|| vec![WireError::UnknownCode { field: "status", code: r.status }]);
        check(r.status(), status)?;
        check(r.result(), expected_result(&r))?;
        check(r.query(parts), expected_query(r.kind, r.state, r.skill, r.previous, parts))?;
        check(r.interaction_set(PartId(r.skill), parts), expected_set(r.interaction_set, r.skill, parts))?;
    }

    #[test]
    fn evidence_is_validated(w in wire_evidence()) {
        let mut o = Oracle::default();
        let value = expected_evidence(&w, &mut o);
        check(w.to_evidence(), o.verdict(value))?;
    }

    #[test]
    fn bridge_requests_are_validated((parts, r) in parts().prop_flat_map(|n| (Just(n), bridge_request(n)))) {
        check(r.decode(parts), expected_bridge_query(&r, parts))?;
    }

    #[test]
    fn bridge_replies_are_validated((parts, r) in parts().prop_flat_map(|n| (Just(n), bridge_reply(n)))) {
        check(r.decode(parts), expected_bridge_answer(&r, parts))?;
    }

    #[test]
    fn timing_samples_are_validated((parts, s) in parts().prop_flat_map(|n| (Just(n), timing_sample(n)))) {
        check(s.decode(parts), expected_timing(&s, parts))?;
    }

    #[test]
    fn bridge_statuses_are_validated(s in bridge_status()) {
        check(s.decode(), expected_report(&s))?;
    }

    #[test]
    fn operator_requests_are_validated((parts, r) in parts().prop_flat_map(|n| (Just(n), operator_request(n)))) {
        check(r.decode(parts), expected_operator_query(&r, parts))?;
    }

    #[test]
    fn operator_replies_are_validated((parts, r) in parts().prop_flat_map(|n| (Just(n), operator_reply(n)))) {
        check(r.decode(parts), expected_operator_answer(&r, parts))?;
    }

    // ---- Round trips ----

    #[test]
    fn eval_queries_and_results_round_trip(
        (parts, query) in valid_parts().prop_flat_map(|n| (Just(n), valid_query(n))),
        ids in (any::<u64>(), any::<u64>(), any::<u32>(), any::<u32>()),
        outcome in (0..Outcome::ALL.len()).prop_map(|i| Outcome::ALL[i]),
        evidence in evidence(),
        time in finite(),
        refusal in transport_status(),
        set_bits in any::<u128>(),
    ) {
        let (request_id, fingerprint, pid, instance) = ids;
        let fingerprint = CellFingerprint(fingerprint);
        let request = EvalRequest::new(request_id, fingerprint, query);
        prop_assert_eq!(request.query(parts), Ok(query));
        prop_assert_eq!(
            (request.request_id, request.cell_fingerprint, request.reserved),
            (request_id, fingerprint, [0; 5])
        );
        let set = AssemblyState(set_bits & AssemblyState::full(parts).0).with(query.skill());
        let answer = EvalResult::answer(&request, outcome, &evidence, time, set, (pid, instance));
        prop_assert_eq!(answer.status(), Ok(TransportStatus::Ok));
        prop_assert_eq!(answer.result(), Ok((outcome, through_the_wire(&evidence), time)));
        prop_assert_eq!(answer.query(parts), Ok(query));
        prop_assert_eq!(answer.interaction_set(query.skill(), parts), Ok(set));
        prop_assert_eq!((answer.server_pid, answer.server_instance, answer.request_id), (pid, instance, request_id));
        let refused = EvalResult::refusal(&request, refusal, CellFingerprint(fingerprint.0 ^ 1), (pid, instance));
        prop_assert_eq!(refused.status(), Ok(refusal));
        prop_assert_eq!(refused.query(parts), Ok(query));
        prop_assert_eq!(refused.cell_fingerprint, CellFingerprint(fingerprint.0 ^ 1));
    }

    #[test]
    fn bridge_requests_and_replies_round_trip(
        (parts, query, done) in valid_parts().prop_flat_map(|n| (Just(n), bridge_query(n), record(n))),
        ids in (any::<u64>(), any::<u64>(), any::<u64>(), any::<u64>()),
        info in bridge_info(),
        detail in text(),
        found in any::<bool>(),
        refusal in transport_status(),
    ) {
        let (request_id, cell, motion, episode) = ids;
        let (cell, motion) = (CellFingerprint(cell), MotionFingerprint(motion));
        let request = BridgeRequest::new(request_id, cell, motion, episode, query);
        prop_assert_eq!(request.decode(parts), Ok(query));
        let detail_then = fitted(&detail, DETAIL_LEN);

        let reply = BridgeReply::result(&request, &done, &info, &detail);
        prop_assert!(reply.answers(&request));
        let answer = BridgeAnswer {
            status: TransportStatus::Ok,
            result: Some(done.clone()),
            pending: info.pending,
            state: info.state,
            found: false,
            waiting_for: None,
            part_arrived_s: None,
            detail: detail_then.clone(),
        };
        prop_assert_eq!(reply.decode(parts), Ok(answer.clone()));
        let arrived = reply.with_part_arrived(Some(f64::from(episode as u32)));
        prop_assert_eq!(
            arrived.decode(parts),
            Ok(BridgeAnswer { part_arrived_s: Some(f64::from(episode as u32)), ..answer.clone() })
        );

        let without = BridgeAnswer { result: None, ..answer.clone() };
        let refused = BridgeReply::refusal(&request, refusal, &info, &detail);
        prop_assert!(refused.answers(&request));
        prop_assert_eq!(refused.decode(parts), Ok(BridgeAnswer { status: refusal, ..without.clone() }));
        prop_assert_eq!(
            BridgeReply::acknowledged(&request, found, &info).decode(parts),
            Ok(BridgeAnswer { found, detail: String::new(), ..without.clone() })
        );
        prop_assert_eq!(
            BridgeReply::nothing_to_collect(&request, &info).decode(parts),
            Ok(BridgeAnswer { detail: String::new(), ..without.clone() })
        );
        prop_assert_eq!(BridgeReply::fault_handled(&request, &info, &detail).decode(parts), Ok(without));

        let sample = TimingSample::from_record(cell, motion, &done);
        prop_assert_eq!(sample.is_some(), done.outcome == ExecOutcome::Completed);
        if let Some(sample) = sample {
            prop_assert_eq!(
                sample.decode(parts),
                Ok(SkillTiming {
                    request_id: done.request_id,
                    episode: done.episode,
                    assembled: done.assembled,
                    skill: done.skill,
                    previous: done.previous,
                    duration_s: done.duration_s,
                    start_s: done.start_s,
                    end_s: done.end_s,
                })
            );
        }
    }

    #[test]
    fn bridge_statuses_round_trip(
        numbers in (any::<u64>(), any::<u64>(), any::<u64>(), any::<u64>(), any::<u32>(), any::<u32>()),
        info in bridge_info(),
        fault in prop::option::of(exec_outcome()),
    ) {
        let (cell_fingerprint, sequence, executed, started_unix_ns, pid, pending) = numbers;
        let report =
            BridgeReport {
                cell_fingerprint: CellFingerprint(cell_fingerprint), sequence, executed, started_unix_ns, pid, pending, state: info.state, fault,
            };
        prop_assert_eq!(BridgeStatus::new(&report).decode(), Ok(report));
    }

    #[test]
    fn operator_requests_and_replies_round_trip(
        (parts, query, flags, plan) in valid_parts().prop_flat_map(|n| (
            Just(n),
            operator_query(n),
            prop::collection::vec((state_within(n), part_below(n), state_within(n), any::<bool>()), 0..40),
            prop::collection::vec((part_below(n), prop::option::of(0.0..1e3f64)), 0..=MAX_PARTS),
        )),
        ids in (any::<u64>(), any::<u64>()),
        status in transport_status(),
        accepted in any::<bool>(),
        detail in text(),
        offset in 0usize..50,
    ) {
        let (request_id, fingerprint) = ids;
        let fingerprint = CellFingerprint(fingerprint);
        let request = OperatorRequest::new(request_id, fingerprint, &query);
        let expected = match query.clone() {
            OperatorQuery::FlagFail { state, skill, reason, exact_state } =>
                OperatorQuery::FlagFail { state, skill, reason: fitted(&reason, REASON_LEN), exact_state },
            OperatorQuery::FlagClear { state, skill, reason } =>
                OperatorQuery::FlagClear { state, skill, reason: fitted(&reason, REASON_LEN) },
            other => other,
        };
        prop_assert_eq!(request.decode(parts), Ok(expected));

        let reply = OperatorReply::new(&request, fingerprint, status, accepted, &detail);
        let bare = OperatorAnswer {
            status,
            accepted,
            total: 0,
            flags: Vec::new(),
            notes: Vec::new(),
            plan: Vec::new(),
            proof: None,
            detail: fitted(&detail, OPERATOR_DETAIL_LEN),
        };
        prop_assert_eq!(reply.decode(parts), Ok(bare.clone()));

        let list = OperatorRequest::new(request_id, fingerprint, &OperatorQuery::FlagList { offset: offset as u32 });
        // A flag's set names its skill's part, or is all ones (the named state alone).
        let flags: Vec<_> = flags
            .into_iter()
            .enumerate()
            .map(|(i, (s, k, set, exact))| {
                let note = FlagNote {
                    reason: fitted(&detail, REASON_LEN),
                    set_unix_ms: (i % 3 > 0).then_some(i as u64 * 1000),
                    after_physical_episodes: i as u32,
                };
                ((s, k, if exact { AssemblyState::EVERY_PART } else { set.with(k) }), note)
            })
            .collect();
        let page = OperatorReply::new(&list, fingerprint, status, accepted, &detail).with_flags(&flags, offset);
        let shown: Vec<_> = flags.iter().skip(offset).take(FLAGS_PER_REPLY).cloned().collect();
        prop_assert_eq!(
            page.decode(parts),
            Ok(OperatorAnswer {
                total: flags.len() as u32,
                flags: shown.iter().map(|(scope, _)| *scope).collect(),
                notes: shown.into_iter().map(|(_, note)| note).collect(),
                ..bare.clone()
            })
        );

        let asked = OperatorRequest::new(request_id, fingerprint, &OperatorQuery::Plan);
        let answered = OperatorReply::new(&asked, fingerprint, status, accepted, &detail).with_plan(&plan);
        prop_assert_eq!(answered.decode(parts), Ok(OperatorAnswer { plan, ..bare }));
    }
}

/// Each kind of bad field, one example each (an unknown code, a part out of range, a state beyond the cell's
/// parts, a number that is not finite, bytes that are not text), with the error it must give.
#[test]
fn the_named_refusals() {
    const PARTS: usize = 9;
    let skill =
        EvalRequest::new(1, CellFingerprint(2), EvalQuery::Skill { state: AssemblyState(0b11), skill: PartId(4) });
    assert_eq!(EvalRequest { kind: 7, ..skill }.query(PARTS), Err(WireError::UnknownCode { field: "kind", code: 7 }));
    assert_eq!(
        EvalRequest { skill: 200, ..skill }.query(PARTS),
        Err(WireError::OutOfRange { field: "skill", value: 200, parts: PARTS })
    );
    assert_eq!(
        EvalRequest { state: [0b11 | 1 << 9 | 1 << 63, 1], ..skill }.query(PARTS),
        Err(WireError::StateBeyondParts { bits: 1 << 9 | 1 << 63 | 1 << 64, parts: PARTS })
    );
    let good = EvalResult::answer(&skill, Outcome::Success, &Evidence::none(), 1.0, AssemblyState::EVERY_PART, (1, 0));
    assert_eq!(EvalResult { status: 4, ..good }.status(), Err(WireError::UnknownCode { field: "status", code: 4 }));
    assert_eq!(EvalResult { outcome: 7, ..good }.result(), Err(WireError::UnknownCode { field: "outcome", code: 7 }));
    assert!(matches!(
        EvalResult { sim_time_s: f64::NAN, ..good }.result(),
        Err(WireError::NotFinite { field: "sim_time_s", .. })
    ));
    let mut text = good;
    text.evidence.message[..2].copy_from_slice(&[0xc3, 0x28]); // a lead byte without its continuation
    assert_eq!(text.result(), Err(WireError::NotText { field: "evidence.message" }));

    let collect = BridgeRequest::new(1, CellFingerprint(2), MotionFingerprint(3), 0, BridgeQuery::Collect);
    assert_eq!(
        BridgeRequest { command: 99, ..collect }.decode(PARTS),
        Err(WireError::UnknownCode { field: "command", code: 99 })
    );
    let execute = BridgeRequest::new(
        1,
        CellFingerprint(2),
        MotionFingerprint(3),
        0,
        BridgeQuery::Execute { skill: PartId(1), previous: None, assembled: AssemblyState(1) },
    );
    assert_eq!(
        BridgeRequest { skill: 200, ..execute }.decode(PARTS),
        Err(WireError::OutOfRange { field: "skill", value: 200, parts: PARTS })
    );
    assert_eq!(
        BridgeRequest { skill: NO_SKILL, ..execute }.decode(PARTS),
        Err(WireError::OutOfRange { field: "skill", value: 255, parts: PARTS })
    );
    assert_eq!(
        BridgeRequest { previous: 9, ..execute }.decode(PARTS),
        Err(WireError::OutOfRange { field: "previous", value: 9, parts: PARTS })
    );
    assert_eq!(
        BridgeRequest { previous: NO_PREVIOUS, ..execute }.decode(PARTS).map(|q| q.command()),
        Ok(BridgeCommand::Execute)
    );
    assert_eq!(
        BridgeRequest { assembled: [1 << 9, 0], ..execute }.decode(PARTS),
        Err(WireError::StateBeyondParts { bits: 1 << 9, parts: PARTS })
    );

    let plan = OperatorRequest::new(1, CellFingerprint(2), &OperatorQuery::Plan);
    assert_eq!(
        OperatorRequest { command: 7, ..plan }.decode(PARTS),
        Err(WireError::UnknownCode { field: "command", code: 7 })
    );
    let late = OperatorRequest::new(1, CellFingerprint(2), &OperatorQuery::SupplyLate { part: PartId(3), eta_s: 9.0 });
    assert_eq!(
        OperatorRequest { eta_s: f64::INFINITY, ..late }.decode(PARTS),
        Err(WireError::NotFinite { field: "eta_s", value: f64::INFINITY })
    );
    assert_eq!(
        OperatorRequest { eta_s: -0.5, ..late }.decode(PARTS),
        Err(WireError::Negative { field: "eta_s", value: -0.5 })
    );
    let flag = OperatorRequest::new(
        1,
        CellFingerprint(2),
        &OperatorQuery::FlagFail {
            state: AssemblyState(1),
            skill: PartId(2),
            reason: "jig".into(),
            exact_state: false,
        },
    );
    assert_eq!(
        OperatorRequest { skill: 99, ..flag }.decode(PARTS),
        Err(WireError::OutOfRange { field: "skill", value: 99, parts: PARTS })
    );
    let mut reason = flag;
    reason.reason[0] = 0xff;
    assert_eq!(reason.decode(PARTS), Err(WireError::NotText { field: "reason" }));
    let status = BridgeStatus::new(&BridgeReport {
        cell_fingerprint: CellFingerprint(1),
        sequence: 1,
        executed: 0,
        started_unix_ns: 0,
        pid: 1,
        pending: 0,
        state: BridgeState::Idle,
        fault: None,
    });
    assert_eq!(BridgeStatus { fault: 8, ..status }.decode(), Err(WireError::UnknownCode { field: "fault", code: 8 }));
}
