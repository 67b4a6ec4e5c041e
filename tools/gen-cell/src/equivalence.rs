//! Proof by equivalence on the generated kinds: each skill and transit answered in the scene of its
//! interaction set equals the full scene's answer, to the bit. Cells of up to 9 parts are checked on every
//! reachable (state, skill) pair and every transit a learning agent can ask; 12-part cells, whose full maps take
//! minutes, on seeded random walks through their reachable states (every skill in every state walked through),
//! among them a housed and a grid cell.
//! The reference cells and the twin's scenario scenes are checked the same way in twin-sim's own tests.

use std::path::Path;

use ipc_types::cell::{Cell, Embedded};
use ipc_types::{AssemblyState, PartId};
use planner::SeededRng;
use twin_sim::Twin;

fn cell(text: &str) -> Cell {
    ipc_types::cell::parse(text, Path::new("generated.toml"), &Embedded(&[])).unwrap_or_else(|e| panic!("{e}")).cell
}

fn same_skill(twin: &Twin<'_>, state: AssemblyState, skill: PartId) -> bool {
    let local = twin.evaluate_skill(state, skill);
    assert_eq!(
        local,
        twin.evaluate_skill_in_full_scene(state, skill),
        "{}: skill {} in {:#x}",
        twin.cell().name,
        skill.0,
        state.0
    );
    local.outcome.is_success()
}

fn same_transit(twin: &Twin<'_>, state: AssemblyState, from: Option<PartId>, to: PartId) {
    let local = twin.evaluate_transit(state, from, to);
    assert_eq!(
        local,
        twin.evaluate_transit_in_full_scene(state, from, to),
        "{}: transit {from:?} -> {} in {:#x}",
        twin.cell().name,
        to.0,
        state.0
    );
}

/// Every reachable pair and every transit into a feasible skill, local against full.
fn every_pair(text: &str) {
    let cell = cell(text);
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let map = twin_sim::explore(&twin, 2, &|_, _| {});
    for pair in &map.pairs {
        same_skill(&twin, pair.state, pair.skill);
    }
    for t in map.transits_into_feasible_skills(&twin) {
        same_transit(&twin, t.state, t.from, t.to);
    }
    assert!(map.pairs.len() > cell.part_count(), "{}: {} pairs", cell.name, map.pairs.len());
}

/// `walks` seeded random walks from the empty state: in each state every skill not done, local against full, and
/// the transit into the skill taken.
fn random_walks(text: &str, walks: usize, seed: u64) {
    let cell = cell(text);
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let mut rng = SeededRng::from_seed(seed);
    let mut compared = 0;
    for _ in 0..walks {
        let (mut state, mut last) = (AssemblyState::EMPTY, None);
        loop {
            let open: Vec<PartId> = cell.part_ids().filter(|s| !state.contains(*s)).collect();
            let feasible: Vec<PartId> = open.iter().copied().filter(|&s| same_skill(&twin, state, s)).collect();
            compared += open.len();
            let Some(&next) = feasible.get(rng.below(feasible.len().max(1))) else { break };
            same_transit(&twin, state, last, next);
            state = state.with(next);
            last = Some(next);
        }
    }
    assert!(compared > walks * cell.part_count(), "{}: {compared} pairs compared", cell.name);
}

#[test]
fn generated_cells_answer_locally_what_the_full_scene_answers() {
    every_pair(&super::pegboard(4));
    for seed in [0, 1] {
        every_pair(&super::structured::structured(9, seed).text);
    }
    random_walks(&super::structured::structured(12, 0).text, 6, 1);
    random_walks(&super::pegboard(10), 2, 2);
    // The coupled kinds whose parts are closest: walls 5 mm from the blocks between them, ties 2 mm past the posts.
    random_walks(&super::coupled(super::Coupled::Housed, 12, 1, 0).text, 3, 3);
    random_walks(&super::coupled(super::Coupled::Grid, 14, 1, 1).text, 3, 4);
}
