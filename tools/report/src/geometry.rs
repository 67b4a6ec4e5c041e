//! The scene of a failure as the report draws it: every solid of the cell (fixtures, parts, the gripper's palm and
//! fingers) as convex pieces at the poses the evidence recorded, projected onto the top (XY) and side (XZ) planes
//! as convex outlines.
//!
//! The world is the twin's: assembled parts at their goals, waiting parts at their initial poses, the handled part
//! where the evidence says it was (else where the state puts it), the gripper at the recorded tool point with its
//! fingers at the recorded opening. A mesh is drawn by the convex hull of its vertices: an outline that bounds it.
//! Poses are the cell model's nalgebra isometries; points stay plain arrays, as the SVG writers take them.

use ipc_types::cell::{Cell, Finger, Pose, Primitive, Shape};
use ipc_types::{AssemblyState, Evidence, EvidenceKind, PartId, PoseRecord};
use ipc_wire::EvalQuery;
use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion};

/// A pose the evidence recorded, as a cell-model pose.
fn pose_of_record(record: &PoseRecord) -> Pose {
    let [w, x, y, z] = record.quaternion_wxyz;
    let quaternion = Quaternion::new(w, x, y, z);
    // Evidence crosses files and shared memory: a degenerate (or NaN) quaternion must not poison the picture.
    let rotation = if quaternion.norm() > 1e-12 {
        UnitQuaternion::from_quaternion(quaternion)
    } else {
        UnitQuaternion::identity()
    };
    let [px, py, pz] = record.position;
    Pose::from_parts(Translation3::new(px, py, pz), rotation)
}

/// `point`, given in `pose`'s frame, in the frame `pose` is given in.
fn apply(pose: &Pose, point: [f64; 3]) -> [f64; 3] {
    pose.transform_point(&Point3::from(point)).coords.into()
}

/// What a piece is in the scene, which decides how it is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Fixture,
    /// A part at its initial pose, not yet assembled.
    Waiting,
    Assembled,
    /// The part the skill moves.
    Handled,
    Gripper,
}

/// One convex piece at its world pose, as its corner points (a cylinder as two rings of points).
#[derive(Debug, Clone)]
pub struct Piece {
    /// As evidence names it: a part's or fixture's name, `palm`, `finger_left`, `finger_right`.
    pub owner: String,
    pub role: Role,
    /// `#rrggbb`.
    pub colour: String,
    /// Where the motion was going (the end of the failing segment, or the goal), drawn dashed.
    pub ghost: bool,
    pub points: Vec<[f64; 3]>,
}

/// The two projections the report draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum View {
    /// Looking down: x to the right, y up.
    Top,
    /// Looking along +y (from the robot's side): x to the right, z up.
    Side,
}

impl View {
    pub fn project(self, p: [f64; 3]) -> [f64; 2] {
        match self {
            View::Top => [p[0], p[1]],
            View::Side => [p[0], p[2]],
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            View::Top => "top",
            View::Side => "side",
        }
    }
}

/// A piece's projected outline: a convex polygon, counter-clockwise, in metres.
#[derive(Debug, Clone)]
pub struct Outline {
    pub owner: String,
    pub role: Role,
    pub colour: String,
    pub ghost: bool,
    pub polygon: Vec<[f64; 2]>,
    /// Drawing order: lower first (the top view sees the highest piece, the side view the nearest).
    pub depth: f64,
    /// The piece's extent along y, metres: which slab of the world a side view shows it in.
    pub y_span: (f64, f64),
}

/// Everything drawn for one failure.
#[derive(Debug, Clone)]
pub struct FailureScene {
    pub pieces: Vec<Piece>,
    /// The colliding pair the evidence names, if any.
    pub pair: Option<[String; 2]>,
}

impl FailureScene {
    /// Whether `owner` is one of the colliding pair.
    pub fn in_pair(&self, owner: &str) -> bool {
        self.pair.as_ref().is_some_and(|p| p.iter().any(|n| n == owner))
    }
}

