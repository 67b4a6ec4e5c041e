//! The clearance margin through the whole process set: the simulators answer `tight` over the wire, the planner
//! journals it with its clearance and never sends that skill to the robot, and plans the order that clears it.

use std::fmt::Write as _;
use std::path::Path;

use ipc_types::cell::builtin::{STANDARD_GRIPPER_TOML, STANDARD_SIMULATION_TOML};
use ipc_types::{EvidenceKind, Outcome};
use planner_daemon::journal;
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::Daemon;

use crate::TWINPLAN;

/// A peg waiting in the kit beside a block, the block's face `gap` beyond the open left finger as the gripper comes
/// down on the peg (the gripper's opening and finger read from the standard gripper), with `clearance = margin`.
/// The block goes far away; the demonstrated order takes the peg first.
fn peg_beside_a_block(dir: &Path, gap: f64, margin: f64) -> String {
    let write = |block_y: f64| {
        let v = |[x, y, z]: [f64; 3]| format!("[{x:?}, {y:?}, {z:?}]");
        let skill = |[px, py, pz]: [f64; 3], [gx, gy, gz]: [f64; 3]| {
            let steps: [(&str, [f64; 3], &str, &str); 8] = [
                ("approach", [px, py, 0.2], "open", ""),
                ("descend", [px, py, pz + 0.03], "keep", ", speed = 0.25, acceleration = 1.2"),
                ("grasp", [px, py, pz], "close", ", speed = 0.05, acceleration = 0.5"),
                ("lift", [px, py, 0.2], "keep", ", speed = 0.25, acceleration = 1.2"),
                ("above goal", [gx, gy, 0.2], "keep", ", speed = 0.5, acceleration = 1.5"),
                ("descend to goal", [gx, gy, gz + 0.03], "keep", ", speed = 0.25, acceleration = 1.2"),
                ("release", [gx, gy, gz], "open", ", speed = 0.05, acceleration = 0.5"),
                ("retreat", [gx, gy, 0.2], "keep", ", speed = 0.25, acceleration = 1.2"),
            ];
            let mut out = String::new();
            for (label, at, action, motion) in steps {
                let _ = writeln!(
                    out,
                    "  {{ label = {label:?}, position = {}, rpy_deg = [180.0, 0.0, 180.0], gripper = {action:?}{motion} }},",
                    v(at)
                );
            }
            out
        };
        let clearance = if margin > 0.0 { format!("clearance = {margin:?}\n") } else { String::new() };
        let mut t = format!(
            "format = 1\nname = \"peg-beside-block\"\ndemonstrated_order = [\"peg\", \"block\"]\n\n[tolerances]\n\
             goal_position = 0.001\ngoal_angle_deg = 1.0\npenetration = 0.0005\nrest_speed = 0.005\n\
             rest_angular_speed_deg = 3.0\n{clearance}\n{STANDARD_SIMULATION_TOML}[robot]\nmodel = \"ur5e\"\n\
             base = {{ position = [0.0, -0.45, 0.0] }}\nreach = 0.85\nmax_tool_speed = 1.0\n\
             max_tool_acceleration = 4.0\ntransit_speed = 0.5\ntransit_acceleration = 1.5\n\
             home = {{ position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }}\n\n{STANDARD_GRIPPER_TOML}\n\
             [[fixtures]]\nname = \"bench\"\nfriction = 0.6\nrestitution = 0.0\ncolour = \"#9c8b73\"\n\
             pose = {{ position = [0.0, 0.0, -0.02] }}\nshape = {{ type = \"box\", size = [0.6, 0.6, 0.04] }}\n"
        );
        /// A box part standing on the bench, held `grip` above its bottom.
        struct Spec {
            name: &'static str,
            initial: [f64; 3],
            goal: [f64; 3],
            size: [f64; 3],
            grip: f64,
        }
        let parts = [
            Spec {
                name: "peg",
                initial: [-0.1, 0.0, 0.0],
                goal: [0.1, 0.0, 0.0],
                size: [0.02, 0.02, 0.05],
                grip: 0.03,
            },
            Spec {
                name: "block",
                initial: [-0.1, block_y, 0.0],
                goal: [0.0, 0.2, 0.0],
                size: [0.04, 0.05, 0.04],
                grip: 0.02,
            },
        ];
        for Spec { name, initial, goal, size, .. } in &parts {
            let (initial, goal, size) = (*initial, *goal, *size);
            let _ = write!(
                t,
                "\n[[parts]]\nname = {name:?}\nmass = 0.05\nfriction = 0.5\nrestitution = 0.0\ncolour = \"#c8553d\"\n\
                 initial = {{ position = {} }}\ngoal = {{ position = {} }}\nshape = {{ type = \"compound\", \
                 children = [{{ shape = {{ type = \"box\", size = {} }}, pose = {{ position = {} }} }}] }}\n",
                v(initial),
                v(goal),
                v(size),
                v([0.0, 0.0, size[2] / 2.0])
            );
        }
        for Spec { name, initial: [ix, iy, iz], goal: [gx, gy, gz], grip, .. } in &parts {
            let (ix, iy, iz, gx, gy, gz, grip) = (*ix, *iy, *iz, *gx, *gy, *gz, *grip);
            let _ = write!(
                t,
                "\n[[skills]]\npart = {name:?}\nwaypoints = [\n{}]\n",
                skill([ix, iy, iz + grip], [gx, gy, gz + grip])
            );
        }
        let path = dir.join("cell.toml");
        std::fs::write(&path, t).expect("the cell is written");
        path
    };
    // Written once to read the gripper back, then with the block where the gap puts it.
    let first = write(0.2);
    let cell = ipc_types::cell::load(&first).unwrap_or_else(|e| panic!("the cell loads: {e}")).cell;
    let finger_outer = cell.gripper.open_width / 2.0 + cell.gripper.finger.size.y;
    let path = write(finger_outer + gap + 0.05 / 2.0);
    path.display().to_string()
}

