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

#[test]
fn the_listed_transits_are_every_one_a_learning_agent_can_ask() {
    let out =
        run(TWINPLAN, &["feasibility", "--list", "--list-transits", "--format", "json", "--cell", &cell("cranfield")]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let doc = out.json();
    let names: Vec<&str> =
        doc["part_names"].as_array().expect("part names").iter().filter_map(|n| n.as_str()).collect();
    assert_eq!(names.len(), 9);
    let id = |v: &serde_json::Value| names.iter().position(|n| Some(*n) == v.as_str()).expect("a part name");
    let state = |v: &serde_json::Value| v.as_array().expect("assembled").iter().fold(0u64, |s, n| s | 1 << id(n));
    let successes: std::collections::BTreeSet<(u64, usize)> = doc["pairs"]
        .as_array()
        .expect("pairs")
        .iter()
        .filter(|p| p["outcome"] == "success")
        .map(|p| (state(&p["assembled"]), id(&p["skill"])))
        .collect();
    // Into each successful skill: from home in the empty state, else from each skill that succeeded into the state.
    let mut expected = std::collections::BTreeSet::new();
    for &(s, k) in &successes {
        if s == 0 {
            expected.insert((s, None, k));
        }
        for &(before, j) in &successes {
            if before | 1 << j == s && before != s {
                expected.insert((s, Some(j), k));
            }
        }
    }
    let transits = doc["transits"].as_array().expect("transits");
    let listed: std::collections::BTreeSet<(u64, Option<usize>, usize)> = transits
        .iter()
        .map(|t| (state(&t["assembled"]), (!t["from"].is_null()).then(|| id(&t["from"])), id(&t["to"])))
        .collect();
    assert_eq!(listed.len(), transits.len(), "each transit is listed once");
    assert_eq!(listed, expected);
    assert!(transits.len() >= doc["transits_checked"].as_u64().unwrap_or(u64::MAX) as usize);
    assert!(transits.iter().all(|t| t["outcome"].is_string() && t["evidence"]["kind"].is_string()));
}
