//! `twinplan gen-cell bridged|capped --parts N --seed S`: cells whose parts all chain into one interaction group.
//!
//! A real product is not a set of independent towers: a beam spans two sub-assemblies, a cap rests on two beams,
//! a part stands where a neighbour's finger comes down. A bridged cell is one row of posts on the bench, each
//! neighbouring pair bridged by a beam whose ends rest on the two posts, and on each beam a stack of up to three
//! blocks. Every post carries the ends of the beams on either side of it (10 mm apart on its top), so the
//! interaction sets chain from one end of the row to the other: the whole cell is one group. A capped cell is the
//! same row with a cap on each inner post, standing on the ends of both beams there, and stacks of at most two.
//! Nothing in the cell is a precedence table; each relation below comes from the geometry, and the twin finds it
//! by simulating.
//!
//! | part | expected precedence, and the physics behind it |
//! | --- | --- |
//! | `post_I` | none: it stands on the bench |
//! | `beam_I` (between `post_I` and `post_I+1`) | after both posts: each end rests 20 mm deep on a post top; on one post its centre of mass is 25 mm past the post's edge and it tips off, on none it falls |
//! | `beam_I_block_K` | after `beam_I` (K = 0) or `beam_I_block_K-1`: it rests on it, and falls without it |
//! | `cap_I` (capped) | after `beam_I-1` and `beam_I`: on one beam end its centre of mass is 5 mm past the end and it tips onto the post, on none it falls onto the post 10 mm below |
//! | `cap_I` (capped) | after `beam_I-1_block_0` and `beam_I_block_0`: those blocks' fingers close along the row, and opening they come down 8 mm into the cap |
//!
//! Those are all: otherwise the grippers that place a post, a beam or a block come down where nothing of a
//! neighbour can be yet (a beam needs both its posts, a block its beam). In a bridged cell no skill is ever
//! blocked: the reachable states are the states closed under the precedences, all on a complete path, and the
//! complete sequences are their linear extensions. With `p` posts and stack heights `h_i`, a transfer over the
//! posts counts the states: each pair of neighbouring posts both in place multiplies by `2 + h_i`. In a capped
//! cell a cap placed before a block it traps leaves that block, and the stack above it, out for good: the
//! reachable states are those closed under the resting precedences, those on a complete path the ones closed
//! under all, and the rest are dead ends. The seed chooses which beams carry the taller stacks.
//!
//! The parts wait in a kit in front of the row, on a grid whose neighbours are apart by more than the open
//! gripper's reach, and every move between the kit and the row happens 25 cm up, above the tallest stack. A cell
//! of several rows (`--rows`) puts them one behind the other, each with its kit, apart by more than two grippers'
//! reach and the gap between tiles: each row is then its own group, and the cell's counts are the composition of
//! the rows'.
//!
//! The layout of rows and kits here is shared with the other coupled kinds: `housed.rs` (housings closing over
//! stacks) and `grid.rs` (a grid of posts, beams and ties), each with its own precedences in its documentation.

use planner::SeededRng;

use super::structured::{
    BLOCK_HEIGHT, GRIPPER_FOOTPRINT, KIT_CLEARANCE, KIT_SEPARATION, Piece, Placed, TILE_GAP, block, cuboid,
    millimetres, part,
};
use super::{Generated, Header, Move, Precedence, Why, header, skill};

/// The fewest parts a coupled cell has: fewer would not chain structures into one another.
pub const MIN_COUPLED_PARTS: usize = 12;
/// The most parts a cell has: one bit each of an assembly state.
pub const MAX_COUPLED_PARTS: usize = ipc_types::ids::MAX_PARTS;

/// The distance between neighbouring posts.
const PITCH: f64 = 0.1;
/// Along the row: two beam ends of 20 mm each and the 10 mm between them.
const POST_WIDTH: f64 = 0.05;
const POST_DEPTH: f64 = 0.03;
const POST_HEIGHT: f64 = 0.06;
/// The fingers close across the row on the post's upper third, below the beams' ends.
const POST_GRASP: f64 = 0.04;
/// A beam ends 5 mm past each post's centre, leaving this much between the ends of two beams on one post.
const BEAM_END_GAP: f64 = 0.01;
const BEAM_LENGTH: f64 = PITCH - BEAM_END_GAP;
const BEAM_WIDTH: f64 = 0.03;
const BEAM_THICKNESS: f64 = 0.01;
const BEAM_GRASP: f64 = 0.002;

