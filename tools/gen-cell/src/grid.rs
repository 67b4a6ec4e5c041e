//! `twinplan gen-cell grid --parts N --seed S`: a frame on a grid of posts, coupled along both directions.
//!
//! A frame is not a chain: a cross member ties two rows together, and each row's members tie its posts. A grid
//! cell is posts on a grid of `q` lines (2 to 4, along y, 100 mm apart) of `p` posts (along x, 100 mm apart); in
//! each line every neighbouring pair of posts is bridged by a beam whose ends rest on the two posts; between two
//! neighbouring lines, each pair of beams facing one another is tied by a tie (a plank along y) whose ends rest on
//! the two beams; on each tie a stack of up to three blocks. A beam carries the ends of the ties on either side of
//! it (10 mm apart across its top), so the parts couple across lines as well as along them: the whole grid is one
//! group, its interaction a grid rather than a chain. Nothing in the cell is a precedence table; each relation
//! below comes from the geometry, and the twin finds it by simulating.
//!
//! | part | expected precedence, and the physics behind it |
//! | --- | --- |
//! | `post_L_I` (line L, post I) | none: it stands on the bench |
//! | `beam_L_I` (between `post_L_I` and `post_L_I+1`) | after both posts: each end rests 20 mm deep on a post top; on one post its centre of mass is 25 mm past the post's edge and it tips off, on none it falls |
//! | `tie_L_I` (between `beam_L_I` and `beam_L+1_I`) | after both beams: each end rests 17 mm deep on a beam; on one beam its centre of mass is 28 mm past the beam's edge and it tips off, on none it falls to the bench |
//! | `tie_L_I_block_K` | after `tie_L_I` (K = 0) or `tie_L_I_block_K-1`: it rests on it, and falls without it |
//!
//! Those are all: the posts and beams are gripped with their fingers across their line, the ties and their blocks
//! with theirs along the lines, at the middle of a tie where nothing of a line is near, so no skill is ever blocked:
//! the reachable states are the states closed under the precedences, all on a complete path, and the complete
//! sequences are their linear extensions. The seed chooses which ties carry the taller stacks. Several grids
//! (`--rows`) stand one behind the other, each with its kit, as the bridged kind's rows do (`coupled.rs`).

use planner::SeededRng;

use super::coupled::{Row, lay_out, prefix, spread};
use super::structured::{BLOCK_HEIGHT, Piece, block, cuboid};
use super::{Generated, Why};

/// The distance between neighbouring posts of a line, and between neighbouring lines.
const PITCH: f64 = 0.1;
/// Along the line: two beam ends of 20 mm each and the 10 mm between them.
const POST_WIDTH: f64 = 0.05;
/// As deep as a block: the fingers close across it as on a block. It carries all but 2 mm either side of a beam,
/// so a tie's end on the beam's edge presses on the post below, not past it.
const POST_DEPTH: f64 = 0.04;
const POST_HEIGHT: f64 = 0.06;
const POST_GRASP: f64 = 0.04;
const BEAM_LENGTH: f64 = PITCH - END_GAP;
/// Across the line: two tie ends of 17 mm each and the 10 mm between them.
const BEAM_WIDTH: f64 = 0.044;
const THICKNESS: f64 = 0.01;
/// A beam (or a tie) ends 5 mm past the centre of what carries it, leaving this much to the next one's end.
const END_GAP: f64 = 0.01;
const TIE_LENGTH: f64 = PITCH - END_GAP;
const TIE_WIDTH: f64 = 0.03;
const GRASP: f64 = 0.002;
/// The tallest stack on a tie: its top 170 mm up, below the travel height.
const MAX_STACK: usize = 3;
/// The most lines of posts a grid has.
const MAX_LINES: usize = 4;

/// A grid's shape: `lines` lines of `posts` posts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Shape {
    pub(super) lines: usize,
    pub(super) posts: usize,
}

