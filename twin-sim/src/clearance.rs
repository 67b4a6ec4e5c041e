//! How close the moving pieces come to the fixed world: the smallest distance of each pair along a motion.
//!
//! The cell's `tolerances.clearance` asks every moving piece to keep that distance from what it must not touch,
//! because the real cell is never the nominal one. A sweep (`sweep.rs`) only says whether pieces touch; this
//! measures the distance of the pairs that come within a horizon (the margin) and finds the smallest.
//!
//! On a straight segment the distance between a convex piece moving without turning and a fixed convex piece is
//! a convex function of the motion's fraction (the distance from a point on a line to their Minkowski
//! difference), so a golden-section search finds its minimum to well under a micrometre in a few dozen distance
//! queries. On a turning segment it is not convex: there the motion is advanced conservatively, never by more
//! than any point of the piece could gain on the smallest distance seen so far plus `TURNING_ACCURACY`, so the
//! answer is within that accuracy above the true minimum.

use parry3d_f64::bounding_volume::BoundingVolume;
use parry3d_f64::query;

use crate::motion::label_suffix;
use crate::scene::{Scene, Solid};
use crate::sweep::{Mover, swept_aabb};

/// How far above the true minimum a turning segment's answer may be, metres.
pub(crate) const TURNING_ACCURACY: f64 = 0.000_02;
/// A straight segment's search stops when its bracket moves no point by more than this, metres.
const STRAIGHT_ACCURACY: f64 = 1e-8;
/// Bounds on the queries of one pair, so that a degenerate motion cannot loop: far above what the accuracies need
/// on a segment of a few metres.
const MAX_STRAIGHT_STEPS: usize = 200;
const MAX_TURNING_STEPS: usize = 200_000;

/// Where a moving piece came closest to something it must not touch.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// Metres.
    pub distance: f64,
    /// The moving piece (`finger_left`, `palm`, or the carried part's name) and what it passed.
    pub pair: [String; 2],
    /// The segment (the move that ends at waypoint `segment`), or None for a finger stroke or a transit.
    pub segment: Option<usize>,
    pub segment_label: Option<String>,
    /// The waypoint of a finger stroke.
    pub waypoint: Option<usize>,
}

impl Clearance {
    /// Where it was, in words: "on segment 3 (descend)", "while closing at waypoint 2", "on the transit ...".
    pub fn place(&self) -> String {
        match (self.segment, self.waypoint) {
            (Some(s), _) => format!("on segment {s}{}", label_suffix(self.segment_label.as_deref())),
            (None, Some(w)) => {
                format!("at waypoint {w}{}", label_suffix(self.segment_label.as_deref()))
            }
            (None, None) => format!("on the {}", self.segment_label.as_deref().unwrap_or("transit")),
        }
    }
}

/// The closest a moving piece came to a fixed one.
#[derive(Debug, Clone)]
pub(crate) struct Near {
    pub mover: String,
    pub solid: usize,
    pub distance: f64,
    /// Fraction of the motion where the distance is smallest.
    pub at: f64,
}

/// The smallest distance under `horizon` between `movers` and the scene's solids along their motions, skipping
/// the pairs for which `ignore(mover_index, solid)` is true; None when every pair stays at least `horizon` apart.
/// Ties keep the first pair in mover then solid order, so the answer is the same on every run.
pub(crate) fn nearest(
    movers: &[Mover],
    scene: &Scene,
    ignore: &dyn Fn(usize, &Solid) -> bool,
    horizon: f64,
) -> Result<Option<Near>, String> {
    if horizon <= 0.0 {
        return Ok(None);
    }
    let mut best: Option<Near> = None;
    for (m, mover) in movers.iter().enumerate() {
        let (swept, reach) = swept_aabb(mover);
        let swept = swept.loosened(horizon);
        for (s, solid) in scene.solids.iter().enumerate() {
            if !swept.intersects(&solid.aabb) || ignore(m, solid) {
                continue;
            }
            crate::guard::in_time()?;
            let below = best.as_ref().map_or(horizon, |b| b.distance);
            if let Some((distance, at)) = closest(mover, solid, reach, below)?
                && distance < below
            {
                best = Some(Near { mover: mover.name.clone(), solid: s, distance, at });
            }
        }
    }
    Ok(best)
}

