//! What the twin knows of the robot's timing before the robot moves.

use ipc_types::PartId;

use super::pair_index;

/// The twin's own estimate of every pair's duration, in seconds, in its two parts (the nominal times of the timing
/// model in docs/controller.md, computed from the cell alone, without the controller's hidden parameters): the
/// transit from the previous skill's last waypoint (home for the first skill) to the skill's first, and the
/// skill's own motion (its segments under the trapezoid profile and its gripper strokes). The robot scales the
/// two differently, so the timing model keeps them apart.
#[derive(Debug, Clone, PartialEq)]
pub struct DurationPrior {
    parts: usize,
    /// By [`pair_index`].
    transit_s: Vec<f64>,
    /// By part id.
    motion_s: Vec<f64>,
}

impl DurationPrior {
    /// The prior of `parts` skills from the transit into each pair and each skill's own motion.
    pub fn new(
        parts: usize,
        transit: impl Fn(Option<PartId>, PartId) -> f64,
        motion: impl Fn(PartId) -> f64,
    ) -> DurationPrior {
        let ids = || (0..parts).filter_map(|i| u8::try_from(i).ok()).map(PartId);
        let mut transit_s = vec![0.0; (parts + 1) * parts];
        for last in std::iter::once(None).chain(ids().map(Some)) {
            for k in ids() {
                transit_s[pair_index(parts, last, k)] = transit(last, k);
            }
        }
        DurationPrior { parts, transit_s, motion_s: ids().map(motion).collect() }
    }

    pub fn parts(&self) -> usize {
        self.parts
    }

    /// The twin's estimate of the whole pair: transit and motion.
    pub fn get(&self, last: Option<PartId>, skill: PartId) -> f64 {
        self.by_index(pair_index(self.parts, last, skill))
    }

    /// The estimate of the pair of [`pair_index`] `pair`.
    pub fn by_index(&self, pair: usize) -> f64 {
        self.transit(pair) + self.motion(pair % self.parts.max(1))
    }

    /// The nominal transit of the pair of [`pair_index`] `pair`.
    pub fn transit(&self, pair: usize) -> f64 {
        self.transit_s.get(pair).copied().unwrap_or(0.0)
    }

    /// The nominal own motion of the skill with part index `skill`.
    pub fn motion(&self, skill: usize) -> f64 {
        self.motion_s.get(skill).copied().unwrap_or(0.0)
    }
}