impl Shape {
    /// Posts, beams and ties: every part but the stacks.
    pub(super) fn frame(self) -> usize {
        self.lines * self.posts + (self.posts - 1) * (2 * self.lines - 1)
    }

    pub(super) fn ties(self) -> usize {
        (self.posts - 1) * (self.lines - 1)
    }

    /// The grid of `parts` parts: two lines below 24 parts, three below 48, four from there, with about one block
    /// a tie; never more blocks than the ties carry.
    pub(super) fn of(parts: usize) -> Shape {
        let lines = match parts {
            ..24 => 2,
            24..48 => 3,
            _ => MAX_LINES,
        };
        // p·q + (p − 1)(2q − 1) parts of frame and (p − 1)(q − 1) blocks: p(4q − 2) − (3q − 2) in all.
        let per_post = (4 * lines - 2) as f64;
        let posts = (((parts + 3 * lines - 2) as f64 / per_post).round() as usize).max(2);
        let mut shape = Shape { lines, posts };
        while shape.posts > 2 && shape.frame() > parts {
            shape.posts -= 1;
        }
        while parts.saturating_sub(shape.frame()) > MAX_STACK * shape.ties() {
            shape.posts += 1;
        }
        shape
    }
}

/// The grid cell of groups of `sizes` parts each, the seed choosing the stack on each tie.
pub(super) fn build(name: &str, command: &str, sizes: &[usize], rng: &mut SeededRng) -> Generated {
    let grids: Vec<Row> = sizes
        .iter()
        .enumerate()
        .map(|(g, &parts)| {
            let shape = Shape::of(parts);
            let stacks = spread(parts - shape.frame(), shape.ties(), MAX_STACK, rng);
            grid(&prefix(sizes.len(), g, "grid"), shape, &stacks)
        })
        .collect();
    let parts: usize = grids.iter().map(|r| r.pieces.len()).sum();
    let in_grids = if grids.len() == 1 { "one grid".to_string() } else { format!("{} grids", grids.len()) };
    let description = format!(
        "{parts} parts in {in_grids} of posts, beams along the lines, ties across, stacks on the ties; each grid one group"
    );
    let comment = format!(
        "A generated grid cell: {parts} parts in {in_grids} of posts, each neighbouring pair of a line bridged by \
         a beam resting on both, each pair of facing beams of neighbouring lines tied by a tie resting on both, a \
         stack of blocks on each tie.\nWritten by `twinplan {command}`; edit the generator, not this file. The \
         precedences its geometry implies are in the generator's documentation."
    );
    lay_out(name, &comment, &description, &grids)
}

