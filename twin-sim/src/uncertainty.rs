//! Placement error: the perturbed copies of the cell that a skill must also succeed in.
//!
//! The real cell is never the nominal one: a part lies a millimetre off where the kit file says, and a part
//! assembled before sits a little away from its goal. A cell's `[uncertainty]` asks the twin to judge each skill in
//! `samples` copies of the cell whose parts' kit poses are shifted in x and y by up to `position` and turned about
//! the vertical by up to `angle`, and whose placed parts (those in the state) sit shifted in x and y by up to
//! `placed_position` from their goals. The robot still follows the demonstrated waypoints, so the fingers close on
//! a part that is not where the demonstration had it: the closing centres it across the fingers, the error along
//! them is carried to the goal. The skill's own part is still judged against its nominal goal: that is where the
//! program sends it.
//!
//! A placed part's offset is its own draw, not its kit offset carried along: where a part ends up is set by what
//! it was put into (the seat's play, the chamfer that took up the error along the fingers, how it settled), not by
//! where it lay in the kit, and a part that passed its own skill is within the goal tolerance whatever its kit
//! error was (so `placed_position` may not exceed `tolerances.goal_position`). The twin does not carry the rest pose
//! a part's own evaluation found into later keys either: that would make an answer a function of the order of
//! evaluations, not of the key. An independent, bounded offset per sample and part is the simple honest model.
//! The placed offset is a shift alone: a turn would need a declared angle of its own, and the goal tolerance
//! bounds the shift that matters first.
//!
//! Each part's offsets in a sample are a function of the seed, the sample's index and the part alone (a counter
//! hash, `unit_offset`), never of the state or of the order of evaluations, so the same cell, state and skill always
//! give the same outcome, and an offset moves a part the same way whichever key it is evaluated in. The interaction
//! sets are dilated by the largest displacement an offset can give a point of a part, kit or placed (`reach`), so a
//! part outside a skill's set stays out of reach of every query in every sample, and locality stays exact.

use ipc_types::AssemblyState;
use ipc_types::cell::{Cell, Uncertainty};
use parry3d_f64::math::{Pose3, Rot3, Vector};

use crate::shapes::Shapes;

/// One part's offsets in one sample, as fractions of the declared error: each in [-1, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct UnitOffset {
    /// Of its kit pose.
    pub x: f64,
    pub y: f64,
    pub turn: f64,
    /// Of its pose once placed, from its goal: draws of their own (the header says why).
    pub placed_x: f64,
    pub placed_y: f64,
}

