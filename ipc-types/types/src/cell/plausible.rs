//! Plausibility: every length, position and mass has a physical range that follows from the cell itself, so a
//! units mistake (a 40 mm box written `[40.0, 40.0, 40.0]`: millimetres in a file that is in metres) is refused
//! where it is written instead of ending as a map with no complete sequence, or as a physics library's panic.
//!
//! The ranges come from the robot and the gripper: nothing the robot handles is larger than its reach or smaller
//! than the contact tolerance, some piece of every part is narrower than the gripper opens, nothing it visits lies
//! far beyond its reach, and no part is heavier than its payload. Findings that make every evaluation of a part
//! meaningless are errors; those that only make some fail, or that are unusual but possible, are warnings.
//!
//! | finding | kind |
//! | --- | --- |
//! | a part larger than the robot's reach | error |
//! | a part smaller than twice the contact tolerance | error |
//! | a part with no piece narrower than the gripper opens (boxes and cylinders) | error |
//! | the same for a mesh (its bounding box may hide a thin piece) | warning |
//! | a waypoint, home, a part's initial pose or goal more than twice the reach away | error |
//! | the same, beyond the reach but within twice it | warning (the twin reports it) |
//! | a mass above the robot's payload | error |
//! | a mass below a gram | warning |
//! | the gripper's opening or a finger larger than the reach | error |
//! | a clearance margin wider than the gripper opens | error |
//! | a placement error wider than the gripper opens | error |

use nalgebra::{Point3, Vector3};

use super::checker::Checker;
use super::file::CellFile;
use super::locate::FieldPath;
use super::model::{Cell, Pose, Primitive, Shape};

/// Beyond this multiple of the reach a position is a units mistake rather than a misplaced waypoint.
const FAR: f64 = 2.0;
/// A gram.
const LIGHTEST: f64 = 0.001;

/// `v` as a person wrote it: `40.0`, `0.85`, `1e308`.
fn number(v: f64) -> String {
    format!("{v:?}")
}

/// A computed length, short: `0.080`, `1.000e308`.
fn metres(v: f64) -> String {
    if v.abs() < 1e4 { format!("{v:.3}") } else { format!("{v:.3e}") }
}

/// One convex piece of a shape as the file writes it: its extents in metres and the field of each.
struct Piece {
    /// Largest extent and its field.
    largest: (f64, FieldPath),
    /// Smallest extent and its field.
    smallest: (f64, FieldPath),
    mesh: bool,
}

fn primitive_piece(path: &FieldPath, p: &Primitive) -> Piece {
    match p {
        Primitive::Box { size } => {
            let mut order: Vec<(f64, usize)> = size.iter().copied().zip(0..).collect();
            order.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (small, big) = (order[0], order[2]);
            Piece {
                largest: (big.0, path.key("size").index(big.1)),
                smallest: (small.0, path.key("size").index(small.1)),
                mesh: false,
            }
        }
        Primitive::Cylinder { radius, height } => {
            let diameter = (2.0 * radius, path.key("radius"));
            let tall = (*height, path.key("height"));
            let (big, small) = if diameter.0 >= tall.0 { (diameter, tall) } else { (tall, diameter) };
            Piece { largest: big, smallest: small, mesh: false }
        }
    }
}

/// The pieces of `shape` (written at `path`) and the bounding box of the whole in its own frame.
fn pieces(path: &FieldPath, shape: &Shape) -> (Vec<Piece>, f64) {
    match shape {
        Shape::Primitive(p) => {
            let piece = primitive_piece(path, p);
            let across = extent(&corners(&Pose::identity(), p));
            (vec![piece], across)
        }
        Shape::Compound(children) => {
            let mut points = Vec::new();
            let mut out = Vec::new();
            for (i, (pose, p)) in children.iter().enumerate() {
                out.push(primitive_piece(&path.key("children").index(i).key("shape"), p));
                points.extend(corners(pose, p));
            }
            (out, extent(&points))
        }
        Shape::Mesh(mesh) => {
            let (min, max) = bounds(&mesh.vertices);
            let size = max - min;
            let big = size.max();
            let small = size.min();
            let field = path.key("scale");
            (vec![Piece { largest: (big, field.clone()), smallest: (small, field), mesh: true }], big)
        }
    }
}

fn corners(pose: &Pose, p: &Primitive) -> Vec<Point3<f64>> {
    let half = match p {
        Primitive::Box { size } => size / 2.0,
        Primitive::Cylinder { radius, height } => Vector3::new(*radius, *radius, height / 2.0),
    };
    let mut out = Vec::with_capacity(8);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                out.push(pose * Point3::new(sx * half.x, sy * half.y, sz * half.z));
            }
        }
    }
    out
}

fn bounds(points: &[Point3<f64>]) -> (Vector3<f64>, Vector3<f64>) {
    let mut min = Vector3::repeat(f64::INFINITY);
    let mut max = Vector3::repeat(f64::NEG_INFINITY);
    for p in points {
        min = min.inf(&p.coords);
        max = max.sup(&p.coords);
    }
    if points.is_empty() { (Vector3::zeros(), Vector3::zeros()) } else { (min, max) }
}

/// The largest side of the bounding box of `points`.
fn extent(points: &[Point3<f64>]) -> f64 {
    let (min, max) = bounds(points);
    (max - min).max()
}

