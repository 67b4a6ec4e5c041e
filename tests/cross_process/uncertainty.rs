//! Placement error through the command line: on the twin's own test cell (a peg into a hole with 0.2 mm of play),
//! `feasibility` with an `[uncertainty]` of 1 mm says the peg is fragile, how much accuracy it needs and that no
//! complete sequence is robust, and without the table says nothing of the kind; `eval` names the failing samples.
//! On the cell with a wall placed beside the peg's hole, a kit error alone leaves both orders robust and the placed
//! parts' error leaves none, the wall named in the evidence.

use std::path::Path;

use twinplan_tests::run;

use crate::TWINPLAN;

const PEG_IN_BLOCK: &str = include_str!("../../twin-sim/tests/cells/peg-in-block.toml");
const ONE_MILLIMETRE: &str = "[uncertainty]\nposition = 0.001\nsamples = 8\n";
const PEG_BESIDE_WALL: &str = include_str!("../../twin-sim/tests/cells/peg-beside-wall.toml");
const KIT_ONLY: &str = "[uncertainty]\nposition = 0.0002\nsamples = 8\nseed = 1\n";

fn write(dir: &Path, name: &str, uncertainty: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, format!("{PEG_IN_BLOCK}\n{uncertainty}")).expect("the cell file");
    path.display().to_string()
}

fn feasibility(cell: &str) -> serde_json::Value {
    let out = run(TWINPLAN, &["feasibility", "--format", "json", "--jobs", "2", "--cell", cell]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    out.json()
}

fn rule<'d>(doc: &'d serde_json::Value, skill: &str) -> &'d serde_json::Value {
    let rules = doc["rules"].as_array().expect("rules");
    rules.iter().find(|r| r["skill"] == skill).unwrap_or_else(|| panic!("no rule for {skill}: {doc}"))
}

#[test]
fn feasibility_names_the_fragile_skill_only_under_an_uncertainty() {
    let dir = tempfile::Builder::new().prefix("twinplan-uncertainty-").tempdir().expect("a folder");
    let nominal = feasibility(&write(dir.path(), "nominal.toml", ""));
    assert_eq!(nominal["complete_sequences"], 2, "{nominal}");
    assert!(nominal["robust_sequences"].is_null() && nominal["uncertainty"].is_null(), "{nominal}");
    for skill in ["peg", "post"] {
        assert_eq!(rule(&nominal, skill)["fragile_keys"], 0);
        assert!(rule(&nominal, skill)["needs_accuracy_m"].is_null());
    }

    let uncertain = feasibility(&write(dir.path(), "uncertain.toml", ONE_MILLIMETRE));
    // The nominal figures stand; the robust ones say the peg does not survive the millimetre.
    assert_eq!(uncertain["complete_sequences"], 2, "{uncertain}");
    assert_eq!(uncertain["robust_sequences"], 0, "{uncertain}");
    assert_ne!(uncertain["fingerprint"], nominal["fingerprint"]);
    assert_eq!(uncertain["uncertainty"]["samples"], 8);
    assert_eq!(uncertain["uncertainty"]["position_m"], 0.001);
    assert_eq!(uncertain["uncertainty"]["placed_position_m"], 0.0);
    let peg = rule(&uncertain, "peg");
    assert!(peg["fragile_keys"].as_u64().is_some_and(|n| n >= 1), "{peg}");
    let needs = peg["needs_accuracy_m"].as_f64().unwrap_or_else(|| panic!("no accuracy: {peg}"));
    assert!(needs > 0.0002 && needs < 0.001, "{peg}");
    assert_eq!(peg["needs_placed_accuracy_m"], 0.0, "no placed error declared: {peg}");
    let evidence = peg["fragile_evidence"].as_str().unwrap_or_default();
    assert!(evidence.starts_with("under placement error, sample "), "{peg}");
    let post = rule(&uncertain, "post");
    assert_eq!(post["fragile_keys"], 0, "{post}");

    let text = run(TWINPLAN, &["feasibility", "--cell", &write(dir.path(), "text.toml", ONE_MILLIMETRE)]);
    assert_eq!(text.code, Some(0), "{}", text.stderr);
    assert!(text.stdout.contains("robust sequences        0"), "{}", text.stdout);
    assert!(text.stdout.contains("fragile: peg fails under the placement error"), "{}", text.stdout);
    assert!(!text.stdout.contains("fragile: post"), "{}", text.stdout);
    let plain = run(TWINPLAN, &["feasibility", "--cell", &write(dir.path(), "plain.toml", "")]);
    assert!(!plain.stdout.contains("robust") && !plain.stdout.contains("fragile"), "{}", plain.stdout);
}