/// Which of the coupled kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coupled {
    /// Posts, beams between them, stacks on the beams.
    Bridged,
    /// The same row with a cap on each inner post, resting on the ends of both beams there.
    Capped,
    /// A row of housings, each a roof on two walls closing over a stack inside; neighbours share a wall.
    Housed,
    /// Posts on a grid, beams along its rows, ties across from a beam to the next row's, stacks on the ties.
    Grid,
}

impl Coupled {
    pub(crate) fn name(self) -> &'static str {
        match self {
            Coupled::Bridged => "bridged",
            Coupled::Capped => "capped",
            Coupled::Housed => "housed",
            Coupled::Grid => "grid",
        }
    }

    /// How many posts a row of `parts` parts has: about one block a beam with caps, two without.
    fn posts(self, parts: usize) -> usize {
        if self == Coupled::Capped {
            // Posts, beams and caps take 3p − 3; one block a beam makes 4p − 4.
            (((parts + 4) as f64 / 4.0).round() as usize).max(3)
        } else {
            // Posts p and beams p − 1 take 2p − 1 parts; two blocks a beam make 4p − 3 in all.
            (((parts + 3) as f64 / 4.0).round() as usize).max(2)
        }
    }

    /// The tallest stack on a beam: its top stays below the travel height, and with caps below the palm of the
    /// gripper that places a cap beside it.
    fn max_stack(self) -> usize {
        if self == Coupled::Capped { 2 } else { 3 }
    }
}

/// The most parts one row (or grid) holds by default: a longer cell is split into rows of about equal size.
pub const PARTS_PER_ROW: usize = 48;
/// The most parts one housed row holds by default: its stacks stand free of its walls, so it has far more states
/// than a bridged row of its size, and one of 48 parts (about 10^11) is beyond what the key map walks.
pub const PARTS_PER_HOUSED_ROW: usize = 32;

/// How many rows a cell of `kind` with `parts` parts has unless asked: one, or as many as keep each within
/// `PARTS_PER_ROW` (`PARTS_PER_HOUSED_ROW` for a housed one).
pub fn default_rows(kind: Coupled, parts: usize) -> usize {
    let most = if kind == Coupled::Housed { PARTS_PER_HOUSED_ROW } else { PARTS_PER_ROW };
    parts.div_ceil(most).max(1)
}

/// The names of the parts of group `g` of `groups` begin with this: nothing when the cell is one group.
pub(super) fn prefix(groups: usize, g: usize, word: &str) -> String {
    if groups == 1 { String::new() } else { format!("{word}_{g}_") }
}

/// The stack height on each beam for `parts` parts, evenly spread, the seed choosing which beams carry one more
/// and moving a block from one beam to another now and then: the same size, another product.
pub(crate) fn stack_heights(kind: Coupled, parts: usize, rng: &mut SeededRng) -> Vec<usize> {
    let posts = kind.posts(parts);
    let beams = posts - 1;
    let caps = if kind == Coupled::Capped { posts - 2 } else { 0 };
    let fixed = posts + beams + caps;
    spread(parts.saturating_sub(fixed), beams, kind.max_stack(), rng)
}

/// `blocks` blocks over `stacks` stacks of at most `tallest` (`blocks` is at most `stacks · tallest`): evenly, the
/// seed choosing which stacks carry one more and moving a block from one stack to another now and then.
pub(super) fn spread(blocks: usize, stacks: usize, tallest: usize, rng: &mut SeededRng) -> Vec<usize> {
    let mut heights = vec![blocks / stacks; stacks];
    let mut extra = blocks % stacks;
    while extra > 0 {
        let i = rng.below(stacks);
        if heights[i] == blocks / stacks {
            heights[i] += 1;
            extra -= 1;
        }
    }
    for _ in 0..stacks / 3 {
        let (from, to) = (rng.below(stacks), rng.below(stacks));
        if from != to && heights[from] > 0 && heights[to] < tallest {
            heights[from] -= 1;
            heights[to] += 1;
        }
    }
    heights
}

