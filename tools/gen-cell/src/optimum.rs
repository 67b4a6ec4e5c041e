//! The search's optimum is the dynamic program's: on every cell of `cells/` and on generated cells of
//! both kinds up to 12 parts, the truth walked state by state and solved by the dynamic program has the same
//! fastest time as the best-first search over the same answers, which the search proves; and the keyed truth of a
//! cell beyond the walk (the map by keys, then the search) finds a plan the walked world would allow too.

use std::path::{Path, PathBuf};

use controller_sim::TimingModel;
use ipc_types::cell::{Cell, Embedded};
use planner::search::SearchLimits;
use planner::{CellKey, EvaluationCache};
use planner_experiment::{LocalTwin, Truth, keyed_truth};
use twin_sim::Twin;

fn parsed(text: &str) -> Cell {
    ipc_types::cell::parse(text, Path::new("generated.toml"), &Embedded(&[])).unwrap_or_else(|e| panic!("{e}")).cell
}

/// The walked truth's fastest time against the search over the same answers, on `cell` under two controllers.
fn same_optimum(cell: &Cell) {
    let twin = Twin::new(cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    for seed in [1, 7] {
        let timing = TimingModel::new(cell, seed);
        let key = CellKey::of(cell);
        let walked = Truth::build(key, EvaluationCache::default(), &mut LocalTwin(&twin), &timing, 0.9);
        let searched = Truth::searched(key, walked.world.snapshot(), &timing, 0.9, SearchLimits::default());
        let proof = searched.search.as_ref().unwrap_or_else(|| panic!("{}: no search", cell.name));
        assert!(proof.proven, "{}: the search stopped at its limit", cell.name);
        match (&walked.optimum.fastest, &searched.optimum.fastest) {
            (Some(dp), Some(search)) => {
                assert!(
                    (dp.cost - search.cost).abs() <= 1e-9 * dp.cost.max(1.0),
                    "{} seed {seed}: dynamic program {} s, search {} s",
                    cell.name,
                    dp.cost,
                    search.cost
                );
                assert!(walked.feasible(&search.skills), "{}: the search's plan is not allowed", cell.name);
            }
            (None, None) => {}
            (dp, search) => panic!("{}: dynamic program {dp:?}, search {search:?}", cell.name),
        }
    }
}

#[test]
fn the_search_has_the_dynamic_programs_optimum_on_every_reference_cell() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../cells");
    let mut seen = 0;
    for entry in std::fs::read_dir(&root).unwrap_or_else(|e| panic!("{}: {e}", root.display())) {
        let path = entry.map(|e| e.path().join("cell.toml")).unwrap_or_default();
        if !path.exists() {
            continue;
        }
        same_optimum(&ipc_types::cell::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).cell);
        seen += 1;
    }
    assert!(seen >= 3, "only {seen} cells in {}", root.display());
}

#[test]
fn the_search_has_the_dynamic_programs_optimum_on_generated_cells_up_to_12_parts() {
    for pegs in [3, 5, 7] {
        same_optimum(&parsed(&super::pegboard(pegs)));
    }
    for (parts, seed) in [(6, 0), (9, 1), (12, 2), (12, 5)] {
        same_optimum(&parsed(&super::structured::structured(parts, seed).text));
    }
}

#[test]
fn a_cell_beyond_the_walk_is_mapped_by_keys_and_its_optimum_proven() {
    let cell = parsed(&super::structured::structured(20, 3).text);
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let timing = TimingModel::new(&cell, 1);
    let truth = keyed_truth(&twin, CellKey::of(&cell), &timing, 0.9, 2, &|_, _| {});
    assert!(truth.walked.is_none());
    let proof = truth.search.as_ref().unwrap_or_else(|| panic!("no search"));
    assert!(proof.proven, "stopped after {} expansions", proof.expanded);
    let fastest = truth.optimum.fastest.as_ref().unwrap_or_else(|| panic!("no plan"));
    assert_eq!(fastest.skills.len(), 20);
    assert!(truth.feasible(&fastest.skills));
    // Every step of the plan is the twin's own answer, asked again in the full scene.
    let mut state = ipc_types::AssemblyState::EMPTY;
    for &k in &fastest.skills {
        assert!(twin.evaluate_skill_in_full_scene(state, k).outcome.is_success(), "skill {} in {:#x}", k.0, state.0);
        state = state.with(k);
    }
}
