//! Generated cells of growing size, for measuring how the twin's cost grows: the cell texts of `twinplan gen-cell`,
//! each with the precedences its geometry implies, which the tests hold the twin's map against.
//!
//! A pegboard is a plate in a fixed place, K round pegs on a grid of five columns, and a cover that rests on the
//! pegs. Physics gives its relations (pegs stand on the plate, the cover needs its pegs and closes the board), so
//! its map has K! complete sequences and about 2^K states: the growth the paper's 9-part benchmark hides. The
//! structured kind (`structured`) is made of small structures with real dependencies, each in its own tile of the
//! bench. The bridged kind (`bridged`) chains every part into one interaction group: a row of posts bridged by
//! beams that rest on neighbouring posts, stacks on the beams; the capped kind (`capped`) adds a cap on each inner
//! post over the two beams' ends, where the fingers placing the stacks come down. The housed kind (`housed`) is a
//! row of housings, each a roof on two walls closing over a stack between them, neighbours sharing a wall; the
//! grid kind (`grid`) is posts on a 2-D grid, beams along its lines and ties across from one line's beam to the
//! next's, stacks on the ties, so its one group is a grid rather than a chain. The precedences are said beside the
//! cell, never written into it: no cell holds a table of which part goes before which.

use std::fmt::Write as _;

use planner::SeededRng;
use serde::Serialize;

mod coupled;
#[cfg(test)]
mod equivalence;
mod grid;
mod housed;
#[cfg(test)]
mod optimum;
mod structured;

pub use coupled::{Coupled, MAX_COUPLED_PARTS, MIN_COUPLED_PARTS, default_rows};
pub use structured::{MAX_STRUCTURED_PARTS, structured};

/// The coupled cell of `kind` with `parts` parts in `rows` rows (each at least `MIN_COUPLED_PARTS`), chosen by
/// `seed`. Here, above the kinds' modules, since it chooses among them and they share `coupled`'s row layout.
pub fn coupled(kind: Coupled, parts: usize, rows: usize, seed: u64) -> Generated {
    let mut rng = SeededRng::from_seed(seed);
    let rows = rows.max(1);
    let sizes: Vec<usize> = (0..rows).map(|r| parts / rows + usize::from(r < parts % rows)).collect();
    let (rows_flag, rows_name) = if rows == default_rows(kind, parts) {
        (String::new(), String::new())
    } else {
        (format!(" --rows {rows}"), format!("-{rows}rows"))
    };
    let name = format!("{}-{parts}{rows_name}-{seed}", kind.name());
    let command = format!("gen-cell {} --parts {parts}{rows_flag} --seed {seed}", kind.name());
    match kind {
        Coupled::Bridged | Coupled::Capped => {
            let heights: Vec<Vec<usize>> = sizes.iter().map(|&n| coupled::stack_heights(kind, n, &mut rng)).collect();
            coupled::build(kind, &name, &command, &heights)
        }
        Coupled::Housed => housed::build(&name, &command, &sizes, &mut rng),
        Coupled::Grid => grid::build(&name, &command, &sizes, &mut rng),
    }
}

const SPACING: f64 = 0.07;
const COLUMNS: usize = 5;
const PEG_RADIUS: f64 = 0.015;
const PEG_HEIGHT: f64 = 0.06;
const PLATE_THICKNESS: f64 = 0.01;
const COVER_THICKNESS: f64 = 0.008;
const TRAVEL_Z: f64 = 0.25;

/// A generated cell's text, its groups of parts (no skill of one group can touch a part of another), and the
/// precedences its geometry implies: what its feasibility map must show, derived from how it was built.
#[derive(Debug, Clone)]
pub struct Generated {
    pub text: String,
    pub groups: Vec<Vec<String>>,
    pub precedences: Vec<Precedence>,
}

/// `before` must be in place before `after` can be, for the reason `why`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Precedence {
    pub before: String,
    pub after: String,
    pub why: Why,
}

