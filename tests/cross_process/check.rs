//! `twinplan check`: the reference cell's summary, bad cells exiting 2 with their findings, and what `gen-cell` refuses
//! and writes.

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

/// The reference cell with `old` (first occurrence) replaced by `new`, written to a file of its own.
fn edited_cell(name: &str, old: &str, new: &str) -> (std::path::PathBuf, usize) {
    let dir = std::env::temp_dir().join(format!("twinplan-check-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("cell.toml");
    let original =
        std::fs::read_to_string(twinplan_tests::workspace().join("cells/cranfield/cell.toml")).expect("cell");
    assert!(original.contains(old), "{old:?}");
    let text = original.replacen(old, new, 1);
    std::fs::write(&path, &text).expect("write cell");
    let line = text.lines().position(|l| l.contains(new)).expect("edited line") + 1;
    (path, line)
}

#[test]
fn a_units_mistake_exits_2_with_the_likely_cause_and_an_unusual_value_only_warns() {
    // A 40 mm peg written in millimetres: refused where it is written, with why.
    let (path, line) = edited_cell("mm", "size = [0.040, 0.040, 0.080]", "size = [40.0, 40.0, 40.0]");
    let out = run(TWINPLAN, &["check", "--cell", &path.display().to_string()]);
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    assert!(
        out.stderr.contains(&format!("cell.toml:{line}:"))
            && out.stderr.contains("parts[1].shape.children[0].shape.size[2]")
            && out.stderr.contains("the cell is in metres; 40.0 m is larger than the robot's reach 0.85 m"),
        "{}",
        out.stderr
    );
    // And feasibility refuses it as well, rather than mapping nothing.
    let out = run(TWINPLAN, &["feasibility", "--cell", &path.display().to_string()]);
    assert_eq!(out.code, Some(2), "{}", out.stderr);

    // A half-gram part is unusual, not impossible: check prints a warning and succeeds.
    let (path, line) = edited_cell("light", "mass = 0.13", "mass = 0.0005");
    let out = run(TWINPLAN, &["check", "--cell", &path.display().to_string()]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    assert!(
        out.stdout.contains(&format!("cell.toml:{line}:")) && out.stdout.contains("below a gram"),
        "{}",
        out.stdout
    );
}

#[test]
fn a_cell_of_129_parts_exits_2_at_the_129th_with_why() {
    let dir = std::env::temp_dir().join(format!("twinplan-check-{}-129", std::process::id()));
    let generated =
        run(TWINPLAN, &["gen-cell", "bridged", "--parts", "128", "--rows", "4", "--out", &dir.display().to_string()]);
    assert_eq!(generated.code, Some(0), "{}", generated.stderr);
    let path = dir.join("cell.toml");
    let most = std::fs::read_to_string(&path).expect("the generated cell");
    // One more part: a copy of the first post's part and skill, under another name, in the demonstrated order too.
    let block = |header: &str| {
        let start = most.find(header).expect("row_0_post_0's block");
        let end = most[start + 1..].find("\n[[").map_or(most.len(), |e| start + 1 + e);
        most[start..end].trim_end().to_string()
    };
    let part = block("[[parts]]\nname = \"row_0_post_0\"").replace("\"row_0_post_0\"", "\"extra_post\"");
    let skill = block("[[skills]]\npart = \"row_0_post_0\"").replace("\"row_0_post_0\"", "\"extra_post\"");
    let order = "\"row_3_beam_7_block_1\"]";
    assert!(most.contains(order), "the demonstrated order ends with the last block");
    let text = format!("{}\n{part}\n\n{skill}\n", most.replacen(order, "\"row_3_beam_7_block_1\", \"extra_post\"]", 1));
    std::fs::write(&path, &text).expect("write the 129-part cell");
    let line = text.find("name = \"extra_post\"").map(|at| text[..at].lines().count()).expect("the 129th part");

    let out = run(TWINPLAN, &["check", "--format", "json", "--cell", &path.display().to_string()]);
    assert_eq!(out.code, Some(2), "{}", out.stderr);
    let doc = out.json();
    let diagnostics = doc["diagnostics"].as_array().expect("diagnostics");
    let limit: Vec<_> = diagnostics.iter().filter(|d| d["field"].as_str() == Some("parts[128]")).collect();
    assert_eq!(limit.len(), 1, "{doc:#}");
    let d = limit[0];
    assert_eq!(d["line"].as_u64(), Some(line as u64), "{d}");
    let message = d["message"].as_str().unwrap_or("");
    assert!(
        message.contains("at most 128 parts: assembly states are 128-bit sets") && message.contains("has 129"),
        "{d}"
    );
    assert!(out.stderr.contains(&format!("cell.toml:{line}:")), "stderr says where: {}", out.stderr);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn gen_cell_says_which_flag_is_wrong_and_why() {
    let dir = std::env::temp_dir().join(format!("twinplan-gen-{}", std::process::id()));
    let out = dir.display().to_string();
    for (args, words) in [
        (&["structured", "--parts", "49"][..], &["--parts", "between 1 and 48", "got 49"][..]),
        (&["structured", "--parts", "0"], &["--parts", "between 1 and 48", "got 0"]),
        (&["structured", "--seed", "3"], &["needs --parts N"]),
        (&["structured", "--parts", "4", "--pegs", "3"], &["--pegs is not an option of a structured cell"]),
        (&["pegboard", "--pegs", "63"], &["--pegs", "between 1 and 62", "got 63"]),
        (&["pegboard", "--pegs", "3", "--seed", "1"], &["--seed is not an option of a pegboard cell"]),
        (&["bridged", "--parts", "11"], &["--parts", "between 12", "and 128", "got 11"]),
        (&["capped", "--parts", "129"], &["--parts", "between 12", "and 128", "got 129"]),
        (&["capped", "--rows", "2"], &["a capped cell needs --parts N"]),
        (&["bridged", "--parts", "24", "--rows", "3"], &["--rows must be between 1 and 2 for 24 parts", "got 3"]),
        (&["bridged", "--parts", "24", "--pegs", "3"], &["--pegs is not an option of a bridged cell"]),
        (&["structured", "--parts", "24", "--rows", "2"], &["--rows is not an option of a structured cell"]),
        (&["housed", "--parts", "11"], &["--parts", "between 12", "and 128", "got 11"]),
        (&["grid", "--parts", "129"], &["--parts", "between 12", "and 128", "got 129"]),
        (&["grid", "--seed", "2"], &["a grid cell needs --parts N"]),
        (&["housed", "--parts", "24", "--pegs", "3"], &["--pegs is not an option of a housed cell"]),
        (
            &["grid", "--parts", "36", "--rows", "4"],
            &["--rows must be between 1 and 3 for 36 parts", "a grid has at least 12", "got 4"],
        ),
    ] {
        let result = run(TWINPLAN, &[&["gen-cell"], args, &["--out", &out]].concat());
        assert_eq!(result.code, Some(2), "{args:?}: {}", result.stderr);
        for word in words {
            assert!(result.stderr.contains(word), "{args:?} does not say {word:?}: {}", result.stderr);
        }
    }
    assert!(!dir.exists(), "a refused cell writes nothing");

    // The same seed writes the same file, and the cell it writes passes check.
    let first = run(TWINPLAN, &["gen-cell", "structured", "--parts", "24", "--seed", "5", "--out", &out]);
    assert_eq!(first.code, Some(0), "{}", first.stderr);
    let text = std::fs::read(dir.join("cell.toml")).expect("the cell");
    let again = run(TWINPLAN, &["gen-cell", "structured", "--parts", "24", "--seed", "5", "--out", &out]);
    assert_eq!(again.code, Some(0), "{}", again.stderr);
    assert_eq!(std::fs::read(dir.join("cell.toml")).expect("the cell again"), text);
    let check = run(TWINPLAN, &["check", "--cell", &dir.join("cell.toml").display().to_string()]);
    assert_eq!(check.code, Some(0), "{}", check.stderr);
    // The coupled kinds' cells pass check too, in one row and in several.
    for args in [
        &["bridged", "--parts", "64", "--rows", "1"][..],
        &["capped", "--parts", "64"],
        &["bridged", "--parts", "12"],
        &["housed", "--parts", "128", "--rows", "1"],
        &["grid", "--parts", "128", "--rows", "1", "--seed", "3"],
        &["grid", "--parts", "96"],
        &["housed", "--parts", "12", "--seed", "2"],
        &["capped", "--parts", "96"],
        &["bridged", "--parts", "128", "--rows", "4"],
    ] {
        let written = run(TWINPLAN, &[&["gen-cell"], args, &["--out", &out]].concat());
        assert_eq!(written.code, Some(0), "{args:?}: {}", written.stderr);
        let check = run(TWINPLAN, &["check", "--cell", &dir.join("cell.toml").display().to_string()]);
        assert_eq!(check.code, Some(0), "{args:?}: {}", check.stderr);
    }
    let _ = std::fs::remove_dir_all(dir);
}
