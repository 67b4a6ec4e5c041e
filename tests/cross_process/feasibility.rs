//! `twinplan feasibility`: the Cranfield cell proved by physics: the relations its map shows, how the safe grasp
//! changes them, its transits, and a map with no complete sequence; and cells past 64 parts.

use twinplan_tests::{cell, run};

use crate::TWINPLAN;

fn map(cell_name: &str) -> serde_json::Value {
    let out = run(TWINPLAN, &["feasibility", "--format", "json", "--jobs", "2", "--cell", &cell(cell_name)]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    out.json()
}

#[test]
fn the_reference_cell_has_the_benchmarks_relations() {
    let doc = map("cranfield");
    assert_eq!(doc["parts"], 9);
    assert_eq!(doc["complete_sequences"], 140);
    assert_eq!(doc["pairs_on_complete_paths"], 62);
    assert!(doc["dead_end_states"].as_u64().unwrap_or(0) > 0, "round pegs before the pendulum are dead ends");
    assert!(doc["transits_checked"].as_u64().unwrap_or(0) > 0);
    assert_eq!(doc["transit_failures"].as_array().map(Vec::len), Some(0), "{}", doc["transit_failures"]);
    let failed: u64 =
        doc["failures_by_outcome"].as_object().expect("failures").values().filter_map(|v| v.as_u64()).sum();
    let evaluations = doc["evaluations"].as_u64().unwrap_or(0);
    assert!(failed > 0 && failed < evaluations, "{failed} failing keys of {evaluations}");
    // Keys pay: fewer evaluations than the (state, skill) pairs they answer.
    let answered = doc["pairs_answered"].as_u64().unwrap_or(0);
    assert!(evaluations < answered, "{evaluations} keys for {answered} pairs");
    assert_eq!(doc["complete_sequences_bound"], doc["complete_sequences"]);
    // The rules come from physics: the pendulum's finger trap between the round pegs, its shaft beneath it.
    let rules = doc["rules"].as_array().expect("rules");
    let pendulum = rules.iter().find(|r| r["skill"] == "pendulum").expect("the pendulum's rule");
    let listed =
        |key: &str| pendulum[key].as_array().expect("a list").iter().filter_map(|v| v.as_str()).collect::<Vec<_>>();
    assert!(listed("needs").contains(&"shaft"), "{pendulum}");
    assert!(
        listed("blocked_by").contains(&"round_peg_left") && listed("blocked_by").contains(&"round_peg_right"),
        "{pendulum}"
    );
    assert!(pendulum["words"].as_str().is_some_and(|w| w.starts_with("pendulum needs")), "{pendulum}");
    assert_eq!(doc["full_scene_fallbacks"].as_array().map(Vec::len), Some(0));
}

#[test]
fn the_safe_grasp_frees_the_round_pegs() {
    let doc = map("cranfield-safe-grasp");
    assert_eq!(doc["complete_sequences"], 840);
    assert_eq!(doc["pairs_on_complete_paths"], 162);
    assert_eq!(doc["transit_failures"].as_array().map(Vec::len), Some(0), "{}", doc["transit_failures"]);
}

#[test]
fn the_maps_differ_exactly_where_the_grasp_mattered() {
    let list = |name: &str| {
        let out = run(TWINPLAN, &["feasibility", "--list", "--format", "json", "--cell", &cell(name)]);
        assert_eq!(out.code, Some(0), "{}", out.stderr);
        out.json()["pairs"].as_array().expect("pairs").clone()
    };
    let key = |p: &serde_json::Value| format!("{}|{}", p["assembled"], p["skill"]);
    let reference: std::collections::BTreeMap<String, serde_json::Value> =
        list("cranfield").iter().map(|p| (key(p), p["outcome"].clone())).collect();
    let mut changed = 0;
    for pair in list("cranfield-safe-grasp") {
        let Some(before) = reference.get(&key(&pair)) else { continue };
        if *before != pair["outcome"] {
            changed += 1;
            assert_eq!(pair["skill"], "pendulum", "only the pendulum's outcomes change: {}", key(&pair));
            let assembled = pair["assembled"].to_string();
            assert!(assembled.contains("round_peg"), "and only where a round peg stands: {assembled}");
            assert_eq!(before, "collision");
        }
    }
    assert!(changed > 0, "the safe grasp changes some outcome");
}

#[test]
fn the_listed_transits_are_keys_of_their_sets() {
    // That the keys are every transit a learning agent can ask, no more, is proved against the full map in
    // twin-sim's tests/locality.rs; here: the listing's shape, as a table-driven simulator reads it.
    let out =
        run(TWINPLAN, &["feasibility", "--list", "--list-transits", "--format", "json", "--cell", &cell("cranfield")]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let doc = out.json();
    let sets: std::collections::BTreeMap<(String, String), Vec<String>> = doc["transit_sets"]
        .as_array()
        .expect("transit sets")
        .iter()
        .map(|t| {
            let parts = t["parts"].as_array().expect("parts").iter().filter_map(|p| p.as_str().map(str::to_string));
            ((t["from"].to_string(), t["to"].to_string()), parts.collect())
        })
        .collect();
    assert_eq!(sets.len(), 9 * 9, "from home or from another skill, into each skill");
    let transits = doc["transits"].as_array().expect("transits");
    let mut listed = std::collections::BTreeSet::new();
    for t in transits {
        let set = &sets[&(t["from"].to_string(), t["to"].to_string())];
        let key: Vec<&str> = t["assembled"].as_array().expect("assembled").iter().filter_map(|p| p.as_str()).collect();
        assert!(key.iter().all(|p| set.iter().any(|s| s == p)), "{t} is not a key of its set {set:?}");
        if let Some(from) = t["from"].as_str() {
            assert!(key.contains(&from), "a transit after {from} happens with it in place: {t}");
        }
        assert!(t["outcome"].is_string() && t["evidence"]["kind"].is_string());
        listed.insert((t["from"].to_string(), t["to"].to_string(), t["assembled"].to_string()));
    }
    assert_eq!(listed.len(), transits.len(), "each key is listed once");
    assert!(transits.len() >= doc["transits_checked"].as_u64().unwrap_or(u64::MAX) as usize);
}

#[test]
fn a_map_with_no_complete_sequence_says_which_skill_never_succeeds_and_where_it_got_stuck() {
    // The separator's goal 100 mm above the pegs it must rest on (a goal no support can reach): it can never
    // come to rest there, so no order completes.
    let dir = std::env::temp_dir().join(format!("twinplan-feasibility-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("cell.toml");
    let text = std::fs::read_to_string(cell("cranfield")).expect("the reference cell");
    let old = "goal = { position = [0.09, 0.0, 0.092] }";
    assert!(text.contains(old));
    std::fs::write(&path, text.replacen(old, "goal = { position = [0.09, 0.0, 0.192] }", 1)).expect("write");
    let path = path.display().to_string();

    let out = run(TWINPLAN, &["feasibility", "--format", "json", "--jobs", "2", "--cell", &path]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let doc = out.json();
    assert_eq!(doc["complete_sequences"], 0);
    let why = &doc["no_complete_sequence"];
    let never = why["never_succeeds"].as_array().expect("the skills that never succeed");
    let separator = never.iter().find(|n| n["skill"] == "separator").unwrap_or_else(|| panic!("{why}"));
    assert_eq!(separator["most_common_outcome"], "postcondition_failed", "{separator}");
    assert!(separator["first_evidence"]["message"].as_str().is_some_and(|m| m.contains("separator")), "{separator}");
    let stuck = why["stuck_states"].as_array().expect("stuck states");
    assert!(!stuck.is_empty(), "{why}");
    assert!(
        stuck.iter().all(|s| s.as_array().is_some_and(|a| !a.iter().any(|p| p == "separator"))),
        "the search is stuck before the separator: {why}"
    );

    let out = run(TWINPLAN, &["feasibility", "--jobs", "2", "--cell", &path]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("no complete sequence:"), "{}", out.stdout);
    assert!(out.stdout.contains("separator never succeeds: mostly postcondition_failed"), "{}", out.stdout);
    assert!(out.stdout.contains("stuck with ["), "{}", out.stdout);
    // The reference map has complete sequences and no such explanation.
    assert!(map("cranfield")["no_complete_sequence"].is_null());
}

/// A cell past 64 parts (states of 128 bits): four coupled rows of 24 parts are four groups, each walked in its own
/// numbering and counted exactly, the parts past the 64th with rules like the others. The text stays rules, not
/// states. (A group of more than 64 parts is not walked: `local.rs`'s test, and BENCHMARKS.md for its bounds.)
#[test]
fn a_cell_past_64_parts_is_counted_exactly_by_its_rows() {
    let dir = std::env::temp_dir().join(format!("twinplan-feasibility-wide-{}", std::process::id()));
    let out = dir.display().to_string();
    let written = run(TWINPLAN, &["gen-cell", "bridged", "--parts", "96", "--rows", "4", "--seed", "3", "--out", &out]);
    assert_eq!(written.code, Some(0), "{}", written.stderr);
    let path = dir.join("cell.toml").display().to_string();
    // Its rows' states are counted, not kept: the transits between rows (a million keys, most of the command's
    // time, BENCHMARKS.md) are another test's.
    let args = ["feasibility", "--format", "json", "--jobs", "2", "--kept-states", "1000", "--cell", &path];
    let result = run(TWINPLAN, &args);
    assert_eq!(result.code, Some(0), "{}", result.stderr);
    let doc = result.json();
    assert_eq!(doc["parts"], 96);
    let sizes: Option<Vec<usize>> =
        doc["groups"].as_array().map(|g| g.iter().map(|p| p.as_array().map_or(0, Vec::len)).collect());
    assert_eq!(sizes, Some(vec![24; 4]));
    let limited = doc["limited"].as_array().expect("limited");
    assert!(limited.iter().all(|l| l.as_str().is_some_and(|l| !l.contains("not walked"))), "{limited:?}");
    for figure in ["reachable_states", "complete_sequences", "pairs_on_complete_paths"] {
        assert!(doc[figure].is_number(), "{figure} is exact: {}", doc[figure]);
        assert_eq!(doc[figure], doc[format!("{figure}_bound")], "{figure}");
    }
    // Parts past the 64th have rules like the others: each block needs what it rests on.
    let rules = doc["rules"].as_array().expect("rules");
    assert_eq!(rules.len(), 96);
    let last = rules.iter().find(|r| r["skill"] == "row_3_beam_0_block_0").expect("a block of the last row");
    assert!(last["needs"].as_array().is_some_and(|n| n.iter().any(|p| p == "row_3_beam_0")), "{last}");
    let text = run(TWINPLAN, &["feasibility", "--jobs", "2", "--kept-states", "1000", "--cell", &path]);
    assert_eq!(text.code, Some(0), "{}", text.stderr);
    assert!(text.stdout.lines().count() < 300, "rules, not states: {} lines", text.stdout.lines().count());
    let _ = std::fs::remove_dir_all(dir);
}

/// A group the walk may not hold is not counted: its figures are null with their bounds, `limited` says why, the log
/// warns, and the exit status says the count was not done. The same cell within the limit is counted and exits 0.
#[test]
fn a_group_past_the_state_limit_gives_bounds_a_warning_and_exit_1() {
    let dir = std::env::temp_dir().join(format!("twinplan-feasibility-limit-{}", std::process::id()));
    let out = dir.display().to_string();
    let written = run(TWINPLAN, &["gen-cell", "bridged", "--parts", "24", "--out", &out]);
    assert_eq!(written.code, Some(0), "{}", written.stderr);
    let path = dir.join("cell.toml").display().to_string();
    // The row has 7 486 reachable states (docs/commands.md).
    let beyond = run(TWINPLAN, &["feasibility", "--format", "json", "--max-states", "1000", "--cell", &path]);
    assert_eq!(beyond.code, Some(1), "{}", beyond.stderr);
    let doc = beyond.json();
    assert!(doc["reachable_states"].is_null() && doc["complete_sequences"].is_null(), "{doc}");
    assert_eq!(doc["reachable_states_bound"], 1 << 24, "every subset of the row");
    let limited = doc["limited"].as_array().expect("limited");
    assert!(limited.iter().any(|l| l.as_str().is_some_and(|l| l.contains("more than 1000 reachable states"))));
    assert!(beyond.stderr.contains("WARN") && beyond.stderr.contains("not walked"), "{}", beyond.stderr);
    let within = run(TWINPLAN, &["feasibility", "--format", "json", "--max-states", "7486", "--cell", &path]);
    assert_eq!(within.code, Some(0), "{}", within.stderr);
    assert_eq!(within.json()["reachable_states"], 7486);
    let _ = std::fs::remove_dir_all(dir);
}
