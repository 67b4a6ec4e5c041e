//! The interface as docs/commands.md states it: every command listed there is run, and its `--format json`
//! document has exactly the keys the page lists, no more and no fewer (a key inside a list that came out empty, or
//! under an object that came out null, cannot be seen, and is not held against the page).

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use twinplan_tests::controller::ControllerSimProcess;
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::Daemon;

use crate::TWINPLAN;

/// One "JSON keys" paragraph of the page: the heading it stands under (without backticks), its label (empty, or
/// `(\`list\`)` where a heading documents several documents), and its keys.
#[derive(Debug)]
struct Listed {
    heading: String,
    label: String,
    keys: Vec<String>,
}

fn documented() -> Vec<Listed> {
    let page = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/commands.md")).unwrap();
    let mut out: Vec<Listed> = Vec::new();
    let mut heading = String::new();
    let mut open = false;
    for line in page.lines() {
        if let Some(h) = line.strip_prefix("### ") {
            heading = h.replace('`', "");
            open = false;
        } else if let Some(rest) = line.strip_prefix("JSON keys") {
            let (label, keys) = rest.split_once(':').unwrap();
            out.push(Listed { heading: heading.clone(), label: label.trim().to_string(), keys: keys_in(keys) });
            open = true;
        } else if line.trim().is_empty() {
            open = false;
        } else if open && let Some(last) = out.last_mut() {
            last.keys.extend(keys_in(line));
        }
    }
    out
}

fn keys_in(text: &str) -> Vec<String> {
    text.split('`').skip(1).step_by(2).map(str::to_string).collect()
}

/// Every key path of a document: `a.b` for objects, `a[].b` inside lists of objects; an `evidence` object's own
/// fields are documented once, in docs/codes.md, and not listed per command.
fn paths(doc: &serde_json::Value) -> (BTreeSet<String>, BTreeSet<String>) {
    fn walk(v: &serde_json::Value, at: &str, out: &mut BTreeSet<String>, empty: &mut BTreeSet<String>) {
        match v {
            serde_json::Value::Object(map) => {
                if at.rsplit('.').next().is_some_and(|k| k.trim_end_matches("[]") == "evidence") {
                    return;
                }
                for (k, x) in map {
                    let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                    out.insert(path.clone());
                    walk(x, &path, out, empty);
                }
            }
            // A null object hides its keys as an empty list does (`waiting_on_operator` while nothing waits).
            serde_json::Value::Null => {
                empty.insert(format!("{at}."));
            }
            serde_json::Value::Array(items) => {
                if items.is_empty() {
                    empty.insert(format!("{at}[]"));
                }
                for x in items {
                    walk(x, &format!("{at}[]"), out, empty);
                }
            }
            _ => {}
        }
    }
    let (mut out, mut empty) = (BTreeSet::new(), BTreeSet::new());
    walk(doc, "", &mut out, &mut empty);
    (out, empty)
}

/// Whether documented `pattern` (with `*` for one name) names `path`.
fn names(pattern: &str, path: &str) -> bool {
    let (p, q): (Vec<&str>, Vec<&str>) = (pattern.split('.').collect(), path.split('.').collect());
    p.len() == q.len() && p.iter().zip(&q).all(|(a, b)| *a == "*" || a == b)
}

/// Checks `doc` against the paragraph under the heading that starts with `heading` and has `label`; returns
/// the paragraph's index.
fn check(docs: &[Listed], heading: &str, label: &str, doc: &serde_json::Value) -> usize {
    let at = docs
        .iter()
        .position(|l| l.heading.starts_with(heading) && l.label == label)
        .unwrap_or_else(|| panic!("docs/commands.md lists no JSON keys {label} under a heading {heading:?}"));
    let (listed, which) = (&docs[at].keys, &docs[at].heading);
    let (found, empty) = paths(doc);
    let unlisted: Vec<&String> = found.iter().filter(|f| !listed.iter().any(|l| names(l, f))).collect();
    assert!(unlisted.is_empty(), "{which}: keys in the output that docs/commands.md does not list: {unlisted:?}");
    let unseen: Vec<&String> = listed
        .iter()
        .filter(|l| !found.iter().any(|f| names(l, f)))
        .filter(|l| !empty.iter().any(|e| l.starts_with(e.as_str())))
        .collect();
    assert!(unseen.is_empty(), "{which}: keys docs/commands.md lists that the output lacks: {unseen:?}\n{doc:#}");
    at
}

