//! `twinplan gen-cell structured --parts N --seed S`: large cells whose order comes from real dependencies.
//!
//! The cell is a bench of tiles, one structure per tile, each with its kit (the parts lying on the bench where
//! the gripper picks them) in front of where it is built. The seed chooses the structures and the order of the
//! tiles; the same seed writes the same text, byte for byte. Nothing in the cell is a precedence table: each
//! relation below comes from a feature of the geometry, and the twin finds it by simulating.
//!
//! | structure | parts | expected precedence, and the physics behind it |
//! | --- | --- | --- |
//! | stack of 2 to 4 blocks | `stack_G_block_K` | block k after block k−1: it rests on it, and falls 30 mm without it |
//! | pin with a cap | `pin_G`, `cap_G` | the cap after its pin: its ring slides over the pin onto the shoulder, and falls to the bench without it |
//! | beam on two posts | `beam_G_post_0`, `_1`, `beam_G` | the beam after both posts: on one it tips, on none it falls |
//! | disc on three pegs | `disc_G_peg_0` to `_2`, `disc_G` | the disc after its three pegs: its centre of mass lies inside their triangle, 15 mm from the line through any two |
//! | finger trap of two or three | `trap_G_trapped`, `trap_G_neighbour_I` | the trapped block before each neighbour: its fingers close along the row and come down in the 4 mm gap, where a placed neighbour stands |
//! | lone block (to make up the count) | `block_G` | none |
//!
//! Those are all: any order that keeps them is a complete sequence, so the number of complete sequences is the
//! number of linear extensions of these precedences, and a state lies on a complete path exactly when it is closed
//! under them. A finger trap also makes dead ends (a neighbour placed first). Tiles are apart by more than the
//! gripper's footprint with a wide margin, and every move between tiles happens 25 cm up, above the tallest
//! structure, so no skill of one structure can touch a part of another: each structure is an independent group.

use std::fmt::Write as _;

use planner::SeededRng;

use super::{Generated, Header, Move, Precedence, Why, header, skill};

/// The most parts a structured cell has: the bench, the kits and the reach are laid out for this many.
pub const MAX_STRUCTURED_PARTS: usize = 48;

pub(super) const BLOCK: f64 = 0.04;
pub(super) const BLOCK_HEIGHT: f64 = 0.03;
/// The tool point at the middle of a block: the fingertips reach no lower, so they never touch the block below.
pub(super) const BLOCK_GRASP: f64 = 0.015;
const POST: f64 = 0.03;
const POST_HEIGHT: f64 = 0.06;
const POST_GRASP: f64 = 0.04;
const BEAM_LENGTH: f64 = 0.14;
const BEAM_WIDTH: f64 = 0.03;
const BEAM_THICKNESS: f64 = 0.01;
const BEAM_GRASP: f64 = 0.002;
/// The posts stand this far either side of the beam's centre: one post alone leaves the centre 35 mm past its edge.
const BEAM_POST_OFFSET: f64 = 0.05;
const SHOULDER_RADIUS: f64 = 0.012;
const SHOULDER_HEIGHT: f64 = 0.03;
const PIN_RADIUS: f64 = 0.006;
const PIN_HEIGHT: f64 = 0.025;
const PIN_GRASP: f64 = 0.015;
const RING: f64 = 0.03;
/// 0.4 mm of play around the pin.
const RING_HOLE: f64 = 0.0128;
const RING_HEIGHT: f64 = 0.01;
const RING_GRASP: f64 = 0.005;
const PEG_RADIUS: f64 = 0.015;
/// The pegs under a disc stand on a circle of this radius: the line through two of them is 30 mm from the centre,
/// 15 mm past their edges, so the disc tips on any two.
const DISC_PEG_CIRCLE: f64 = 0.06;
const DISC_RADIUS: f64 = 0.085;
const DISC_THICKNESS: f64 = 0.008;
const DISC_GRASP: f64 = 0.01;
const BOSS: f64 = 0.02;
/// Less than a finger's thickness (8 mm): a finger that comes down in the gap lands on the neighbour.
const TRAP_GAP: f64 = 0.004;
/// Clear distance between neighbouring parts of a kit: the open gripper reaches 45 mm from its axis.
pub(super) const KIT_CLEARANCE: f64 = 0.07;
/// Clear distance between a kit and the structure built behind it.
pub(super) const KIT_SEPARATION: f64 = 0.1;
/// How far the gripper reaches beyond a part it handles (its palm is 90 mm long): a tile's parts plus this is
/// everything a skill of the tile can touch below the travel height.
pub(super) const GRIPPER_FOOTPRINT: f64 = 0.05;
/// Clear distance between the reaches of two tiles.
pub(super) const TILE_GAP: f64 = 0.1;

