//! The cell's solids, prepared once per twin: each part's and the palm's convex pieces and the finger's box, and
//! the pieces that move when the tool follows a path. The evaluations sweep them and the interaction sets
//! (`locality.rs`) bound them, so they live here, below both, and the twin holds one copy.

use ipc_types::PartId;
use ipc_types::cell::Cell;
use parry3d_f64::math::Pose3;
use parry3d_f64::shape::{Cuboid, SharedShape};

use crate::geometry::{pieces, to_glam, vector_to_glam};
use crate::motion::{PALM, SIDES, ToolPath, finger_pose};
use crate::sweep::Mover;

/// Why a twin could not be made for a cell.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    #[error("cannot build the shape of {name}: {why}")]
    Shape { name: String, why: String },
}

/// A cell and its shapes as parry's convex pieces, and where the parts wait in the kit.
#[derive(Clone)]
pub(crate) struct Shapes<'a> {
    cell: &'a Cell,
    /// Each part's kit pose: the file's, or a perturbed copy's (`uncertainty.rs`); pieces are shared between copies.
    initial: Vec<Pose3>,
    /// Where each part sits once assembled: its goal, or a perturbed copy's pose near it.
    placed: Vec<Pose3>,
    part_pieces: Vec<Vec<(Pose3, SharedShape)>>,
    palm_pieces: Vec<(Pose3, SharedShape)>,
    finger: SharedShape,
}

impl<'a> Shapes<'a> {
    pub(crate) fn prepare(cell: &'a Cell) -> Result<Shapes<'a>, TwinError> {
        let part_pieces = cell
            .parts
            .iter()
            .map(|p| pieces(&p.shape).map_err(|why| TwinError::Shape { name: p.name.clone(), why }))
            .collect::<Result<Vec<_>, _>>()?;
        let (palm_pose, palm_shape) = &cell.gripper.palm;
        let palm_pose = to_glam(palm_pose);
        let palm_pieces = pieces(palm_shape)
            .map_err(|why| TwinError::Shape { name: "gripper palm".into(), why })?
            .into_iter()
            .map(|(local, shape)| (palm_pose * local, shape))
            .collect();
        let finger = SharedShape::new(Cuboid::new(vector_to_glam(&(cell.gripper.finger.size / 2.0))));
        let initial = cell.parts.iter().map(|p| to_glam(&p.initial)).collect();
        let placed = cell.parts.iter().map(|p| to_glam(&p.goal)).collect();
        Ok(Shapes { cell, initial, placed, part_pieces, palm_pieces, finger })
    }

    /// The same shapes with the parts waiting at `initial` and sitting, once assembled, at `placed` (one pose a
    /// part each, in id order).
    pub(crate) fn with_poses(&self, initial: Vec<Pose3>, placed: Vec<Pose3>) -> Shapes<'a> {
        Shapes { initial, placed, ..self.clone() }
    }

    /// Where a part waits in the kit.
    pub(crate) fn initial(&self, id: PartId) -> &Pose3 {
        &self.initial[id.index()]
    }

    /// Where every part waits in the kit, by id.
    pub(crate) fn initials(&self) -> &[Pose3] {
        &self.initial
    }

    /// Where a part sits once assembled.
    pub(crate) fn placed(&self, id: PartId) -> &Pose3 {
        &self.placed[id.index()]
    }

    /// Where every part sits once assembled, by id.
    pub(crate) fn placeds(&self) -> &[Pose3] {
        &self.placed
    }

    pub(crate) fn cell(&self) -> &'a Cell {
        self.cell
    }

    /// A part's convex pieces, each with its pose in the part's frame.
    pub(crate) fn part_pieces(&self, id: PartId) -> &[(Pose3, SharedShape)] {
        &self.part_pieces[id.index()]
    }

    /// One finger's box, centred on its own frame.
    pub(crate) fn finger(&self) -> &SharedShape {
        &self.finger
    }

    /// The gripper's pieces moving along `path` with the pads `opening` apart.
    pub(crate) fn gripper_movers(&self, path: &ToolPath, opening: f64) -> Vec<Mover> {
        let finger = &self.cell.gripper.finger;
        let mut movers: Vec<Mover> = self
            .palm_pieces
            .iter()
            .map(|(local, shape)| Mover { name: PALM.into(), motion: path.carrying(local), shape: shape.clone() })
            .collect();
        for (side, name) in SIDES {
            let local = finger_pose(finger, opening, side);
            movers.push(Mover { name: name.into(), motion: path.carrying(&local), shape: self.finger.clone() });
        }
        movers
    }

    /// The handled part's pieces carried along `path` at `grip`.
    pub(crate) fn part_movers(&self, id: PartId, path: &ToolPath, grip: &Pose3) -> Vec<Mover> {
        let name = &self.cell.part(id).name;
        self.part_pieces[id.index()]
            .iter()
            .map(|(local, shape)| Mover {
                name: name.clone(),
                motion: path.carrying(&(*grip * *local)),
                shape: shape.clone(),
            })
            .collect()
    }
}
