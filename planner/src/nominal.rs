//! What the twin's estimate of a skill's duration (its nominal time, docs/controller.md) means to the learning:
//! the bound on an assembly's time that scales the cost of a mistake, and the model strategy's prior.
//!
//! Both are known before the robot moves, from the cell alone ([`NominalTimes`]), so the planner daemon and the
//! experiments take them from the same place and neither needs the simulated controller.

use ipc_types::PartId;
use ipc_types::trajectory::NominalTimes;

use crate::model_based::DurationPrior;

/// An upper bound of any complete assembly's time that the planner can know before the robot moves: for each
/// skill, its slowest nominal time after any other (the twin's estimate), summed; then a fifth more for what the
/// controller hides (at most 5 % slowdown, 8 % transit factor and 10 % pair term).
pub fn assembly_time_bound(nominal: &NominalTimes) -> f64 {
    let parts = nominal.part_count();
    let ids = || (0..parts).filter_map(|i| u8::try_from(i).ok()).map(PartId);
    let slowest = |k: PartId| {
        std::iter::once(None)
            .chain(ids().filter(|&j| j != k).map(Some))
            .map(|j| nominal.after(j, k))
            .fold(0.0, f64::max)
    };
    1.2 * ids().map(slowest).sum::<f64>()
}

/// The twin's own duration estimate of every pair, its transit and its motion apart, as the model strategy's prior.
pub fn twin_duration_prior(nominal: &NominalTimes) -> DurationPrior {
    DurationPrior::new(nominal.part_count(), |last, k| nominal.transit(last, k), |k| nominal.skill(k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::cell::builtin::cranfield;

    #[test]
    fn the_bound_exceeds_every_complete_order_by_its_margin() {
        let cell = cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
        let nominal = NominalTimes::new(&cell);
        let bound = assembly_time_bound(&nominal);
        // The demonstrated order (part ids in order) is one complete sequence: its nominal time times the margin
        // for what the controller hides stays below the bound.
        let mut last = None;
        let mut total = 0.0;
        for k in cell.part_ids() {
            total += nominal.after(last, k);
            last = Some(k);
        }
        assert!(total > 0.0);
        assert!(1.2 * total <= bound + 1e-9, "{total} s, bound {bound} s");
    }
}