/// One kind of structure, with what the seed chose for it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    /// A stack of this many blocks.
    Stack(usize),
    PinCap,
    Beam,
    Disc,
    /// A trapped block with one neighbour, on its right (or left, mirrored).
    TrapPair {
        mirrored: bool,
    },
    /// A trapped block between two neighbours.
    TrapTriple,
    Block,
}

impl Kind {
    fn parts(self) -> usize {
        match self {
            Kind::Stack(height) => height,
            Kind::PinCap | Kind::TrapPair { .. } => 2,
            Kind::Beam | Kind::TrapTriple => 3,
            Kind::Disc => 4,
            Kind::Block => 1,
        }
    }
}

/// One part of a structure, relative to the centre of where the structure is built.
pub(super) struct Piece {
    pub(super) name: String,
    pub(super) mass: f64,
    pub(super) colour: &'static str,
    pub(super) round: bool,
    /// Shapes (cell-file syntax) and their offsets from the part frame, which is at the part's base.
    pub(super) children: Vec<(String, [f64; 3])>,
    pub(super) goal: [f64; 3],
    /// Half the part's extent along x and y.
    pub(super) half: [f64; 2],
    pub(super) grasp: f64,
    pub(super) yaw: f64,
}

struct Structure {
    pieces: Vec<Piece>,
    /// (before, after, why) as indices into `pieces`.
    precedences: Vec<(usize, usize, Why)>,
}

pub(super) fn cuboid(size: [f64; 3]) -> String {
    format!("{{ type = \"box\", size = [{:.4}, {:.4}, {:.4}] }}", size[0], size[1], size[2])
}

fn cylinder(radius: f64, height: f64) -> String {
    format!("{{ type = \"cylinder\", radius = {radius:.4}, height = {height:.4} }}")
}

pub(super) fn block(name: String, x: f64, z: f64, yaw: f64) -> Piece {
    Piece {
        name,
        mass: 0.05,
        colour: "#e0a458",
        round: false,
        children: vec![(cuboid([BLOCK, BLOCK, BLOCK_HEIGHT]), [0.0, 0.0, BLOCK_HEIGHT / 2.0])],
        goal: [x, 0.0, z],
        half: [BLOCK / 2.0; 2],
        grasp: BLOCK_GRASP,
        yaw,
    }
}