/// The grid of `shape` whose tie `t` (line by line, then along the line) carries `stacks[t]` blocks, its parts'
/// names after `prefix`.
pub(super) fn grid(prefix: &str, shape: Shape, stacks: &[usize]) -> Row {
    let Shape { lines, posts } = shape;
    let x = |i: f64| (i - (posts as f64 - 1.0) / 2.0) * PITCH;
    let y = |l: f64| (l - (lines as f64 - 1.0) / 2.0) * PITCH;
    let mut pieces: Vec<Piece> = Vec::new();
    for l in 0..lines {
        for i in 0..posts {
            pieces.push(Piece {
                name: format!("{prefix}post_{l}_{i}"),
                mass: 0.05,
                colour: "#c8553d",
                round: false,
                children: vec![(cuboid([POST_WIDTH, POST_DEPTH, POST_HEIGHT]), [0.0, 0.0, POST_HEIGHT / 2.0])],
                goal: [x(i as f64), y(l as f64), 0.0],
                half: [POST_WIDTH / 2.0, POST_DEPTH / 2.0],
                grasp: POST_GRASP,
                // Fingers across the line: they never reach into the space between two posts.
                yaw: 0.0,
            });
        }
    }
    let post = |l: usize, i: usize| l * posts + i;
    let mut precedences = Vec::new();
    let first_beam = pieces.len();
    for l in 0..lines {
        for i in 0..posts - 1 {
            precedences.push((post(l, i), pieces.len(), Why::RestsOn));
            precedences.push((post(l, i + 1), pieces.len(), Why::RestsOn));
            pieces.push(Piece {
                name: format!("{prefix}beam_{l}_{i}"),
                mass: 0.05,
                colour: "#3b6ea5",
                round: false,
                children: vec![(cuboid([BEAM_LENGTH, BEAM_WIDTH, THICKNESS]), [0.0, 0.0, THICKNESS / 2.0])],
                goal: [x(i as f64 + 0.5), y(l as f64), POST_HEIGHT],
                half: [BEAM_LENGTH / 2.0, BEAM_WIDTH / 2.0],
                grasp: GRASP,
                yaw: 0.0,
            });
        }
    }
    let beam = |l: usize, i: usize| first_beam + l * (posts - 1) + i;
    let mut ties = Vec::new();
    for l in 0..lines - 1 {
        for i in 0..posts - 1 {
            precedences.push((beam(l, i), pieces.len(), Why::RestsOn));
            precedences.push((beam(l + 1, i), pieces.len(), Why::RestsOn));
            ties.push((pieces.len(), format!("{prefix}tie_{l}_{i}"), x(i as f64 + 0.5), y(l as f64 + 0.5)));
            pieces.push(Piece {
                name: format!("{prefix}tie_{l}_{i}"),
                mass: 0.05,
                colour: "#2a9d8f",
                round: false,
                children: vec![(cuboid([TIE_WIDTH, TIE_LENGTH, THICKNESS]), [0.0, 0.0, THICKNESS / 2.0])],
                goal: [x(i as f64 + 0.5), y(l as f64 + 0.5), POST_HEIGHT + THICKNESS],
                half: [TIE_WIDTH / 2.0, TIE_LENGTH / 2.0],
                grasp: GRASP,
                // Fingers along the lines, across the tie, at its middle: 18 mm clear of either beam.
                yaw: 90.0,
            });
        }
    }
    for ((tie, name, tx, ty), &height) in ties.into_iter().zip(stacks) {
        let mut below = tie;
        for k in 0..height {
            let z = POST_HEIGHT + 2.0 * THICKNESS + k as f64 * BLOCK_HEIGHT;
            let mut piece = block(format!("{name}_block_{k}"), tx, z, 90.0);
            piece.goal[1] = ty;
            precedences.push((below, pieces.len(), Why::RestsOn));
            below = pieces.len();
            pieces.push(piece);
        }
    }
    // A kit about as wide as it is deep: a grid is deep along y, and its kit in front of it would be too.
    let kit_columns = (pieces.len() as f64).sqrt().ceil() as usize;
    Row { pieces, precedences, kit_columns }
}

#[cfg(test)]
mod tests {
    use super::super::coupled::tests::check_key_map;
    use super::super::structured::tests::check_map;
    use super::super::structured::tests::{before_masks, closed_states, load};
    use super::super::{Coupled, Generated, MAX_COUPLED_PARTS, MIN_COUPLED_PARTS, coupled, default_rows};
    use super::*;

    /// (parts, seed, reachable states) of the grid cells in `BENCHMARKS.md`.
    const BENCHMARKED: [(usize, u64, u128); 6] = [
        (24, 0, 3_880),
        (24, 2, 3_838),
        (48, 0, 6_878_656),
        (48, 2, 6_907_816),
        (96, 0, 45_486_240_899_584),
        (96, 2, 46_530_026_219_232),
    ];

