//! Placement error in the twin: a skill that succeeds in the nominal cell and fails when the kit is a millimetre
//! off is judged failing under a declared `[uncertainty]`, with the sample and the offset in its evidence; the
//! answers are deterministic, a function of the key as without an uncertainty (the full scene answers the same),
//! and without the table nothing changes.

use std::path::Path;

use ipc_types::cell::{self, Cell, Embedded};
use ipc_types::{AssemblyState, Outcome};
use twin_sim::Twin;

/// The test's own cell: a peg into a hole with 0.2 mm of play per side, and a post that goes anywhere.
const PEG_IN_BLOCK: &str = include_str!("cells/peg-in-block.toml");

fn load(uncertainty: &str) -> Cell {
    let text = format!("{PEG_IN_BLOCK}\n{uncertainty}");
    match cell::parse(&text, Path::new("peg-in-block.toml"), &Embedded(&[])) {
        Ok(loaded) => loaded.cell,
        Err(e) => panic!("the test's cell does not load: {e}"),
    }
}

fn part(cell: &Cell, name: &str) -> ipc_types::PartId {
    cell.part_id(name).unwrap_or_else(|| panic!("no part {name}"))
}

const ONE_MILLIMETRE: &str = "[uncertainty]\nposition = 0.001\nsamples = 8\n";

#[test]
fn the_peg_succeeds_nominally_and_fails_a_millimetre_off_and_the_post_survives_it() {
    let nominal = load("");
    let twin = Twin::new(&nominal).unwrap_or_else(|e| panic!("{e}"));
    let peg = part(&nominal, "peg");
    let post = part(&nominal, "post");
    let e = twin.evaluate_skill(AssemblyState::EMPTY, peg);
    assert_eq!(e.outcome, Outcome::Success, "{e:#?}");
    assert!(twin.sample_evaluations(AssemblyState::EMPTY, peg).is_empty());
    assert_eq!(twin.needs_accuracy(AssemblyState::EMPTY, peg), None);

    let uncertain = load(ONE_MILLIMETRE);
    assert_ne!(uncertain.fingerprint, nominal.fingerprint, "an uncertainty changes outcomes: another cell");
    assert_eq!(uncertain.motion_fingerprint, nominal.motion_fingerprint);
    let twin = Twin::new(&uncertain).unwrap_or_else(|e| panic!("{e}"));
    let e = twin.evaluate_skill(AssemblyState::EMPTY, peg);
    assert!(!e.outcome.is_success(), "{e:#?}");
    assert!(e.evidence.message.starts_with("under placement error, sample "), "{}", e.evidence.message);
    assert!(e.evidence.message.contains("kit pose off by"), "{}", e.evidence.message);
    // The same skill without the samples: the nominal answer, as the cell without the table gives it.
    let nominal_twin = twin.clone().nominal();
    assert_eq!(nominal_twin.evaluate_skill(AssemblyState::EMPTY, peg).outcome, Outcome::Success);

    let samples = twin.sample_evaluations(AssemblyState::EMPTY, peg);
    assert_eq!(samples.len(), 8);
    let failed: Vec<_> = samples.iter().filter(|s| !s.evaluation.outcome.is_success()).collect();
    assert!(!failed.is_empty() && failed.len() < 8, "some samples, not all, are off by more than the play");
    // The answer is the first failing sample's.
    assert!(e.evidence.message.contains(&format!("sample {} of 8", failed[0].index + 1)), "{}", e.evidence.message);
    assert_eq!(e.outcome, failed[0].evaluation.outcome);

    // The peg needs its kit position to within about the hole's play; the post survives the whole millimetre.
    let needs = twin.needs_accuracy(AssemblyState::EMPTY, peg).unwrap_or_else(|| panic!("declared"));
    assert!(!needs.survives_declared);
    assert!(needs.position_m > 0.0002 && needs.position_m < 0.001, "{needs:?}");
    assert!(needs.resolution_m > 0.0 && needs.resolution_m <= 0.001 / 32.0, "{needs:?}");
    let post_needs = twin.needs_accuracy(AssemblyState::EMPTY, post).unwrap_or_else(|| panic!("declared"));
    assert!(post_needs.survives_declared, "{post_needs:?}");
    let e = twin.evaluate_skill(AssemblyState::EMPTY, post);
    assert_eq!(e.outcome, Outcome::Success, "{e:#?}");

    // Allowing every sample but one to fail lets the peg through.
    let lenient = load(&format!("{ONE_MILLIMETRE}required_fraction = {:?}\n", 1.0 / 8.0));
    let twin = Twin::new(&lenient).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(twin.evaluate_skill(AssemblyState::EMPTY, peg).outcome, Outcome::Success);
}

#[test]
fn under_uncertainty_every_answer_is_the_full_scenes_and_the_same_twice() {
    let cell = load("[uncertainty]\nposition = 0.001\nangle_deg = 0.5\nsamples = 4\nseed = 11\n");
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let again = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    for state in 0..4u128 {
        let state = AssemblyState(state);
        for skill in cell.part_ids() {
            let local = twin.evaluate_skill(state, skill);
            assert_eq!(local, twin.evaluate_skill_in_full_scene(state, skill), "{state:?} {skill:?}");
            assert_eq!(local, again.evaluate_skill(state, skill));
            for from in std::iter::once(None).chain(cell.part_ids().map(Some)) {
                let transit = twin.evaluate_transit(state, from, skill);
                assert_eq!(transit, twin.evaluate_transit_in_full_scene(state, from, skill));
            }
        }
    }
}

#[test]
fn another_seed_draws_other_offsets() {
    let peg = |seed: u64| {
        let cell = load(&format!("{ONE_MILLIMETRE}seed = {seed}\n"));
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let id = part(&cell, "peg");
        twin.sample_evaluations(AssemblyState::EMPTY, id).into_iter().map(|s| s.offset).collect::<Vec<_>>()
    };
    assert_eq!(peg(3), peg(3));
    assert_ne!(peg(3), peg(4));
}

#[test]
fn under_uncertainty_the_map_by_keys_has_the_full_maps_figures() {
    use twin_sim::key_map::Limits;
    for table in ["", ONE_MILLIMETRE, "[uncertainty]\nposition = 0.0003\nsamples = 8\n"] {
        let cell = load(table);
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let full = twin_sim::explore(&twin, 2, &|_, _| {}).summary();
        let keyed = twin_sim::explore_by_keys(&twin, 2, &Limits::default(), &|_, _| {}).counts();
        let exact = |f: &twin_sim::key_map::Figure| f.exact.as_ref().map(|n| n.to_string());
        assert_eq!(exact(&keyed.complete_sequences), Some(full.complete_sequences.to_string()), "{table}");
        assert_eq!(exact(&keyed.reachable_states), Some(full.reachable_states.to_string()), "{table}");
        assert_eq!(exact(&keyed.feasible_pairs), Some(full.feasible_pairs.to_string()), "{table}");
        // The peg survives 0.3 mm (its play is 0.2 mm a side, and its needs are above that): both orders stand.
        let expected = if table == ONE_MILLIMETRE { "0" } else { "2" };
        assert_eq!(full.complete_sequences.to_string(), expected, "{table}");
    }
}
