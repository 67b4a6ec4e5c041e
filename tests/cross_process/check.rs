//! `twinplan check`: the reference cell's summary, and bad cells exiting 2 with their findings.

use twinplan_tests::{cell, run};

use crate::TWINPLAN;

fn assert_reference_summary(doc: &serde_json::Value) {
    assert_eq!(doc["cell"], "cranfield");
    let parts = doc["parts"].as_array().expect("parts is a list");
    assert_eq!(parts.len(), 9);
    assert_eq!(parts[0]["name"], "faceplate_bottom");
    for key in ["fingerprint", "motion_fingerprint"] {
        let hex = doc[key].as_str().expect("a fingerprint is a string");
        assert_eq!(hex.len(), 16, "{key} is 16 hex digits: {hex}");
        assert!(hex.chars().all(|c| c.is_ascii_hexdigit()));
    }
    assert_ne!(doc["fingerprint"], doc["motion_fingerprint"]);
    assert_eq!(doc["skills"].as_array().map(Vec::len), Some(9));
    assert_eq!(doc["demonstrated_order"].as_array().map(Vec::len), Some(9));
}

#[test]
fn the_built_in_cell_is_the_cranfield_file() {
    let built_in = run(TWINPLAN, &["check", "--format", "json"]);
    assert_eq!(built_in.code, Some(0), "{}", built_in.stderr);
    let from_file = run(TWINPLAN, &["check", "--format", "json", "--cell", &cell("cranfield")]);
    assert_eq!(from_file.code, Some(0), "{}", from_file.stderr);
    let (a, b) = (built_in.json(), from_file.json());
    assert_reference_summary(&a);
    assert_reference_summary(&b);
    assert_eq!(a["fingerprint"], b["fingerprint"], "the embedded cell is the file in cells/cranfield");
    assert_eq!(a["motion_fingerprint"], b["motion_fingerprint"]);
}

#[test]
fn text_output_names_the_parts_and_fingerprints() {
    let out = run(TWINPLAN, &["check"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(out.stdout.contains("fingerprint") && out.stdout.contains("pendulum"), "{}", out.stdout);
}

#[test]
fn a_broken_cell_exits_2_with_file_line_and_field() {
    let dir = std::env::temp_dir().join(format!("twinplan-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("broken.toml");
    let text = twinplan_tests::workspace().join("cells/cranfield/cell.toml");
    let original = std::fs::read_to_string(text).expect("reference cell");
    let broken = original.replacen("mass = 0.13", "mass = -0.13", 1);
    std::fs::write(&path, &broken).expect("write broken cell");
    let line = broken.lines().position(|l| l.contains("mass = -0.13")).expect("edited line") + 1;

    let out = run(TWINPLAN, &["check", "--format", "json", "--cell", &path.display().to_string()]);
    assert_eq!(out.code, Some(2), "bad input exits 2: {}", out.stderr);
    let doc = out.json();
    let d = &doc["diagnostics"][0];
    assert_eq!(d["line"], line);
    assert_eq!(d["field"], "parts[1].mass");
    assert!(d["message"].as_str().unwrap_or("").contains("greater than zero"));
    assert!(out.stderr.contains(&format!("broken.toml:{line}:")), "stderr says where: {}", out.stderr);

    let missing = run(TWINPLAN, &["check", "--cell", "/nonexistent/cell.toml"]);
    assert_eq!(missing.code, Some(2));
    assert!(missing.stderr.contains("/nonexistent/cell.toml"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn bad_arguments_exit_2() {
    let out = run(TWINPLAN, &["check", "--format", "yaml"]);
    assert_eq!(out.code, Some(2));
}
