//! Placement error: the perturbed copies of the cell that a skill must also succeed in.
//!
//! The real cell is never the nominal one: a part lies a millimetre off where the kit file says. A cell's
//! `[uncertainty]` asks the twin to judge each skill in `samples` copies of the cell whose parts' kit poses are
//! shifted in x and y by up to `position` and turned about the vertical by up to `angle`. The robot still follows
//! the demonstrated waypoints, so the fingers close on a part that is not where the demonstration had it: the
//! closing centres it across the fingers, the error along them is carried to the goal.
//!
//! Each part's offset in a sample is a function of the seed, the sample's index and the part alone (a counter hash,
//! `unit_offset`), never of the state or of the order of evaluations, so the same cell, state and skill always give
//! the same outcome, and an offset moves a part the same way whichever key it is evaluated in. The interaction
//! sets are dilated by the largest displacement an offset can give a point of a part (`reach`), so a part outside
//! a skill's set stays out of reach of every query in every sample, and locality stays exact.
//!
//! Only kit poses are perturbed: a part assembled before sits at its goal in every sample. A placed part away from
//! its goal needs the scene to hold it apart from the goal the moving part is checked against.

use ipc_types::cell::Uncertainty;
use parry3d_f64::math::{Pose3, Rot3, Vector};

use crate::shapes::Shapes;

/// One part's offset in one sample, as fractions of the declared error: each in [-1, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct UnitOffset {
    pub x: f64,
    pub y: f64,
    pub turn: f64,
}

/// The offset of `part` in sample `sample` of a cell seeded with `seed`.
pub(crate) fn unit_offset(seed: u64, sample: u32, part: usize) -> UnitOffset {
    let base = seed ^ (u64::from(sample) << 32) ^ (part as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    let draw = |k: u64| {
        let bits = splitmix64(base.wrapping_add(k.wrapping_mul(0xbf58_476d_1ce4_e5b9)));
        // 53 random bits as a fraction in [0, 1), then onto [-1, 1).
        (bits >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    UnitOffset { x: draw(1), y: draw(2), turn: draw(3) }
}

/// A 64-bit mixing function: consecutive inputs give unrelated outputs.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Where each part waits in sample `sample`, with the declared error scaled by `scale` (1: as declared).
pub(crate) fn perturbed_initials(shapes: &Shapes<'_>, u: &Uncertainty, sample: u32, scale: f64) -> Vec<Pose3> {
    shapes
        .cell()
        .part_ids()
        .map(|id| {
            let o = unit_offset(u.seed, sample, id.index());
            let nominal = shapes.initial(id);
            let shift = Vector::new(o.x * u.position * scale, o.y * u.position * scale, 0.0);
            let turn = Rot3::from_rotation_z(o.turn * u.angle * scale);
            Pose3::from_parts(nominal.translation + shift, (turn * nominal.rotation).normalize())
        })
        .collect()
}

/// The farthest an offset within `u` can move any point of any part: the shift's diagonal and the turn's arc at
/// the part's farthest point from its origin.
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
    u.position * std::f64::consts::SQRT_2 + u.angle * radius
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_offset_depends_on_its_seed_sample_and_part_alone_and_covers_its_range() {
        assert_eq!(unit_offset(7, 3, 2), unit_offset(7, 3, 2));
        assert_ne!(unit_offset(7, 3, 2), unit_offset(7, 3, 1));
        assert_ne!(unit_offset(7, 3, 2), unit_offset(7, 2, 2));
        assert_ne!(unit_offset(7, 3, 2), unit_offset(8, 3, 2));
        let draws: Vec<f64> =
            (0..200).flat_map(|s| (0..8).map(move |p| unit_offset(0, s, p))).flat_map(|o| [o.x, o.y, o.turn]).collect();
        assert!(draws.iter().all(|d| (-1.0..1.0).contains(d)));
        // Spread over the range, both signs and near both ends: not a constant or a narrow band.
        assert!(draws.iter().any(|d| *d < -0.9) && draws.iter().any(|d| *d > 0.9));
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        assert!(mean.abs() < 0.05, "{mean}");
    }
}
