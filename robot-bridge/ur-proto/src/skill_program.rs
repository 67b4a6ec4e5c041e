//! The URScript program of one skill, and how programs are named: the one translation from the cell model to the
//! controller's language, shared by the bridge (which sends it) and the controller simulator (which recognises it).
//!
//! A skill's program sets the TCP to the gripper's tool point, moves straight (`movel`, no blending) from wherever
//! the tool is to the skill's first waypoint at the cell's transit speed and acceleration, then along each
//! demonstrated segment at the waypoint's speed and acceleration (clamped to the robot's limits); the gripper is
//! standard digital output [`GRIPPER_OUTPUT`] (True closes), each stroke followed by a `sleep` of the gripper's
//! actuation time. As in the timing model, a close always strokes and an open only when the fingers are closed,
//! so the program's own duration is the skill's nominal time. Poses are written in the robot's base frame.
//!
//! Programs are named `skill_K_TAG`: `K` the part id, `TAG` anything that makes the name unique (the bridge uses
//! its request id), so that the key messages of one run can be told from another's.

use ipc_types::PartId;
use ipc_types::cell::{Cell, GripperAction, Pose};
use ipc_types::trajectory::Trapezoid;
use nalgebra::{Translation3, UnitQuaternion, Vector3};

use crate::urscript::{Instruction, OutputBank, Program, ProgramKind, Statement, UrPose};

/// The standard digital output that closes the gripper.
pub const GRIPPER_OUTPUT: u8 = 0;

/// `skill_K_TAG`.
pub fn program_name(skill: PartId, tag: u64) -> String {
    format!("skill_{}_{tag}", skill.0)
}

/// The part id of a program named `skill_K` or `skill_K_...`.
pub fn skill_of(name: &str) -> Option<PartId> {
    let rest = name.strip_prefix("skill_")?;
    let digits = rest.split('_').next()?;
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) || (digits.len() > 1 && digits.starts_with('0'))
    {
        return None;
    }
    digits.parse::<u8>().ok().map(PartId)
}

/// A pose as URScript writes it (metres, rotation vector).
pub fn ur_pose(p: &Pose) -> UrPose {
    let t = p.translation.vector;
    let r = p.rotation.scaled_axis();
    [t.x, t.y, t.z, r.x, r.y, r.z]
}

/// A URScript pose as a transform.
pub fn from_ur_pose(p: &UrPose) -> Pose {
    Pose::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[3], p[4], p[5])),
    )
}

/// A world-frame pose of the cell in the robot's base frame.
pub fn in_base(cell: &Cell, world: &Pose) -> Pose {
    cell.robot.base.inverse() * world
}

fn statement(instruction: Instruction) -> Statement {
    Statement { line: 0, column: 0, instruction }
}

/// The program that runs `skill` from wherever the tool is.
pub fn skill_program(cell: &Cell, skill: PartId, name: String) -> Program {
    let robot = &cell.robot;
    let mut out = vec![statement(Instruction::SetTcp { pose: ur_pose(&cell.gripper.tool_point) })];
    let mut closed = false;
    for (j, w) in cell.skill(skill).waypoints.iter().enumerate() {
        let (v, a) = match (j, w.motion) {
            (0, _) | (_, None) => (robot.transit_speed, robot.transit_acceleration),
            (_, Some(m)) => (m.speed.min(robot.max_tool_speed), m.acceleration.min(robot.max_tool_acceleration)),
        };
        out.push(statement(Instruction::MoveL { pose: ur_pose(&in_base(cell, &w.pose)), a, v, t: 0.0, r: 0.0 }));
        let stroke = match w.gripper {
            GripperAction::Close => Some(true),
            GripperAction::Open if closed => Some(false),
            GripperAction::Open | GripperAction::Keep => None,
        };
        if let Some(close) = stroke {
            closed = close;
            out.push(statement(Instruction::SetDigitalOut {
                bank: OutputBank::Standard,
                pin: GRIPPER_OUTPUT,
                value: close,
            }));
            out.push(statement(Instruction::Sleep { seconds: cell.gripper.actuation_time }));
        }
    }
    Program { kind: ProgramKind::Def, name, statements: out }
}