/// One row's parts, their goals about the row's centre, in an order that keeps its precedences (indices into
/// `pieces`).
pub(crate) struct Row {
    pub(super) pieces: Vec<Piece>,
    pub(super) precedences: Vec<(usize, usize, Why)>,
    /// The fewest columns of its kit: a structure deep along y would otherwise get a kit too deep to cross.
    pub(super) kit_columns: usize,
}

/// The cell of rows whose row `r` has beams carrying `heights[r][i]` blocks; `command` is how it was asked for.
pub(crate) fn build(kind: Coupled, name: &str, command: &str, heights: &[Vec<usize>]) -> Generated {
    let rows: Vec<Row> =
        heights.iter().enumerate().map(|(r, h)| row(kind, &prefix(heights.len(), r, "row"), h)).collect();
    let parts: usize = rows.iter().map(|r| r.pieces.len()).sum();
    let caps = if kind == Coupled::Capped { ", a cap on each inner post" } else { "" };
    let in_rows = if rows.len() == 1 { "one row".to_string() } else { format!("{} rows", rows.len()) };
    let description =
        format!("{parts} parts in {in_rows} of posts bridged by beams, stacks on the beams{caps}; each row one group");
    let comment = format!(
        "A generated {kind} cell: {parts} parts in {in_rows} of posts, each neighbouring pair bridged by a beam \
         resting on both, a stack of blocks on each beam{caps}.\nWritten by `twinplan {command}`; edit the \
         generator, not this file. The precedences its geometry implies are in the generator's documentation.",
        kind = kind.name(),
    );
    lay_out(name, &comment, &description, &rows)
}

/// The row whose beam `i` carries `heights[i]` blocks, its parts' names after `prefix`.
fn row(kind: Coupled, prefix: &str, heights: &[usize]) -> Row {
    let posts = heights.len() + 1;
    let x = |i: f64| (i - (posts as f64 - 1.0) / 2.0) * PITCH;
    let mut pieces: Vec<Piece> = (0..posts)
        .map(|i| Piece {
            name: format!("{prefix}post_{i}"),
            mass: 0.05,
            colour: "#c8553d",
            round: false,
            children: vec![(cuboid([POST_WIDTH, POST_DEPTH, POST_HEIGHT]), [0.0, 0.0, POST_HEIGHT / 2.0])],
            goal: [x(i as f64), 0.0, 0.0],
            half: [POST_WIDTH / 2.0, POST_DEPTH / 2.0],
            grasp: POST_GRASP,
            // Fingers across the row: they never reach into the space between two posts.
            yaw: 0.0,
        })
        .collect();
    let mut precedences = Vec::new();
    for i in 0..heights.len() {
        precedences.push((i, pieces.len(), Why::RestsOn));
        precedences.push((i + 1, pieces.len(), Why::RestsOn));
        pieces.push(Piece {
            name: format!("{prefix}beam_{i}"),
            mass: 0.05,
            colour: "#3b6ea5",
            round: false,
            children: vec![(cuboid([BEAM_LENGTH, BEAM_WIDTH, BEAM_THICKNESS]), [0.0, 0.0, BEAM_THICKNESS / 2.0])],
            goal: [x(i as f64 + 0.5), 0.0, POST_HEIGHT],
            half: [BEAM_LENGTH / 2.0, BEAM_WIDTH / 2.0],
            grasp: BEAM_GRASP,
            yaw: 0.0,
        });
    }
    for (i, &height) in heights.iter().enumerate() {
        let mut below = posts + i;
        for k in 0..height {
            let z = POST_HEIGHT + BEAM_THICKNESS + k as f64 * BLOCK_HEIGHT;
            let mut piece = block(format!("{prefix}beam_{i}_block_{k}"), x(i as f64 + 0.5), z, 90.0);
            piece.colour = "#e0a458";
            precedences.push((below, pieces.len(), Why::RestsOn));
            below = pieces.len();
            pieces.push(piece);
        }
    }
    if kind == Coupled::Capped {
        for i in 1..posts - 1 {
            // The cap stands on the ends of the beams either side of post i, where the fingers that place the
            // bottom block of either beam's stack come down.
            let z = POST_HEIGHT + BEAM_THICKNESS;
            let mut piece = block(format!("{prefix}cap_{i}"), x(i as f64), z, 0.0);
            piece.colour = "#2a9d8f";
            let cap = pieces.len();
            for beam in [i - 1, i] {
                precedences.push((posts + beam, cap, Why::RestsOn));
                if let Some(bottom) = pieces.iter().position(|p| p.name == format!("{prefix}beam_{beam}_block_0")) {
                    precedences.push((bottom, cap, Why::FingerTrap));
                }
            }
            pieces.push(piece);
        }
    }
    Row { pieces, precedences, kit_columns: 1 }
}

