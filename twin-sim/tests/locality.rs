//! Proof by equivalence: an evaluation in the scene of its interaction set answers exactly what the full scene
//! answers, for every reachable (state, skill) pair and every transit a learning agent can ask, on the cells of
//! `cells/`. The full scene (`evaluate_*_in_full_scene`) is the oracle; the scenario scenes are checked the same
//! way by `scenarios.rs`, whose every evaluation is compared with the full scene.

use ipc_types::AssemblyState;
use ipc_types::cell::{self, Cell, Embedded};
use twin_sim::Twin;

fn load(name: &str) -> Cell {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../cells").join(name).join("cell.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    cell::parse(&text, &path, &Embedded(&[])).unwrap_or_else(|e| panic!("{e}")).cell
}

/// Every reachable state's every pair and every transit into a successful skill, local against full.
fn assert_equivalent(cell: &Cell) -> (usize, usize) {
    let twin = Twin::new(cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let map = twin_sim::explore(&twin, 2, &|_, _| {});
    let mut pairs = 0;
    for pair in &map.pairs {
        let full = twin.evaluate_skill_in_full_scene(pair.state, pair.skill);
        assert_eq!(
            pair.evaluation,
            full,
            "{}: skill {} in state {:#x} (key {:#x})",
            cell.name,
            cell.part(pair.skill).name,
            pair.state.0,
            twin.locality().skill_key(pair.state, pair.skill).0
        );
        pairs += 1;
    }
    let transits = map.transits_into_feasible_skills(&twin);
    for t in &transits {
        let full = twin.evaluate_transit_in_full_scene(t.state, t.from, t.to);
        assert_eq!(t.evaluation, full, "{}: transit {:?} -> {:?} in {:#x}", cell.name, t.from, t.to, t.state.0);
    }
    (pairs, transits.len())
}

/// Every cell of `cells/`.
fn shipped_cells() -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../cells");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|entry| entry.ok())
        .filter(|entry| entry.path().join("cell.toml").is_file())
        .filter_map(|entry| entry.file_name().to_str().map(str::to_string))
        .collect();
    names.sort();
    names
}

#[test]
fn the_shipped_cells_answer_locally_what_the_full_scene_answers() {
    let names = shipped_cells();
    assert!(names.iter().any(|n| n == "cranfield"), "{names:?}");
    for name in &names {
        let cell = load(name);
        let (pairs, transits) = assert_equivalent(&cell);
        assert!(pairs > 100 && transits > 100, "{name}: {pairs} pairs, {transits} transits compared");
    }
}

#[test]
fn a_set_holds_its_own_part_and_what_the_skill_needs() {
    let cell = load("cranfield");
    let twin = Twin::new(&cell).expect("twin");
    let id = |name: &str| cell.part_id(name).unwrap_or_else(|| panic!("no part {name}"));
    let names = |set: AssemblyState| set.parts().map(|p| cell.part(p).name.clone()).collect::<Vec<_>>();
    let pendulum = twin.locality().skill_set(id("pendulum"));
    for needed in ["pendulum", "shaft", "round_peg_left", "round_peg_right"] {
        assert!(pendulum.contains(id(needed)), "the pendulum's set {:?} lacks {needed}", names(pendulum));
    }
    // Locality pays only if some set is smaller than the cell.
    let smaller = cell.part_ids().filter(|&s| twin.locality().skill_set(s).count() < cell.part_count() as u32).count();
    assert!(smaller > 0, "every set is the whole cell");
    for s in cell.part_ids() {
        let set = twin.locality().skill_set(s);
        assert!(set.contains(s), "{}'s set lacks its own part", cell.part(s).name);
        let key = twin.locality().skill_key(AssemblyState::full(cell.part_count()), s);
        assert_eq!(key, set, "the key of the full state is the set");
    }
}