/// The smallest distance of one pair along the motion and where it is, if it can be under `below`.
fn closest(mover: &Mover, solid: &Solid, reach: f64, below: f64) -> Result<Option<(f64, f64)>, String> {
    let motion = &mover.motion;
    let distance = |t: f64| -> Result<f64, String> {
        let pose = motion.position_at_time(t);
        query::distance(&pose, &*mover.shape.0, &solid.pose, &*solid.shape.0)
            .map(|d| d.distance)
            .map_err(|_| format!("parry cannot measure the distance of {} to {}", mover.name, solid.name))
    };
    // How far any point of the piece moves per unit of the motion's fraction.
    let speed = motion.linvel.length() + motion.angvel.length() * reach;
    if speed <= 1e-15 {
        return Ok(Some((distance(0.0)?, 0.0)));
    }
    if motion.angvel.length() <= 1e-12 {
        straight(&distance, speed).map(Some)
    } else {
        turning(&distance, speed, below)
    }
}

/// Golden-section search of a convex distance over `[0, 1]`.
fn straight(distance: &dyn Fn(f64) -> Result<f64, String>, speed: f64) -> Result<(f64, f64), String> {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut a = hi - ratio * (hi - lo);
    let mut b = lo + ratio * (hi - lo);
    let (mut da, mut db) = (distance(a)?, distance(b)?);
    for _ in 0..MAX_STRAIGHT_STEPS {
        if (hi - lo) * speed <= STRAIGHT_ACCURACY {
            break;
        }
        crate::guard::in_time()?;
        // Ties move the upper end, so that of a flat stretch of minima the earliest is kept.
        if da <= db {
            hi = b;
            b = a;
            db = da;
            a = hi - ratio * (hi - lo);
            da = distance(a)?;
        } else {
            lo = a;
            a = b;
            da = db;
            b = lo + ratio * (hi - lo);
            db = distance(b)?;
        }
    }
    // The ends too: a minimum at an end is approached but never sampled by the bracket.
    let mut best = if da <= db { (da, a) } else { (db, b) };
    for t in [0.0, 1.0] {
        let d = distance(t)?;
        if d < best.0 || (d == best.0 && t < best.1) {
            best = (d, t);
        }
    }
    Ok(best)
}

/// Conservative advancement: from a sample at distance `d`, no point within `(d - floor) / speed` of the motion
/// can be closer than `floor`, the smallest distance so far (or `below`) less the accuracy.
fn turning(
    distance: &dyn Fn(f64) -> Result<f64, String>,
    speed: f64,
    below: f64,
) -> Result<Option<(f64, f64)>, String> {
    let mut best: Option<(f64, f64)> = None;
    let mut t = 0.0f64;
    for _ in 0..MAX_TURNING_STEPS {
        crate::guard::in_time()?;
        let d = distance(t)?;
        if d < best.map_or(below, |b| b.0) {
            best = Some((d, t));
        }
        if t >= 1.0 {
            return Ok(best);
        }
        let floor = best.map_or(below, |b| b.0) - TURNING_ACCURACY;
        let step = ((d - floor) / speed).max(TURNING_ACCURACY / speed);
        t = (t + step).min(1.0);
    }
    Err("the clearance along a turning segment did not converge".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_straight_search_finds_the_minimum_of_a_convex_distance_and_its_ends() {
        let v = |t: f64| -> Result<f64, String> { Ok((t - 0.3).abs() * 0.2 + 0.001) };
        let (d, at) = straight(&v, 0.2).unwrap_or_else(|e| panic!("{e}"));
        assert!((d - 0.001).abs() < 1e-8, "{d}");
        assert!((at - 0.3).abs() < 1e-6, "{at}");
        let falling = |t: f64| -> Result<f64, String> { Ok(0.01 - 0.005 * t) };
        let (d, at) = straight(&falling, 0.005).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((d, at), (0.005, 1.0));
    }

    #[test]
    fn conservative_advancement_does_not_step_over_a_narrow_dip() {
        // A dip 0.5 mm deep and 1 mm wide in a motion of 100 mm: slopes of 1, as fast as the points move.
        let dip = |t: f64| -> Result<f64, String> { Ok(0.002f64.min(0.0015 + ((t - 0.6) * 0.1).abs())) };
        let found = turning(&dip, 0.1, 0.01).unwrap_or_else(|e| panic!("{e}"));
        let (d, at) = found.unwrap_or_else(|| panic!("the dip is under the horizon"));
        assert!(d - 0.0015 <= TURNING_ACCURACY && d >= 0.0015, "{d}");
        assert!((at - 0.6).abs() < 0.001, "{at}");
        assert_eq!(turning(&dip, 0.1, 0.001).unwrap_or_else(|e| panic!("{e}")), None);
    }
}
