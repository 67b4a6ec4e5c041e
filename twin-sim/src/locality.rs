//! Which parts can change the outcome of a skill or a transit: its interaction set.
//!
//! A skill's outcome depends on the parts it can touch, not on the whole assembly: a peg's insertion is decided by
//! its hole and its neighbours, not by a part at the other end of the board. For each skill the twin computes,
//! once per cell and from geometry alone, a region that contains everything the evaluation moves or simulates: the
//! palm and both fingers at every opening between open and closed along every segment and at every waypoint, the
//! carried part along every segment from the grasp to the release (with the centring shift the closing can give
//! it), the part at its initial and goal poses with the gap within which it rests on something, and the settling
//! box (the goal dilated by the distance at which settling already declares the part gone). The interaction set
//! is the skill's own part and every part with a piece, at its goal or at its initial pose, whose box meets that
//! region. A part outside the set is never within reach of any query of the evaluation (sweeps, contacts and the
//! settling's contacts all filter by the same boxes), so the twin builds the scene of the set alone and the outcome
//! is, by construction, a function of the state masked by the set: the *key* of the evaluation.
//!
//! The one motion the region cannot bound in advance is the part's under dynamics (a jammed insertion, a part
//! tipping off its supports): the settling checks at every step that the part stays in its box and, if it leaves
//! it, the evaluation runs again in the full scene and says so.
//!
//! A transit's set is `from` and `to` and every part whose box meets the open gripper's sweep along the straight
//! move. Fixtures do not depend on the state and are always in the scene.

use ipc_types::cell::Cell;
use ipc_types::{AssemblyState, PartId};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::Pose3;

use crate::dynamics::{CONTACT_REACH, GONE_FACTOR};
use crate::geometry::to_glam;
use crate::motion::{ToolPath, transit_ends};
use crate::shapes::Shapes;
use crate::sweep::swept_aabb;

/// Added to every box of a region: a part this close to the region is taken in. It covers rounding between the
/// region's computation and the evaluation's, which compute the same poses along slightly different paths.
/// The cell's clearance margin is added to it, and the clearance the twin measures stops at the margin plus this
/// (`evaluate::Twin::clearance_horizon`): a part outside the set is farther than that from every moving piece, so
/// a clearance, measured or not, is a function of the key as the outcome is.
pub(crate) const MARGIN: f64 = 0.001;

/// How far a part may slip in the grasp during the insertion before the settling box no longer holds it: beyond
/// it the runtime check sends the evaluation to the full scene.
const SLIP_ALLOWANCE: f64 = 0.01;

/// The interaction set of one skill, and the box its part must stay in while it settles.
#[derive(Debug, Clone)]
pub(crate) struct SkillInteraction {
    pub set: AssemblyState,
    /// None when the skill has no release segment to simulate (the set then bounds everything).
    pub settling: Option<Aabb>,
}

/// The interaction sets of every skill and every transit of one cell.
#[derive(Debug, Clone)]
pub struct Locality {
    parts: usize,
    skills: Vec<SkillInteraction>,
    /// Indexed by `(from + 1) * parts + to`, `from` None (home) being 0.
    transits: Vec<AssemblyState>,
}

impl Locality {
    /// Every set the whole cell: a locality for tests that have no cell's geometry.
    #[cfg(test)]
    pub(crate) fn everything(parts: usize) -> Locality {
        let full = AssemblyState::full(parts);
        Locality {
            parts,
            skills: vec![SkillInteraction { set: full, settling: None }; parts],
            transits: vec![full; parts * (parts + 1)],
        }
    }

    pub(crate) fn compute(shapes: &Shapes<'_>) -> Locality {
        let cell = shapes.cell();
        let parts = cell.part_count();
        let boxes = PartBoxes::of(shapes);
        let skills = cell.part_ids().map(|id| skill_interaction(shapes, &boxes, id)).collect();
        let mut transits = Vec::with_capacity(parts * (parts + 1));
        for from in std::iter::once(None).chain(cell.part_ids().map(Some)) {
            for to in cell.part_ids() {
                transits.push(transit_set(shapes, &boxes, from, to));
            }
        }
        Locality { parts, skills, transits }
    }

    pub fn parts(&self) -> usize {
        self.parts
    }

    /// The parts that can change `skill`'s outcome, the skill's own part among them.
    pub fn skill_set(&self, skill: PartId) -> AssemblyState {
        self.skills.get(skill.index()).map_or(AssemblyState::full(self.parts), |s| s.set)
    }

