//! `twinplan gen-cell housed --parts N --seed S`: housings in a row, each closing over the sub-assembly inside it.
//!
//! A product often closes a sub-assembly under a housing: what is inside must be in place before the housing goes
//! on, since no gripper reaches under it afterwards. A housed row is a row of walls on the bench, 100 mm apart,
//! each neighbouring pair roofed by a plate whose ends rest on the two walls; between the two walls of each
//! housing, on the bench and under its roof, a stack of up to two blocks (walls 85 mm high, the stack's top 25 mm
//! below the roof). Every inner wall carries the ends of the
//! roofs on either side of it (10 mm apart on its top), so the housings chain from one end of the row to the
//! other: the whole row is one group. Nothing in the cell is a precedence table; each relation below comes from
//! the geometry, and the twin finds it by simulating.
//!
//! | part | expected precedence, and the physics behind it |
//! | --- | --- |
//! | `wall_I` | none: it stands on the bench |
//! | `roof_I` (over housing I, between `wall_I` and `wall_I+1`) | after both walls: each end rests 20 mm deep on a wall top; on one wall its centre of mass is 25 mm past the wall's edge and it tips off, on none it falls |
//! | `housing_I_block_K` | after `housing_I_block_K-1` (K > 0): it rests on it, and falls without it |
//! | `roof_I` | after the top block of housing I's stack: the roof closes over the stack, 25 mm above its top, and a gripper coming down to any block of the stack meets it |
//!
//! Those are all. The inner blocks are gripped with their fingers across the row, 15 mm clear of the walls, the
//! walls with theirs across the row too, their palms 5 mm clear of the stacks beside them, so walls and stacks go
//! in in any order. A roof placed before its housing's stack is complete leaves the rest of the stack out for good:
//! the reachable states are those closed under the resting precedences, those on a complete path the ones closed
//! under all, and the rest are dead ends. The seed chooses which housings hold the taller stacks. Rows, kits and
//! the travel height are as in the bridged kind (`coupled.rs`), but a row holds at most 32 parts unless asked: its
//! stacks stand free of its walls, so its states grow about 1.7-fold a part, and one row of 48 (about 10^11 states)
//! is more than the key map walks.

use planner::SeededRng;

use super::coupled::{Row, lay_out, prefix, spread};
use super::structured::{BLOCK_HEIGHT, Piece, block, cuboid};
use super::{Generated, Why};

/// The distance between neighbouring walls.
const PITCH: f64 = 0.1;
/// Along the row: two roof ends of 20 mm each and the 10 mm between them.
const WALL_WIDTH: f64 = 0.05;
const WALL_DEPTH: f64 = 0.03;
/// Two blocks and 25 mm to the roof. Placing the bottom block of an open housing, the gripper's palm cylinder
/// (35 mm in radius, from 75 mm above the fingertips) passes 5 mm above the walls' tops beside it; under a roof,
/// the palm meets the roof.
const WALL_HEIGHT: f64 = 0.085;
/// The fingers close across the row 25 mm below the wall's top.
const WALL_GRASP: f64 = 0.06;
/// A roof ends 5 mm past each wall's centre, leaving this much between the ends of two roofs on one wall.
const ROOF_END_GAP: f64 = 0.01;
const ROOF_LENGTH: f64 = PITCH - ROOF_END_GAP;
const ROOF_WIDTH: f64 = 0.03;
const ROOF_THICKNESS: f64 = 0.01;
const ROOF_GRASP: f64 = 0.002;
/// The tallest stack inside a housing.
pub(super) const MAX_INNER: usize = 2;

/// How many walls a row of `parts` parts has: walls p and roofs p − 1 take 2p − 1 parts, and about one and a half
/// blocks a housing make 3.5p − 2.5 in all; never more blocks than the housings hold.
pub(super) fn walls(parts: usize) -> usize {
    let mut walls = (((parts as f64 + 2.5) / 3.5).round() as usize).max(2);
    while 2 * walls - 1 > parts {
        walls -= 1;
    }
    while parts - (2 * walls - 1) > MAX_INNER * (walls - 1) {
        walls += 1;
    }
    walls
}

