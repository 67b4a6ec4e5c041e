//! Placement error of placed parts: a peg whose fingers pass 0.5 mm from a wall placed before survives a kit error
//! of 0.2 mm (it moves the peg inside the fingers, not the fingers) and fails once the wall may sit a millimetre
//! off its goal, with the wall's offset in its evidence and a smaller accuracy needed; a part not yet placed is
//! not moved by it; the answers are the full scene's, the same twice, and a cell that declares no placed error
//! keeps its fingerprint and its answers. A key stops judging samples once the required share is out of reach.

use std::path::Path;

use ipc_types::cell::{self, Cell, Embedded};
use ipc_types::{AssemblyState, Outcome};
use twin_sim::Twin;

/// The test's own cell: a wall placed beside the block's hole, its face 0.5 mm from the peg's fingers.
const PEG_BESIDE_WALL: &str = include_str!("cells/peg-beside-wall.toml");

fn load(uncertainty: &str) -> Cell {
    let text = format!("{PEG_BESIDE_WALL}\n{uncertainty}");
    match cell::parse(&text, Path::new("peg-beside-wall.toml"), &Embedded(&[])) {
        Ok(loaded) => loaded.cell,
        Err(e) => panic!("the test's cell does not load: {e}"),
    }
}

fn part(cell: &Cell, name: &str) -> ipc_types::PartId {
    cell.part_id(name).unwrap_or_else(|| panic!("no part {name}"))
}

const KIT_ONLY: &str = "[uncertainty]\nposition = 0.0002\nsamples = 8\nseed = 1\n";
const KIT_AND_PLACED: &str = "[uncertainty]\nposition = 0.0002\nplaced_position = 0.001\nsamples = 8\nseed = 1\n";

#[test]
fn the_peg_survives_the_kit_error_and_fails_beside_a_wall_placed_a_millimetre_off() {
    let kit_only = load(KIT_ONLY);
    let twin = Twin::new(&kit_only).unwrap_or_else(|e| panic!("{e}"));
    let (peg, wall) = (part(&kit_only, "peg"), part(&kit_only, "wall"));
    let after_wall = AssemblyState::EMPTY.with(wall);
    let e = twin.evaluate_skill(after_wall, peg);
    assert_eq!(e.outcome, Outcome::Success, "{e:#?}");
    let kit_needs = twin.needs_accuracy(after_wall, peg).unwrap_or_else(|| panic!("declared"));
    assert!(kit_needs.survives_declared, "{kit_needs:?}");

    let placed = load(KIT_AND_PLACED);
    assert_eq!(placed.uncertainty.map(|u| u.placed_position), Some(0.001));
    let twin = Twin::new(&placed).unwrap_or_else(|e| panic!("{e}"));
    let e = twin.evaluate_skill(after_wall, peg);
    assert!(!e.outcome.is_success(), "{e:#?}");
    let message = &e.evidence.message;
    assert!(message.starts_with("under placement error, sample "), "{message}");
    assert!(message.contains("wall placed ") && message.contains(" off its goal"), "{message}");
    // The sample it names is the first whose wall stands in the way: every sample evaluated says the same.
    let samples = twin.sample_evaluations(after_wall, peg);
    let first = samples.iter().find(|s| !s.evaluation.outcome.is_success()).unwrap_or_else(|| panic!("a failure"));
    assert!(message.contains(&format!("sample {} of 8", first.index + 1)), "{message}");
    assert_eq!(e.outcome, first.evaluation.outcome);
    assert!(samples.iter().any(|s| s.evaluation.outcome.is_success()), "not every wall offset is towards the peg");
    let needs = twin.needs_accuracy(after_wall, peg).unwrap_or_else(|| panic!("declared"));
    assert!(!needs.survives_declared, "{needs:?}");
    assert!(needs.position_m < kit_needs.position_m && needs.position_m > 0.0, "{needs:?} against {kit_needs:?}");
    assert!(needs.scale < 1.0 && (needs.placed_position_m - needs.scale * 0.001).abs() < 1e-15, "{needs:?}");
    assert_eq!(kit_needs.placed_position_m, 0.0);

    // Before the wall is placed nothing but kit poses move: the peg goes in as under the kit error alone.
    let e = twin.evaluate_skill(AssemblyState::EMPTY, peg);
    assert_eq!(e.outcome, Outcome::Success, "{e:#?}");
    // And the nominal twin of the same cell still passes the peg beside the wall.
    assert_eq!(twin.clone().nominal().evaluate_skill(after_wall, peg).outcome, Outcome::Success);
}

