//! Exact continuous sweeps of moving pieces against the fixed world, and how deep they go.
//!
//! A sweep first finds the time of first touch with parry's shape casts (linear when the segment does not turn,
//! nonlinear when it does), which are continuous: no thin obstacle is stepped over. Touching is not yet a
//! collision (a fingertip may graze a surface); from the first touch on, the penetration depth is measured at
//! fine steps along the rest of the motion, and a pair whose depth exceeds the tolerance is a collision. The
//! earliest such collision is reported, with the deepest penetration of that pair along the motion.

use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::Vector;
use parry3d_f64::query::{self, NonlinearRigidMotion, ShapeCastOptions};
use parry3d_f64::shape::SharedShape;

use crate::scene::{Scene, Solid};

/// A convex piece that moves during the sweep.
#[derive(Clone)]
pub(crate) struct Mover {
    /// As evidence names it: `finger_left`, `palm`, or the carried part's name.
    pub name: String,
    pub motion: NonlinearRigidMotion,
    pub shape: SharedShape,
}

/// A collision found by a sweep.
#[derive(Debug, Clone)]
pub(crate) struct Hit {
    pub mover: String,
    pub solid: usize,
    /// Fraction of the motion at the first touch.
    pub time_of_impact: f64,
    /// Fraction at which the depth first exceeded the tolerance.
    pub exceeded_at: f64,
    /// Deepest penetration of this pair along the motion.
    pub depth: f64,
}

/// How finely depth is sampled: at most this much motion of any point between two samples.
const DEPTH_STEP: f64 = 0.000_25;
const MAX_DEPTH_SAMPLES: usize = 4000;

/// The earliest collision deeper than `tolerance` between `movers` and the scene's solids, skipping the pairs for
/// which `ignore(mover_index, solid)` is true.
pub(crate) fn sweep(
    movers: &[Mover],
    scene: &Scene,
    ignore: &dyn Fn(usize, &Solid) -> bool,
    tolerance: f64,
) -> Result<Option<Hit>, String> {
    let mut earliest: Option<Hit> = None;
    for (m, mover) in movers.iter().enumerate() {
        let (swept, reach) = swept_aabb(mover);
        for (s, solid) in scene.solids.iter().enumerate() {
            if !swept.intersects(&solid.aabb) || ignore(m, solid) {
                continue;
            }
            crate::guard::in_time()?;
            let Some(toi) = first_touch(mover, solid)? else {
                continue;
            };
            if let Some(hit) = depth_after(mover, solid, s, toi, reach, tolerance)?
                && earliest.as_ref().is_none_or(|e| hit.exceeded_at < e.exceeded_at)
            {
                earliest = Some(hit);
            }
        }
    }
    Ok(earliest)
}

/// A box around everything the mover covers, and the farthest any of its points lies from the motion's pivot.
pub(crate) fn swept_aabb(mover: &Mover) -> (Aabb, f64) {
    let motion = &mover.motion;
    let start = mover.shape.compute_aabb(&motion.start);
    let end_pose = motion.position_at_time(1.0);
    let end = mover.shape.compute_aabb(&end_pose);
    let sphere = mover.shape.compute_bounding_sphere(&motion.start);
    let pivot = motion.start.transform_point(motion.local_center);
    let reach = (sphere.center - pivot).length() + sphere.radius;
    if motion.angvel.length() <= 1e-12 {
        return (start.merged(&end), reach);
    }
    // Turning: every point stays within `reach` of the pivot, which moves on a straight line.
    let pivot_end = pivot + motion.linvel;
    let line = Aabb::new(pivot.min(pivot_end), pivot.max(pivot_end)).loosened(reach);
    (line.merged(&start).merged(&end), reach)
}

fn first_touch(mover: &Mover, solid: &Solid) -> Result<Option<f64>, String> {
    let motion = &mover.motion;
    let hit = if motion.angvel.length() <= 1e-12 {
        let options = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: 0.0,
            stop_at_penetration: true,
            compute_impact_geometry_on_penetration: false,
        };
        query::cast_shapes(
            &motion.start,
            motion.linvel,
            &*mover.shape.0,
            &solid.pose,
            Vector::ZERO,
            &*solid.shape.0,
            options,
        )
    } else {
        let fixed = crate::motion::standing(solid.pose);
        query::cast_shapes_nonlinear(motion, &*mover.shape.0, &fixed, &*solid.shape.0, 0.0, 1.0, true)
    };
    match hit {
        Ok(hit) => Ok(hit.map(|h| h.time_of_impact.clamp(0.0, 1.0))),
        Err(_) => Err(format!("parry cannot sweep {} against {}", mover.name, solid.name)),
    }
}

fn depth_after(
    mover: &Mover,
    solid: &Solid,
    index: usize,
    toi: f64,
    reach: f64,
    tolerance: f64,
) -> Result<Option<Hit>, String> {
    let motion = &mover.motion;
    let travel = (motion.linvel.length() + motion.angvel.length() * reach) * (1.0 - toi);
    let samples = ((travel / DEPTH_STEP).ceil() as usize).clamp(1, MAX_DEPTH_SAMPLES);
    let mut deepest = 0.0f64;
    let mut exceeded_at = None;
    for k in 0..=samples {
        crate::guard::in_time()?;
        let t = toi + (1.0 - toi) * k as f64 / samples as f64;
        let pose = motion.position_at_time(t);
        let contact = query::contact(&pose, &*mover.shape.0, &solid.pose, &*solid.shape.0, 0.0)
            .map_err(|_| format!("parry cannot measure contact of {} with {}", mover.name, solid.name))?;
        if let Some(c) = contact {
            let depth = -c.dist;
            deepest = deepest.max(depth);
            if depth > tolerance && exceeded_at.is_none() {
                exceeded_at = Some(t);
            }
        }
    }
    Ok(exceeded_at.map(|at| Hit {
        mover: mover.name.clone(),
        solid: index,
        time_of_impact: toi,
        exceeded_at: at,
        depth: deepest,
    }))
}