/// The cell of `rows`, each with its kit on a grid in front of it, the rows one behind the other far enough apart
/// that no skill of one row can touch a part of another: each row one group, since every coupled kind chains its
/// row's parts into one.
pub(super) fn lay_out(name: &str, comment: &str, description: &str, rows: &[Row]) -> Generated {
    let mut placed: Vec<Placed<'_>> = Vec::new();
    // The top edge of the next row's block (its structure, then its kit below it).
    let mut top = 0.0_f64;
    for row in rows {
        let pieces = &row.pieces;
        let extent = |axis: usize| pieces.iter().map(|p| p.goal[axis].abs() + p.half[axis]).fold(0.0, f64::max);
        let widest = |axis: usize| pieces.iter().map(|p| 2.0 * p.half[axis]).fold(0.0, f64::max);
        let (pitch_x, pitch_y) = (widest(0) + KIT_CLEARANCE, widest(1) + KIT_CLEARANCE);
        let columns = (((2.0 * extent(0) + KIT_CLEARANCE) / pitch_x).floor() as usize).max(row.kit_columns);
        let centre = millimetres(top - extent(1));
        let first_row = centre - (extent(1) + KIT_SEPARATION + widest(1) / 2.0 + GRIPPER_FOOTPRINT);
        let mut bottom = centre - extent(1);
        for (i, piece) in pieces.iter().enumerate() {
            let (kit_row, column) = (i / columns, i % columns);
            let kit_x = (column as f64 - (columns as f64 - 1.0) / 2.0) * pitch_x;
            let kit_y = millimetres(first_row - kit_row as f64 * pitch_y);
            bottom = bottom.min(kit_y - piece.half[1]);
            let goal = [piece.goal[0], piece.goal[1] + centre, piece.goal[2]];
            placed.push(Placed { piece, initial: [millimetres(kit_x), kit_y], goal });
        }
        top = bottom - (TILE_GAP + 2.0 * GRIPPER_FOOTPRINT);
    }
    // Centre the bench on the robot.
    let (low_y, high_y) = placed
        .iter()
        .flat_map(|p| [p.initial[1] - p.piece.half[1], p.goal[1] + p.piece.half[1]])
        .fold((f64::MAX, f64::MIN), |(l, h), y| (l.min(y), h.max(y)));
    let shift = millimetres((low_y + high_y) / 2.0);
    let placed: Vec<Placed<'_>> = placed
        .into_iter()
        .map(|p| Placed {
            piece: p.piece,
            initial: [p.initial[0], p.initial[1] - shift],
            goal: [p.goal[0], p.goal[1] - shift, p.goal[2]],
        })
        .collect();
    let points = || placed.iter().flat_map(|p| [p.initial, [p.goal[0], p.goal[1]]]);
    let farthest =
        points().map(|[x, y]| (x * x + y * y + super::TRAVEL_Z * super::TRAVEL_Z).sqrt()).fold(0.0, f64::max);
    let reach = ((farthest + 0.1) * 10.0).ceil() / 10.0;
    let span = |axis: usize| {
        let (low, high) = points().fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p[axis]), h.max(p[axis])));
        ((high - low + 0.4) * 10.0).ceil() / 10.0
    };
    let order: Vec<String> = placed.iter().map(|p| p.piece.name.clone()).collect();
    let mut s = header(&Header {
        comment,
        name,
        description,
        order: &order,
        model: "gantry",
        base: [0.0, 0.0, 0.0],
        reach,
        home: [0.0, 0.0, 0.4],
        bench: [span(0), span(1)],
    });
    for p in &placed {
        part(&mut s, p);
    }
    for p in &placed {
        let piece = p.piece;
        let from = (p.initial[0], p.initial[1]);
        let to = (p.goal[0], p.goal[1]);
        skill(&mut s, &Move { part: &piece.name, from, to, grasp_z: piece.grasp, goal_z: p.goal[2], yaw: piece.yaw });
    }
    let precedences = rows
        .iter()
        .flat_map(|row| {
            row.precedences.iter().map(|&(before, after, why)| Precedence {
                before: row.pieces[before].name.clone(),
                after: row.pieces[after].name.clone(),
                why,
            })
        })
        .collect();
    let groups = rows.iter().map(|row| row.pieces.iter().map(|p| p.name.clone()).collect()).collect();
    Generated { text: s, groups, precedences }
}