    /// The parts a skill's answer holds over, as the twin tells the planner: the skill's set, or every part when
    /// the answer came from the full scene (the part left its region, so the set did not bound the outcome).
    pub fn answer_set(&self, skill: PartId, full_scene_fallback: bool) -> AssemblyState {
        if full_scene_fallback { AssemblyState::EVERY_PART } else { self.skill_set(skill) }
    }

    pub(crate) fn skill_interaction(&self, skill: PartId) -> Option<&SkillInteraction> {
        self.skills.get(skill.index())
    }

    /// The parts that can change the transit's outcome, `from` and `to` among them.
    pub fn transit_set(&self, from: Option<PartId>, to: PartId) -> AssemblyState {
        let row = from.map_or(0, |f| f.index() + 1);
        self.transits.get(row * self.parts + to.index()).copied().unwrap_or(AssemblyState::full(self.parts))
    }

    /// The key of `skill` in `state`: what of the state its outcome can depend on.
    pub fn skill_key(&self, state: AssemblyState, skill: PartId) -> AssemblyState {
        AssemblyState(state.0 & self.skill_set(skill).0)
    }

    pub fn transit_key(&self, state: AssemblyState, from: Option<PartId>, to: PartId) -> AssemblyState {
        AssemblyState(state.0 & self.transit_set(from, to).0)
    }

    /// The parts split into groups that never interact: parts are in one group when one is in the other's skill
    /// set, directly or through others. Each group as the set of its parts, ordered by their lowest part.
    pub fn groups(&self) -> Vec<AssemblyState> {
        let mut group_of: Vec<usize> = (0..self.parts).collect();
        fn root(group_of: &mut [usize], mut i: usize) -> usize {
            while group_of[i] != i {
                group_of[i] = group_of[group_of[i]];
                i = group_of[i];
            }
            i
        }
        for (skill, interaction) in self.skills.iter().enumerate() {
            for other in interaction.set.parts().map(PartId::index).filter(|&p| p < self.parts) {
                let (a, b) = (root(&mut group_of, skill), root(&mut group_of, other));
                group_of[a.max(b)] = a.min(b);
            }
        }
        let mut groups: Vec<AssemblyState> = Vec::new();
        let mut index_of_root = vec![usize::MAX; self.parts];
        for part in 0..self.parts {
            let r = root(&mut group_of, part);
            if index_of_root[r] == usize::MAX {
                index_of_root[r] = groups.len();
                groups.push(AssemblyState::EMPTY);
            }
            let g = &mut groups[index_of_root[r]];
            *g = AssemblyState(g.0 | 1 << part);
        }
        groups
    }

    /// The same sets with `skill`'s widened to the whole cell (its part left the region its set assumed).
    pub(crate) fn widen(&mut self, skill: PartId) {
        if let Some(s) = self.skills.get_mut(skill.index()) {
            *s = SkillInteraction { set: AssemblyState::full(self.parts), settling: None };
        }
    }
}

/// The boxes of every part's pieces at its goal and at its initial pose.
struct PartBoxes {
    at_goal: Vec<Vec<Aabb>>,
    at_initial: Vec<Vec<Aabb>>,
}

impl PartBoxes {
    fn of(shapes: &Shapes<'_>) -> PartBoxes {
        let cell = shapes.cell();
        let boxes = |id: PartId, pose: &Pose3| -> Vec<Aabb> {
            shapes.part_pieces(id).iter().map(|(local, shape)| shape.compute_aabb(&(*pose * *local))).collect()
        };
        PartBoxes {
            at_goal: cell.part_ids().map(|id| boxes(id, &to_glam(&cell.part(id).goal))).collect(),
            at_initial: cell.part_ids().map(|id| boxes(id, &to_glam(&cell.part(id).initial))).collect(),
        }
    }

    /// The set of `own` (always in) and every part with a box meeting one of `region`'s.
    fn meeting(&self, cell: &Cell, own: &[PartId], region: &[Aabb]) -> AssemblyState {
        let mut set = own.iter().fold(AssemblyState::EMPTY, |s, id| s.with(*id));
        for id in cell.part_ids() {
            let boxes = self.at_goal[id.index()].iter().chain(&self.at_initial[id.index()]);
            if boxes.clone().any(|b| region.iter().any(|r| r.intersects(b))) {
                set = set.with(id);
            }
        }
        set
    }
}