fn structure(kind: Kind, g: usize) -> Structure {
    match kind {
        Kind::Stack(height) => Structure {
            pieces: (0..height)
                .map(|k| block(format!("stack_{g}_block_{k}"), 0.0, k as f64 * BLOCK_HEIGHT, 90.0))
                .collect(),
            precedences: (1..height).map(|k| (k - 1, k, Why::RestsOn)).collect(),
        },
        Kind::Block => Structure { pieces: vec![block(format!("block_{g}"), 0.0, 0.0, 90.0)], precedences: vec![] },
        Kind::PinCap => {
            let pin = Piece {
                name: format!("pin_{g}"),
                mass: 0.04,
                colour: "#8d99ae",
                round: true,
                children: vec![
                    (cylinder(SHOULDER_RADIUS, SHOULDER_HEIGHT), [0.0, 0.0, SHOULDER_HEIGHT / 2.0]),
                    (cylinder(PIN_RADIUS, PIN_HEIGHT), [0.0, 0.0, SHOULDER_HEIGHT + PIN_HEIGHT / 2.0]),
                ],
                goal: [0.0; 3],
                half: [SHOULDER_RADIUS; 2],
                grasp: PIN_GRASP,
                yaw: 0.0,
            };
            // A square ring: two walls along y (where the fingers close, along x) and two short ones between them.
            let wall = (RING - RING_HOLE) / 2.0;
            let offset = (RING_HOLE + wall) / 2.0;
            let z = RING_HEIGHT / 2.0;
            let cap = Piece {
                name: format!("cap_{g}"),
                mass: 0.02,
                colour: "#2a9d8f",
                round: false,
                children: vec![
                    (cuboid([wall, RING, RING_HEIGHT]), [-offset, 0.0, z]),
                    (cuboid([wall, RING, RING_HEIGHT]), [offset, 0.0, z]),
                    (cuboid([RING_HOLE, wall, RING_HEIGHT]), [0.0, -offset, z]),
                    (cuboid([RING_HOLE, wall, RING_HEIGHT]), [0.0, offset, z]),
                ],
                goal: [0.0, 0.0, SHOULDER_HEIGHT],
                half: [RING / 2.0; 2],
                grasp: RING_GRASP,
                yaw: 90.0,
            };
            Structure { pieces: vec![pin, cap], precedences: vec![(0, 1, Why::RestsOn)] }
        }
        Kind::Beam => {
            let post = |i: usize, x: f64| Piece {
                name: format!("beam_{g}_post_{i}"),
                mass: 0.05,
                colour: "#c8553d",
                round: false,
                children: vec![(cuboid([POST, POST, POST_HEIGHT]), [0.0, 0.0, POST_HEIGHT / 2.0])],
                goal: [x, 0.0, 0.0],
                half: [POST / 2.0; 2],
                grasp: POST_GRASP,
                yaw: 0.0,
            };
            let beam = Piece {
                name: format!("beam_{g}"),
                mass: 0.05,
                colour: "#3b6ea5",
                round: false,
                children: vec![(cuboid([BEAM_LENGTH, BEAM_WIDTH, BEAM_THICKNESS]), [0.0, 0.0, BEAM_THICKNESS / 2.0])],
                goal: [0.0, 0.0, POST_HEIGHT],
                half: [BEAM_LENGTH / 2.0, BEAM_WIDTH / 2.0],
                grasp: BEAM_GRASP,
                yaw: 0.0,
            };
            Structure {
                pieces: vec![post(0, -BEAM_POST_OFFSET), post(1, BEAM_POST_OFFSET), beam],
                precedences: vec![(0, 2, Why::RestsOn), (1, 2, Why::RestsOn)],
            }
        }
        Kind::Disc => {
            let mut pieces: Vec<Piece> = (0..3)
                .map(|i| {
                    let angle = (90.0 + 120.0 * i as f64).to_radians();
                    Piece {
                        name: format!("disc_{g}_peg_{i}"),
                        mass: 0.04,
                        colour: "#c8553d",
                        round: true,
                        children: vec![(cylinder(PEG_RADIUS, POST_HEIGHT), [0.0, 0.0, POST_HEIGHT / 2.0])],
                        goal: [DISC_PEG_CIRCLE * angle.cos(), DISC_PEG_CIRCLE * angle.sin(), 0.0],
                        half: [PEG_RADIUS; 2],
                        grasp: POST_GRASP,
                        yaw: 0.0,
                    }
                })
                .collect();
            pieces.push(Piece {
                name: format!("disc_{g}"),
                mass: 0.12,
                colour: "#3b6ea5",
                round: false,
                children: vec![
                    (cylinder(DISC_RADIUS, DISC_THICKNESS), [0.0, 0.0, DISC_THICKNESS / 2.0]),
                    (cuboid([BOSS; 3]), [0.0, 0.0, DISC_THICKNESS + BOSS / 2.0]),
                ],
                goal: [0.0, 0.0, POST_HEIGHT],
                half: [DISC_RADIUS; 2],
                grasp: DISC_GRASP,
                yaw: 0.0,
            });
            Structure { pieces, precedences: (0..3).map(|i| (i, 3, Why::RestsOn)).collect() }
        }
        Kind::TrapPair { mirrored } => {
            let side = if mirrored { -1.0 } else { 1.0 };
            let pitch = (BLOCK + TRAP_GAP) / 2.0;
            Structure {
                pieces: vec![
                    // The trapped block is gripped across the row (fingers along x), its neighbour along the row.
                    block(format!("trap_{g}_trapped"), -side * pitch, 0.0, 90.0),
                    block(format!("trap_{g}_neighbour_0"), side * pitch, 0.0, 0.0),
                ],
                precedences: vec![(0, 1, Why::FingerTrap)],
            }
        }
        Kind::TrapTriple => {
            let pitch = BLOCK + TRAP_GAP;
            Structure {
                pieces: vec![
                    block(format!("trap_{g}_trapped"), 0.0, 0.0, 90.0),
                    block(format!("trap_{g}_neighbour_0"), -pitch, 0.0, 0.0),
                    block(format!("trap_{g}_neighbour_1"), pitch, 0.0, 0.0),
                ],
                precedences: vec![(0, 1, Why::FingerTrap), (0, 2, Why::FingerTrap)],
            }
        }
    }
}