/// The program that takes the tool home (the start of an episode), at the transit speed.
pub fn home_program(cell: &Cell, name: String) -> Program {
    let robot = &cell.robot;
    Program {
        kind: ProgramKind::Def,
        name,
        statements: vec![
            statement(Instruction::SetTcp { pose: ur_pose(&cell.gripper.tool_point) }),
            statement(Instruction::MoveL {
                pose: ur_pose(&in_base(cell, &robot.home)),
                a: robot.transit_acceleration,
                v: robot.transit_speed,
                t: 0.0,
                r: 0.0,
            }),
        ],
    }
}

/// How long `program` takes when it starts with the tool at `from` (base frame): each `movel` under the
/// trapezoidal profile, clamped to the robot's limits, and each `sleep`. For a skill program started at the end of
/// the previous skill this is the timing model's nominal time; the bridge derives its deadlines from it.
pub fn nominal_duration(cell: &Cell, program: &Program, from: &Pose) -> f64 {
    let robot = &cell.robot;
    let mut at = from.translation.vector;
    let mut total = 0.0;
    for s in &program.statements {
        match &s.instruction {
            Instruction::MoveL { pose, a, v, .. } => {
                let to = from_ur_pose(pose).translation.vector;
                let (v, a) = (v.min(robot.max_tool_speed), a.min(robot.max_tool_acceleration));
                total += Trapezoid::new((to - at).norm(), v, a).duration();
                at = to;
            }
            Instruction::Sleep { seconds } => total += seconds,
            _ => {}
        }
    }
    total
}

/// Where the program's last `movel` takes the tool (base frame).
pub fn final_target(program: &Program) -> Option<Pose> {
    program.statements.iter().rev().find_map(|s| match &s.instruction {
        Instruction::MoveL { pose, .. } => Some(from_ur_pose(pose)),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::urscript;
    use ipc_types::cell::builtin::cranfield;

    #[test]
    fn names_carry_the_skill() {
        assert_eq!(program_name(PartId(3), 17), "skill_3_17");
        assert_eq!(skill_of("skill_3_17"), Some(PartId(3)));
        assert_eq!(skill_of("skill_12"), Some(PartId(12)));
        for name in ["skill_", "skill_03", "skill_x", "skill_300", "home_1", "skill__1"] {
            assert_eq!(skill_of(name), None, "{name}");
        }
    }

    #[test]
    fn poses_convert_both_ways() {
        let p = from_ur_pose(&[0.1, -0.2, 0.3, 0.0, 3.0, 0.1]);
        let back = ur_pose(&p);
        for (a, b) in back.iter().zip([0.1, -0.2, 0.3, 0.0, 3.0, 0.1]) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn a_skill_program_moves_through_every_waypoint_and_strokes_the_gripper() {
        let cell = cranfield().unwrap().cell;
        let k = PartId(0);
        let program = skill_program(&cell, k, program_name(k, 1));
        let skill = cell.skill(k);
        let moves = program.statements.iter().filter(|s| matches!(s.instruction, Instruction::MoveL { .. })).count();
        assert_eq!(moves, skill.waypoints.len());
        let sleeps = program.statements.iter().filter(|s| matches!(s.instruction, Instruction::Sleep { .. })).count();
        assert_eq!(sleeps, 2, "one close at the grasp, one open at the release");
        // It is valid URScript of the subset.
        let text = program.to_script();
        let parsed = urscript::parse(&text).unwrap();
        assert_eq!(parsed.statements.len(), program.statements.len());
        // The first waypoint, in the base frame.
        let Instruction::MoveL { pose, .. } = program.statements[1].instruction else { panic!("not a move") };
        let world = cell.robot.base * from_ur_pose(&pose);
        assert!((world.translation.vector - skill.waypoints[0].pose.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn a_skill_programs_nominal_duration_is_the_cells() {
        let cell = cranfield().unwrap().cell;
        let model = ipc_types::trajectory::NominalTimes::new(&cell);
        let home = in_base(&cell, &cell.robot.home);
        for k in cell.part_ids() {
            let program = skill_program(&cell, k, program_name(k, 1));
            let from_home = nominal_duration(&cell, &program, &home);
            assert!((from_home - model.after(None, k)).abs() < 1e-9, "skill {}", k.0);
            let last = final_target(&program).expect("a skill moves");
            let end = in_base(&cell, &cell.skill(k).waypoints.last().expect("waypoints").pose);
            assert!((last.translation.vector - end.translation.vector).norm() < 1e-12);
        }
    }
}