/// The map by keys has the full map's figures and transits: every transit (state, from, to) of the full map is
/// answered by a key the keyed map evaluated, with the same outcome, and every key it evaluated occurs.
fn assert_same_map(cell: &Cell) {
    use twin_sim::key_map::{Limits, TransitWalk};
    let twin = Twin::new(cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let full = twin_sim::explore(&twin, 2, &|_, _| {});
    let summary = full.summary();
    let keyed = twin_sim::explore_by_keys(&twin, 2, &Limits::default(), &|_, _| {});
    let counts = keyed.counts();
    let exact = |f: &twin_sim::key_map::Figure| f.exact.as_ref().map(|n| n.to_string());
    assert_eq!(exact(&counts.reachable_states), Some(summary.reachable_states.to_string()), "{}", cell.name);
    assert_eq!(exact(&counts.feasible_pairs), Some(summary.feasible_pairs.to_string()));
    assert_eq!(exact(&counts.complete_sequences), Some(summary.complete_sequences.to_string()));
    assert_eq!(exact(&counts.pairs_on_complete_paths), Some(summary.pairs_on_complete_paths.to_string()));
    assert_eq!(exact(&counts.dead_end_states), Some(summary.dead_end_states.to_string()));
    assert_eq!(exact(&counts.pairs_answered), Some(summary.evaluations.to_string()));
    assert!(keyed.evaluations() <= summary.evaluations);
    // The states a picture draws: the full map's, each with the skills that succeed there, its dead ends marked.
    let states = keyed.cell_states(usize::MAX).unwrap_or_else(|| panic!("every group is kept"));
    assert_eq!(states.len().to_string(), summary.reachable_states.to_string());
    assert_eq!(states.iter().filter(|s| !s.on_complete_path).count().to_string(), summary.dead_end_states.to_string());
    let successes = full.successes();
    for s in &states {
        let expected = successes.get(&s.state).unwrap_or_else(|| panic!("{:#x} is not reachable", s.state.0));
        assert_eq!(s.successes, expected.iter().fold(AssemblyState::EMPTY, |a, k| a.with(*k)), "{:#x}", s.state.0);
    }
    assert!(keyed.cell_states(states.len() - 1).is_none(), "a limit below the count draws nothing");
    // Seeded with its own answers, the map evaluates nothing and comes out the same.
    let asked = std::sync::atomic::AtomicUsize::new(0);
    let again = twin_sim::explore_by_keys_from(&twin, keyed.keys.clone(), 2, &Limits::default(), &|done, _| {
        asked.fetch_max(done, std::sync::atomic::Ordering::Relaxed);
    });
    assert_eq!(asked.into_inner(), 0, "nothing evaluated again");
    assert_eq!(again.counts(), counts);
    // Every pair of the full map is answered by its key, with the same outcome.
    for pair in &full.pairs {
        let key = keyed.locality.skill_key(pair.state, pair.skill);
        let by_key = keyed.keys[pair.skill.index()].get(&key).unwrap_or_else(|| panic!("key {:#x} missing", key.0));
        assert_eq!(by_key, &pair.evaluation);
    }
    for (walk, transits) in [
        (TransitWalk::OnCompletePaths, full.transits_on_complete_paths(&twin)),
        (TransitWalk::Reachable, full.transits_into_feasible_skills(&twin)),
    ] {
        let mut limited = Vec::new();
        let by_key = keyed
            .transits(&twin, walk, 2, &Limits::default(), &mut limited, &|_, _| {})
            .unwrap_or_else(|| panic!("every group is walked"));
        assert!(limited.is_empty(), "{limited:?}");
        let index: std::collections::BTreeMap<_, _> =
            by_key.iter().map(|t| ((t.from, t.to, t.key), &t.evaluation)).collect();
        let mut used = std::collections::BTreeSet::new();
        for t in &transits {
            let key = keyed.locality.transit_key(t.state, t.from, t.to);
            let found = index.get(&(t.from, t.to, key)).unwrap_or_else(|| panic!("{walk:?}: transit key missing"));
            assert_eq!(*found, &t.evaluation);
            used.insert((t.from, t.to, key));
        }
        assert_eq!(used.len(), by_key.len(), "{walk:?}: every keyed transit occurs in the full map");
    }
}

#[test]
fn the_map_by_keys_has_the_full_maps_figures_and_transits() {
    for name in shipped_cells() {
        assert_same_map(&load(&name));
    }
}

/// The walk's state limit is exact: a group of exactly the limit's states is walked, one state fewer allowed and it
/// is not (said in `limited`, its figures bounds), however early the walk can tell that the next layer is too many.
#[test]
fn a_group_is_walked_up_to_exactly_its_state_limit() {
    use twin_sim::key_map::Limits;
    let cell = load("cranfield");
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let full = twin_sim::explore_by_keys(&twin, 2, &Limits::default(), &|_, _| {});
    let largest = full.groups.iter().filter_map(|g| g.reachable_states()).max().unwrap_or(0);
    assert!(largest > 10, "a group of some size: {largest}");
    let within = Limits { states_per_group: largest, ..Limits::default() };
    let map = twin_sim::explore_by_keys(&twin, 2, &within, &|_, _| {});
    assert!(map.groups.iter().all(|g| g.walked()), "{:?}", map.limited);
    assert_eq!(map.counts(), full.counts());
    let beyond = Limits { states_per_group: largest - 1, ..Limits::default() };
    let map = twin_sim::explore_by_keys(&twin, 2, &beyond, &|_, _| {});
    assert!(map.groups.iter().any(|g| !g.walked()));
    let said = format!("it has more than {} reachable states", largest - 1);
    assert!(map.limited.iter().any(|l| l.contains(&said)), "{:?}", map.limited);
}