#[test]
fn eval_names_each_failing_sample_and_how_it_failed() {
    let dir = tempfile::Builder::new().prefix("twinplan-uncertainty-").tempdir().expect("a folder");
    let cell = write(dir.path(), "uncertain.toml", ONE_MILLIMETRE);
    let out = run(TWINPLAN, &["eval", "--skill", "peg", "--format", "json", "--cell", &cell]);
    assert_eq!(out.code, Some(1), "the peg fails under the error: {}", out.stderr);
    let doc = out.json();
    let samples = doc["samples"].as_array().unwrap_or_else(|| panic!("no samples: {doc}"));
    assert_eq!(samples.len(), 8);
    let failed: Vec<&serde_json::Value> = samples.iter().filter(|s| s["outcome"] != "success").collect();
    assert!(!failed.is_empty() && failed.len() < 8, "{doc}");
    let first = failed[0]["sample"].as_u64().unwrap_or(0);
    let message = doc["evidence"]["message"].as_str().unwrap_or_default();
    assert!(message.contains(&format!("sample {first} of 8")), "{message}");
    assert!(failed[0]["offset"].as_str().is_some_and(|o| o.starts_with("kit pose off by")), "{doc}");

    let nominal = write(dir.path(), "nominal.toml", "");
    let out = run(TWINPLAN, &["eval", "--skill", "peg", "--format", "json", "--cell", &nominal]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert_eq!(out.json()["samples"].as_array().map(Vec::len), Some(0));
}

#[test]
fn feasibility_finds_no_robust_order_once_placed_parts_are_off_their_goals() {
    let dir = tempfile::Builder::new().prefix("twinplan-uncertainty-").tempdir().expect("a folder");
    let write_wall = |name: &str, table: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, format!("{PEG_BESIDE_WALL}\n{table}")).expect("the cell file");
        path.display().to_string()
    };
    let kit = feasibility(&write_wall("kit.toml", KIT_ONLY));
    assert_eq!(kit["complete_sequences"], 2, "{kit}");
    assert_eq!(kit["robust_sequences"], 2, "{kit}");
    let placed = feasibility(&write_wall("placed.toml", &format!("{KIT_ONLY}placed_position = 0.001\n")));
    assert_eq!(placed["complete_sequences"], 2, "{placed}");
    assert_eq!(placed["robust_sequences"], 0, "{placed}");
    assert_eq!(placed["uncertainty"]["placed_position_m"], 0.001);
    assert_ne!(placed["fingerprint"], kit["fingerprint"]);
    let peg = rule(&placed, "peg");
    let evidence = peg["fragile_evidence"].as_str().unwrap_or_default();
    assert!(evidence.contains("wall placed ") && evidence.contains("off its goal"), "{peg}");
    let needs = peg["needs_accuracy_m"].as_f64().unwrap_or_else(|| panic!("no accuracy: {peg}"));
    assert!(needs > 0.0 && needs < 0.0002, "{peg}");
    // The wall's error at the same share of the declared error: its millimetre against the kit's 0.2 mm, five times.
    let placed_needs = peg["needs_placed_accuracy_m"].as_f64().unwrap_or_else(|| panic!("no placed accuracy: {peg}"));
    assert!((placed_needs - 5.0 * needs).abs() < 1e-12 && placed_needs < 0.001, "{peg}");

    let out = run(
        TWINPLAN,
        &["feasibility", "--cell", &write_wall("text.toml", &format!("{KIT_ONLY}placed_position = 0.001\n"))],
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("placed parts by up to 1.00 mm"), "{}", out.stdout);
    assert!(out.stdout.contains("with placed parts off by up to "), "{}", out.stdout);
}