/// Points a cylinder's outline is sampled with: enough that a 20 mm peg looks round at a few pixels per millimetre.
const RING: usize = 48;

fn primitive_points(frame: &Pose, p: &Primitive) -> Vec<[f64; 3]> {
    match *p {
        Primitive::Box { size } => {
            let (hx, hy, hz) = (size.x / 2.0, size.y / 2.0, size.z / 2.0);
            let mut out = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        out.push(apply(frame, [sx * hx, sy * hy, sz * hz]));
                    }
                }
            }
            out
        }
        Primitive::Cylinder { radius, height } => {
            let mut out = Vec::with_capacity(2 * RING);
            for z in [-height / 2.0, height / 2.0] {
                for i in 0..RING {
                    let a = std::f64::consts::TAU * i as f64 / RING as f64;
                    out.push(apply(frame, [radius * a.cos(), radius * a.sin(), z]));
                }
            }
            out
        }
    }
}

/// A shape's convex pieces at `frame`, as point sets.
pub fn shape_points(frame: &Pose, shape: &Shape) -> Vec<Vec<[f64; 3]>> {
    match shape {
        Shape::Primitive(p) => vec![primitive_points(frame, p)],
        Shape::Compound(children) => children.iter().map(|(pose, p)| primitive_points(&(frame * pose), p)).collect(),
        Shape::Mesh(mesh) => vec![mesh.vertices.iter().map(|v| apply(frame, [v.x, v.y, v.z])).collect()],
    }
}

/// The tool-frame pose of a finger's box centre with the pads `opening` apart, as the twin places it (`side` +1
/// for `finger_left` on the tool's +y side).
fn finger_frame(finger: &Finger, opening: f64, side: f64) -> Pose {
    Pose::translation(0.0, side * (opening / 2.0 + finger.size.y / 2.0), finger.tip - finger.size.z / 2.0)
}

/// The gripper's palm pieces and fingers with the tool point at `tool`.
fn gripper_pieces(cell: &Cell, tool: &Pose, opening: f64, ghost: bool) -> Vec<Piece> {
    let g = &cell.gripper;
    let colour = "#4a4e69".to_string();
    let mut out = Vec::new();
    let palm = tool * g.palm.0;
    for points in shape_points(&palm, &g.palm.1) {
        out.push(Piece { owner: "palm".into(), role: Role::Gripper, colour: colour.clone(), ghost, points });
    }
    let size = g.finger.size;
    let finger = Primitive::Box { size };
    for (side, name) in [(1.0, "finger_left"), (-1.0, "finger_right")] {
        let frame = tool * finger_frame(&g.finger, opening, side);
        out.push(Piece {
            owner: name.into(),
            role: Role::Gripper,
            colour: colour.clone(),
            ghost,
            points: primitive_points(&frame, &finger),
        });
    }
    out
}

fn part_pieces(cell: &Cell, id: PartId, frame: &Pose, role: Role, ghost: bool) -> Vec<Piece> {
    let part = cell.part(id);
    shape_points(frame, &part.shape)
        .into_iter()
        .map(|points| Piece { owner: part.name.clone(), role, colour: part.colour.clone(), ghost, points })
        .collect()
}