fn skill_interaction(shapes: &Shapes<'_>, boxes: &PartBoxes, id: PartId) -> SkillInteraction {
    let cell = shapes.cell();
    let part = cell.part(id);
    let skill = cell.skill(id);
    let gripper = &cell.gripper;
    let tolerances = &cell.tolerances;
    let pieces = shapes.part_pieces(id);
    let initial = to_glam(&part.initial);
    let goal = to_glam(&part.goal);
    let tool_at = |j: usize| to_glam(&skill.waypoints[j].pose);
    let widths = [gripper.open_width, gripper.closed_width];
    // The closing centres the part between the fingers: it moves along the tool's y axis by at most half a stroke.
    let centring = ((gripper.open_width - gripper.closed_width) / 2.0).abs();
    let grip = tool_at(skill.grasp).inverse() * initial;

    let mut region: Vec<Aabb> = Vec::new();
    // What rests on, leans against or overlaps the part where it waits and where it goes.
    for pose in [&initial, &goal] {
        region.extend(
            pieces
                .iter()
                .map(|(local, shape)| shape.compute_aabb(&(*pose * *local)).loosened(tolerances.goal_position)),
        );
    }
    let mut settling: Option<Aabb> = None;
    for j in 0..skill.waypoints.len() {
        // Standing at a waypoint covers the fingers' strokes there; a segment covers the move into it.
        let standing = ToolPath::new(tool_at(j), tool_at(j));
        let moving = (j > 0).then(|| ToolPath::new(tool_at(j - 1), tool_at(j)));
        for path in std::iter::once(&standing).chain(moving.as_ref()) {
            for width in widths {
                region.extend(shapes.gripper_movers(path, width).iter().map(|m| swept_aabb(m).0));
            }
        }
        let Some(path) = moving else { continue };
        if j > skill.grasp && j <= skill.release {
            let carried: Vec<Aabb> =
                shapes.part_movers(id, &path, &grip).iter().map(|m| swept_aabb(m).0.loosened(centring)).collect();
            if j == skill.release {
                let mut held = carried.iter().fold(None, |acc: Option<Aabb>, b| Some(acc.map_or(*b, |a| a.merged(b))));
                held = held.map(|h| h.loosened(SLIP_ALLOWANCE));
                settling = held;
            }
            region.extend(carried);
        }
    }
    if let Some(held) = settling {
        // Settling ends once the part is this far off its goal: it does not come back from there.
        let radius = pieces
            .iter()
            .map(|(local, shape)| {
                let sphere = shape.compute_bounding_sphere(local);
                sphere.center.length() + sphere.radius
            })
            .fold(0.0f64, f64::max);
        let gone = GONE_FACTOR * (tolerances.goal_position + tolerances.goal_angle * radius);
        let around_goal = pieces
            .iter()
            .map(|(local, shape)| shape.compute_aabb(&(goal * *local)).loosened(gone))
            .fold(held, |acc, b| acc.merged(&b));
        settling = Some(around_goal);
        region.push(around_goal.loosened(CONTACT_REACH));
    }
    let reach = MARGIN + tolerances.clearance + placement_reach(shapes);
    let region: Vec<Aabb> = region.into_iter().map(|b| b.loosened(reach)).collect();
    // A perturbed kit pose carries the part off the nominal path by up to the error: its box goes with it.
    let settling = match cell.uncertainty {
        Some(u) => settling.map(|b| b.loosened(crate::uncertainty::reach(shapes, &u))),
        None => settling,
    };
    SkillInteraction { set: boxes.meeting(cell, &[id], &region), settling }
}

fn transit_set(shapes: &Shapes<'_>, boxes: &PartBoxes, from: Option<PartId>, to: PartId) -> AssemblyState {
    let cell = shapes.cell();
    let (start, end) = transit_ends(cell, from, to);
    let path = ToolPath::new(to_glam(&start), to_glam(&end));
    let reach = MARGIN + cell.tolerances.clearance + placement_reach(shapes);
    let region: Vec<Aabb> =
        shapes.gripper_movers(&path, cell.gripper.open_width).iter().map(|m| swept_aabb(m).0.loosened(reach)).collect();
    let own: Vec<PartId> = from.into_iter().chain(std::iter::once(to)).collect();
    boxes.meeting(cell, &own, &region)
}

/// How much farther a region reaches under the cell's placement error (0 without one): the boxes of the parts are
/// the nominal ones and the region's moving pieces are the nominal ones, and each may be off by the largest
/// displacement of a perturbation (`uncertainty::reach`), so the two together by twice it.
fn placement_reach(shapes: &Shapes<'_>) -> f64 {
    shapes.cell().uncertainty.map_or(0.0, |u| 2.0 * crate::uncertainty::reach(shapes, &u))
}
