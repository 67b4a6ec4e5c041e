//! `twinplan eval` in its three forms.

use twinplan_tests::run;

use crate::TWINPLAN;

#[test]
fn the_demonstrated_order_fails_at_the_pendulum_because_of_a_round_peg() {
    let out = run(TWINPLAN, &["eval", "--sequence", "demonstrated", "--format", "json"]);
    assert_eq!(out.code, Some(1), "a failing sequence exits 1: {}", out.stderr);
    let doc = out.json();
    let first = doc["first_failure"].as_u64().expect("the demonstrated order fails") as usize;
    let step = &doc["steps"][first];
    assert_eq!(step["skill"], "pendulum");
    assert_eq!(step["outcome"], "collision");
    let pair: Vec<&str> =
        step["evidence"]["pair"].as_array().expect("a pair").iter().filter_map(|v| v.as_str()).collect();
    assert!(pair.iter().any(|n| n.starts_with("round_peg")), "a round peg is named: {pair:?}");
    assert!(pair.iter().any(|n| n.starts_with("finger")), "a finger is named: {pair:?}");
    assert!(step["evidence"]["depth"].as_f64().unwrap_or(0.0) > 0.0005);
    for earlier in &doc["steps"].as_array().expect("steps")[..first] {
        assert_eq!(earlier["outcome"], "success");
    }

    // People count from 1: the text says step first + 1, as `twinplan run` and the report do; the JSON index stays
    // 0-based.
    let text = run(TWINPLAN, &["eval", "--sequence", "demonstrated"]);
    assert_eq!(text.code, Some(1), "{}", text.stderr);
    let step = first + 1;
    assert!(text.stdout.contains(&format!("\n  {step}. pendulum ")), "{}", text.stdout);
    assert!(text.stdout.contains(&format!("fails at step {step} (pendulum)")), "{}", text.stdout);
    assert!(text.stdout.contains("\n  1. "), "the first step is 1: {}", text.stdout);
}

#[test]
fn one_skill_one_transit_and_bad_names() {
    let ok = run(TWINPLAN, &["eval", "--assembled", "faceplate_bottom", "--skill", "shaft", "--format", "json"]);
    assert_eq!(ok.code, Some(0), "{}", ok.stderr);
    let doc = ok.json();
    assert_eq!(doc["outcome"], "success");
    assert!(doc["sim_time_s"].as_f64().unwrap_or(0.0) > 1.0);
    assert!(doc["wall_ms"].as_f64().is_some());

    let already =
        run(TWINPLAN, &["eval", "--assembled", "faceplate_bottom", "--skill", "faceplate_bottom", "--format", "json"]);
    assert_eq!(already.code, Some(1));
    assert_eq!(already.json()["outcome"], "precondition_failed");

    let transit = run(
        TWINPLAN,
        &[
            "eval",
            "--assembled",
            "faceplate_bottom",
            "--from",
            "faceplate_bottom",
            "--skill",
            "shaft",
            "--format",
            "json",
        ],
    );
    assert_eq!(transit.code, Some(0), "{}", transit.stderr);
    assert_eq!(transit.json()["outcome"], "success");

    let unknown = run(TWINPLAN, &["eval", "--skill", "flywheel"]);
    assert_eq!(unknown.code, Some(2));
    assert!(unknown.stderr.contains("flywheel"));
}

#[test]
fn a_failing_evaluation_is_told_once_and_bad_arguments_are_one_json_document() {
    // The command did its job: its outcome on stdout, the exit status says the skill failed, no error line.
    let args = ["eval", "--assembled", "faceplate_bottom,shaft,round_peg_right", "--skill", "pendulum"];
    let failed = run(TWINPLAN, &args);
    assert_eq!(failed.code, Some(1));
    assert!(failed.stdout.contains("collision"), "{}", failed.stdout);
    assert!(!failed.stderr.contains("error"), "told once, on stdout: {}", failed.stderr);
    let json = run(TWINPLAN, &[&args[..], &["--format", "json"]].concat());
    assert_eq!(json.code, Some(1));
    assert_eq!(json.json()["outcome"], "collision", "one document: {}", json.stdout);

    // An argument clap cannot take, with --format json: one JSON error document, exit 2.
    let bad = run(TWINPLAN, &["eval", "--no-such-option", "--format", "json"]);
    assert_eq!(bad.code, Some(2));
    let doc = bad.json();
    assert_eq!(doc["exit_code"], 2);
    assert!(doc["error"].as_str().is_some_and(|e| e.contains("--no-such-option")), "{doc}");
    // A message of several lines keeps them: which argument is missing, not only that one is.
    let missing = run(TWINPLAN, &["experiment", "--runs", "1", "--format", "json"]);
    assert_eq!(missing.code, Some(2));
    let doc = missing.json();
    let error = doc["error"].as_str().unwrap_or_default();
    assert!(error.contains("were not provided") && error.contains("--out <DIR>"), "{doc}");
    assert!(!error.contains("Usage"), "without clap's usage block: {doc}");
    // Help is still help.
    let help = run(TWINPLAN, &["eval", "--help", "--format", "json"]);
    assert_eq!(help.code, Some(0));
    assert!(help.stdout.contains("Examples:"), "{}", help.stdout);
}