#[test]
fn the_process_set_never_sends_a_tight_skill_and_plans_the_order_that_clears_the_margin() {
    let world = IpcWorld::new("clearance-run");
    let dir = world.path("cell");
    std::fs::create_dir_all(&dir).expect("cell folder");
    let cell = peg_beside_a_block(&dir, 0.0005, 0.002);
    let data = world.path("data");
    let data_arg = data.display().to_string();
    let args = ["--cell", &cell, "run", "--data", &data_arg, "--episodes", "3", "--time-scale", "200"];
    let env: Vec<(&str, String)> = world.env();
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let stdout = world.path("run.json");
    let mut all: Vec<&str> = args.to_vec();
    all.extend(["--format", "json"]);
    let mut run = Daemon::start_split("clearance", TWINPLAN, &all, &env, &stdout, &world.path("run.log"));
    let status = run
        .wait_for_exit(std::time::Duration::from_secs(240))
        .unwrap_or_else(|| panic!("run finishes:\n{}", run.log()));
    let text = std::fs::read_to_string(&stdout).unwrap_or_default();
    assert!(status.success(), "{status:?}\n{text}\n{}", run.log());
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
    assert_eq!(doc["demonstrated"]["feasible"], false, "{doc}");
    let why = doc["demonstrated"]["why"].as_str().unwrap_or_default();
    assert!(why.contains("finger_left passes 0.50 mm from block") && why.contains("margin 2.00 mm"), "{why}");
    let plan: Vec<&str> = doc["plan"].as_array().into_iter().flatten().filter_map(|s| s.as_str()).collect();
    assert_eq!(plan, ["block", "peg"], "{doc}");
    assert_eq!(doc["infeasible_executed"], 0, "{doc}");

    // The planner journalled the simulators' `tight` answer with its clearance, as they sent it.
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap_or_else(|e| panic!("{e}"));
    let tight: Vec<f64> = records
        .iter()
        .filter_map(|r| r.evaluation())
        .filter(|e| e.outcome == Outcome::Tight)
        .map(|e| {
            assert_eq!(e.evidence.kind, EvidenceKind::Clearance, "{:?}", e.evidence);
            e.evidence.clearance.unwrap_or_else(|| panic!("no clearance: {:?}", e.evidence))
        })
        .collect();
    assert!(!tight.is_empty(), "no tight answer journalled");
    assert!(tight.iter().all(|c| (c - 0.0005).abs() < 1e-6), "{tight:?}");

    // Without the margin the same cell plans either order: the peg first is feasible again.
    let free = peg_beside_a_block(&dir, 0.0005, 0.0);
    let out =
        twinplan_tests::run(TWINPLAN, &["--cell", &free, "--format", "json", "eval", "--sequence", "demonstrated"]);
    let doc = out.json();
    assert_eq!(doc["first_failure"], serde_json::Value::Null, "{doc}");
    assert_eq!(doc["closest"][0]["clearance"]["pair"], serde_json::json!(["finger_left", "block"]), "{doc}");
}

