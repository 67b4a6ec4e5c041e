//! What the twin knows of the robot's timing before the robot moves.

use ipc_types::PartId;

use super::pair_index;

/// The twin's own estimate of every pair's duration, in seconds: what it computes from the cell alone (the
/// nominal time of the timing model in docs/controller.md), without the controller's hidden parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct DurationPrior {
    parts: usize,
    seconds: Vec<f64>,
}

impl DurationPrior {
    pub fn from_fn(parts: usize, estimate: impl Fn(Option<PartId>, PartId) -> f64) -> DurationPrior {
        let ids = || (0..parts).filter_map(|i| u8::try_from(i).ok()).map(PartId);
        let mut seconds = vec![0.0; (parts + 1) * parts];
        for last in std::iter::once(None).chain(ids().map(Some)) {
            for k in ids() {
                seconds[pair_index(parts, last, k)] = estimate(last, k);
            }
        }
        DurationPrior { parts, seconds }
    }

    pub fn get(&self, last: Option<PartId>, skill: PartId) -> f64 {
        self.by_index(pair_index(self.parts, last, skill))
    }

    /// The estimate of the pair of [`pair_index`] `pair`.
    pub fn by_index(&self, pair: usize) -> f64 {
        self.seconds.get(pair).copied().unwrap_or(0.0)
    }
}