/// Checks a valid model against the ranges its own robot and gripper set.
pub(crate) fn check(c: &mut Checker<'_>, file: &CellFile, cell: &Cell) {
    let root = FieldPath::root();
    let robot = &cell.robot;
    let reach = robot.reach;
    let gripper = &cell.gripper;
    let base = robot.base.translation.vector;

    let gripper_path = root.key("gripper");
    if gripper.open_width > reach {
        c.error(
            &gripper_path.key("open_width"),
            format!(
                "the cell is in metres; an opening of {} m is larger than the robot's reach {} m",
                number(gripper.open_width),
                number(reach)
            ),
        );
    }
    let clearance = cell.tolerances.clearance;
    if clearance > gripper.open_width {
        c.error(
            &root.key("tolerances").key("clearance"),
            format!(
                "the cell is in metres; a clearance of {} m is wider than the gripper opens (gripper.open_width {} \
                 m): a margin is a few millimetres, 0.002 for 2 mm",
                number(clearance),
                number(gripper.open_width)
            ),
        );
    }
    if let Some(u) = &cell.uncertainty
        && u.position > gripper.open_width
    {
        c.error(
            &root.key("uncertainty").key("position"),
            format!(
                "the cell is in metres; a placement error of {} m is wider than the gripper opens (gripper.open_width \
                 {} m): a kit's error is a millimetre or so, 0.001 for 1 mm",
                number(u.position),
                number(gripper.open_width)
            ),
        );
    }
    if let Some(i) = (0..3).find(|&i| gripper.finger.size[i] > reach) {
        c.error(
            &gripper_path.key("finger").key("size").index(i),
            format!(
                "the cell is in metres; a finger {} m long is larger than the robot's reach {} m",
                number(gripper.finger.size[i]),
                number(reach)
            ),
        );
    }

    // A position the tool (or a part it carries) must reach: warning beyond the reach, error far beyond it.
    let place = |c: &mut Checker<'_>, path: FieldPath, what: &str, at: Vector3<f64>, slack: f64| {
        let distance = (at - base).norm();
        if distance > FAR * reach + slack {
            c.error(
                &path,
                format!(
                    "the cell is in metres; {what} is {} m from the robot base, more than twice its reach {} m",
                    metres(distance),
                    number(reach)
                ),
            );
        } else if distance > reach + slack && what != "this waypoint" {
            // A waypoint beyond the reach has its own warning (the twin reports it as waypoint_timeout).
            c.warn(
                &path,
                format!(
                    "{what} is {} m from the robot base, beyond its reach {}: its skill will fail",
                    metres(distance),
                    number(reach)
                ),
            );
        }
    };
    place(c, root.key("robot").key("home").key("position"), "home", robot.home.translation.vector, 0.0);
    for skill in &cell.skills {
        let Some(written) = file.skills.iter().position(|f| cell.part_id(&f.part) == Some(skill.part)) else {
            continue;
        };
        let path = root.key("skills").index(written).key("waypoints");
        for (j, w) in skill.waypoints.iter().enumerate() {
            place(c, path.index(j).key("position"), "this waypoint", w.pose.translation.vector, 0.0);
        }
    }

    for (i, part) in cell.parts.iter().enumerate() {
        let path = root.key("parts").index(i);
        let shape_path = path.key("shape");
        let (parts_pieces, across) = pieces(&shape_path, &part.shape);
        let Some(largest) = parts_pieces.iter().max_by(|a, b| a.largest.0.total_cmp(&b.largest.0)) else {
            continue;
        };
        if across > reach {
            let (value, field) = &largest.largest;
            let written = if largest.mesh { across } else { *value };
            c.error(
                field,
                format!(
                    "the cell is in metres; {} m is larger than the robot's reach {} m ({} is {} m across)",
                    number(written),
                    number(reach),
                    part.name,
                    metres(across)
                ),
            );
        } else {
            let contact = 2.0 * cell.tolerances.penetration;
            if across < contact {
                c.error(
                    &largest.largest.1,
                    format!(
                        "the cell is in metres; {} is {} m across, smaller than twice the contact tolerance \
                         (tolerances.penetration {} m): the twin cannot tell it from a touch",
                        part.name,
                        number(across),
                        number(cell.tolerances.penetration)
                    ),
                );
            }
            let narrowest = parts_pieces.iter().min_by(|a, b| a.smallest.0.total_cmp(&b.smallest.0));
            if let Some(narrowest) = narrowest
                && narrowest.smallest.0 > gripper.open_width
            {
                let message = format!(
                    "no finger can close on {}: its narrowest piece is {} m across, wider than the gripper opens \
                     (gripper.open_width {} m)",
                    part.name,
                    number(narrowest.smallest.0),
                    number(gripper.open_width)
                );
                if narrowest.mesh {
                    c.warn(&narrowest.smallest.1, format!("{message}, by its bounding box"));
                } else {
                    c.error(&narrowest.smallest.1, message);
                }
            }
        }
        let slack = across.min(reach);
        place(c, path.key("initial").key("position"), "its initial pose", part.initial.translation.vector, slack);
        place(c, path.key("goal").key("position"), "its goal", part.goal.translation.vector, slack);

        if let Some(payload) = robot.payload
            && part.mass > payload
        {
            c.error(
                &path.key("mass"),
                format!(
                    "the cell is in kilograms; {} kg is more than the robot's payload {} kg (robot.payload)",
                    number(part.mass),
                    number(payload)
                ),
            );
        } else if part.mass < LIGHTEST {
            c.warn(
                &path.key("mass"),
                format!("{} kg is below a gram: the cell is in kilograms (a 1 g part is 0.001)", number(part.mass)),
            );
        }
    }
}