/// The structures the seed chooses for `parts` parts, in the order of their tiles.
pub(crate) fn choose(parts: usize, rng: &mut SeededRng) -> Vec<Kind> {
    let mut kinds = Vec::new();
    let mut left = parts;
    while left > 0 {
        let fitting: Vec<Kind> = [
            Kind::Stack(2),
            Kind::PinCap,
            Kind::Beam,
            Kind::Disc,
            Kind::TrapPair { mirrored: false },
            Kind::TrapTriple,
        ]
        .into_iter()
        .filter(|k| k.parts() <= left)
        .collect();
        let kind = match rng.choose(&fitting) {
            Some(Kind::Stack(_)) => Kind::Stack(2 + rng.below(left.min(4) - 1)),
            Some(Kind::TrapPair { .. }) => Kind::TrapPair { mirrored: rng.chance(0.5) },
            Some(kind) => kind,
            // Only one part is left: nothing with a relation fits.
            None => Kind::Block,
        };
        left -= kind.parts();
        kinds.push(kind);
    }
    // The placement of the tiles: a shuffle, so that neighbouring tiles hold any pair of structures.
    for i in (1..kinds.len()).rev() {
        kinds.swap(i, rng.below(i + 1));
    }
    kinds
}

/// The structured cell of `parts` parts chosen by `seed`.
pub fn structured(parts: usize, seed: u64) -> Generated {
    let kinds = choose(parts, &mut SeededRng::from_seed(seed));
    build(&format!("structured-{parts}-{seed}"), &format!("gen-cell structured --parts {parts} --seed {seed}"), &kinds)
}

/// Millimetres are the grid of the layout: positions print exactly, and parts of one structure line up.
pub(super) fn millimetres(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// A part where it lies in its kit and where it goes, in world coordinates.
pub(super) struct Placed<'s> {
    pub(super) piece: &'s Piece,
    pub(super) initial: [f64; 2],
    pub(super) goal: [f64; 3],
}