/// Runs `twinplan args --format json` and returns its document, whatever its exit status (a failed evaluation's
/// document is documented too).
fn json(env: &[(&str, String)], args: &[&str]) -> serde_json::Value {
    let out = Command::new(TWINPLAN)
        .args(args)
        .args(["--format", "json"])
        .envs(env.iter().map(|(k, v)| (*k, v.as_str())))
        .env_remove("TWINPLAN_CELL")
        .output()
        .unwrap();
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{args:?} prints one JSON document ({e}): {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

#[test]
fn every_command_documents_exactly_the_keys_it_prints() {
    let docs = documented();
    let world = IpcWorld::new("docs-keys");
    let env = world.env();
    let dir = |name: &str| world.path(name).display().to_string();
    let mut checked = BTreeSet::new();
    let mut run = |heading: &str, label: &str, args: &[&str]| {
        checked.insert(check(&docs, heading, label, &json(&env, args)));
    };

    run("twinplan check", "", &["check"]);
    run(
        "twinplan eval --assembled",
        "",
        &["eval", "--assembled", "faceplate_bottom,shaft,round_peg_right", "--skill", "pendulum"],
    );
    run(
        "twinplan eval --assembled",
        "",
        &["eval", "--assembled", "faceplate_bottom", "--from", "faceplate_bottom", "--skill", "shaft"],
    );
    run("twinplan eval --sequence", "", &["eval", "--sequence", "demonstrated"]);
    run("twinplan feasibility", "", &["feasibility", "--list", "--list-transits"]);
    run("twinplan optimum", "", &["optimum"]);
    run("twinplan gen-cell", "", &["gen-cell", "pegboard", "--pegs", "3", "--out", &dir("gen")]);
    run("twinplan gen-cell", "", &["gen-cell", "structured", "--parts", "12", "--out", &dir("structured")]);
    run("twinplan gen-cell", "", &["gen-cell", "capped", "--parts", "24", "--rows", "2", "--out", &dir("capped")]);
    run("twinplan gen-cell", "", &["gen-cell", "grid", "--parts", "14", "--seed", "1", "--out", &dir("grid")]);
    run("twinplan install", "", &["install", "--root", &dir("root")]);
    run("twinplan uninstall", "", &["uninstall", "--root", &dir("root")]);
    run("twinplan experiment", "", &["experiment", "--runs", "1", "--episodes", "3", "--out", &dir("experiment")]);

    // A short run to its end: its document, then its data folder as journal and report read it.
    let data = dir("short");
    run("twinplan run", "", &["run", "--episodes", "3", "--data", &data]);
    run("twinplan journal", "", &["journal", "--data", &data]);
    run("twinplan report", "", &["report", "--data", &data, "--out", &dir("report")]);

    let controller = ControllerSimProcess::start(TWINPLAN, &world.path(""), 1000.0, 1, &[]);
    run("twinplan exec-skill", "", &["exec-skill", "--controller", &controller.address, "--skill", "faceplate_bottom"]);
    drop(controller);

    // A long run, for the operator's commands while it learns (they find it through the world's prefix and root
    // in the environment); stopped once they are done.
    let long = world.path("long");
    let long_arg = long.display().to_string();
    let args = ["run", "--episodes", "500", "--time-scale", "20", "--data", &long_arg];
    let env_pairs: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let daemon =
        Daemon::start_split("run", TWINPLAN, &args, &env_pairs, &world.path("long.json"), &world.path("long.log"));
    let deadline = Instant::now() + Duration::from_secs(120);
    while std::fs::read_to_string(long.join("phase2.jsonl")).map_or(0, |t| t.lines().count()) < 1 {
        assert!(Instant::now() < deadline, "the long run's first episode in time:\n{}", daemon.log());
        std::thread::sleep(Duration::from_millis(50));
    }
    run("twinplan status", "", &["status"]);
    run("twinplan plan", "", &["plan"]);
    let flag = ["--skill", "shaft", "--assembled", "faceplate_bottom"];
    // The state alone: a flag over shaft's whole key would leave no way through, and the run would race to its end.
    let fail = [&["flag", "fail"], &flag[..], &["--reason", "docs", "--exact-state"]].concat();
    run("twinplan flag", "(`fail`, `clear`)", &fail);
    run("twinplan flag", "(`list`)", &["flag", "list"]);
    run("twinplan flag", "(`fail`, `clear`)", &[&["flag", "clear"], &flag[..]].concat());
    run("twinplan supply", "", &["supply", "late", "--part", "pendulum", "--eta", "5"]);
    run("twinplan supply", "", &["supply", "arrived", "--part", "pendulum"]);
    run("twinplan ack", "", &["ack"]);
    run("twinplan reset-done", "", &["reset-done"]);
    run("twinplan doctor", "", &["doctor"]);
    drop(daemon);

    let unchecked: Vec<&str> =
        (0..docs.len()).filter(|i| !checked.contains(i)).map(|i| docs[i].heading.as_str()).collect();
    assert!(unchecked.is_empty(), "documented keys this test does not check: {unchecked:?}");
}