    /// The states of grid `g` of a cell by a transfer over its columns of posts: for each column the set of its
    /// posts in place; between two columns, over the beams that can stand there (those whose two posts are in
    /// place) in or out, each tie whose two beams are in adds its absence or its stack at any height, `2 + h`
    /// states.
    fn transfer(generated: &Generated, g: usize) -> u128 {
        let own = prefix(generated.groups.len(), g, "grid");
        let names: Vec<&str> = generated.groups[g].iter().filter_map(|n| n.strip_prefix(&own)).collect();
        let count = |start: &str| names.iter().filter(|n| n.starts_with(start)).count();
        let lines = count("post_") / (count("beam_0_") + 1);
        let gaps = count("beam_0_");
        let masks = 1usize << lines;
        let mut ways = vec![1u128; masks];
        for i in 0..gaps {
            let stack = |l: usize| count(&format!("tie_{l}_{i}_block_")) as u128;
            let mut next = vec![0u128; masks];
            for (a, &w) in ways.iter().enumerate() {
                for (b, slot) in next.iter_mut().enumerate() {
                    let standing = a & b;
                    // Every subset of the beams that can stand, with the ties each allows.
                    let mut beams = standing;
                    loop {
                        let ties: u128 =
                            (0..lines - 1).filter(|&l| beams >> l & 0b11 == 0b11).map(|l| 2 + stack(l)).product();
                        *slot += w * ties;
                        if beams == 0 {
                            break;
                        }
                        beams = (beams - 1) & standing;
                    }
                }
            }
            ways = next;
        }
        ways.iter().sum()
    }

    #[test]
    fn the_transfer_counts_the_closed_states_of_small_grids() {
        for (parts, seed) in [(12, 0), (13, 1), (15, 2), (19, 0)] {
            let generated = coupled(Coupled::Grid, parts, 1, seed);
            let cell = load(&generated);
            let masks = before_masks(&cell, &generated.precedences);
            assert_eq!(closed_states(&masks).len() as u128, transfer(&generated, 0), "{parts} parts, seed {seed}");
        }
    }

    /// The reachable states `BENCHMARKS.md` gives for the grid cells it measures (each with its default grids), by
    /// the transfer: a cell of several grids has the product of theirs.
    #[test]
    fn the_transfer_counts_the_measured_grids() {
        for (parts, seed, reachable) in BENCHMARKED {
            let generated = coupled(Coupled::Grid, parts, default_rows(Coupled::Grid, parts), seed);
            let product: u128 = (0..generated.groups.len()).map(|g| transfer(&generated, g)).product();
            assert_eq!(product, reachable, "{parts} parts, seed {seed}");
        }
    }

    #[test]
    fn every_size_has_a_grid_whose_ties_carry_its_blocks() {
        for parts in MIN_COUPLED_PARTS..=2 * MAX_COUPLED_PARTS {
            let shape = Shape::of(parts);
            assert!(shape.frame() <= parts, "{parts} parts: {shape:?}");
            assert!(parts - shape.frame() <= MAX_STACK * shape.ties(), "{parts} parts: {shape:?}");
            assert!(shape.lines >= 2 && shape.posts >= 2, "{parts} parts: {shape:?}");
        }
        assert_eq!(Shape::of(12), Shape { lines: 2, posts: 3 });
        assert_eq!(Shape::of(48), Shape { lines: 4, posts: 4 });
    }

    /// A 12-part grid (two lines of three posts) and one of 14 with stacks, by the key map and by the full map;
    /// and a 24-part grid of three lines, one group whose counts follow its precedences.
    #[test]
    fn the_twin_finds_one_group_whose_counts_follow_the_precedences() {
        for (parts, seed) in [(12, 0), (14, 1)] {
            let generated = coupled(Coupled::Grid, parts, 1, seed);
            check_key_map(&generated);
            check_map(&generated);
        }
        let generated = coupled(Coupled::Grid, 24, 1, 2);
        assert_eq!(Shape::of(24).lines, 3);
        assert_eq!(generated.groups.len(), 1);
        assert_eq!(check_key_map(&generated) as u128, transfer(&generated, 0));
    }
}
