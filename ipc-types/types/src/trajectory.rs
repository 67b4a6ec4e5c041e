//! How long a straight tool move takes: the trapezoidal velocity profile.
//!
//! The twin (to decide `waypoint_timeout` and to drive its kinematic gripper), the simulated controller and the
//! timing model all use this one profile, so that a move's shape in time is defined once. A move accelerates at
//! `acceleration` up to `speed`, cruises, and brakes symmetrically; a move too short to reach `speed` is a
//! triangle.
//!
//! [`NominalTimes`] applies it to a cell's skills: the duration of each skill and of each transit as the cell alone
//! says (docs/controller.md, "nominal"), which is the twin's own estimate and what a controller's time is measured
//! against.

use crate::cell::{Cell, GripperAction, Pose};
use crate::ids::PartId;

/// The controller time a program of nominal time `nominal_s` may take before it is a timeout: generous against the
/// hidden slowdowns, the pair terms and the noise of a real controller (together well under 1.5 of nominal), with a
/// floor for very short programs. The bridge stops a program past it; the planner learns no time above it.
pub fn program_budget_s(nominal_s: f64) -> f64 {
    nominal_s * 1.5 + 2.0
}

/// The time profile of one straight move of `length` metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trapezoid {
    length: f64,
    /// The peak speed actually reached (below the limit on short moves).
    peak: f64,
    acceleration: f64,
    accel_time: f64,
    cruise_time: f64,
}

impl Trapezoid {
    /// The profile of a move of `length` with the given limits (both must be positive).
    pub fn new(length: f64, speed: f64, acceleration: f64) -> Trapezoid {
        let length = length.max(0.0);
        // Distance needed to reach `speed` and brake again.
        let ramp = speed * speed / acceleration;
        let (peak, accel_time, cruise_time) = if length >= ramp {
            (speed, speed / acceleration, (length - ramp) / speed)
        } else {
            let peak = (length * acceleration).sqrt();
            (peak, peak / acceleration, 0.0)
        };
        Trapezoid { length, peak, acceleration, accel_time, cruise_time }
    }

    pub fn duration(&self) -> f64 {
        2.0 * self.accel_time + self.cruise_time
    }

    pub fn length(&self) -> f64 {
        self.length
    }

    /// The fraction of the move covered after `t` seconds, in `[0, 1]`.
    pub fn fraction_at(&self, t: f64) -> f64 {
        if self.length <= 0.0 {
            return 1.0;
        }
        let t = t.clamp(0.0, self.duration());
        let a = self.acceleration;
        let distance = if t <= self.accel_time {
            0.5 * a * t * t
        } else if t <= self.accel_time + self.cruise_time {
            0.5 * a * self.accel_time * self.accel_time + self.peak * (t - self.accel_time)
        } else {
            let remaining = self.duration() - t;
            self.length - 0.5 * a * remaining * remaining
        };
        (distance / self.length).clamp(0.0, 1.0)
    }
}

/// The nominal durations of one cell's skills: what can be computed from the cell alone, without a controller.
#[derive(Debug, Clone, PartialEq)]
pub struct NominalTimes {
    /// Each skill's own motion (segments and gripper), by part id.
    skill: Vec<f64>,
    /// The transit into skill `k`: `transit[j + 1][k]`, row 0 from home.
    transit: Vec<Vec<f64>>,
}

impl NominalTimes {
    pub fn new(cell: &Cell) -> NominalTimes {
        let skill = cell.part_ids().map(|k| skill_nominal(cell, k)).collect();
        let transit = std::iter::once(None)
            .chain(cell.part_ids().map(Some))
            .map(|from| cell.part_ids().map(|to| transit_nominal(cell, from, to)).collect())
            .collect();
        NominalTimes { skill, transit }
    }

    pub fn part_count(&self) -> usize {
        self.skill.len()
    }

    /// Skill `skill` after `prev` (None: the first skill, from home): the transit into it plus its own motion.
    ///
    /// # Panics
    /// If either id is not a part of the cell the times were computed for.
    pub fn after(&self, prev: Option<PartId>, skill: PartId) -> f64 {
        self.transit(prev, skill) + self.skill(skill)
    }

    /// The skill's own motion, without the transit into it.
    pub fn skill(&self, skill: PartId) -> f64 {
        self.skill[skill.index()]
    }

    /// The transit from the end of `prev` (None: home) to the start of `skill`.
    pub fn transit(&self, prev: Option<PartId>, skill: PartId) -> f64 {
        self.transit[prev.map_or(0, |p| p.index() + 1)][skill.index()]
    }
}

/// The nominal time of a skill's own motion: every segment under the trapezoid profile, and the gripper's strokes.
pub fn skill_nominal(cell: &Cell, skill: PartId) -> f64 {
    let robot = &cell.robot;
    let waypoints = &cell.skill(skill).waypoints;
    let mut total = 0.0;
    let mut closed = false;
    for (j, w) in waypoints.iter().enumerate() {
        if let (Some(m), Some(prev)) = (w.motion, j.checked_sub(1).and_then(|p| waypoints.get(p))) {
            let length = distance(&prev.pose, &w.pose);
            total += Trapezoid::new(
                length,
                m.speed.min(robot.max_tool_speed),
                m.acceleration.min(robot.max_tool_acceleration),
            )
            .duration();
        }
        // As the twin does: a close always strokes, an open only when the fingers are closed.
        match w.gripper {
            GripperAction::Close => {
                total += cell.gripper.actuation_time;
                closed = true;
            }
            GripperAction::Open if closed => {
                total += cell.gripper.actuation_time;
                closed = false;
            }
            GripperAction::Open | GripperAction::Keep => {}
        }
    }
    total
}

/// The nominal time of the straight transit from the end of `from` (None: home) to the start of `to`.
pub fn transit_nominal(cell: &Cell, from: Option<PartId>, to: PartId) -> f64 {
    let robot = &cell.robot;
    let start = from.and_then(|f| cell.skill(f).waypoints.last()).map_or(robot.home, |w| w.pose);
    let end = cell.skill(to).waypoints.first().map_or(robot.home, |w| w.pose);
    Trapezoid::new(distance(&start, &end), robot.transit_speed, robot.transit_acceleration).duration()
}

fn distance(a: &Pose, b: &Pose) -> f64 {
    (b.translation.vector - a.translation.vector).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_move_cruises() {
        // 1 m at 0.5 m/s with 1 m/s²: 0.5 s up, 0.5 s down (0.25 m each), 1.5 s cruise.
        let p = Trapezoid::new(1.0, 0.5, 1.0);
        assert!((p.duration() - 2.5).abs() < 1e-12);
        assert!((p.fraction_at(0.5) - 0.125).abs() < 1e-12);
        assert!((p.fraction_at(1.25) - 0.5).abs() < 1e-12);
        assert_eq!(p.fraction_at(10.0), 1.0);
    }

    #[test]
    fn a_short_move_is_a_triangle() {
        // 0.01 m with 1 m/s² never reaches 0.5 m/s: peak 0.1 m/s after 0.1 s.
        let p = Trapezoid::new(0.01, 0.5, 1.0);
        assert!((p.duration() - 0.2).abs() < 1e-12);
        assert!((p.fraction_at(0.1) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_zero_length_move_takes_no_time() {
        let p = Trapezoid::new(0.0, 0.5, 1.0);
        assert_eq!(p.duration(), 0.0);
        assert_eq!(p.fraction_at(0.0), 1.0);
    }
}
