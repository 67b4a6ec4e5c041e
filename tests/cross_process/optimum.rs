//! `twinplan optimum`: the fastest plan of a cell with the proof of how far from the best it can be, checked from
//! outside: the plan it proves is one the twin passes step by step, a search stopped by its memory limit still
//! answers with a plan and an honest gap, and a cell with no complete order ends with exit 1.

use twinplan_tests::{cell, run};

use crate::TWINPLAN;

/// A generated cell in a fresh folder; its path.
fn generated(kind_args: &[&str], name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("twinplan-optimum-{name}-{}", std::process::id()));
    let out = dir.display().to_string();
    let args = [&["gen-cell"], kind_args, &["--out", &out]].concat();
    let made = run(TWINPLAN, &args);
    assert_eq!(made.code, Some(0), "{}", made.stderr);
    dir.join("cell.toml").display().to_string()
}

fn optimum(cell_path: &str, extra: &[&str]) -> (Option<i32>, serde_json::Value) {
    let out = run(TWINPLAN, &[&["optimum", "--format", "json", "--cell", cell_path], extra].concat());
    (out.code, out.json())
}

fn plan_of(doc: &serde_json::Value) -> Vec<String> {
    doc["plan"].as_array().expect("a plan list").iter().map(|p| p.as_str().unwrap().to_string()).collect()
}

/// The twin's own verdict on a whole order, from the empty assembly.
fn twin_passes(cell_path: &str, plan: &[String]) -> bool {
    let out = run(TWINPLAN, &["eval", "--cell", cell_path, "--sequence", &plan.join(","), "--format", "json"]);
    out.code == Some(0) && out.json()["first_failure"].is_null()
}

#[test]
fn the_proven_plan_of_a_generated_cell_passes_the_twin_step_by_step() {
    // A seed no search setting was chosen on.
    let path = generated(&["structured", "--parts", "24", "--seed", "11"], "s24");
    let (code, doc) = optimum(&path, &[]);
    assert_eq!(code, Some(0), "{doc}");
    assert_eq!(doc["proven"], true, "{doc}");
    assert_eq!(doc["gap_pct"], 0.0, "{doc}");
    let (time, bound) = (doc["time_s"].as_f64().unwrap(), doc["lower_bound_s"].as_f64().unwrap());
    assert!((time - bound).abs() <= 1e-9 * time, "{doc}");
    let plan = plan_of(&doc);
    let distinct: std::collections::BTreeSet<&String> = plan.iter().collect();
    assert_eq!((plan.len(), distinct.len()), (24, 24), "{plan:?}");
    assert!(twin_passes(&path, &plan), "{plan:?}");
    assert!(doc["stopped_by"].is_null(), "{doc}");
}

#[test]
fn a_search_stopped_by_its_memory_limit_still_answers_with_a_plan_and_a_true_gap() {
    let path = generated(&["structured", "--parts", "48", "--seed", "12"], "s48");
    // One megabyte holds a few thousand nodes: far from enough to prove 48 parts.
    let (code, doc) = optimum(&path, &["--memory-limit", "1"]);
    assert_eq!(code, Some(0), "a plan is an answer even unproven: {doc}");
    let plan = plan_of(&doc);
    assert_eq!(plan.len(), 48, "{doc}");
    assert!(twin_passes(&path, &plan), "{plan:?}");
    let (time, bound) = (doc["time_s"].as_f64().unwrap(), doc["lower_bound_s"].as_f64().unwrap());
    assert!(bound <= time, "{doc}");
    if doc["proven"] == false {
        assert_eq!(doc["stopped_by"], "memory limit", "{doc}");
        let gap = doc["gap_pct"].as_f64().unwrap();
        assert!((gap - 100.0 * (time - bound) / bound).abs() < 1e-6, "{doc}");
    }
}

/// The reference cell with the separator's goal 100 mm above the pegs it must rest on: no order completes.
pub fn cell_without_a_complete_order(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("twinplan-no-order-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("cell.toml");
    let text = std::fs::read_to_string(cell("cranfield")).expect("the reference cell");
    let old = "goal = { position = [0.09, 0.0, 0.092] }";
    assert!(text.contains(old));
    std::fs::write(&path, text.replacen(old, "goal = { position = [0.09, 0.0, 0.192] }", 1)).expect("write");
    path.display().to_string()
}

#[test]
fn a_cell_with_no_complete_order_has_no_optimum_and_exits_1() {
    let path = cell_without_a_complete_order("optimum");
    let (code, doc) = optimum(&path, &[]);
    assert_eq!(code, Some(1), "{doc}");
    assert_eq!(doc["proven"], true, "{doc}");
    assert!(plan_of(&doc).is_empty() && doc["time_s"].is_null(), "{doc}");
}
