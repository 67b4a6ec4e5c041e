//! The fixed world of one evaluation: fixtures, assembled parts at their goals (or where a perturbed copy of the
//! cell has them), waiting parts at their initial poses.
//!
//! During a skill nothing but the handled part moves, so everything else is a list of fixed convex pieces with
//! their world poses and bounding boxes. Pieces are listed in a fixed order (fixtures, then parts by id), which
//! keeps every query, and so every outcome, deterministic.

use ipc_types::cell::Cell;
use ipc_types::{AssemblyState, PartId};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::Pose3;
use parry3d_f64::query;
use parry3d_f64::shape::SharedShape;

use crate::geometry::{pieces, to_glam};

/// Who a fixed piece belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Owner {
    Part(PartId),
    Fixture(usize),
}

/// One convex piece of the fixed world.
#[derive(Clone)]
pub(crate) struct Solid {
    pub owner: Owner,
    /// The owner's name, as evidence prints it.
    pub name: String,
    pub pose: Pose3,
    pub shape: SharedShape,
    pub aabb: Aabb,
    pub friction: f64,
    pub restitution: f64,
}

impl std::fmt::Debug for Solid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Solid").field("owner", &self.owner).field("name", &self.name).finish_non_exhaustive()
    }
}

#[derive(Debug, Clone, Default)]
pub(crate) struct Scene {
    pub solids: Vec<Solid>,
}

impl Scene {
    /// The fixed world in `state` of the parts in `members` (every fixture, whatever the members), without
    /// `handled` (the part the skill moves).
    /// `initial` is each part's kit pose, by id, and `placed` its pose once assembled: the file's (its goal), or a
    /// perturbed copy's (`uncertainty.rs`).
    pub fn build(
        cell: &Cell,
        initial: &[Pose3],
        placed: &[Pose3],
        state: AssemblyState,
        handled: Option<PartId>,
        members: AssemblyState,
    ) -> Result<Scene, String> {
        let mut scene = Scene::default();
        for (i, fixture) in cell.fixtures.iter().enumerate() {
            scene.add(
                Owner::Fixture(i),
                &fixture.name,
                &to_glam(&fixture.pose),
                &fixture.shape,
                fixture.friction,
                fixture.restitution,
            )?;
        }
        for id in cell.part_ids() {
            if Some(id) == handled || !members.contains(id) {
                continue;
            }
            let part = cell.part(id);
            let pose = if state.contains(id) { placed[id.index()] } else { initial[id.index()] };
            scene.add(Owner::Part(id), &part.name, &pose, &part.shape, part.friction, part.restitution)?;
        }
        Ok(scene)
    }

    /// Adds a shape's pieces at `pose`.
    pub fn add(
        &mut self,
        owner: Owner,
        name: &str,
        pose: &Pose3,
        shape: &ipc_types::cell::Shape,
        friction: f64,
        restitution: f64,
    ) -> Result<(), String> {
        for (local, piece) in pieces(shape)? {
            let world = *pose * local;
            let aabb = piece.compute_aabb(&world);
            self.solids.push(Solid {
                owner,
                name: name.to_string(),
                pose: world,
                shape: piece,
                aabb,
                friction,
                restitution,
            });
        }
        Ok(())
    }

    /// Owners with a piece within `gap` of the shape at `pose`: what the shape rests on or leans against there.
    pub fn touching(&self, pose: &Pose3, shape_pieces: &[(Pose3, SharedShape)], gap: f64) -> Vec<Owner> {
        let mut owners: Vec<Owner> = Vec::new();
        for (local, piece) in shape_pieces {
            let world = *pose * *local;
            let aabb = piece.compute_aabb(&world).loosened(gap);
            for solid in &self.solids {
                if owners.contains(&solid.owner) || !aabb.intersects(&solid.aabb) {
                    continue;
                }
                if let Ok(Some(_)) = query::contact(&world, &*piece.0, &solid.pose, &*solid.shape.0, gap) {
                    owners.push(solid.owner);
                }
            }
        }
        owners
    }

    /// The deepest overlap of the shape at `pose` with any fixed piece: `(depth, solid)`.
    pub fn deepest_overlap(&self, pose: &Pose3, shape_pieces: &[(Pose3, SharedShape)]) -> Option<(f64, &Solid)> {
        let mut deepest: Option<(f64, &Solid)> = None;
        for (local, piece) in shape_pieces {
            let world = *pose * *local;
            let aabb = piece.compute_aabb(&world);
            for solid in &self.solids {
                if !aabb.intersects(&solid.aabb) {
                    continue;
                }
                if let Ok(Some(c)) = query::contact(&world, &*piece.0, &solid.pose, &*solid.shape.0, 0.0) {
                    let depth = -c.dist;
                    if depth > 0.0 && deepest.is_none_or(|(d, _)| depth > d) {
                        deepest = Some((depth, solid));
                    }
                }
            }
        }
        deepest
    }
}
