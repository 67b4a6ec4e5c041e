//! What the twin says of a skill an operator flagged on the robot: the twin passed it (that is why it was sent),
//! so how close did it come? The closest pass a moving piece made to something it must not touch is the margin
//! (`[tolerances] clearance`) that would have kept the twin from passing it; a flag with no close pass points at
//! a cause a margin cannot catch (a placement error, a slipping grip, a wrong pose).

use ipc_types::{AssemblyState, PartId};
use serde::Serialize;
use twin_sim::Twin;

/// The twin's answer for a flagged pair, measured for its clearance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwinOnFlag {
    /// The twin's outcome for the pair, under the cell's own margin.
    pub outcome: &'static str,
    /// Metres: the closest pass within the twin's clearance horizon (`horizon_m`); None when nothing came that near.
    pub clearance_m: Option<f64>,
    pub horizon_m: f64,
    /// The pass in words and the margin that would have caught it.
    pub words: String,
}

/// How far a flagged skill's closest pass is looked for: a margin of a centimetre is more than a cell keeps.
pub const HORIZON_M: f64 = 0.01;

/// Evaluates `skill` in `state` in the full scene with its clearance measured up to [`HORIZON_M`] (the twin
/// answers every outcome as the run's twin did: only a pass under the cell's margin fails).
pub fn twin_on_flag(twin: &Twin<'_>, state: AssemblyState, skill: PartId) -> TwinOnFlag {
    let measuring = twin.clone().measuring_clearance_up_to(HORIZON_M);
    let horizon_m = measuring.clearance_horizon();
    let answer = measuring.evaluate_skill_in_full_scene(state, skill);
    let outcome = answer.outcome.name();
    let clearance_m = answer.clearance.as_ref().map(|c| c.distance);
    let words = match (&answer.clearance, answer.outcome.is_success()) {
        (_, false) => format!("the twin fails it here too ({outcome}): {}", answer.evidence.message),
        (Some(c), true) => format!(
            "the twin passed it, {} {:.1} mm from {} {}: a margin over {:.1} mm would have kept it from the robot",
            c.pair[0],
            c.distance * 1000.0,
            c.pair[1],
            c.place(),
            c.distance * 1000.0
        ),
        (None, true) => format!(
            "the twin passed it with nothing within {:.1} mm: no clearance margin up to that would have caught it",
            horizon_m * 1000.0
        ),
    };
    TwinOnFlag { outcome, clearance_m, horizon_m, words }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_on_a_skill_that_passed_close_names_the_margin_that_would_have_caught_it() {
        let cell = ipc_types::cell::builtin::cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let separator = cell.part_id("separator").unwrap_or_else(|| panic!("separator"));
        // The first state on a feasible order where the separator succeeds.
        let mut state = AssemblyState::EMPTY;
        while twin.evaluate_skill(state, separator).outcome != ipc_types::Outcome::Success {
            let next = (0..cell.part_count())
                .map(|k| PartId(k as u8))
                .find(|&k| !state.contains(k) && k != separator && twin.evaluate_skill(state, k).outcome.is_success())
                .unwrap_or_else(|| panic!("a way on from {state:?}"));
            state = state.with(next);
        }
        let on_twin = twin_on_flag(&twin, state, separator);
        // The separator's fingers pass about 2 mm from a neighbour: a 2.5 mm margin makes it tight (feasibility's
        // test of the fewest tight skills).
        let clearance = on_twin.clearance_m.unwrap_or_else(|| panic!("{on_twin:?}"));
        assert!(clearance > 0.001 && clearance < 0.0025, "{on_twin:?}");
        assert_eq!(on_twin.outcome, "success");
        let margin = format!("a margin over {:.1} mm would have kept it from the robot", clearance * 1000.0);
        assert!(on_twin.words.contains(&margin), "{}", on_twin.words);
    }
}
