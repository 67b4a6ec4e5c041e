//! The evidence as the journal's first evaluation records hold it: every field of [`Evidence`] before `clearance`.
//!
//! postcard writes a struct as its fields in order, with no names and no count, so a field added to `Evidence`
//! would make every older record unreadable. The records written before it keep this layout (a record's
//! `evidence` is read and written through [`serialize`] and [`deserialize`]); what is written now is
//! `Record::KeyedEvaluationWithClearance`, which holds today's `Evidence`.

use ipc_types::{Evidence, EvidenceKind, PoseRecord};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

#[derive(Serialize, Deserialize)]
struct EvidenceV1 {
    kind: EvidenceKind,
    message: String,
    pair: Option<[String; 2]>,
    segment: Option<usize>,
    segment_label: Option<String>,
    waypoint: Option<usize>,
    time_of_impact: Option<f64>,
    depth: Option<f64>,
    gripper_pose: Option<PoseRecord>,
    part_pose: Option<PoseRecord>,
    gripper_opening: Option<f64>,
    position_error: Option<f64>,
    angle_error: Option<f64>,
}

pub(super) fn serialize<S: Serializer>(e: &Evidence, serializer: S) -> Result<S::Ok, S::Error> {
    EvidenceV1 {
        kind: e.kind,
        message: e.message.clone(),
        pair: e.pair.clone(),
        segment: e.segment,
        segment_label: e.segment_label.clone(),
        waypoint: e.waypoint,
        time_of_impact: e.time_of_impact,
        depth: e.depth,
        gripper_pose: e.gripper_pose,
        part_pose: e.part_pose,
        gripper_opening: e.gripper_opening,
        position_error: e.position_error,
        angle_error: e.angle_error,
    }
    .serialize(serializer)
}

pub(super) fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Evidence, D::Error> {
    let v = EvidenceV1::deserialize(deserializer)?;
    let mut e = Evidence::new(v.kind, v.message);
    e.pair = v.pair;
    e.segment = v.segment;
    e.segment_label = v.segment_label;
    e.waypoint = v.waypoint;
    e.time_of_impact = v.time_of_impact;
    e.depth = v.depth;
    e.gripper_pose = v.gripper_pose;
    e.part_pose = v.part_pose;
    e.gripper_opening = v.gripper_opening;
    e.position_error = v.position_error;
    e.angle_error = v.angle_error;
    Ok(e)
}