#[cfg(test)]
pub(super) mod tests {
    use std::collections::BTreeSet;

    use num_bigint::BigUint;
    use twin_sim::Twin;

    use super::super::coupled;
    use super::super::structured::tests::{
        before_masks, check_map, closed_states, id, linear_extensions, load, moves_fit_in_a_segment,
    };
    use super::*;

    /// The closed states of a bridged row by the transfer over its posts, as the module's documentation says.
    fn transfer(heights: &[usize]) -> u128 {
        let (mut absent, mut present) = (1u128, 1u128);
        for &h in heights {
            (absent, present) = (absent + present, absent + present * (2 + h as u128));
        }
        absent + present
    }

    /// The key map of `generated` (one group a row) against what its precedences imply: the reachable states are
    /// the states closed under the resting precedences (a cap or a roof placed before what it traps or covers is
    /// still reached), those on a complete path the states closed under all, the rest dead ends (there are some
    /// exactly when some precedence is not a resting one), the complete sequences their linear extensions; counted
    /// without keeping a map of states, the figures are the same. It returns the reachable states' count.
    pub(in super::super) fn check_key_map(generated: &Generated) -> usize {
        let cell = load(generated);
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let map = twin_sim::explore_by_keys(&twin, 2, &twin_sim::key_map::Limits::default(), &|_, _| {});
        let mask = |names: &[String]| names.iter().fold(0u128, |m, n| m | 1 << id(&cell, n).index());
        let found: BTreeSet<u128> = map.groups.iter().map(|g| g.parts.0).collect();
        let built: BTreeSet<u128> = generated.groups.iter().map(|g| mask(g)).collect();
        assert_eq!(found, built, "{}: the twin's interaction groups are the generator's", cell.name);
        let all = before_masks(&cell, &generated.precedences);
        let resting: Vec<Precedence> =
            generated.precedences.iter().filter(|p| p.why == Why::RestsOn).cloned().collect();
        let reachable: BTreeSet<u128> = closed_states(&before_masks(&cell, &resting));
        let on_path = closed_states(&all);
        let counts = map.counts();
        assert_eq!(counts.reachable_states.exact, Some(BigUint::from(reachable.len())), "{}", cell.name);
        let dead_ends = reachable.len() - on_path.len();
        assert_eq!(counts.dead_end_states.exact, Some(BigUint::from(dead_ends)), "{}", cell.name);
        assert_eq!(resting.len() < generated.precedences.len(), dead_ends > 0, "{}: traps make dead ends", cell.name);
        assert_eq!(counts.complete_sequences.exact, Some(BigUint::from(linear_extensions(&all))), "{}", cell.name);
        // Counted without keeping a map of states, the figures are the same: what a group too large to keep gets.
        let counted = twin_sim::key_map::Limits { states_kept_per_group: 0, ..Default::default() };
        let unkept = twin_sim::explore_by_keys(&twin, 2, &counted, &|_, _| {});
        assert!(unkept.groups.iter().all(|g| g.walked() && !g.kept()));
        assert_eq!(unkept.counts(), counts, "{}", cell.name);
        assert_eq!(unkept.stuck_states(1000), map.stuck_states(1000), "{}", cell.name);
        reachable.len()
    }

