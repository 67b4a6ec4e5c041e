//! Poses as a cell file writes them: a position plus roll-pitch-yaw in degrees or a quaternion.
//!
//! Roll, pitch and yaw are rotations about the fixed x, y and z axes applied in that order (R = Rz·Ry·Rx), the
//! convention of UR's and ROS's `rpy`. UR's rotation vectors (axis times angle) convert with `rotation_vector`.

use nalgebra::{Quaternion, Translation3, UnitQuaternion, Vector3};

use super::model::Pose;

/// Why a written rotation is not a rotation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum PoseProblem {
    BothRotations,
    ZeroQuaternion,
    NotUnit(f64),
}

impl std::fmt::Display for PoseProblem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PoseProblem::BothRotations => {
                write!(f, "give either rpy_deg or quaternion_wxyz, not both")
            }
            PoseProblem::ZeroQuaternion => {
                write!(f, "the quaternion is zero, which is no rotation at all")
            }
            PoseProblem::NotUnit(norm) => {
                write!(f, "the quaternion has norm {norm}, a rotation's quaternion has norm 1 (within 0.001)")
            }
        }
    }
}

/// Builds a pose; with neither rotation given, the frame is not rotated.
pub(crate) fn pose_from(
    position: [f64; 3],
    rpy_deg: Option<[f64; 3]>,
    quaternion_wxyz: Option<[f64; 4]>,
) -> Result<Pose, PoseProblem> {
    let rotation = match (rpy_deg, quaternion_wxyz) {
        (Some(_), Some(_)) => return Err(PoseProblem::BothRotations),
        (Some([r, p, y]), None) => UnitQuaternion::from_euler_angles(r.to_radians(), p.to_radians(), y.to_radians()),
        (None, Some([w, x, y, z])) => {
            let q = Quaternion::new(w, x, y, z);
            let norm = q.norm();
            if norm == 0.0 {
                return Err(PoseProblem::ZeroQuaternion);
            }
            if (norm - 1.0).abs() > 1e-3 {
                return Err(PoseProblem::NotUnit(norm));
            }
            UnitQuaternion::from_quaternion(q)
        }
        (None, None) => UnitQuaternion::identity(),
    };
    Ok(Pose::from_parts(Translation3::new(position[0], position[1], position[2]), rotation))
}

/// A UR rotation vector (axis × angle in radians) as a rotation.
pub fn rotation_vector(v: Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(v)
}

/// The UR rotation vector of a rotation.
pub fn to_rotation_vector(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_is_fixed_axes_x_then_y_then_z() {
        let pose = pose_from([0.0; 3], Some([0.0, 0.0, 90.0]), None).unwrap();
        let x = pose.rotation * Vector3::x();
        assert!((x - Vector3::y()).norm() < 1e-12);
        let down = pose_from([0.0; 3], Some([180.0, 0.0, 0.0]), None).unwrap();
        assert!((down.rotation * Vector3::z() + Vector3::z()).norm() < 1e-12);
    }

    #[test]
    fn quaternion_and_rpy_agree() {
        let half = std::f64::consts::FRAC_1_SQRT_2;
        let q = pose_from([0.0; 3], None, Some([half, 0.0, 0.0, half])).unwrap();
        let r = pose_from([0.0; 3], Some([0.0, 0.0, 90.0]), None).unwrap();
        assert!(q.rotation.angle_to(&r.rotation) < 1e-12);
    }

    #[test]
    fn bad_rotations_are_named() {
        assert_eq!(pose_from([0.0; 3], None, Some([0.0; 4])), Err(PoseProblem::ZeroQuaternion));
        assert!(matches!(pose_from([0.0; 3], None, Some([2.0, 0.0, 0.0, 0.0])), Err(PoseProblem::NotUnit(_))));
        assert_eq!(pose_from([0.0; 3], Some([0.0; 3]), Some([1.0, 0.0, 0.0, 0.0])), Err(PoseProblem::BothRotations));
    }

    #[test]
    fn rotation_vectors_round_trip() {
        let v = Vector3::new(0.1, -2.0, 0.5);
        assert!((to_rotation_vector(&rotation_vector(v)) - v).norm() < 1e-12);
    }
}
