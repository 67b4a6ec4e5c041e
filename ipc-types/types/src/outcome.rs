//! What an evaluation says: the outcome codes of docs/codes.md and the evidence behind a failure.
//!
//! Codes are fixed by docs/codes.md (they cross shared memory and land in journals): never renumber. Evidence is
//! what an operator needs to believe a failure: which colliders, where along the skill, how deep, and the poses
//! of gripper and part at that moment (the report draws them).

use crate::coded_enum;
use serde::{Deserialize, Serialize};

coded_enum! {
    /// The outcome of one skill (or one transit) in one assembly state.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum Outcome: u8 {
        Success = 0 as "success",
        PreconditionFailed = 1 as "precondition_failed",
        Collision = 2 as "collision",
        WaypointTimeout = 3 as "waypoint_timeout",
        PostconditionFailed = 4 as "postcondition_failed",
        /// The simulation could not run; counts as infeasible.
        Error = 5 as "error",
        /// Nothing touched, but a moving piece came closer than the cell's clearance margin to something it must not
        /// touch: infeasible, as a collision would be on a real cell that is not the nominal one.
        Tight = 6 as "tight",
    }
}

impl Outcome {
    pub fn is_success(self) -> bool {
        self == Outcome::Success
    }
}

/// What kind of fact a piece of evidence records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EvidenceKind {
    /// The outcome is a success: nothing to explain.
    #[default]
    None,
    /// The skill's own part is already assembled in this state.
    AlreadyAssembled,
    /// The part's initial pose overlaps something already there.
    InitialPoseBlocked,
    /// Two colliders that must not touch did, deeper than the tolerance.
    Contact,
    OutOfReach,
    /// A segment takes longer than the cell's limit.
    SegmentTooSlow,
    /// At the grasp the part was not between the fingers.
    GraspMissed,
    /// After release the part came to rest away from its goal.
    NotAtGoal,
    /// After release the part did not come to rest within the settle time.
    NotAtRest,
    SimulationError,
    /// A transit after a skill whose part is not assembled in this state (so that skill cannot have come before).
    PreviousNotAssembled,
    /// A moving piece passed closer than the cell's clearance margin to something it must not touch.
    Clearance,
}

impl EvidenceKind {
    pub const ALL: [EvidenceKind; 12] = [
        EvidenceKind::None,
        EvidenceKind::AlreadyAssembled,
        EvidenceKind::InitialPoseBlocked,
        EvidenceKind::Contact,
        EvidenceKind::OutOfReach,
        EvidenceKind::SegmentTooSlow,
        EvidenceKind::GraspMissed,
        EvidenceKind::NotAtGoal,
        EvidenceKind::NotAtRest,
        EvidenceKind::SimulationError,
        EvidenceKind::PreviousNotAssembled,
        EvidenceKind::Clearance,
    ];

    /// The wire code (docs/wire.md): the position in `ALL`. Never renumbered; new kinds are appended.
    pub fn code(self) -> u8 {
        Self::ALL.iter().position(|k| *k == self).and_then(|i| u8::try_from(i).ok()).unwrap_or(u8::MAX)
    }

    pub fn from_code(code: u8) -> Option<EvidenceKind> {
        Self::ALL.get(usize::from(code)).copied()
    }
}

/// A pose as evidence carries it: metres, and a unit quaternion `[w, x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    pub position: [f64; 3],
    pub quaternion_wxyz: [f64; 4],
}

/// Why an evaluation ended as it did (the default: a success's, which explains nothing).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Evidence {
    pub kind: EvidenceKind,
    /// One sentence for an operator.
    pub message: String,
    /// The two colliders that touched, as `part:collider` or `gripper:finger_left` names.
    pub pair: Option<[String; 2]>,
    /// The segment (the move that ends at waypoint `segment`), when the failure happened on one.
    pub segment: Option<usize>,
    pub segment_label: Option<String>,
    /// The waypoint, when the failure happened at one (a grasp, a release, a reach).
    pub waypoint: Option<usize>,
    /// Fraction of the segment (0 to 1) at the first touch.
    pub time_of_impact: Option<f64>,
    /// Deepest penetration along the segment, metres.
    pub depth: Option<f64>,
    /// Tool point pose at the failure.
    pub gripper_pose: Option<PoseRecord>,
    /// Pose of the handled part at the failure.
    pub part_pose: Option<PoseRecord>,
    /// Opening between the finger pads at the failure.
    pub gripper_opening: Option<f64>,
    /// Distance of the part's final position from its goal, metres.
    pub position_error: Option<f64>,
    /// Angle of the part's final orientation from its goal (symmetry ignored), radians.
    pub angle_error: Option<f64>,
    /// The smallest distance between the pair along the segment, metres, when it is under the clearance margin.
    pub clearance: Option<f64>,
}

impl Evidence {
    pub fn new(kind: EvidenceKind, message: impl Into<String>) -> Evidence {
        Evidence { kind, message: message.into(), ..Evidence::default() }
    }

    pub fn none() -> Evidence {
        Evidence::new(EvidenceKind::None, "")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_contracts_and_round_trip() {
        let codes: Vec<u8> = Outcome::ALL.iter().map(|o| o.code()).collect();
        assert_eq!(codes, vec![0, 1, 2, 3, 4, 5, 6]);
        for o in Outcome::ALL {
            assert_eq!(Outcome::from_code(o.code()), Some(o));
        }
        assert_eq!(Outcome::from_code(7), None);
        assert_eq!(Outcome::Tight.name(), "tight");
        assert_eq!(Outcome::PostconditionFailed.name(), "postcondition_failed");
    }

    #[test]
    fn evidence_kinds_round_trip_their_codes() {
        for (i, k) in EvidenceKind::ALL.iter().enumerate() {
            assert_eq!(usize::from(k.code()), i);
            assert_eq!(EvidenceKind::from_code(k.code()), Some(*k));
        }
        assert_eq!(EvidenceKind::from_code(200), None);
    }
}