/// The cell of `kinds`, one tile each, in rows; `command` is how it was asked for.
pub(crate) fn build(name: &str, command: &str, kinds: &[Kind]) -> Generated {
    let structures: Vec<Structure> = kinds.iter().enumerate().map(|(g, &k)| structure(k, g)).collect();
    let columns = (structures.len() as f64).sqrt().ceil().max(1.0) as usize;
    let mut placed: Vec<Vec<Placed<'_>>> = Vec::new();
    let (mut row_top, mut cursor, mut row_depth) = (0.0_f64, 0.0_f64, 0.0_f64);
    for (t, st) in structures.iter().enumerate() {
        if t > 0 && t % columns == 0 {
            row_top -= row_depth + TILE_GAP;
            cursor = 0.0;
            row_depth = 0.0;
        }
        let goal_half = |axis: usize| st.pieces.iter().map(|p| p.goal[axis].abs() + p.half[axis]).fold(0.0, f64::max);
        let (hx, hy) = (goal_half(0), goal_half(1));
        let kit_width: f64 =
            st.pieces.iter().map(|p| 2.0 * p.half[0]).sum::<f64>() + KIT_CLEARANCE * (st.pieces.len() - 1) as f64;
        let kit_hy = st.pieces.iter().map(|p| p.half[1]).fold(0.0, f64::max);
        let kit_y = -(hy + KIT_SEPARATION + kit_hy);
        let half_width = hx.max(kit_width / 2.0) + GRIPPER_FOOTPRINT;
        let top = hy + GRIPPER_FOOTPRINT;
        let depth = top - (kit_y - kit_hy - GRIPPER_FOOTPRINT);
        let origin = [millimetres(cursor + half_width), millimetres(row_top - top)];
        cursor += 2.0 * half_width + TILE_GAP;
        row_depth = row_depth.max(depth);
        let mut kit_x = -kit_width / 2.0;
        let mut tile = Vec::new();
        for piece in &st.pieces {
            let x = millimetres(kit_x + piece.half[0]);
            kit_x += 2.0 * piece.half[0] + KIT_CLEARANCE;
            tile.push(Placed {
                piece,
                initial: [origin[0] + x, origin[1] + millimetres(kit_y)],
                goal: [origin[0] + piece.goal[0], origin[1] + piece.goal[1], piece.goal[2]],
            });
        }
        placed.push(tile);
    }
    // Centre the bench on the origin, where the robot stands.
    let (mut low, mut high) = ([f64::MAX; 2], [f64::MIN; 2]);
    for point in points(&placed) {
        for axis in 0..2 {
            low[axis] = low[axis].min(point[axis]);
            high[axis] = high[axis].max(point[axis]);
        }
    }
    let centre = [millimetres((low[0] + high[0]) / 2.0), millimetres((low[1] + high[1]) / 2.0)];
    for p in placed.iter_mut().flatten() {
        for (axis, shift) in centre.iter().enumerate() {
            p.initial[axis] -= shift;
            p.goal[axis] -= shift;
        }
    }
    // A gantry over the bench: its reach is a sphere about the bench's centre, large enough for every waypoint.
    let farthest =
        points(&placed).map(|[x, y]| (x * x + y * y + super::TRAVEL_Z * super::TRAVEL_Z).sqrt()).fold(0.0, f64::max);
    let reach = ((farthest + 0.1) * 10.0).ceil() / 10.0;
    let bench = [((high[0] - low[0] + 0.4) * 10.0).ceil() / 10.0, ((high[1] - low[1] + 0.4) * 10.0).ceil() / 10.0];
    let order: Vec<String> = placed.iter().flatten().map(|p| p.piece.name.clone()).collect();
    let mut s = header(&Header {
        comment: &format!(
            "A generated structured cell: {parts} parts in {groups} independent structures (stacks, pins with caps, \
             covers on posts, finger traps), each built behind its kit.\nWritten by `twinplan {command}`; edit the \
             generator, not this file. The precedences its geometry implies are in the generator's documentation.",
            parts = order.len(),
            groups = structures.len(),
        ),
        name,
        description: &format!("{} parts in independent structures with real dependencies", order.len()),
        order: &order,
        model: "gantry",
        base: [0.0, 0.0, 0.0],
        reach,
        home: [0.0, 0.0, 0.4],
        bench,
    });
    for p in placed.iter().flatten() {
        part(&mut s, p);
    }
    for p in placed.iter().flatten() {
        let piece = p.piece;
        let from = (p.initial[0], p.initial[1]);
        let to = (p.goal[0], p.goal[1]);
        skill(&mut s, &Move { part: &piece.name, from, to, grasp_z: piece.grasp, goal_z: p.goal[2], yaw: piece.yaw });
    }
    let groups = structures.iter().map(|st| st.pieces.iter().map(|p| p.name.clone()).collect()).collect();
    let precedences = structures
        .iter()
        .flat_map(|st| {
            st.precedences.iter().map(|&(before, after, why)| Precedence {
                before: st.pieces[before].name.clone(),
                after: st.pieces[after].name.clone(),
                why,
            })
        })
        .collect();
    Generated { text: s, groups, precedences }
}