/// The offset of `part` in sample `sample` of a cell seeded with `seed`.
pub(crate) fn unit_offset(seed: u64, sample: u32, part: usize) -> UnitOffset {
    let base = seed ^ (u64::from(sample) << 32) ^ (part as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let draw = |k: u64| {
        let bits = splitmix64(base.wrapping_add(k.wrapping_mul(0xbf58_476d_1ce4_e5b9)));
        // 53 random bits as a fraction in [0, 1), then onto [-1, 1).
        (bits >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    UnitOffset { x: draw(1), y: draw(2), turn: draw(3), placed_x: draw(4), placed_y: draw(5) }
}

/// A 64-bit mixing function: consecutive inputs give unrelated outputs.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The shapes of sample `sample`, with the declared error scaled by `scale` (1: as declared): each part waiting at
/// its perturbed kit pose and sitting, once placed, at its perturbed goal (at its goal without a placed error).
pub(crate) fn perturbed<'a>(shapes: &Shapes<'a>, u: &Uncertainty, sample: u32, scale: f64) -> Shapes<'a> {
    let ids = || shapes.cell().part_ids();
    let initial = ids()
        .map(|id| {
            let o = unit_offset(u.seed, sample, id.index());
            let nominal = shapes.initial(id);
            let shift = Vector::new(o.x * u.position * scale, o.y * u.position * scale, 0.0);
            let turn = Rot3::from_rotation_z(o.turn * u.angle * scale);
            Pose3::from_parts(nominal.translation + shift, (turn * nominal.rotation).normalize())
        })
        .collect();
    let placed = ids()
        .map(|id| {
            let nominal = *shapes.placed(id);
            if u.placed_position <= 0.0 {
                // Bit for bit the goal: a cell that declares no placed error judges placed parts as before.
                return nominal;
            }
            let o = unit_offset(u.seed, sample, id.index());
            let shift =
                Vector::new(o.placed_x * u.placed_position * scale, o.placed_y * u.placed_position * scale, 0.0);
            Pose3::from_parts(nominal.translation + shift, nominal.rotation)
        })
        .collect();
    shapes.with_poses(initial, placed)
}

/// The farthest an offset within `u` can move any point of any part: in the kit, the shift's diagonal and the
/// turn's arc at the part's farthest point from its origin; once placed, the placed shift's diagonal.
pub(crate) fn reach(shapes: &Shapes<'_>, u: &Uncertainty) -> f64 {
    let radius = shapes
        .cell()
        .part_ids()
        .flat_map(|id| shapes.part_pieces(id).iter())
        .map(|(local, shape)| {
            let sphere = shape.compute_bounding_sphere(local);
            sphere.center.length() + sphere.radius
        })
        .fold(0.0f64, f64::max);
    // A turn moves a point along a chord no longer than its arc.
    let kit = u.position * std::f64::consts::SQRT_2 + u.angle * radius;
    kit.max(u.placed_position * std::f64::consts::SQRT_2)
}

/// The offset of one part in words: "kit pose off by +0.62 mm in x, -0.31 mm in y, turned 0.12°".
pub(crate) fn describe(u: &Uncertainty, sample: u32, part: usize, scale: f64) -> String {
    let o = unit_offset(u.seed, sample, part);
    let mut words = format!(
        "kit pose off by {:+.2} mm in x, {:+.2} mm in y",
        o.x * u.position * scale * 1000.0,
        o.y * u.position * scale * 1000.0
    );
    if u.angle > 0.0 {
        words.push_str(&format!(", turned {:+.2}°", (o.turn * u.angle * scale).to_degrees()));
    }
    words
}

/// Where the placed parts `placed` sit in sample `sample`, in words: "wall placed +0.41 mm in x, -0.87 mm in y off
/// its goal; ...". Empty without a placed error or without placed parts.
pub(crate) fn describe_placed(cell: &Cell, u: &Uncertainty, sample: u32, placed: AssemblyState) -> String {
    if u.placed_position <= 0.0 {
        return String::new();
    }
    cell.part_ids()
        .filter(|id| placed.contains(*id))
        .map(|id| {
            let o = unit_offset(u.seed, sample, id.index());
            format!(
                "{} placed {:+.2} mm in x, {:+.2} mm in y off its goal",
                cell.part(id).name,
                o.placed_x * u.placed_position * 1000.0,
                o.placed_y * u.placed_position * 1000.0
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_offset_depends_on_its_seed_sample_and_part_alone_and_covers_its_range() {
        assert_eq!(unit_offset(7, 3, 2), unit_offset(7, 3, 2));
        assert_ne!(unit_offset(7, 3, 2), unit_offset(7, 3, 1));
        assert_ne!(unit_offset(7, 3, 2), unit_offset(7, 2, 2));
        assert_ne!(unit_offset(7, 3, 2), unit_offset(8, 3, 2));
        let draws: Vec<f64> = (0..200)
            .flat_map(|s| (0..8).map(move |p| unit_offset(0, s, p)))
            .flat_map(|o| [o.x, o.y, o.turn, o.placed_x, o.placed_y])
            .collect();
        assert!(draws.iter().all(|d| (-1.0..1.0).contains(d)));
        // Spread over the range, both signs and near both ends: not a constant or a narrow band.
        assert!(draws.iter().any(|d| *d < -0.9) && draws.iter().any(|d| *d > 0.9));
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        assert!(mean.abs() < 0.05, "{mean}");
        // The placed offset is a draw of its own, not the kit offset again: across many they are uncorrelated.
        let pairs: Vec<(f64, f64)> =
            (0..400).flat_map(|s| (0..8).map(move |p| unit_offset(0, s, p))).map(|o| (o.x, o.placed_x)).collect();
        let correlation = pairs.iter().map(|(a, b)| a * b).sum::<f64>() / pairs.len() as f64 * 3.0;
        assert!(correlation.abs() < 0.1, "{correlation}");
        assert!(pairs.iter().all(|(a, b)| a != b));
    }
}