/// The scene of one failed evaluation: the twin's world in the query's state, the handled part and the gripper
/// where the evidence recorded them, and dashed where the failing motion was going.
pub fn failure_scene(cell: &Cell, query: &EvalQuery, evidence: &Evidence) -> FailureScene {
    let state = query.state();
    let handled = match query {
        EvalQuery::Skill { skill, .. } => Some(*skill),
        // A transit carries nothing: the part whose skill comes next still waits where it is.
        EvalQuery::Transit { .. } => None,
    };
    let mut pieces = Vec::new();
    for f in &cell.fixtures {
        for points in shape_points(&f.pose, &f.shape) {
            pieces.push(Piece {
                owner: f.name.clone(),
                role: Role::Fixture,
                colour: f.colour.clone(),
                ghost: false,
                points,
            });
        }
    }
    for id in cell.part_ids() {
        let part = cell.part(id);
        let (frame, role) = if Some(id) == handled {
            let at = evidence.part_pose.as_ref().map(pose_of_record);
            let placed = if state.contains(id) { &part.goal } else { &part.initial };
            (at.unwrap_or(*placed), Role::Handled)
        } else if state.contains(id) {
            (part.goal, Role::Assembled)
        } else {
            (part.initial, Role::Waiting)
        };
        pieces.extend(part_pieces(cell, id, &frame, role, false));
    }
    let opening = evidence.gripper_opening.unwrap_or(cell.gripper.open_width);
    let tool = evidence.gripper_pose.as_ref().map(pose_of_record);
    if let Some(tool) = &tool {
        pieces.extend(gripper_pieces(cell, tool, opening, false));
    }
    if let Some(skill) = handled {
        pieces.extend(ghosts(cell, skill, state, evidence, tool.as_ref(), opening));
    }
    FailureScene { pieces, pair: evidence.pair.clone() }
}

/// Where the failing motion was headed: the gripper (and the part it carried) at the end of the segment it was
/// on, or the part at its goal when it came to rest elsewhere.
fn ghosts(
    cell: &Cell,
    skill: PartId,
    state: AssemblyState,
    evidence: &Evidence,
    tool: Option<&Pose>,
    opening: f64,
) -> Vec<Piece> {
    let mut out = Vec::new();
    let s = cell.skill(skill);
    if evidence.kind == EvidenceKind::Contact
        && let (Some(segment), Some(tool)) = (evidence.segment, tool)
        && let Some(end) = s.waypoints.get(segment)
    {
        let end = &end.pose;
        out.extend(gripper_pieces(cell, end, opening, true));
        let carried = segment > s.grasp && segment <= s.release;
        if carried && let Some(part) = evidence.part_pose.as_ref().map(pose_of_record) {
            // The part as the gripper held it, carried along to where the segment ends.
            let grip = tool.inverse() * part;
            out.extend(part_pieces(cell, skill, &(end * grip), Role::Handled, true));
        }
    }
    if matches!(evidence.kind, EvidenceKind::NotAtGoal | EvidenceKind::NotAtRest) && !state.contains(skill) {
        out.extend(part_pieces(cell, skill, &cell.part(skill).goal, Role::Handled, true));
    }
    out
}

/// The grid, metres, that hull points and drawing depths are snapped to: far below what the report draws (a tenth
/// of a pixel is tens of micrometres), far above the rounding noise of a turned pose.
const SNAP: f64 = 1e-9;

fn snap(v: f64) -> f64 {
    (v / SNAP).round() * SNAP
}

/// The convex hull of `points`, metres, counter-clockwise (Andrew's monotone chain); fewer than three distinct
/// points give what there is.
pub fn convex_hull(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    // A corner met twice a rounding step apart would otherwise make nearly collinear triples, for which the chain
    // drops a true corner; snapped, the two are one point.
    let mut p: Vec<[f64; 2]> =
        points.iter().filter(|q| q[0].is_finite() && q[1].is_finite()).map(|q| [snap(q[0]), snap(q[1])]).collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let ordered: Box<dyn Iterator<Item = &[f64; 2]>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in ordered {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 1e-15 {
                hull.pop();
            }
            hull.push(q);
        }
        // Each chain's last point is the other chain's first.
        hull.pop();
    }
    hull
}