/// The housed cell of rows of `sizes` parts each, the seed choosing the stack in each housing.
pub(super) fn build(name: &str, command: &str, sizes: &[usize], rng: &mut SeededRng) -> Generated {
    let rows: Vec<Row> = sizes
        .iter()
        .enumerate()
        .map(|(r, &parts)| {
            let walls = walls(parts);
            let inner = spread(parts - (2 * walls - 1), walls - 1, MAX_INNER, rng);
            row(&prefix(sizes.len(), r, "row"), &inner)
        })
        .collect();
    let parts: usize = rows.iter().map(|r| r.pieces.len()).sum();
    let in_rows = if rows.len() == 1 { "one row".to_string() } else { format!("{} rows", rows.len()) };
    let description = format!(
        "{parts} parts in {in_rows} of housings, each a roof on two walls closing over a stack; each row one group"
    );
    let comment = format!(
        "A generated housed cell: {parts} parts in {in_rows} of walls, each neighbouring pair roofed by a plate \
         resting on both, a stack of blocks inside each housing under its roof.\nWritten by `twinplan {command}`; \
         edit the generator, not this file. The precedences its geometry implies are in the generator's \
         documentation."
    );
    lay_out(name, &comment, &description, &rows)
}

/// The row whose housing `i` holds a stack of `inner[i]` blocks, its parts' names after `prefix`.
pub(super) fn row(prefix: &str, inner: &[usize]) -> Row {
    let walls = inner.len() + 1;
    let x = |i: f64| (i - (walls as f64 - 1.0) / 2.0) * PITCH;
    let mut pieces: Vec<Piece> = (0..walls)
        .map(|i| Piece {
            name: format!("{prefix}wall_{i}"),
            mass: 0.08,
            colour: "#c8553d",
            round: false,
            children: vec![(cuboid([WALL_WIDTH, WALL_DEPTH, WALL_HEIGHT]), [0.0, 0.0, WALL_HEIGHT / 2.0])],
            goal: [x(i as f64), 0.0, 0.0],
            half: [WALL_WIDTH / 2.0, WALL_DEPTH / 2.0],
            grasp: WALL_GRASP,
            // Fingers across the row: they never reach into the housing beside the wall.
            yaw: 0.0,
        })
        .collect();
    let mut precedences = Vec::new();
    let mut tops = Vec::new();
    for (i, &height) in inner.iter().enumerate() {
        let mut below = None;
        for k in 0..height {
            // Fingers across the row as well: between the walls there is 5 mm beside a block, less than a finger.
            let mut piece =
                block(format!("{prefix}housing_{i}_block_{k}"), x(i as f64 + 0.5), k as f64 * BLOCK_HEIGHT, 0.0);
            piece.colour = "#e0a458";
            if let Some(below) = below {
                precedences.push((below, pieces.len(), Why::RestsOn));
            }
            below = Some(pieces.len());
            pieces.push(piece);
        }
        tops.push(below);
    }
    for (i, top) in tops.into_iter().enumerate() {
        let roof = pieces.len();
        precedences.push((i, roof, Why::RestsOn));
        precedences.push((i + 1, roof, Why::RestsOn));
        if let Some(top) = top {
            precedences.push((top, roof, Why::Covers));
        }
        pieces.push(Piece {
            name: format!("{prefix}roof_{i}"),
            mass: 0.05,
            colour: "#3b6ea5",
            round: false,
            children: vec![(cuboid([ROOF_LENGTH, ROOF_WIDTH, ROOF_THICKNESS]), [0.0, 0.0, ROOF_THICKNESS / 2.0])],
            goal: [x(i as f64 + 0.5), 0.0, WALL_HEIGHT],
            half: [ROOF_LENGTH / 2.0, ROOF_WIDTH / 2.0],
            grasp: ROOF_GRASP,
            yaw: 0.0,
        });
    }
    Row { pieces, precedences, kit_columns: 1 }
}

#[cfg(test)]
mod tests {
    use super::super::coupled::tests::check_key_map;
    use super::super::structured::tests::{before_masks, check_map, closed_states, load};
    use super::super::{Coupled, MAX_COUPLED_PARTS, MIN_COUPLED_PARTS, Precedence, coupled};
    use super::*;

    /// (parts, rows, seed, reachable states, states on a complete path) of the housed cells in `BENCHMARKS.md`.
    const BENCHMARKED: [(usize, usize, u64, u128, u128); 7] = [
        (24, 1, 0, 459_936, 166_768),
        (24, 1, 3, 344_952, 134_698),
        (32, 1, 0, 21_279_024, 5_745_355),
        (48, 2, 0, 211_541_124_096, 27_937_475_664),
        (48, 2, 3, 158_655_843_072, 22_472_206_132),
        (96, 3, 0, 9_635_075_301_976_322_125_824, 189_870_396_126_136_508_475),
        (96, 3, 3, 17_129_022_759_069_017_112_576, 292_302_437_631_780_343_104),
    ];

