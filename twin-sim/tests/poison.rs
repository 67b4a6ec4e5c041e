//! A part that makes the physics library panic is an `error` outcome of the evaluations it spoils, never a crash
//!. The cell is built past the loader (which now refuses a part this large): the twin must
//! hold even for a model nobody checked.

use ipc_types::cell::{Primitive, Shape};
use ipc_types::{AssemblyState, EvidenceKind, Outcome, PartId};
use nalgebra::Vector3;
use twin_sim::Twin;

#[test]
fn a_part_that_makes_parry_panic_gives_error_outcomes_naming_the_stage() {
    let mut cell = ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"));
    let separator = cell.part_id("separator").unwrap_or_else(|| panic!("the reference cell has a separator"));
    let Shape::Compound(children) = &mut cell.parts[separator.index()].shape else { panic!("a compound") };
    children[0].1 = Primitive::Box { size: Vector3::new(1e308, 0.160, 0.010) };
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let mut panicked = 0;
    for skill in cell.part_ids() {
        let evaluation = twin.evaluate_skill(AssemblyState::EMPTY, skill);
        if evaluation.outcome == Outcome::Error {
            let message = &evaluation.evidence.message;
            assert_eq!(evaluation.evidence.kind, EvidenceKind::SimulationError);
            if message.contains("panicked") {
                panicked += 1;
                assert!(message.contains(" while "), "the stage is named: {message}");
            }
        }
        // Deterministic: the same pair gives the same outcome and evidence again.
        assert_eq!(twin.evaluate_skill(AssemblyState::EMPTY, skill), evaluation);
    }
    assert!(panicked > 0, "at least one evaluation met parry's panic");
    // And the twin still answers a healthy cell afterwards, in the same process.
    let healthy = ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"));
    let twin = Twin::new(&healthy).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(twin.evaluate_skill(AssemblyState::EMPTY, PartId(0)).outcome, Outcome::Success);
}
