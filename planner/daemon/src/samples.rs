//! Which measured times the planner learns: every completed skill's time is checked against what the cell allows
//! before it reaches the journal as a sample.
//!
//! A controller whose clock steps back (a reboot, a clock reset), stands still or lies would otherwise teach the
//! learning negative or zero durations, and a plan's expected time would follow them. A time is learned only when
//! it is positive, not faster than the twin's motion (the trapezoid profile at the robot's own speed and
//! acceleration limits) by more than [`FASTEST_FRACTION`], not slower than the skill's budget (past which the
//! bridge stops the program as a timeout), and the bridge did not doubt it (a completed result with a detail: the
//! bridge saw the controller's clock step back or stall while the skill ran, docs/wire.md). A rejected sample is
//! journalled as such with its reason, and the agent learns the step as an interruption: the skill ran, its time
//! is unknown.

use ipc_types::trajectory::{NominalTimes, program_budget_s};
use ipc_types::{Cell, PartId};

/// The least fraction of the twin's nominal time a measured skill may take: no real arm beats its own speed and
/// acceleration limits by half, while the simulated robot's hidden factors and noise stay within a few percent
/// below nominal (docs/controller.md).
pub const FASTEST_FRACTION: f64 = 0.5;

/// The checks of one cell's measured times.
#[derive(Debug, Clone)]
pub struct SampleCheck {
    nominal: NominalTimes,
}

impl SampleCheck {
    pub fn new(cell: &Cell) -> SampleCheck {
        SampleCheck { nominal: NominalTimes::new(cell) }
    }

    /// The range a measured time of `skill` after `last` must fall in, seconds: None for ids beyond the cell.
    pub fn range(&self, last: Option<PartId>, skill: PartId) -> Option<(f64, f64)> {
        let parts = self.nominal.part_count();
        if skill.index() >= parts || last.is_some_and(|l| l.index() >= parts) {
            return None;
        }
        let nominal = self.nominal.after(last, skill);
        Some((nominal * FASTEST_FRACTION, program_budget_s(nominal)))
    }

    /// Why the completed time `seconds` of `skill` after `last` must not be learned, or None when it may be.
    /// `detail` is the bridge's word on the result (empty when it has no doubt).
    pub fn rejection(&self, last: Option<PartId>, skill: PartId, seconds: f64, detail: &str) -> Option<String> {
        if !detail.is_empty() {
            return Some(format!("the bridge doubts the time: {detail}"));
        }
        if !seconds.is_finite() || seconds <= 0.0 {
            return Some(format!(
                "a duration of {seconds} s is not positive: the controller's clock did not run forward"
            ));
        }
        let Some((least, most)) = self.range(last, skill) else {
            return Some(format!("skill {} after {last:?} is not one of this cell's", skill.0));
        };
        if seconds < least {
            return Some(format!(
                "{seconds:.3} s is faster than the twin's motion allows ({least:.3} s at the least, {FASTEST_FRACTION} of its nominal time)"
            ));
        }
        if seconds > most {
            return Some(format!("{seconds:.3} s is slower than the skill's budget of {most:.3} s"));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn cell() -> Cell {
        ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_nominal_time_passes_and_what_no_clock_running_forward_gives_does_not() {
        let check = SampleCheck::new(&cell());
        let nominal = NominalTimes::new(&cell()).after(None, PartId(0));
        assert_eq!(check.rejection(None, PartId(0), nominal, ""), None);
        assert_eq!(check.rejection(None, PartId(0), nominal * 1.3, ""), None);
        for bad in [-9.2, 0.0, -0.0, f64::NAN, f64::INFINITY, nominal * 0.3, program_budget_s(nominal) + 0.1] {
            let why = check.rejection(None, PartId(0), bad, "").unwrap_or_else(|| panic!("{bad} passed"));
            assert!(!why.is_empty());
        }
        let doubted = check.rejection(None, PartId(0), nominal, "the controller clock stepped back by 9.2 s");
        assert!(doubted.is_some_and(|w| w.contains("stepped back")));
        assert!(check.rejection(None, PartId(60), nominal, "").is_some(), "a part the cell does not have");
    }

    proptest! {
        /// Whatever a controller reports, a learned time is positive and inside the skill's declared range.
        #[test]
        fn a_time_that_passes_is_positive_and_within_the_range(
            seconds in prop_oneof![any::<f64>(), -100.0..100.0f64],
            skill in 0u8..10,
            last in proptest::option::of(0u8..10),
        ) {
            let check = SampleCheck::new(&cell());
            let (skill, last) = (PartId(skill), last.map(PartId));
            if check.rejection(last, skill, seconds, "").is_none() {
                let (least, most) = check.range(last, skill).expect("a part of the cell");
                prop_assert!(seconds > 0.0 && seconds >= least && seconds <= most, "{seconds} passed");
            }
        }
    }
}
