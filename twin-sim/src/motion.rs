//! One description of every motion in a skill, shared by the sweeps and the dynamics.
//!
//! A segment moves the tool point on a straight line while its orientation turns about the tool point at a
//! constant rate (exact slerp). parry's `NonlinearRigidMotion` describes exactly that for any body fixed to the
//! tool, so the sweep casts use it directly and the kinematic gripper's targets in the dynamic phase are taken from
//! the same object: what is swept is what is simulated.

use ipc_types::PartId;
use ipc_types::cell::{Cell, Finger, Pose};
use parry3d_f64::math::{Pose3, Vector};
use parry3d_f64::query::NonlinearRigidMotion;

/// The tool point's motion over one segment, parameterised by the fraction `t` in `[0, 1]`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ToolPath {
    pub from: Pose3,
    pub to: Pose3,
    linvel: Vector,
    angvel: Vector,
}

impl ToolPath {
    pub fn new(from: Pose3, to: Pose3) -> ToolPath {
        let mut turn = to.rotation * from.rotation.inverse();
        // The short way round.
        if turn.w < 0.0 {
            turn = -turn;
        }
        ToolPath { from, to, linvel: to.translation - from.translation, angvel: turn.to_scaled_axis() }
    }

    /// The motion of a body fixed to the tool at `local` (its pose in the tool frame).
    pub fn carrying(&self, local: &Pose3) -> NonlinearRigidMotion {
        let start = self.from * *local;
        let tool_point_in_body = local.inverse().translation;
        NonlinearRigidMotion::new(start, tool_point_in_body, self.linvel, self.angvel)
    }

    /// The tool point pose at fraction `t`.
    pub fn at(&self, t: f64) -> Pose3 {
        self.carrying(&Pose3::IDENTITY).position_at_time(t)
    }

    pub fn length(&self) -> f64 {
        self.linvel.length()
    }
}

/// The pose in the tool frame of one finger's box centre when the pads are `opening` apart; `side` is +1 for the
/// finger on the tool's +y side (`finger_left`), -1 for the other.
pub(crate) fn finger_pose(finger: &Finger, opening: f64, side: f64) -> Pose3 {
    let y = side * (opening / 2.0 + finger.size.y / 2.0);
    Pose3::from_translation(Vector::new(0.0, y, finger.tip - finger.size.z / 2.0))
}

/// The straight motion of a finger from one opening to another while the tool stands at `tool`.
pub(crate) fn finger_stroke(tool: &Pose3, finger: &Finger, side: f64, from: f64, to: f64) -> NonlinearRigidMotion {
    let start = *tool * finger_pose(finger, from, side);
    let end = *tool * finger_pose(finger, to, side);
    NonlinearRigidMotion::new(start, Vector::ZERO, end.translation - start.translation, Vector::ZERO)
}

/// A motion that does not move.
pub(crate) fn standing(pose: Pose3) -> NonlinearRigidMotion {
    NonlinearRigidMotion::new(pose, Vector::ZERO, Vector::ZERO, Vector::ZERO)
}

/// The names evidence gives the gripper's pieces.
pub(crate) const FINGER_LEFT: &str = "finger_left";
pub(crate) const FINGER_RIGHT: &str = "finger_right";
pub(crate) const PALM: &str = "palm";

/// Which side of the tool a finger is on.
pub(crate) const SIDES: [(f64, &str); 2] = [(1.0, FINGER_LEFT), (-1.0, FINGER_RIGHT)];

/// Where a transit starts and ends: the last waypoint of `from` (or home) and the first of `to`.
pub(crate) fn transit_ends(cell: &Cell, from: Option<PartId>, to: PartId) -> (Pose, Pose) {
    let start = match from {
        Some(from) => cell.skill(from).waypoints.last().map(|w| w.pose).unwrap_or(cell.robot.home),
        None => cell.robot.home,
    };
    let end = cell.skill(to).waypoints.first().map(|w| w.pose).unwrap_or(cell.robot.home);
    (start, end)
}

/// A waypoint's label as it follows the waypoint's or segment's number in words: " (descend)", or nothing.
pub(crate) fn label_suffix(label: Option<&str>) -> String {
    label.map_or(String::new(), |l| format!(" ({l})"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::math::Rot3;

    fn yaw(angle: f64) -> Rot3 {
        Rot3::from_rotation_z(angle)
    }

    #[test]
    fn a_body_on_the_tool_follows_the_tool_exactly() {
        let from = Pose3::from_parts(Vector::new(0.0, 0.0, 0.3), Rot3::from_rotation_x(std::f64::consts::PI));
        let to = Pose3::from_parts(Vector::new(0.2, 0.1, 0.1), Rot3::from_rotation_x(std::f64::consts::PI) * yaw(1.0));
        let path = ToolPath::new(from, to);
        let local = Pose3::from_translation(Vector::new(0.0, 0.03, -0.02));
        let body = path.carrying(&local);
        for k in 0..=10 {
            let t = f64::from(k) / 10.0;
            let expected = path.at(t) * local;
            let got = body.position_at_time(t);
            assert!((got.translation - expected.translation).length() < 1e-12);
            assert!(1.0 - got.rotation.dot(expected.rotation).abs() < 1e-12);
        }
        let end = path.at(1.0);
        assert!((end.translation - to.translation).length() < 1e-12);
        assert!(1.0 - end.rotation.dot(to.rotation).abs() < 1e-12);
    }
}
