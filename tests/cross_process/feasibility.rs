//! `twinplan feasibility`: the Cranfield cell proved by physics (issue: the feasibility map).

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
    let feasible = doc["feasible_pairs"].as_u64().unwrap_or(0);
    let failed: u64 =
        doc["failures_by_outcome"].as_object().expect("failures").values().filter_map(|v| v.as_u64()).sum();
    assert_eq!(feasible + failed, doc["evaluations"].as_u64().unwrap_or(0));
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