/// Which physics makes a precedence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Why {
    /// `after` rests on `before`: without it, `after` falls or tips away from its goal.
    RestsOn,
    /// `after` closes over `before`: once it is in place, the gripper cannot reach under it.
    Covers,
    /// `before`'s gripper finger comes down where `after` stands: once `after` is in place, it is in the way.
    FingerTrap,
}

/// The cell text of a pegboard with `pegs` pegs.
pub fn pegboard(pegs: usize) -> String {
    let rows = pegs.div_ceil(COLUMNS);
    let columns = pegs.min(COLUMNS);
    let grid: Vec<(f64, f64)> = (0..pegs)
        .map(|i| {
            let (r, c) = (i / COLUMNS, i % COLUMNS);
            let in_row = if r + 1 == rows { pegs - r * COLUMNS } else { columns };
            let x = (c as f64 - (in_row as f64 - 1.0) / 2.0) * SPACING;
            let y = (r as f64 - (rows as f64 - 1.0) / 2.0) * SPACING;
            (x, y)
        })
        .collect();
    let front = -(rows as f64 - 1.0) / 2.0 * SPACING;
    let back = -front;
    let width = columns as f64 * SPACING + 0.06;
    // The plate reaches in front of the first row far enough to carry its handling boss.
    let plate_front = front - 0.075;
    let plate_back = back + 0.035;
    let depth = plate_back - plate_front;
    let plate_centre_y = (plate_front + plate_back) / 2.0;
    let boss_y = front - 0.05;
    let plate_initial_x = -(width + 0.12);
    let cover_initial_x = width + 0.12;
    let peg_top = PLATE_THICKNESS + PEG_HEIGHT;
    let name = format!("pegboard-{pegs}");

    let order: Vec<String> = std::iter::once("plate".to_string())
        .chain((0..pegs).map(|i| format!("peg_{i}")))
        .chain(std::iter::once("cover".to_string()))
        .collect();
    let mut s = header(&Header {
        comment: &format!(
            "A generated pegboard: a plate, {pegs} round pegs on a grid of {COLUMNS} columns, and a cover resting on \
             the pegs.\nWritten by `twinplan gen-cell pegboard --pegs {pegs}`; edit the generator, not this file."
        ),
        name: &name,
        description: &format!("pegboard with {pegs} pegs, for measuring how the twin's cost grows"),
        order: &order,
        model: "ur10e",
        base: [0.0, -0.6, 0.0],
        reach: 1.3,
        home: [0.0, -0.4, 0.4],
        bench: [2.0, 1.2],
    });
    let _ = write!(
        s,
        r##"
[[parts]]
name = "plate"
mass = 0.5
friction = 0.5
restitution = 0.0
colour = "#3b6ea5"
initial = {{ position = [{plate_initial_x:.4}, 0.0, 0.0] }}
goal = {{ position = [0.0, 0.0, 0.0] }}
shape = {{ type = "compound", children = [
  {{ shape = {{ type = "box", size = [{width:.4}, {depth:.4}, {PLATE_THICKNESS}] }}, pose = {{ position = [0.0, {plate_centre_y:.4}, {half_plate}] }} }},
  {{ shape = {{ type = "box", size = [0.02, 0.02, 0.02] }}, pose = {{ position = [0.0, {boss_y:.4}, {boss_z}] }} }},
] }}
"##,
        half_plate = PLATE_THICKNESS / 2.0,
        boss_z = PLATE_THICKNESS + 0.01,
    );
    for (i, (x, y)) in grid.iter().enumerate() {
        let _ = write!(
            s,
            r##"
[[parts]]
name = "peg_{i}"
mass = 0.05
friction = 0.5
restitution = 0.0
colour = "#e0a458"
symmetry_axis = "z"
initial = {{ position = [{x:.4}, {iy:.4}, 0.0] }}
goal = {{ position = [{x:.4}, {y:.4}, {PLATE_THICKNESS}] }}
shape = {{ type = "compound", children = [
  {{ shape = {{ type = "cylinder", radius = {PEG_RADIUS}, height = {PEG_HEIGHT} }}, pose = {{ position = [0.0, 0.0, {hh}] }} }},
] }}
"##,
            iy = y - 0.33,
            hh = PEG_HEIGHT / 2.0,
        );
    }
    let cover_width = width;
    let cover_depth = (rows as f64) * SPACING + 0.03;
    let _ = write!(
        s,
        r##"
[[parts]]
name = "cover"
mass = 0.3
friction = 0.5
restitution = 0.0
colour = "#3b6ea5"
initial = {{ position = [{cover_initial_x:.4}, 0.0, 0.0] }}
goal = {{ position = [0.0, 0.0, {peg_top}] }}
shape = {{ type = "compound", children = [
  {{ shape = {{ type = "box", size = [{cover_width:.4}, {cover_depth:.4}, {COVER_THICKNESS}] }}, pose = {{ position = [0.0, 0.0, {hc}] }} }},
  {{ shape = {{ type = "box", size = [0.02, 0.02, 0.02] }}, pose = {{ position = [0.0, 0.0, {kc}] }} }},
] }}
"##,
        hc = COVER_THICKNESS / 2.0,
        kc = COVER_THICKNESS + 0.01,
    );
    // Skills: (part, grasp point at the initial pose, grasp point at the goal, grasp height, fingers along x?).
    let mut skills =
        vec![("plate".to_string(), (plate_initial_x, boss_y), (0.0, boss_y), PLATE_THICKNESS + 0.002, 0.0, true)];
    for (i, (x, y)) in grid.iter().enumerate() {
        skills.push((format!("peg_{i}"), (*x, y - 0.33), (*x, *y), 0.04, PLATE_THICKNESS, true));
    }
    skills.push(("cover".to_string(), (cover_initial_x, 0.0), (0.0, 0.0), COVER_THICKNESS + 0.002, peg_top, false));
    for (part, from, to, grasp_z, goal_z, along_x) in skills {
        skill(&mut s, &Move { part: &part, from, to, grasp_z, goal_z, yaw: if along_x { 90.0 } else { 180.0 } });
    }
    s
}