    /// The states of a housed row by a transfer over its walls: a housing of `h` blocks has `h + 1` states of its
    /// stack while either wall is missing; with both walls in place its roof may go on too, over a stack of any
    /// height when only the resting precedences count (`open_roofs`), over the whole stack only when all do.
    fn transfer(inner: &[usize], open_roofs: bool) -> usize {
        let (mut absent, mut present) = (1, 1);
        for &h in inner {
            let roofed = if open_roofs { 2 * (h + 1) } else { h + 2 };
            (absent, present) = ((absent + present) * (h + 1), absent * (h + 1) + present * roofed);
        }
        absent + present
    }

    #[test]
    fn the_transfer_counts_the_closed_states_of_small_rows() {
        for inner in [vec![0], vec![2, 1], vec![1, 0, 2], vec![2, 2, 1]] {
            let generated = lay_out("row", "test", "test", &[row("", &inner)]);
            let cell = load(&generated);
            let all = before_masks(&cell, &generated.precedences);
            let resting: Vec<Precedence> =
                generated.precedences.iter().filter(|p| p.why == Why::RestsOn).cloned().collect();
            assert_eq!(closed_states(&all).len(), transfer(&inner, false), "{inner:?}");
            assert_eq!(closed_states(&before_masks(&cell, &resting)).len(), transfer(&inner, true), "{inner:?}");
        }
    }

    #[test]
    fn every_size_has_housings_that_hold_its_blocks() {
        for parts in MIN_COUPLED_PARTS..=2 * MAX_COUPLED_PARTS {
            let walls = walls(parts);
            let blocks = parts - (2 * walls - 1);
            assert!(blocks <= MAX_INNER * (walls - 1), "{parts} parts: {walls} walls");
            assert!(walls >= 3, "{parts} parts: {walls} walls make one housing");
        }
    }

    /// Two seeds of 12 parts against their precedences, by the key map and by the full map; a cell of two rows,
    /// two groups; and a 24-part row, one group whose counts follow its precedences and the transfer.
    #[test]
    fn the_twin_finds_one_group_whose_counts_follow_the_precedences() {
        for seed in [0, 1] {
            let generated = coupled(Coupled::Housed, 12, 1, seed);
            assert!(generated.precedences.iter().any(|p| p.why == Why::Covers));
            check_key_map(&generated);
            check_map(&generated);
        }
        // Two rows of 12: the twin's groups are the rows.
        let generated = coupled(Coupled::Housed, 24, 2, 5);
        assert_eq!(generated.groups.len(), 2);
        check_key_map(&generated);
        let generated = coupled(Coupled::Housed, 24, 1, 3);
        assert_eq!(generated.groups.len(), 1);
        let reachable = check_key_map(&generated);
        assert_eq!(reachable, transfer(&inner_heights(&generated, 0), true));
    }

    /// How many blocks each housing of row `r` holds, read from its parts' names.
    fn inner_heights(generated: &Generated, r: usize) -> Vec<usize> {
        let prefix = prefix(generated.groups.len(), r, "row");
        let names: Vec<&str> = generated.groups[r].iter().filter_map(|n| n.strip_prefix(&prefix)).collect();
        let housings = names.iter().filter(|n| n.starts_with("roof_")).count();
        (0..housings).map(|i| names.iter().filter(|n| n.starts_with(&format!("housing_{i}_block_"))).count()).collect()
    }

    /// The counts `BENCHMARKS.md` gives for the housed cells it measures, by the transfer (a cell of several rows
    /// has the product of its rows'): reachable states and those on a complete path.
    #[test]
    fn the_transfer_counts_the_measured_rows() {
        for (parts, rows, seed, reachable, on_path) in BENCHMARKED {
            let generated = coupled(Coupled::Housed, parts, rows, seed);
            let rows: Vec<Vec<usize>> = (0..rows).map(|r| inner_heights(&generated, r)).collect();
            let count = |open: bool| rows.iter().map(|inner| transfer(inner, open) as u128).product::<u128>();
            assert_eq!(
                (count(true), count(false)),
                (reachable, on_path),
                "{parts} parts, {} rows, seed {seed}",
                rows.len()
            );
        }
    }
}
