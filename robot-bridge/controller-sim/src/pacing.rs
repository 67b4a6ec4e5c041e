//! How long the simulated robot takes: the timing model of docs/controller.md applied to the programs it runs.
//!
//! A program's own motion is timed exactly as the program says (each `movel` under the trapezoidal profile of
//! [`ipc_types::trajectory::Trapezoid`], each `sleep` as written). A program that runs a skill of the cell
//! (named `skill_K...`, see [`ur_proto::skill_program`]) is then stretched, uniformly in time, by
//! `observed / nominal` of [`TimingModel`]: the controller's hidden parameters and the noise, drawn in program order
//! from the seed. A skill program as [`ur_proto::skill_program::skill_program`] writes it lasts its nominal time
//! before stretching, so on the controller clock it lasts exactly the model's observed time. Other programs (a move
//! home, a test's own script) run at their nominal time.
//!
//! The previous skill, which the model's transit and pair terms depend on, is read from where the tool stands
//! when the program starts: at the last waypoint of the skill that last completed (or of any skill), or at home
//! (the first skill of an episode).

use ipc_types::PartId;
use ipc_types::cell::{Cell, Pose};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

use crate::timing::TimingModel;
use ur_proto::skill_program::in_base;

/// How close (metres) the tool must stand to a waypoint to be "there".
const AT_WAYPOINT: f64 = 1e-3;

/// Separates the noise stream from the hidden parameters drawn from the same seed.
const NOISE_STREAM: u64 = 0x6e6f_6973_6500_0001;

#[derive(Debug)]
pub struct Pacing {
    model: TimingModel,
    noise: ChaCha8Rng,
    /// Home, in the base frame.
    home: Pose,
    /// Each skill's last waypoint, in the base frame.
    skill_ends: Vec<Pose>,
    pub max_tool_speed: f64,
    pub max_tool_acceleration: f64,
}

impl Pacing {
    /// The pacing of the controller seeded `seed`; its noise from `noise_seed` when given (so that a run can meet
    /// the robot of an in-process experiment), else from a stream of `seed`.
    pub fn new(cell: &Cell, seed: u64, noise_seed: Option<u64>, noise_sigma: f64) -> Pacing {
        Pacing {
            model: TimingModel::new(cell, seed).with_noise(noise_sigma),
            noise: ChaCha8Rng::seed_from_u64(noise_seed.unwrap_or(seed ^ NOISE_STREAM)),
            home: in_base(cell, &cell.robot.home),
            skill_ends: cell
                .part_ids()
                .map(|k| in_base(cell, &cell.skill(k).waypoints.last().map_or(cell.robot.home, |w| w.pose)))
                .collect(),
            max_tool_speed: cell.robot.max_tool_speed,
            max_tool_acceleration: cell.robot.max_tool_acceleration,
        }
    }

    pub fn model(&self) -> &TimingModel {
        &self.model
    }

    /// Home in the base frame: where the tool starts.
    pub fn home(&self) -> Pose {
        self.home
    }

    /// The skill whose end the tool stands at (preferring `last_completed`), or None (home, or anywhere else).
    pub fn previous(&self, tool: &Pose, last_completed: Option<PartId>) -> Option<PartId> {
        let at = |p: &Pose| (p.translation.vector - tool.translation.vector).norm() <= AT_WAYPOINT;
        if let Some(j) = last_completed.filter(|j| self.skill_ends.get(j.index()).is_some_and(at)) {
            return Some(j);
        }
        if at(&self.home) {
            return None;
        }
        self.skill_ends.iter().position(at).and_then(|i| u8::try_from(i).ok()).map(PartId)
    }

    /// The time stretch of one program: `observed / nominal` for a skill of the cell, 1 otherwise. Each skill
    /// program draws the noise once, in the order the programs run.
    pub fn stretch(&mut self, skill: Option<PartId>, previous: Option<PartId>) -> f64 {
        let Some(k) = skill.filter(|k| k.index() < self.model.part_count()) else { return 1.0 };
        let nominal = self.model.nominal(previous, k);
        let observed = self.model.sample(previous, k, &mut self.noise);
        if nominal > 0.0 { observed / nominal } else { 1.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::cell::builtin::cranfield;

    #[test]
    fn the_previous_skill_is_read_from_the_tool_pose() {
        let cell = cranfield().unwrap().cell;
        let p = Pacing::new(&cell, 1, None, 0.02);
        assert_eq!(p.previous(&p.home(), None), None);
        let end0 = in_base(&cell, &cell.skill(PartId(0)).waypoints.last().unwrap().pose);
        assert_eq!(p.previous(&end0, None), Some(PartId(0)));
        assert_eq!(p.previous(&end0, Some(PartId(0))), Some(PartId(0)));
        let nowhere = Pose::translation(9.0, 9.0, 9.0);
        assert_eq!(p.previous(&nowhere, Some(PartId(0))), None);
    }

    #[test]
    fn skills_stretch_by_the_models_observed_time_and_others_not_at_all() {
        let cell = cranfield().unwrap().cell;
        let mut quiet = Pacing::new(&cell, 3, None, 0.0);
        let k = PartId(2);
        let expected = quiet.model().expected(Some(PartId(0)), k) / quiet.model().nominal(Some(PartId(0)), k);
        // The observed time is on the controller clock's microsecond grid.
        assert!((quiet.stretch(Some(k), Some(PartId(0))) - expected).abs() < 1e-6);
        assert_eq!(quiet.stretch(None, None), 1.0);
        assert_eq!(quiet.stretch(Some(PartId(200)), None), 1.0);
        // The same seed draws the same noise in the same order.
        let mut a = Pacing::new(&cell, 9, None, 0.02);
        let mut b = Pacing::new(&cell, 9, None, 0.02);
        let xs: Vec<f64> = (0..5).map(|_| a.stretch(Some(k), None)).collect();
        let ys: Vec<f64> = (0..5).map(|_| b.stretch(Some(k), None)).collect();
        assert_eq!(xs, ys);
        assert!(xs.windows(2).any(|w| w[0] != w[1]));
    }
}