    #[test]
    fn every_size_is_a_valid_cell_of_one_group_with_its_part_count() {
        for kind in [Coupled::Bridged, Coupled::Capped, Coupled::Housed, Coupled::Grid] {
            for parts in MIN_COUPLED_PARTS..=MAX_COUPLED_PARTS {
                for seed in [0, 1] {
                    let generated = coupled(kind, parts, default_rows(kind, parts), seed);
                    let cell = load(&generated);
                    assert_eq!(cell.part_count(), parts);
                    assert_eq!(generated.groups.len(), default_rows(kind, parts));
                    // The demonstrated order keeps every precedence: the cell has a complete sequence.
                    let position = |name: &str| cell.parts.iter().position(|p| p.name == name);
                    for p in &generated.precedences {
                        assert!(position(&p.before) < position(&p.after), "{p:?}");
                    }
                    // Kit parts apart by more than the open gripper's reach, every move within one segment's time.
                    for (i, a) in cell.parts.iter().enumerate() {
                        for b in &cell.parts[i + 1..] {
                            let gap = (a.initial.translation.vector - b.initial.translation.vector).norm();
                            assert!(
                                gap >= KIT_CLEARANCE,
                                "{}: {} and {} lie {gap:.3} m apart",
                                cell.name,
                                a.name,
                                b.name
                            );
                        }
                    }
                    moves_fit_in_a_segment(&cell);
                }
            }
        }
        // The largest in one group: its kit still within one segment's move.
        for kind in [Coupled::Bridged, Coupled::Capped, Coupled::Housed, Coupled::Grid] {
            let generated = coupled(kind, MAX_COUPLED_PARTS, 1, 0);
            assert_eq!(generated.groups.len(), 1);
            moves_fit_in_a_segment(&load(&generated));
        }
        for kind in [Coupled::Housed, Coupled::Grid] {
            assert_eq!(coupled(kind, 40, 1, 3).text, coupled(kind, 40, 1, 3).text);
            assert_ne!(coupled(kind, 40, 1, 3).text, coupled(kind, 40, 1, 4).text);
        }
        assert_eq!(coupled(Coupled::Bridged, 40, 1, 3).text, coupled(Coupled::Bridged, 40, 1, 3).text);
        assert_ne!(coupled(Coupled::Capped, 40, 1, 3).text, coupled(Coupled::Capped, 40, 1, 4).text);
    }

    /// Rows apart by more than two grippers' reach and the gap between tiles: no skill of one row touches another.
    #[test]
    fn rows_are_apart_and_each_is_one_group() {
        for (kind, parts, rows) in [
            (Coupled::Bridged, 64, 2),
            (Coupled::Capped, 48, 4),
            (Coupled::Bridged, 36, 3),
            (Coupled::Housed, 64, 3),
            (Coupled::Grid, 64, 2),
            (Coupled::Grid, 36, 3),
        ] {
            let generated = coupled(kind, parts, rows, 5);
            let cell = load(&generated);
            assert_eq!(generated.groups.len(), rows);
            assert!(generated.groups.iter().all(|g| g.len() >= MIN_COUPLED_PARTS), "{:?}", generated.groups);
            let group_of = |name: &str| generated.groups.iter().position(|g| g.iter().any(|n| n == name));
            for p in &generated.precedences {
                assert_eq!(group_of(&p.before), group_of(&p.after), "{p:?}");
            }
            let places: Vec<_> = cell
                .parts
                .iter()
                .flat_map(|p| [p.initial, p.goal].map(|pose| (group_of(&p.name), pose.translation.vector)))
                .collect();
            for (i, (g, a)) in places.iter().enumerate() {
                for (h, b) in &places[i + 1..] {
                    let distance = (a.xy() - b.xy()).norm();
                    assert!(g == h || distance >= TILE_GAP + 2.0 * GRIPPER_FOOTPRINT, "{}: {distance:.3} m", cell.name);
                }
            }
        }
    }

    #[test]
    fn the_transfer_counts_the_closed_states_of_small_rows() {
        for heights in [vec![0], vec![2, 1], vec![1, 0, 3], vec![2, 2, 1]] {
            let generated = build(Coupled::Bridged, "row", "test", std::slice::from_ref(&heights));
            let cell = load(&generated);
            let masks = before_masks(&cell, &generated.precedences);
            assert_eq!(closed_states(&masks).len() as u128, transfer(&heights), "{heights:?}");
        }
    }

    /// The key map of a 12-part row of each kind against what its precedences imply (`check_key_map`), and the full
    /// map against every precedence (`check_map`).
    #[test]
    fn the_twin_finds_one_group_whose_counts_follow_the_precedences() {
        for (kind, seed) in [(Coupled::Bridged, 0), (Coupled::Capped, 1)] {
            let generated = coupled(kind, 12, 1, seed);
            check_key_map(&generated);
            check_map(&generated);
        }
    }
}