/// Every piece of `scene` projected onto `view`, in drawing order.
pub fn outlines(scene: &FailureScene, view: View) -> Vec<Outline> {
    let mut out: Vec<Outline> = scene
        .pieces
        .iter()
        .map(|piece| {
            let projected: Vec<[f64; 2]> = piece.points.iter().map(|&p| view.project(p)).collect();
            let depth = match view {
                View::Top => piece.points.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max),
                // Seen from -y: the nearest (smallest y) is drawn last.
                View::Side => -piece.points.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min),
            };
            let y_span = piece
                .points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
            Outline {
                owner: piece.owner.clone(),
                role: piece.role,
                colour: piece.colour.clone(),
                ghost: piece.ghost,
                polygon: convex_hull(&projected),
                depth,
                y_span,
            }
        })
        .collect();
    // Fixtures lie under everything; the colliding pair is drawn over the rest so that its overlap shows. Depths
    // equal but for rounding noise (two fingers side by side) keep the scene's order: the sort is stable.
    let rank = |o: &Outline| (o.role != Role::Fixture, scene.in_pair(&o.owner) && !o.ghost);
    out.sort_by(|a, b| rank(a).cmp(&rank(b)).then(snap(a.depth).total_cmp(&snap(b.depth))));
    out
}

/// The top-view outlines of the scene of a failed evaluation (see [`failure_scene`]).
pub fn top_outlines(cell: &Cell, query: &EvalQuery, evidence: &Evidence) -> Vec<Outline> {
    outlines(&failure_scene(cell, query, evidence), View::Top)
}

/// Whether two convex polygons share an area (separating axis test over both polygons' edge normals); touching
/// along an edge does not count.
pub fn overlaps(a: &[[f64; 2]], b: &[[f64; 2]]) -> bool {
    if a.len() < 3 || b.len() < 3 {
        return false;
    }
    for poly in [a, b] {
        for i in 0..poly.len() {
            let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
            let axis = [q[1] - p[1], p[0] - q[0]];
            let span = |s: &[[f64; 2]]| {
                s.iter()
                    .map(|v| v[0] * axis[0] + v[1] * axis[1])
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |m, d| (m.0.min(d), m.1.max(d)))
            };
            let (a_lo, a_hi) = span(a);
            let (b_lo, b_hi) = span(b);
            let scale = (axis[0].hypot(axis[1])).max(1e-300);
            if (a_hi.min(b_hi) - a_lo.max(b_lo)) / scale <= 1e-9 {
                return false;
            }
        }
    }
    true
}

