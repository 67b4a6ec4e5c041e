//! The wire types must match `docs/wire.md`, the document another language implements them from: every type's
//! name, size and alignment, and every field's offset, size and type.

#![allow(clippy::expect_used)]

use std::mem::{align_of, offset_of, size_of, size_of_val};

use ipc_wire::{
    BridgeReply, BridgeRequest, BridgeStatus, EvalRequest, EvalResult, FlagEntry, OperatorReply, OperatorRequest,
    PlannerStatus, SimAnnouncement, TimingSample, WireEvidence,
};

struct Layout {
    name: &'static str,
    size: usize,
    align: usize,
    fields: Vec<(&'static str, usize, usize, &'static str)>,
}

macro_rules! layout {
    ($ty:ident, $value:expr, [$(($field:ident, $kind:literal)),* $(,)?]) => {{
        let value: $ty = $value;
        Layout {
            name: stringify!($ty),
            size: size_of::<$ty>(),
            align: align_of::<$ty>(),
            fields: vec![$((stringify!($field), offset_of!($ty, $field), size_of_val(&value.$field), $kind)),*],
        }
    }};
}

fn layouts() -> Vec<Layout> {
    use ipc_types::{AssemblyState, Evidence, Outcome, PartId};
    use ipc_wire::{
        BridgeInfo, BridgeQuery, BridgeReport, BridgeState, CellFingerprint, EvalQuery, MotionFingerprint,
        TransportStatus,
    };
    let request =
        EvalRequest::new(0, CellFingerprint(0), EvalQuery::Skill { state: AssemblyState::EMPTY, skill: PartId(0) });
    let result =
        EvalResult::answer(&request, Outcome::Success, &Evidence::none(), 0.0, AssemblyState::EVERY_PART, (0, 0));
    let bridge_request = BridgeRequest::new(0, CellFingerprint(0), MotionFingerprint(0), 0, BridgeQuery::Home);
    let bridge = BridgeInfo { cell_fingerprint: CellFingerprint(0), pid: 0, state: BridgeState::Idle, pending: 0 };
    let bridge_reply = BridgeReply::refusal(&bridge_request, TransportStatus::Busy, &bridge, "");
    let bridge_status = BridgeStatus::new(&BridgeReport {
        cell_fingerprint: CellFingerprint(0),
        sequence: 0,
        executed: 0,
        started_unix_ns: 0,
        pid: 0,
        pending: 0,
        state: BridgeState::Idle,
        fault: None,
    });
    let timing = TimingSample {
        cell_fingerprint: CellFingerprint(0),
        motion_fingerprint: MotionFingerprint(0),
        request_id: 0,
        episode: 0,
        assembled: [0; 2],
        duration_s: 0.0,
        start_s: 0.0,
        end_s: 0.0,
        skill: 0,
        previous: 0,
        reserved: [0; 6],
    };
    let operator_request = OperatorRequest::new(0, CellFingerprint(0), &ipc_wire::OperatorQuery::ResetDone);
    let operator_reply =
        OperatorReply::new(&operator_request, CellFingerprint(0), ipc_wire::TransportStatus::Ok, true, "");
    vec![
        layout!(
            EvalRequest,
            request,
            [
                (request_id, "u64"),
                (cell_fingerprint, "u64"),
                (state, "u64[2]"),
                (kind, "u8"),
                (skill, "u8"),
                (previous, "u8"),
                (reserved, "u8[5]"),
            ]
        ),
        layout!(
            EvalResult,
            result,
            [
                (request_id, "u64"),
                (cell_fingerprint, "u64"),
                (state, "u64[2]"),
                (server_pid, "u32"),
                (server_instance, "u32"),
                (sim_time_s, "f64"),
                (evidence, "WireEvidence"),
                (kind, "u8"),
                (skill, "u8"),
                (previous, "u8"),
                (status, "u8"),
                (outcome, "u8"),
                (reserved, "u8[3]"),
                (interaction_set, "u64[2]"),
            ]
        ),
        layout!(
            WireEvidence,
            result.evidence,
            [
                (time_of_impact, "f64"),
                (depth, "f64"),
                (gripper_opening, "f64"),
                (position_error, "f64"),
                (angle_error, "f64"),
                (gripper_pose, "f64[7]"),
                (part_pose, "f64[7]"),
                (present, "u32"),
                (segment, "u16"),
                (waypoint, "u16"),
                (kind, "u8"),
                (reserved, "u8[7]"),
                (pair_first, "u8[48]"),
                (pair_second, "u8[48]"),
                (segment_label, "u8[48]"),
                (message, "u8[320]"),
                (clearance, "f64"),
            ]
        ),
        layout!(
            SimAnnouncement,
            SimAnnouncement { cell_fingerprint: CellFingerprint(0), started_unix_ns: 0, pid: 0, instance: 0 },
            [(cell_fingerprint, "u64"), (started_unix_ns, "u64"), (pid, "u32"), (instance, "u32"),]
        ),
        layout!(
            PlannerStatus,
            PlannerStatus {
                cell_fingerprint: CellFingerprint(0),
                sequence: 0,
                twin_episodes: 0,
                physical_episodes: 0,
                evaluations: 0,
                plan_expected_time_s: 0.0,
                plan: [0; 128],
                plan_len: 0,
                phase: 0,
                simulators_alive: 0,
                valid_sequence_known: 0,
                simulation_errors: 0,
                reserved: [0; 2],
                episode: 0,
                assembled: [0; 2],
                plan_changed_unix_ms: 0,
                stopped_assembled: [0; 2],
                step: 0,
                running_skill: 0,
                waiting: 0,
                stopped_skill: 0,
                reserved_live: [0; 3],
                plan_change_why: [0; 96],
                supply_changed: [0; 2],
                supply_arrived: [0; 2],
                arrivals_s: [0.0; 128],
            },
            [
                (cell_fingerprint, "u64"),
                (sequence, "u64"),
                (twin_episodes, "u64"),
                (physical_episodes, "u64"),
                (evaluations, "u64"),
                (plan_expected_time_s, "f64"),
                (plan, "u8[128]"),
                (plan_len, "u8"),
                (phase, "u8"),
                (simulators_alive, "u8"),
                (valid_sequence_known, "u8"),
                (simulation_errors, "u16"),
                (reserved, "u8[2]"),
                (episode, "u64"),
                (assembled, "u64[2]"),
                (plan_changed_unix_ms, "u64"),
                (stopped_assembled, "u64[2]"),
                (step, "u16"),
                (running_skill, "u8"),
                (waiting, "u8"),
                (stopped_skill, "u8"),
                (reserved_live, "u8[3]"),
                (plan_change_why, "u8[96]"),
                (supply_changed, "u64[2]"),
                (supply_arrived, "u64[2]"),
                (arrivals_s, "f64[128]"),
            ]
        ),
        layout!(
            BridgeRequest,
            bridge_request,
            [
                (request_id, "u64"),
                (cell_fingerprint, "u64"),
                (motion_fingerprint, "u64"),
                (episode, "u64"),
                (assembled, "u64[2]"),
                (subject, "u64"),
                (command, "u8"),
                (skill, "u8"),
                (previous, "u8"),
                (reserved, "u8[5]"),
                (part_arrival_s, "f64"),
            ]
        ),
        layout!(
            BridgeReply,
            bridge_reply,
            [
                (request_id, "u64"),
                (cell_fingerprint, "u64"),
                (result_request_id, "u64"),
                (episode, "u64"),
                (assembled, "u64[2]"),
                (start_s, "f64"),
                (end_s, "f64"),
                (duration_s, "f64"),
                (final_pose, "f64[6]"),
                (pending, "u32"),
                (bridge_pid, "u32"),
                (status, "u8"),
                (outcome, "u8"),
                (command, "u8"),
                (skill, "u8"),
                (previous, "u8"),
                (has_result, "u8"),
                (bridge_state, "u8"),
                (found, "u8"),
                (waiting_for_part, "u8"),
                (reserved, "u8[7]"),
                (assembly_elapsed_s, "f64"),
                (part_arrived_s, "f64"),
                (detail, "u8[160]"),
            ]
        ),
        layout!(
            TimingSample,
            timing,
            [
                (cell_fingerprint, "u64"),
                (motion_fingerprint, "u64"),
                (request_id, "u64"),
                (episode, "u64"),
                (assembled, "u64[2]"),
                (duration_s, "f64"),
                (start_s, "f64"),
                (end_s, "f64"),
                (skill, "u8"),
                (previous, "u8"),
                (reserved, "u8[6]"),
            ]
        ),
        layout!(
            OperatorRequest,
            operator_request,
            [
                (request_id, "u64"),
                (cell_fingerprint, "u64"),
                (state, "u64[2]"),
                (offset, "u32"),
                (command, "u8"),
                (skill, "u8"),
                (exact_state, "u8"),
                (reserved, "u8[1]"),
                (reason, "u8[120]"),
                (eta_s, "f64"),
            ]
        ),
        layout!(
            FlagEntry,
            operator_reply.flags[0],
            [
                (state, "u64[2]"),
                (interaction_set, "u64[2]"),
                (set_unix_ms, "u64"),
                (after_physical_episodes, "u32"),
                (skill, "u8"),
                (reserved, "u8[3]"),
                (reason, "u8[120]"),
            ]
        ),
        layout!(
            OperatorReply,
            operator_reply,
            [
                (request_id, "u64"),
                (cell_fingerprint, "u64"),
                (total, "u32"),
                (status, "u8"),
                (accepted, "u8"),
                (command, "u8"),
                (count, "u8"),
                (flags, "FlagEntry[16]"),
                (plan, "u8[128]"),
                (plan_times_s, "f64[128]"),
                (plan_lower_bound_s, "f64"),
                (plan_estimated_s, "f64"),
                (plan_proven, "u8"),
                (reserved_proof, "u8[7]"),
                (detail, "u8[160]"),
            ]
        ),
        layout!(
            BridgeStatus,
            bridge_status,
            [
                (cell_fingerprint, "u64"),
                (sequence, "u64"),
                (executed, "u64"),
                (started_unix_ns, "u64"),
                (pid, "u32"),
                (pending, "u32"),
                (state, "u8"),
                (fault, "u8"),
                (reserved, "u8[6]"),
            ]
        ),
    ]
}