/// Where the parts lie and where they go, seen from above.
fn points<'a>(placed: &'a [Vec<Placed<'_>>]) -> impl Iterator<Item = [f64; 2]> + 'a {
    placed.iter().flatten().flat_map(|p| [p.initial, [p.goal[0], p.goal[1]]])
}

pub(super) fn part(s: &mut String, p: &Placed<'_>) {
    let piece = p.piece;
    let [ix, iy] = p.initial;
    let [gx, gy, gz] = p.goal;
    let _ = write!(
        s,
        "\n[[parts]]\nname = \"{name}\"\nmass = {mass}\nfriction = 0.5\nrestitution = 0.0\ncolour = \"{colour}\"\n",
        name = piece.name,
        mass = piece.mass,
        colour = piece.colour,
    );
    if piece.round {
        s.push_str("symmetry_axis = \"z\"\n");
    }
    let _ = write!(
        s,
        "initial = {{ position = [{ix:.4}, {iy:.4}, 0.0] }}\ngoal = {{ position = [{gx:.4}, {gy:.4}, {gz:.4}] }}\n\
         shape = {{ type = \"compound\", children = [\n"
    );
    for (shape, [x, y, z]) in &piece.children {
        let _ = writeln!(s, "  {{ shape = {shape}, pose = {{ position = [{x:.4}, {y:.4}, {z:.4}] }} }},");
    }
    s.push_str("] }\n");
}

#[cfg(test)]
pub(super) mod tests {
    use std::collections::{BTreeSet, HashMap};
    use std::path::Path;

    use ipc_types::cell::{Cell, Embedded};
    use ipc_types::{AssemblyState, Outcome, PartId};
    use twin_sim::Twin;

    use super::*;

    pub(in super::super) fn load(generated: &Generated) -> Cell {
        match ipc_types::cell::parse(&generated.text, Path::new("structured.toml"), &Embedded(&[])) {
            Ok(loaded) => {
                assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
                loaded.cell
            }
            Err(e) => panic!("the generated cell is not valid:\n{e}\n{}", generated.text),
        }
    }

    pub(in super::super) fn id(cell: &Cell, name: &str) -> PartId {
        cell.part_id(name).unwrap_or_else(|| panic!("no part {name}"))
    }

    /// For each part, the mask of the parts the precedences put before it.
    pub(in super::super) fn before_masks(cell: &Cell, precedences: &[Precedence]) -> Vec<u128> {
        let mut masks = vec![0u128; cell.part_count()];
        for p in precedences {
            masks[id(cell, &p.after).index()] |= 1 << id(cell, &p.before).index();
        }
        masks
    }

    /// Every state closed under the precedences (each part in it has what must precede it).
    pub(in super::super) fn closed_states(masks: &[u128]) -> BTreeSet<u128> {
        (0..1u128 << masks.len())
            .filter(|&s| (0..masks.len()).all(|i| s & (1 << i) == 0 || masks[i] & !s == 0))
            .collect()
    }

    /// The orders of all parts that keep the precedences, counted over the closed states.
    pub(in super::super) fn linear_extensions(masks: &[u128]) -> u128 {
        let full = (1u128 << masks.len()) - 1;
        let mut count: HashMap<u128, u128> = HashMap::from([(0, 1)]);
        let mut states: Vec<u128> = closed_states(masks).into_iter().collect();
        states.sort_by_key(|s| s.count_ones());
        for s in states {
            let Some(&n) = count.get(&s) else { continue };
            for (i, &mask) in masks.iter().enumerate() {
                if s & (1 << i) == 0 && mask & !s == 0 {
                    *count.entry(s | 1 << i).or_insert(0) += n;
                }
            }
        }
        count.get(&full).copied().unwrap_or(0)
    }

    /// The twin's whole map of `generated` against its expected precedences: the states on a complete path are
    /// exactly the closed ones, the complete sequences are the linear extensions, and each precedence is seen in
    /// the map as the physics that makes it (a support's absence fails the part on it, a placed neighbour fails
    /// the trapped part's release with a finger on it).
    pub(in super::super) fn check_map(generated: &Generated) {
        let cell = load(generated);
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let map = twin_sim::explore(&twin, 2, &|_, _| {});
        let masks = before_masks(&cell, &generated.precedences);
        let on_path: BTreeSet<u128> = map.completions().into_iter().filter(|(_, n)| *n > 0).map(|(s, _)| s.0).collect();
        let closed = closed_states(&masks);
        let name = |s: u128| AssemblyState(s).parts().map(|p| cell.part(p).name.clone()).collect::<Vec<_>>();
        let unexpected: Vec<Vec<String>> = on_path.difference(&closed).map(|&s| name(s)).take(3).collect();
        assert!(
            unexpected.is_empty(),
            "{}: states on a complete path that break a precedence: {unexpected:?}",
            cell.name
        );
        let missing: Vec<Vec<String>> = closed.difference(&on_path).map(|&s| name(s)).take(3).collect();
        assert!(
            missing.is_empty(),
            "{}: states the precedences allow that no complete path has: {missing:?}",
            cell.name
        );
        assert_eq!(map.summary().complete_sequences, linear_extensions(&masks), "{}", cell.name);

        let reachable: BTreeSet<u128> = map.successes().keys().map(|s| s.0).collect();
        let outcome = |s: u128, part: PartId| twin.evaluate_skill(AssemblyState(s), part);
        for p in &generated.precedences {
            let (before, after) = (id(&cell, &p.before), id(&cell, &p.after));
            let (b, a) = (1u128 << before.index(), 1u128 << after.index());
            // Some reachable state without the support fails the part on it and succeeds once it is added.
            let supported = || {
                reachable.iter().any(|&s| {
                    s & (a | b) == 0
                        && reachable.contains(&(s | b))
                        && outcome(s, after).outcome == Outcome::PostconditionFailed
                        && outcome(s | b, after).outcome.is_success()
                })
            };
            // Some reachable state with `after` in place fails `before` on it (the gripper hits it), and succeeds
            // without it.
            let blocked = || {
                reachable.iter().any(|&s| {
                    s & a != 0 && s & b == 0 && reachable.contains(&(s & !a)) && {
                        let hit = outcome(s, before);
                        hit.outcome == Outcome::Collision
                            && hit.evidence.pair.as_ref().is_some_and(|pair| pair[1] == p.after)
                            && outcome(s & !a, before).outcome.is_success()
                    }
                })
            };
            let seen = match p.why {
                Why::RestsOn => supported(),
                Why::FingerTrap => blocked(),
                // A cover may also need what it covers: then no state has it in place without it.
                Why::Covers => blocked() || supported(),
            };
            assert!(
                seen,
                "{}: the map does not show that {} goes before {} ({:?})",
                cell.name, p.before, p.after, p.why
            );
        }
    }

    #[test]
    fn the_same_seed_writes_the_same_text_and_another_seed_another_cell() {
        assert_eq!(structured(24, 7).text, structured(24, 7).text);
        assert_ne!(choose(24, &mut SeededRng::from_seed(7)), choose(24, &mut SeededRng::from_seed(8)));
    }

    #[test]
    fn every_size_is_a_valid_cell_of_separate_groups() {
        for parts in 1..=MAX_STRUCTURED_PARTS {
            for seed in [0, 1] {
                let generated = structured(parts, seed);
                let cell = load(&generated);
                assert_eq!(cell.part_count(), parts);
                let grouped: Vec<&String> = generated.groups.iter().flatten().collect();
                let names: Vec<&String> = cell.parts.iter().map(|p| &p.name).collect();
                assert_eq!(grouped, names, "the groups hold every part once, in the cell's order");
                let group_of: HashMap<&str, usize> = generated
                    .groups
                    .iter()
                    .enumerate()
                    .flat_map(|(g, members)| members.iter().map(move |m| (m.as_str(), g)))
                    .collect();
                for p in &generated.precedences {
                    assert_eq!(group_of[p.before.as_str()], group_of[p.after.as_str()], "{p:?}");
                }
                // Where a part lies and where it goes, against every part of another group: apart by the two
                // grippers' reaches and the gap between tiles, so that no skill of one group touches another.
                let places: Vec<(usize, [f64; 2])> = cell
                    .parts
                    .iter()
                    .flat_map(|p| {
                        let g = group_of[p.name.as_str()];
                        [p.initial, p.goal].map(|pose| (g, [pose.translation.x, pose.translation.y]))
                    })
                    .collect();
                for (i, (g, a)) in places.iter().enumerate() {
                    for (h, b) in &places[i + 1..] {
                        let distance = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                        assert!(
                            g == h || distance >= TILE_GAP + 2.0 * GRIPPER_FOOTPRINT,
                            "{}: groups {g} and {h} are {distance:.3} m apart",
                            cell.name
                        );
                    }
                }
                moves_fit_in_a_segment(&cell);
            }
        }
    }

    /// Every move between two skills (from any skill's first or last waypoint to any other's) is within the
    /// cell's time limit for one segment.
    pub(in super::super) fn moves_fit_in_a_segment(cell: &Cell) {
        let ends: Vec<_> =
            cell.skills.iter().flat_map(|k| [k.waypoints.first(), k.waypoints.last()]).flatten().collect();
        let longest = ends
            .iter()
            .flat_map(|a| ends.iter().map(move |b| (a.pose.translation.vector - b.pose.translation.vector).norm()))
            .fold(0.0, f64::max);
        let robot = &cell.robot;
        let profile = ipc_types::trajectory::Trapezoid::new(longest, robot.transit_speed, robot.transit_acceleration);
        assert!(profile.duration() < cell.limits.segment_time, "{}: {longest:.2} m", cell.name);
    }

    /// The groups the twin's interaction sets find are the generator's structures, and the key map's exact count
    /// of complete sequences is the composition of theirs: the multinomial of the group sizes times the orders of
    /// each group that keep its precedences.
    #[test]
    fn the_key_map_of_a_24_part_cell_finds_its_structures_and_counts_its_sequences() {
        let generated = structured(24, 0);
        let cell = load(&generated);
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let map = twin_sim::explore_by_keys(&twin, 2, &twin_sim::key_map::Limits::default(), &|_, _| {});
        let mask = |names: &[String]| names.iter().fold(0u128, |m, n| m | 1 << id(&cell, n).index());
        let found: BTreeSet<u128> = map.groups.iter().map(|g| g.parts.0).collect();
        let built: BTreeSet<u128> = generated.groups.iter().map(|g| mask(g)).collect();
        assert_eq!(found, built, "the twin's groups are the structures");

        let masks = before_masks(&cell, &generated.precedences);
        let mut expected: u128 = 1;
        let mut placed = 0u128;
        for group in &generated.groups {
            // Orders within the group, renumbered to its own parts.
            let ids: Vec<usize> = group.iter().map(|n| id(&cell, n).index()).collect();
            let local: Vec<u128> = ids
                .iter()
                .map(|&i| {
                    ids.iter().enumerate().filter(|(_, j)| masks[i] & 1 << **j != 0).fold(0, |m, (k, _)| m | 1 << k)
                })
                .collect();
            // Interleavings: choose the group's places among all parts placed so far.
            for k in 1..=ids.len() as u128 {
                placed += 1;
                expected = expected * placed / k;
            }
            expected *= linear_extensions(&local);
        }
        let exact = map.counts().complete_sequences.exact;
        assert_eq!(exact, Some(num_bigint::BigUint::from(expected)));
    }

    #[test]
    fn the_map_of_every_kind_of_structure_follows_its_expected_precedences() {
        let mixes: [&[Kind]; 2] = [
            &[Kind::Stack(3), Kind::Beam, Kind::TrapTriple],
            &[Kind::Disc, Kind::TrapPair { mirrored: true }, Kind::PinCap, Kind::Block],
        ];
        for (i, mix) in mixes.iter().enumerate() {
            check_map(&build(&format!("mix-{i}"), "test", mix));
        }
    }

    #[test]
    fn the_map_of_seeded_cells_and_of_a_pegboard_follows_their_expected_precedences() {
        for (parts, seed) in [(10, 2), (8, 5)] {
            check_map(&structured(parts, seed));
        }
        check_map(&super::super::pegboard_cell(3));
    }
}