/// The pegboard with its groups (one: the cover touches every peg) and the precedences its geometry implies.
pub fn pegboard_cell(pegs: usize) -> Generated {
    let pegs_named = (0..pegs).map(|i| format!("peg_{i}"));
    let mut precedences: Vec<Precedence> =
        pegs_named.clone().map(|peg| Precedence { before: "plate".into(), after: peg, why: Why::RestsOn }).collect();
    precedences.extend(pegs_named.clone().map(|peg| Precedence {
        before: peg,
        after: "cover".into(),
        why: Why::Covers,
    }));
    let group = std::iter::once("plate".to_string()).chain(pegs_named).chain(std::iter::once("cover".into())).collect();
    Generated { text: pegboard(pegs), groups: vec![group], precedences }
}

/// What a generated cell says before its fixtures' parts: the file's comment, its name and order, tolerances,
/// simulation, robot and gripper, and a bench whose top is z = 0.
struct Header<'a> {
    /// Lines without their `# `.
    comment: &'a str,
    name: &'a str,
    description: &'a str,
    order: &'a [String],
    model: &'a str,
    base: [f64; 3],
    reach: f64,
    home: [f64; 3],
    /// The bench's size along x and y, centred on the origin.
    bench: [f64; 2],
}

fn header(h: &Header<'_>) -> String {
    let mut s = String::new();
    for line in h.comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    let order = h.order.iter().map(|p| format!("\"{p}\"")).collect::<Vec<_>>().join(", ");
    let [bx, by, bz] = h.base;
    let [hx, hy, hz] = h.home;
    let [width, depth] = h.bench;
    let _ = write!(
        s,
        r##"format = 1
name = "{name}"
description = "{description}"
demonstrated_order = [{order}]

[tolerances]
goal_position = 0.001
goal_angle_deg = 1.0
penetration = 0.0005
rest_speed = 0.005
rest_angular_speed_deg = 3.0

{rig}[robot]
model = "{model}"
base = {{ position = [{bx:?}, {by:?}, {bz:?}] }}
reach = {reach:?}
max_tool_speed = 1.0
max_tool_acceleration = 4.0
transit_speed = 0.5
transit_acceleration = 1.5
home = {{ position = [{hx:?}, {hy:?}, {hz:?}], rpy_deg = [180.0, 0.0, 0.0] }}

{gripper}
[[fixtures]]
name = "bench"
friction = 0.6
restitution = 0.0
colour = "#9c8b73"
pose = {{ position = [0.0, 0.0, -0.02] }}
shape = {{ type = "box", size = [{width:?}, {depth:?}, 0.04] }}
"##,
        name = h.name,
        description = h.description,
        model = h.model,
        reach = h.reach,
        rig = ipc_types::cell::builtin::STANDARD_SIMULATION_TOML,
        gripper = ipc_types::cell::builtin::STANDARD_GRIPPER_TOML,
    );
    s
}