/// The markdown `docs/wire.md` must contain for `layout`.
fn render(layout: &Layout, type_name: &str) -> String {
    let mut out = format!(
        "### {}\n\nType name `{type_name}`, {} bytes, alignment {}.\n\n| offset | size | field | type |\n| ---: | ---: | --- | --- |\n",
        layout.name, layout.size, layout.align
    );
    for (field, offset, size, kind) in &layout.fields {
        out.push_str(&format!("| {offset} | {size} | `{field}` | {kind} |\n"));
    }
    out
}

/// The `#[type_name]` written above `pub struct NAME` in the wire sources.
fn declared_type_name(name: &str) -> String {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for entry in std::fs::read_dir(&dir).expect("wire sources") {
        let text = std::fs::read_to_string(entry.expect("entry").path()).expect("source");
        if let Some(at) = text.find(&format!("pub struct {name} {{")) {
            let before = &text[..at];
            let start = before.rfind("#[type_name(\"").expect("a type_name attribute") + "#[type_name(\"".len();
            let end = start + before[start..].find('"').expect("closing quote");
            return before[start..end].to_string();
        }
    }
    panic!("no wire type {name}");
}

#[test]
fn docs_wire_md_describes_every_wire_type_exactly() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/wire.md");
    let doc = std::fs::read_to_string(&path).expect("docs/wire.md exists");
    let mut missing = Vec::new();
    for layout in layouts() {
        let expected = render(&layout, &declared_type_name(layout.name));
        if !doc.contains(&expected) {
            missing.push(expected);
        }
    }
    assert!(missing.is_empty(), "docs/wire.md must contain, verbatim:\n\n{}", missing.join("\n"));
}

#[test]
fn no_wire_type_has_hidden_padding() {
    for layout in layouts() {
        let mut end = 0;
        for (field, offset, size, _) in &layout.fields {
            assert_eq!(*offset, end, "{}.{field} starts after a gap", layout.name);
            end = offset + size;
        }
        assert_eq!(end, layout.size, "{} ends with padding", layout.name);
    }
}