/// Cranfield at a 2.5 mm margin: the separator's fingertips stop 2 mm over the bench, so it is tight in every key and
/// the cell has no complete sequence; `feasibility` names it as the one tight skill to allow, with its room.
#[test]
fn without_a_complete_sequence_feasibility_names_the_fewest_tight_skills_to_allow() {
    let dir = tempfile::Builder::new().prefix("twinplan-fewest-tight-").tempdir().expect("a folder");
    let anchor = "\n[limits]";
    let text = ipc_types::cell::builtin::CRANFIELD_TOML.replacen(anchor, &format!("clearance = 0.0025\n{anchor}"), 1);
    assert!(text.contains("clearance = 0.0025"), "the anchor moved");
    let cell = dir.path().join("cell.toml");
    std::fs::write(&cell, text).expect("the cell file");
    let cell = cell.display().to_string();
    let out = twinplan_tests::run(TWINPLAN, &["--cell", &cell, "--format", "json", "feasibility", "--jobs", "2"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let doc = out.json();
    assert_eq!(doc["complete_sequences"], 0, "{doc}");
    let fewest = &doc["no_complete_sequence"]["fewest_tight"];
    let skills: Vec<&str> =
        fewest["skills"].as_array().into_iter().flatten().filter_map(|s| s["skill"].as_str()).collect();
    assert_eq!(skills, ["separator"], "{fewest}");
    // Allowed, the separator's passes give the cell its 140 orders back.
    assert_eq!(fewest["complete_sequences"], 140, "{fewest}");
    let separator = &fewest["skills"][0];
    assert!(separator["tight_keys"].as_u64().is_some_and(|n| n > 0), "{separator}");
    let room = separator["clearance_m"].as_f64().unwrap_or_else(|| panic!("no clearance: {separator}"));
    assert!((room - 0.002).abs() < 1e-5, "{separator}");
    assert!(separator["message"].as_str().is_some_and(|m| m.contains("margin 2.50 mm")), "{separator}");

    // The reference cell as shipped has a complete sequence, so nothing to allow.
    let out = twinplan_tests::run(TWINPLAN, &["--format", "json", "feasibility", "--jobs", "2"]);
    assert!(out.json()["no_complete_sequence"].is_null());
}

/// `twinplan run` on `text` in `world` (3 episodes): its exit status and its JSON document.
fn run_cell(world: &IpcWorld, name: &str, text: &str) -> (std::process::ExitStatus, serde_json::Value, String) {
    let cell = world.path(&format!("{name}.toml"));
    std::fs::write(&cell, text).expect("the cell file");
    let cell = cell.display().to_string();
    let data = world.path(&format!("{name}-data"));
    let data_arg = data.display().to_string();
    let all =
        ["--cell", &cell, "run", "--data", &data_arg, "--episodes", "3", "--time-scale", "200", "--format", "json"];
    let env: Vec<(&str, String)> = world.env();
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let stdout = world.path(&format!("{name}.json"));
    let mut run = Daemon::start_split(name, TWINPLAN, &all, &env, &stdout, &world.path(&format!("{name}.log")));
    let status = run
        .wait_for_exit(std::time::Duration::from_secs(240))
        .unwrap_or_else(|| panic!("run finishes:\n{}", run.log()));
    let text = std::fs::read_to_string(&stdout).unwrap_or_default();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{e}: {text}\n{}", run.log()));
    (status, doc, data_arg)
}

/// Cranfield at the 2.5 mm margin: `run` has no complete plan and names the separator as the one tight skill to
/// allow; the worker accepts it (`allow_tight = ["separator"]`), `feasibility` has its 140 orders back, and the
/// process set learns one with the separator in it, and says so.
#[test]
fn a_skill_the_cell_allows_to_be_tight_is_planned_and_named() {
    let world = IpcWorld::new("allow-tight");
    let anchor = "\n[limits]";
    let margin = ipc_types::cell::builtin::CRANFIELD_TOML.replacen(anchor, &format!("clearance = 0.0025\n{anchor}"), 1);
    let (status, doc, _) = run_cell(&world, "margin", &margin);
    assert!(!status.success(), "no complete plan is a job not done: {doc}");
    let fewest: Vec<&str> =
        doc["fewest_tight"]["skills"].as_array().into_iter().flatten().filter_map(|s| s["skill"].as_str()).collect();
    assert_eq!(fewest, ["separator"], "{doc}");
    assert_eq!(doc["allowed_tight"], serde_json::json!([]), "{doc}");

    let allowed = margin.replacen("clearance = 0.0025\n", "clearance = 0.0025\nallow_tight = [\"separator\"]\n", 1);
    assert!(allowed.contains("allow_tight"), "the anchor moved");
    let cell = world.path("allowed.toml");
    std::fs::write(&cell, &allowed).expect("the cell file");
    let cell = cell.display().to_string();
    let out = twinplan_tests::run(TWINPLAN, &["--cell", &cell, "--format", "json", "feasibility", "--jobs", "2"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let feasibility = out.json();
    assert_eq!(feasibility["complete_sequences"], 140, "{feasibility}");
    assert!(feasibility["no_complete_sequence"].is_null(), "{feasibility}");

    let (status, doc, data) = run_cell(&world, "allowed", &allowed);
    assert!(status.success(), "{status:?}\n{doc}");
    assert_eq!(doc["allowed_tight"], serde_json::json!(["separator"]), "{doc}");
    assert!(doc["fewest_tight"].is_null(), "{doc}");
    assert_eq!(doc["plan"].as_array().map(Vec::len), Some(9), "a complete plan: {doc}");
    assert_eq!(doc["infeasible_executed"], 0, "{doc}");
    // The journal holds the separator's passes as successes, and none of its answers (nor of the transits into
    // it) as tight.
    let (_, records) = journal::read(&Path::new(&data).join(journal::FILE_NAME)).unwrap_or_else(|e| panic!("{e}"));
    let cell = ipc_types::cell::load(Path::new(&cell)).unwrap_or_else(|e| panic!("{e}")).cell;
    let separator = cell.part_id("separator").unwrap_or_else(|| panic!("separator"));
    let answers: Vec<_> = records.iter().filter_map(|r| r.evaluation()).collect();
    let tight_separator = answers.iter().filter(|e| e.outcome == Outcome::Tight && e.query.skill() == separator);
    assert_eq!(tight_separator.count(), 0, "the separator and the transits into it are allowed under the margin");
    let passed = answers.iter().filter(|e| e.outcome == Outcome::Success && e.query.skill() == separator).count();
    assert!(passed > 0, "the separator passed somewhere");
}