/// One demonstrated pick and place: from a part lying on the bench at `from` to its goal at `to`, `goal_z` high,
/// gripped with the tool point `grasp_z` above the part's base, the tool turned `yaw` degrees about the vertical
/// (90: the fingers close along x; 0 or 180: along y).
struct Move<'a> {
    part: &'a str,
    from: (f64, f64),
    to: (f64, f64),
    grasp_z: f64,
    goal_z: f64,
    yaw: f64,
}

/// The `[[skills]]` block of `m`: approach, descend, grasp, lift, above the goal, descend, release, retreat.
fn skill(s: &mut String, m: &Move<'_>) {
    let Move { part, from, to, grasp_z, goal_z, yaw } = *m;
    let release_z = goal_z + grasp_z;
    let _ = write!(s, "\n[[skills]]\npart = \"{part}\"\nwaypoints = [\n");
    let waypoints = [
        ("approach", from, TRAVEL_Z, "open", None),
        ("descend", from, grasp_z + 0.03, "keep", Some((0.25, 1.2))),
        ("grasp", from, grasp_z, "close", Some((0.05, 0.5))),
        ("lift", from, TRAVEL_Z, "keep", Some((0.25, 1.2))),
        ("above goal", to, TRAVEL_Z, "keep", Some((0.5, 1.5))),
        ("descend to goal", to, release_z + 0.03, "keep", Some((0.25, 1.2))),
        ("release", to, release_z, "open", Some((0.05, 0.5))),
        ("retreat", to, TRAVEL_Z, "keep", Some((0.25, 1.2))),
    ];
    for (label, (x, y), z, gripper, motion) in waypoints {
        let motion = motion.map_or(String::new(), |(v, a)| format!(", speed = {v}, acceleration = {a}"));
        let _ = writeln!(
            s,
            "  {{ label = \"{label}\", position = [{x:.4}, {y:.4}, {z:.4}], rpy_deg = [180.0, 0.0, {yaw:.1}], \
             gripper = \"{gripper}\"{motion} }},"
        );
    }
    s.push_str("]\n");
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn every_size_generates_a_valid_cell() {
        for pegs in [1, 2, 5, 6, 10, 20] {
            let text = pegboard(pegs);
            let loaded = ipc_types::cell::parse(&text, Path::new("gen.toml"), &ipc_types::cell::Embedded(&[]))
                .unwrap_or_else(|e| panic!("{pegs} pegs:\n{e}"));
            assert_eq!(loaded.cell.part_count(), pegs + 2);
            assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
        }
    }
}
