//! The one place where the cell model (nalgebra, cylinders along z) meets parry and rapier (glam, cylinders along
//! y): poses and shapes are converted here and nowhere else.

use ipc_types::PoseRecord;
use ipc_types::cell::{Axis, Pose, Primitive, Shape};
use parry3d_f64::math::{Pose3, Rot3, Vector};
use parry3d_f64::shape::{SharedShape, TriMeshFlags};

/// A cell pose as parry's.
pub(crate) fn to_glam(pose: &Pose) -> Pose3 {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    Pose3::from_parts(Vector::new(t.x, t.y, t.z), Rot3::from_xyzw(q.i, q.j, q.k, q.w).normalize())
}

/// A cell vector (gravity, an axis) as parry's and rapier's.
pub(crate) fn vector_to_glam(v: &nalgebra::Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// The angle between two orientations, ignoring rotation about a symmetry axis of the part frame.
pub(crate) fn angle_error(pose: &Pose3, goal: &Pose3, symmetry: Option<Axis>) -> f64 {
    match symmetry {
        Some(axis) => {
            let local = vector_to_glam(&axis.unit());
            let now = pose.rotation * local;
            let want = goal.rotation * local;
            now.dot(want).clamp(-1.0, 1.0).acos()
        }
        None => pose.rotation.angle_between(goal.rotation),
    }
}

/// A parry pose as evidence records it.
pub(crate) fn record(pose: &Pose3) -> PoseRecord {
    let t = pose.translation;
    let q = pose.rotation;
    PoseRecord { position: [t.x, t.y, t.z], quaternion_wxyz: [q.w, q.x, q.y, q.z] }
}

/// The convex pieces of a shape, each with its pose in the shape's frame.
///
/// Sweeps and contact queries run piece against piece: convex-convex queries are the fast, well-tested ones, and a
/// hit names the piece's owner either way.
pub(crate) fn pieces(shape: &Shape) -> Result<Vec<(Pose3, SharedShape)>, String> {
    match shape {
        Shape::Primitive(p) => Ok(vec![primitive(&Pose3::IDENTITY, p)]),
        Shape::Compound(children) => Ok(children.iter().map(|(pose, p)| primitive(&to_glam(pose), p)).collect()),
        Shape::Mesh(mesh) => {
            let vertices = mesh.vertices.iter().map(|v| Vector::new(v.x, v.y, v.z)).collect();
            let flags = TriMeshFlags::MERGE_DUPLICATE_VERTICES
                | TriMeshFlags::DELETE_DEGENERATE_TRIANGLES
                | TriMeshFlags::FIX_INTERNAL_EDGES
                | TriMeshFlags::ORIENTED;
            let shape = SharedShape::trimesh_with_flags(vertices, mesh.triangles.clone(), flags)
                .map_err(|e| format!("mesh {}: {e}", mesh.source))?;
            Ok(vec![(Pose3::IDENTITY, shape)])
        }
    }
}

/// A primitive placed at `pose`; parry's cylinders stand along y, ours along z.
fn primitive(pose: &Pose3, p: &Primitive) -> (Pose3, SharedShape) {
    match p {
        Primitive::Box { size } => (*pose, SharedShape::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0)),
        Primitive::Cylinder { radius, height } => {
            let y_to_z = Pose3::from_rotation(Rot3::from_rotation_x(std::f64::consts::FRAC_PI_2));
            (*pose * y_to_z, SharedShape::cylinder(height / 2.0, *radius))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn poses_convert_without_changing_what_they_do() {
        let pose =
            Pose::from_parts(Translation3::new(0.1, -0.2, 0.3), UnitQuaternion::from_euler_angles(0.3, -0.5, 1.2));
        let p = nalgebra::Point3::new(0.02, 0.05, -0.01);
        let expected = pose * p;
        let got = to_glam(&pose).transform_point(Vector::new(p.x, p.y, p.z));
        assert!((got - Vector::new(expected.x, expected.y, expected.z)).length() < 1e-12);
    }

    #[test]
    fn cylinders_stand_along_z() {
        let (pose, shape) = primitive(&Pose3::IDENTITY, &Primitive::Cylinder { radius: 0.01, height: 0.1 });
        let aabb = shape.compute_aabb(&pose);
        assert!((aabb.maxs.z - 0.05).abs() < 1e-9 && (aabb.maxs.x - 0.01).abs() < 1e-9);
    }
}