#[test]
fn a_key_stops_at_its_first_failing_sample_when_every_sample_must_succeed() {
    let kit_only = load(KIT_ONLY);
    let (peg, wall) = (part(&kit_only, "peg"), part(&kit_only, "wall"));
    let after_wall = AssemblyState::EMPTY.with(wall);
    let twin = Twin::new(&kit_only).unwrap_or_else(|e| panic!("{e}"));
    let before = twin.walks();
    assert!(twin.evaluate_skill(after_wall, peg).outcome.is_success());
    assert_eq!(twin.walks() - before, 9, "a success is the nominal walk and all 8 samples");

    let placed = load(KIT_AND_PLACED);
    let twin = Twin::new(&placed).unwrap_or_else(|e| panic!("{e}"));
    let first = twin
        .sample_evaluations(after_wall, peg)
        .iter()
        .position(|s| !s.evaluation.outcome.is_success())
        .unwrap_or_else(|| panic!("a failing sample"));
    let before = twin.walks();
    let e = twin.evaluate_skill(after_wall, peg);
    assert_eq!(twin.walks() - before, 1 + first + 1, "the nominal walk and the samples up to the first failure");
    assert!(first + 1 < 8, "the test's seed fails before the last sample, so stopping saves walks");
    let stopped = format!("stopped after {} of 8 samples: 1 failed, so fewer than 8 can succeed", first + 1);
    assert!(e.evidence.message.contains(&stopped), "{}", e.evidence.message);
    // With half the samples allowed to fail, more are judged, and the outcome still follows the count of all.
    let lenient = load(&format!("{KIT_AND_PLACED}required_fraction = 0.5\n"));
    let twin = Twin::new(&lenient).unwrap_or_else(|e| panic!("{e}"));
    let passed = twin.sample_evaluations(after_wall, peg).iter().filter(|s| s.evaluation.outcome.is_success()).count();
    assert_eq!(twin.evaluate_skill(after_wall, peg).outcome.is_success(), passed >= 4, "{passed} of 8 passed");
}

#[test]
fn a_placed_error_names_another_cell_and_none_declared_keeps_the_name() {
    let kit_only = load(KIT_ONLY);
    let zero = load(&format!("{KIT_ONLY}placed_position = 0.0\n"));
    let placed = load(KIT_AND_PLACED);
    assert_eq!(zero.fingerprint, kit_only.fingerprint, "a placed error of 0 is the cell without one");
    assert_ne!(placed.fingerprint, kit_only.fingerprint, "a placed error changes outcomes: another cell");
    assert_eq!(placed.motion_fingerprint, kit_only.motion_fingerprint);
    // Answers of a zero placed error are those of the cell without the key, sample for sample.
    let (a, b) = (Twin::new(&kit_only), Twin::new(&zero));
    let (Ok(a), Ok(b)) = (a, b) else { panic!("twins") };
    for state in 0..4u128 {
        for skill in kit_only.part_ids() {
            let state = AssemblyState(state);
            assert_eq!(a.evaluate_skill(state, skill), b.evaluate_skill(state, skill), "{state:?} {skill:?}");
        }
    }
}

#[test]
fn under_a_placed_error_every_answer_is_the_full_scenes_and_the_same_twice() {
    let cell =
        load("[uncertainty]\nposition = 0.0002\nangle_deg = 0.3\nplaced_position = 0.001\nsamples = 6\nseed = 1\n");
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let again = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let mut failed = 0;
    for state in 0..4u128 {
        let state = AssemblyState(state);
        for skill in cell.part_ids() {
            let local = twin.evaluate_skill(state, skill);
            failed += usize::from(!local.outcome.is_success() && local.evidence.message.contains("off its goal"));
            assert_eq!(local, twin.evaluate_skill_in_full_scene(state, skill), "{state:?} {skill:?}");
            assert_eq!(local, again.evaluate_skill(state, skill));
            assert_eq!(twin.needs_accuracy(state, skill), again.needs_accuracy(state, skill));
            for from in std::iter::once(None).chain(cell.part_ids().map(Some)) {
                let transit = twin.evaluate_transit(state, from, skill);
                assert_eq!(transit, twin.evaluate_transit_in_full_scene(state, from, skill));
                assert_eq!(transit, again.evaluate_transit(state, from, skill));
            }
        }
    }
    assert!(failed > 0, "the placed error decides some answer here, or the comparison proves little");
}

#[test]
fn under_a_placed_error_the_map_by_keys_has_the_full_maps_figures() {
    use twin_sim::key_map::Limits;
    for table in ["", KIT_ONLY, KIT_AND_PLACED] {
        let cell = load(table);
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let full = twin_sim::explore(&twin, 2, &|_, _| {}).summary();
        let keyed = twin_sim::explore_by_keys(&twin, 2, &Limits::default(), &|_, _| {}).counts();
        let exact = |f: &twin_sim::key_map::Figure| f.exact.as_ref().map(|n| n.to_string());
        assert_eq!(exact(&keyed.complete_sequences), Some(full.complete_sequences.to_string()), "{table}");
        assert_eq!(exact(&keyed.reachable_states), Some(full.reachable_states.to_string()), "{table}");
        assert_eq!(exact(&keyed.feasible_pairs), Some(full.feasible_pairs.to_string()), "{table}");
        // Both orders stand nominally and under the kit error; with the placed parts off, the part placed first is in
        // the way of the second in some sample either way.
        let expected = if table == KIT_AND_PLACED { "0" } else { "2" };
        assert_eq!(full.complete_sequences.to_string(), expected, "{table}");
    }
}