/// The axis-aligned bounds `[min, max]` of some outlines' points, if any.
pub fn bounds<'a>(polygons: impl IntoIterator<Item = &'a [[f64; 2]]>) -> Option<([f64; 2], [f64; 2])> {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for poly in polygons {
        for p in poly {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    (lo[0].is_finite() && hi[0].is_finite()).then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::cell::builtin;

    fn cranfield() -> Cell {
        builtin::cranfield().unwrap_or_else(|e| panic!("{e}")).cell
    }

    fn state(cell: &Cell, names: &[&str]) -> AssemblyState {
        names.iter().fold(AssemblyState::EMPTY, |s, n| s.with(cell.part_id(n).unwrap_or_else(|| panic!("{n}"))))
    }

    fn square() -> Vec<[f64; 2]> {
        vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    }

    #[test]
    fn hulls_are_counter_clockwise_and_drop_inner_points() {
        let hull = convex_hull(&[[0.0, 0.0], [1.0, 1.0], [0.5, 0.5], [1.0, 0.0], [0.0, 1.0], [0.2, 0.7]]);
        assert_eq!(hull, vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    }

    #[test]
    fn a_box_seen_edge_on_keeps_its_four_corners_whatever_the_rounding_noise() {
        // A box's eight corners projected onto a plane it is square to: each corner of the outline twice, a
        // rounding step or two apart, as a turned pose leaves them. Before snapping, the near-duplicates made
        // nearly collinear triples that the hull dropped a true corner for.
        let points = [
            [-0.058, 0.092_000_000_000_000_01],
            [-0.058, 0.091_999_999_999_999_98],
            [-0.058_000_000_000_000_02, 0.136_999_999_999_999_98],
            [-0.058_000_000_000_000_02, 0.137_000_000_000_000_04],
            [-0.049_999_999_999_999_996, 0.092_000_000_000_000_01],
            [-0.050_000_000_000_000_02, 0.092_000_000_000_000_01],
            [-0.05, 0.137],
            [-0.050_000_000_000_000_02, 0.136_999_999_999_999_98],
        ];
        let hull = convex_hull(&points);
        assert_eq!(hull.len(), 4, "{hull:?}");
        let near = |p: [f64; 2]| hull.iter().any(|q| (q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9);
        let corners = [[-0.058, 0.092], [-0.05, 0.092], [-0.05, 0.137], [-0.058, 0.137]];
        assert!(corners.into_iter().all(near), "{hull:?}");
    }

    #[test]
    fn separating_axes_tell_overlap_from_touching_and_apart() {
        let shifted = |dx: f64, dy: f64| square().iter().map(|p| [p[0] + dx, p[1] + dy]).collect::<Vec<_>>();
        assert!(overlaps(&square(), &shifted(0.5, 0.5)));
        assert!(!overlaps(&square(), &shifted(1.0, 0.0)), "sharing an edge is not overlapping");
        assert!(!overlaps(&square(), &shifted(2.0, 0.3)));
        // Apart only along a diagonal: no axis of the bounding boxes separates them, an edge normal does.
        let diamond = vec![[1.6, 1.0], [2.2, 1.6], [1.6, 2.2], [1.0, 1.6]];
        assert!(!overlaps(&square(), &diamond));
        let inside = vec![[0.4, 0.4], [0.6, 0.4], [0.5, 0.6]];
        assert!(overlaps(&square(), &inside), "one inside the other");
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn poses_compose_apply_and_invert_as_by_hand() {
        let half = std::f64::consts::FRAC_1_SQRT_2;
        // A quarter turn about z at (1, 2, 3), in the w, x, y, z order the evidence records.
        let a = pose_of_record(&PoseRecord { position: [1.0, 2.0, 3.0], quaternion_wxyz: [half, 0.0, 0.0, half] });
        assert!(close(apply(&a, [1.0, 0.0, 0.0]), [1.0, 3.0, 3.0]), "{:?}", apply(&a, [1.0, 0.0, 0.0]));
        // A quarter turn about x at (0.5, 0, 0), given in a's frame: (0, 1, 0) goes to (0.5, 0, 1) in a's frame,
        // which a turns to (0, 0.5, 1) and moves to (1, 2.5, 4).
        let b = pose_of_record(&PoseRecord { position: [0.5, 0.0, 0.0], quaternion_wxyz: [half, half, 0.0, 0.0] });
        let composed = apply(&(a * b), [0.0, 1.0, 0.0]);
        assert!(close(composed, [1.0, 2.5, 4.0]), "{composed:?}");
        assert!(close(composed, apply(&a, apply(&b, [0.0, 1.0, 0.0]))), "composing is applying in turn");
        let back = apply(&(a.inverse() * a), [0.3, -0.2, 0.1]);
        assert!(close(back, [0.3, -0.2, 0.1]), "{back:?}");
        // The carried part's ghost: the grip taken at `a` and carried to `a` again puts the part where it was.
        let grip = a.inverse() * b;
        assert!(close(apply(&(a * grip), [0.2, 0.4, 0.6]), apply(&b, [0.2, 0.4, 0.6])));
    }

    #[test]
    fn a_recorded_quaternion_is_normalised_and_a_degenerate_one_is_no_turn() {
        let doubled = pose_of_record(&PoseRecord { position: [0.0; 3], quaternion_wxyz: [0.0, 0.0, 0.0, 2.0] });
        // Half a turn about z, whatever the quaternion's length.
        assert!(close(apply(&doubled, [1.0, 2.0, 3.0]), [-1.0, -2.0, 3.0]));
        for degenerate in [[0.0; 4], [f64::NAN, 0.0, 0.0, 0.0]] {
            let pose = pose_of_record(&PoseRecord { position: [1.0, 0.0, 0.0], quaternion_wxyz: degenerate });
            assert!(close(apply(&pose, [0.0, 1.0, 0.0]), [1.0, 1.0, 0.0]), "{degenerate:?}");
        }
    }

    #[test]
    fn the_pendulums_finger_comes_down_inside_the_round_peg_in_the_top_view() {
        let cell = cranfield();
        let twin = twin_sim::Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let pendulum = cell.part_id("pendulum").unwrap_or_else(|| panic!("pendulum"));
        let s = state(&cell, &["faceplate_bottom", "shaft", "round_peg_left"]);
        let eval = twin.evaluate_skill(s, pendulum);
        let pair = eval.evidence.pair.clone().unwrap_or_else(|| panic!("a contact: {:?}", eval.evidence));
        assert_eq!(pair, ["finger_left".to_string(), "round_peg_left".to_string()]);
        let query = EvalQuery::Skill { state: s, skill: pendulum };
        let top = top_outlines(&cell, &query, &eval.evidence);
        let solid =
            |owner: &str| -> Vec<&Outline> { top.iter().filter(|o| o.owner == owner && !o.ghost).collect::<Vec<_>>() };
        let finger = solid("finger_left");
        let peg = solid("round_peg_left");
        assert_eq!(finger.len(), 1);
        assert_eq!(peg.len(), 1);
        assert!(overlaps(&finger[0].polygon, &peg[0].polygon), "{:?}\n{:?}", finger[0].polygon, peg[0].polygon);
        // The other finger is nowhere near the left peg, and the right peg is not in this state at all.
        assert!(!overlaps(&solid("finger_right")[0].polygon, &peg[0].polygon));
        let right = solid("round_peg_right");
        assert!(right.iter().all(|o| o.role == Role::Waiting));
        // The pair is drawn last, over the palm that hides the finger from above.
        let last: Vec<&str> = top.iter().rev().take(2).map(|o| o.owner.as_str()).collect();
        assert!(last.contains(&"finger_left") && last.contains(&"round_peg_left"), "{last:?}");
    }

    #[test]
    fn without_recorded_poses_the_part_stands_where_the_state_puts_it_and_no_gripper_is_drawn() {
        let cell = cranfield();
        let shaft = cell.part_id("shaft").unwrap_or_else(|| panic!("shaft"));
        let query = EvalQuery::Skill { state: AssemblyState::EMPTY, skill: shaft };
        let evidence = Evidence::new(EvidenceKind::InitialPoseBlocked, "blocked");
        let scene = failure_scene(&cell, &query, &evidence);
        assert!(scene.pieces.iter().all(|p| p.role != Role::Gripper));
        let initial = cell.part(shaft).initial.translation.vector;
        let shaft_points: Vec<&[f64; 3]> =
            scene.pieces.iter().filter(|p| p.owner == "shaft").flat_map(|p| &p.points).collect();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &shaft_points {
            lo = lo.min(p[0]);
            hi = hi.max(p[0]);
        }
        assert!((0.5 * (lo + hi) - initial.x).abs() < 1e-9, "the shaft stands at its initial pose");
    }

    #[test]
    fn the_finger_is_placed_as_the_twin_places_it() {
        let cell = cranfield();
        let tool = PoseRecord { position: [0.0, 0.0, 0.2], quaternion_wxyz: [0.0, 1.0, 0.0, 0.0] };
        let pieces = gripper_pieces(&cell, &pose_of_record(&tool), 0.04, false);
        let left = pieces.iter().find(|p| p.owner == "finger_left").unwrap_or_else(|| panic!("finger"));
        let ys: Vec<f64> = left.points.iter().map(|p| p[1]).collect();
        let zs: Vec<f64> = left.points.iter().map(|p| p[2]).collect();
        let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
        let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // Turned about x by 180 degrees: the tool's +y is the world's -y, its z points down.
        assert!((max(&ys) + 0.02).abs() < 1e-12 && (min(&ys) + 0.028).abs() < 1e-12, "{ys:?}");
        assert!((min(&zs) - 0.2).abs() < 1e-12 && (max(&zs) - 0.245).abs() < 1e-12, "{zs:?}");
    }
}
