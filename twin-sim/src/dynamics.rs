//! Dynamics where contact decides: the insertion that ends at release, and the settling after it.
//!
//! The handled part becomes a dynamic body held to a kinematic tool by a fixed joint (constraint-based, so it
//! can slip or jam when the part is pressed against something), the tool follows the release segment on its
//! trapezoidal profile along the same `ToolPath` the sweeps used, the joint is removed at release, and the part
//! is stepped until it rests or the cell's settle time runs out. Everything else is fixed: rapier's fixed bodies
//! with the scene's pieces. Pieces are inserted in scene order, so a run is bit-for-bit repeatable.

use ipc_types::cell::{Cell, Part};
use ipc_types::trajectory::Trapezoid;
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::math::Pose3;
use rapier3d_f64::prelude::{ColliderBuilder, FixedJointBuilder, PhysicsWorld, RigidBodyBuilder, SharedShape};

use crate::geometry::{angle_error, pieces, vector_to_glam};
use crate::motion::ToolPath;
use crate::scene::Scene;

/// Where the part ended up.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placement {
    pub pose: Pose3,
    /// How far the part moved in the grasp during the insertion (slip or jamming).
    pub slip: f64,
    pub at_rest: bool,
    /// Simulated time from release to rest (or to the settle limit).
    pub settle_time: f64,
    pub speed: f64,
    pub angular_speed: f64,
}

/// How many consecutive steps the part must be below the rest thresholds: about 50 ms at 240 Hz.
const REST_STEPS: u32 = 12;

/// How far past its tolerances a part may stray while settling before it counts as gone: a part this far off its
/// goal (a peg falling over, a plate tipping off its supports) does not come back, so simulating on is wasted.
pub(crate) const GONE_FACTOR: f64 = 10.0;

/// Added to the settling box when parts are chosen, beyond the part's own box checked at every step: rapier makes
/// contacts a little before bodies touch (its prediction distance), so a part must be in the scene before it can
/// be touched.
pub(crate) const CONTACT_REACH: f64 = 0.01;

/// Why the dynamics gave no placement.
#[derive(Debug)]
pub(crate) enum Unsettled {
    /// The part left `within`, the box the scene was built for (`locality`): the answer needs the full scene.
    LeftRegion,
    Failed(String),
}

impl From<String> for Unsettled {
    fn from(why: String) -> Unsettled {
        Unsettled::Failed(why)
    }
}

/// Runs the release segment `path` with the part held at `grip` (its pose in the tool frame), releases, settles.
/// Settling ends when the part rests, when it is clearly off its `goal`, or at the cell's settle limit. With
/// `within`, the part must be inside that box at the start of every step.
#[allow(clippy::too_many_arguments)]
pub(crate) fn insert_and_settle(
    cell: &Cell,
    scene: &Scene,
    part: &Part,
    grip: &Pose3,
    path: &ToolPath,
    profile: &Trapezoid,
    goal: &Pose3,
    within: Option<&Aabb>,
) -> Result<Placement, Unsettled> {
    let sim = &cell.simulation;
    let dt = 1.0 / sim.steps_per_second;
    let mut world = PhysicsWorld::new();
    world.gravity = vector_to_glam(&sim.gravity);
    world.integration_parameters.dt = dt;
    world.integration_parameters.length_unit = sim.length_unit;
    world.integration_parameters.num_solver_iterations = sim.solver_iterations as usize;
    // rapier's continuous collision detection sweeps any body it deems fast against the fixed ones with nonlinear
    // casts; a plate tipping off a pin spent 2 ms a step there. Parts here move millimetres per step, far less
    // than any part is thick, so discrete contacts at the cell's step rate are enough.
    world.integration_parameters.max_ccd_substeps = 0;

    let ground = world.insert_body(RigidBodyBuilder::fixed());
    // With a settling box, the world holds only what the part can touch from inside it: every scene that holds
    // the box's parts (the interaction set's, or the full one) then gives rapier the same bodies in the same
    // order, and the same answer to the last bit (the fixed body's colliders change its mass properties, and with
    // them the rounding of every contact).
    let reach = within.map(|b| b.loosened(CONTACT_REACH));
    for solid in scene.solids.iter().filter(|s| reach.is_none_or(|r| r.intersects(&s.aabb))) {
        let collider = ColliderBuilder::new(solid.shape.clone())
            .position(solid.pose)
            .friction(solid.friction)
            .restitution(solid.restitution);
        world.insert_collider(collider, Some(ground));
    }

    let tool = world.insert_body(RigidBodyBuilder::kinematic_position_based().pose(path.from));
    let start = path.from * *grip;
    let body = world.insert_body(RigidBodyBuilder::dynamic().pose(start).can_sleep(true));
    let shape = SharedShape::compound(pieces(&part.shape)?);
    let collider = ColliderBuilder::new(shape).mass(part.mass).friction(part.friction).restitution(part.restitution);
    let part_collider = world.insert_collider(collider, Some(body));
    let stays = |world: &PhysicsWorld| -> Result<(), Unsettled> {
        match within {
            Some(region) if !region.contains(&world.colliders[part_collider].compute_aabb()) => {
                Err(Unsettled::LeftRegion)
            }
            _ => Ok(()),
        }
    };
    let joint =
        world.insert_impulse_joint(tool, body, FixedJointBuilder::new().local_frame1(*grip).contacts_enabled(false));

    let steps = (profile.duration() * sim.steps_per_second).ceil() as usize;
    for k in 1..=steps {
        let fraction = profile.fraction_at(k as f64 * dt);
        world.bodies[tool].set_next_kinematic_position(path.at(fraction));
        crate::guard::in_time()?;
        world.step();
        check_finite(&world, body)?;
        stays(&world)?;
    }
    let held = path.to * *grip;
    let slip = (world.bodies[body].position().translation - held.translation).length();

    world.remove_impulse_joint(joint);
    let max_steps = (cell.limits.settle_time * sim.steps_per_second).ceil() as u32;
    let tolerances = &cell.tolerances;
    let mut calm = 0;
    let mut taken = 0;
    while taken < max_steps {
        crate::guard::in_time()?;
        world.step();
        taken += 1;
        check_finite(&world, body)?;
        let rb = &world.bodies[body];
        let slow = rb.linvel().length() < tolerances.rest_speed && rb.angvel().length() < tolerances.rest_angular_speed;
        calm = if slow { calm + 1 } else { 0 };
        if rb.is_sleeping() || calm >= REST_STEPS {
            break;
        }
        let pose = rb.position();
        let gone = (pose.translation - goal.translation).length() > GONE_FACTOR * tolerances.goal_position
            || angle_error(pose, goal, part.symmetry_axis) > GONE_FACTOR * tolerances.goal_angle;
        if gone {
            break;
        }
        // Checked last: a step that starts inside the box sees only what the box's scene holds (rapier makes its
        // contacts from where the step starts), so a part that ends outside it and is done, gone or at rest, has
        // its answer; one that goes on needs the full scene for its next step.
        stays(&world)?;
    }
    let rb = &world.bodies[body];
    let speed = rb.linvel().length();
    let angular_speed = rb.angvel().length();
    Ok(Placement {
        pose: *rb.position(),
        slip,
        at_rest: rb.is_sleeping() || calm >= REST_STEPS,
        settle_time: f64::from(taken) * dt,
        speed,
        angular_speed,
    })
}

fn check_finite(world: &PhysicsWorld, body: rapier3d_f64::prelude::RigidBodyHandle) -> Result<(), String> {
    if world.bodies[body].position().is_finite() {
        Ok(())
    } else {
        Err("the part's pose became non-finite during the simulation".into())
    }
}
