//! ARCHITECTURE.md's claims of absence ("only X does Y"), read off the sources: each test names the files where a
//! kind of code may stand, finds it there (so the search reads what it should), and nowhere else in the crate.
//! Comments and test modules are not code that runs, and are left out.

use std::collections::BTreeMap;
use std::path::Path;

use crate::imports::{production_code, sources};
use crate::layout::workspace;

/// Each production file of `package` (its path below the crate's root, `/`-separated) and its code.
fn code_of(package: &str) -> BTreeMap<String, String> {
    let workspace = workspace();
    let root = workspace.source_root.get(package).unwrap_or_else(|| panic!("no crate {package}"));
    let mut files = Vec::new();
    sources(root, &mut files);
    files
        .iter()
        .map(|file| {
            let relative = file.strip_prefix(root).expect("below the root");
            let name = relative.iter().map(|c| c.to_string_lossy()).collect::<Vec<_>>().join("/");
            (name, production_code(&std::fs::read_to_string(file).expect("a source file")))
        })
        .collect()
}

/// The files of `package` with a line that `marks`; `allowed` must be exactly those, or a subset that is not empty.
fn only_in(package: &str, allowed: &[&str], what: &str, marks: impl Fn(&str) -> bool) {
    let found: Vec<String> =
        code_of(package).into_iter().filter(|(_, code)| code.lines().any(&marks)).map(|(file, _)| file).collect();
    assert!(!found.is_empty(), "{package}: {what} found nowhere, not even in {allowed:?}");
    let elsewhere: Vec<&String> = found.iter().filter(|f| !allowed.contains(&f.as_str())).collect();
    assert!(elsewhere.is_empty(), "{package}: {what} outside {allowed:?}, in {elsewhere:?} (ARCHITECTURE.md)");
}

#[test]
fn only_the_twins_geometry_converts_between_the_cell_models_nalgebra_and_parrys_glam() {
    // A conversion names nalgebra, reads a nalgebra rotation's quaternion, or builds a glam vector from the three
    // components of a cell vector (a single component, as a finger's length, is a number, not a type).
    only_in("twin-sim", &["geometry.rs"], "a conversion between nalgebra and glam", |line| {
        line.contains("nalgebra")
            || line.contains(".quaternion()")
            || line.contains("Vector::new(") && [".x", ".y", ".z"].iter().all(|c| line.contains(c))
    });
}

/// Names that only code doing IO (files, sockets, the terminal) writes.
fn does_io(line: &str) -> bool {
    ["std::fs", "std::net", "std::io", "File::", "OpenOptions", "TcpListener", "TcpStream", "stdin()", "stdout()"]
        .iter()
        .any(|name| line.contains(name))
}

#[test]
fn the_controller_simulator_does_io_only_in_its_server_and_its_run_log() {
    only_in("controller-sim", &["server.rs", "run_log.rs"], "IO", does_io);
    only_in("controller-sim", &["server.rs"], "threads", |line| line.contains("std::thread"));
}

#[test]
fn the_bridges_ur_adapter_talks_to_the_controller_only_through_its_link() {
    let code = code_of("robot-bridge");
    assert!(code.keys().any(|file| file == "ur/link.rs"), "the adapter's link is read: {:?}", code.keys());
    let sockets: Vec<&String> = code
        .iter()
        .filter(|(file, code)| file.starts_with("ur/") && code.lines().any(does_io))
        .map(|(file, _)| file)
        .collect();
    assert_eq!(sockets, ["ur/link.rs"], "IO in the UR adapter outside its link (ARCHITECTURE.md)");
}

#[test]
fn the_learning_core_has_no_threads_files_or_clocks() {
    let clocks = ["Instant", "SystemTime", "std::thread"];
    let code = code_of("planner");
    assert!(code.contains_key("learning.rs"), "the core's files are read: {:?}", code.keys());
    let found: Vec<String> = code
        .into_iter()
        .filter(|(_, code)| code.lines().any(|line| does_io(line) || clocks.iter().any(|c| line.contains(c))))
        .map(|(file, _)| file)
        .collect();
    assert!(found.is_empty(), "the planner's core does IO or reads a clock in {found:?} (ARCHITECTURE.md)");
}

#[test]
fn the_binary_decides_exit_codes_in_exit_rs_and_sets_up_logging_in_logging_rs() {
    only_in("twinplan", &["exit.rs"], "an exit code made from a number", |line| {
        line.contains("ExitCode::from(") || line.contains("process::exit(")
    });
    only_in("twinplan", &["logging.rs"], "the logging set-up", |line| line.contains("tracing_subscriber"));
}

#[test]
fn only_the_binary_uses_anyhow() {
    let workspace = workspace();
    let manifest = |package: &str| Path::new(&workspace.source_root[package]).join("..").join("Cargo.toml");
    let users: Vec<&String> = workspace
        .source_root
        .keys()
        .filter(|package| {
            let text = std::fs::read_to_string(manifest(package)).expect("a manifest");
            text.lines().any(|line| line.trim_start().starts_with("anyhow"))
        })
        .collect();
    assert_eq!(users, ["twinplan"], "anyhow is for the binary's edge; libraries say their errors with thiserror");
}

#[test]
fn the_daemons_serve_loop_is_written_once() {
    // The WaitSet, its tick and the end on a termination request: `ipc-services`' serve loop, which the simulator
    // and the bridge call; neither builds a WaitSet of its own.
    only_in("ipc-services", &["serve.rs"], "a WaitSet", |line| line.contains("WaitSetBuilder"));
    for daemon in ["twin-sim-daemon", "robot-bridge", "planner-daemon"] {
        let found: Vec<String> = code_of(daemon)
            .into_iter()
            .filter(|(_, code)| code.contains("WaitSetBuilder"))
            .map(|(file, _)| file)
            .collect();
        assert!(found.is_empty(), "{daemon} builds its own WaitSet in {found:?} (ARCHITECTURE.md: serve.rs)");
    }
}

#[test]
fn which_states_a_flag_covers_is_decided_in_one_place() {
    // The rule reads the twin's answer for the pair unless the flag is for its state alone: `covered_set`, which
    // the learning and the operators' desk both call; the desk keeps no flags of its own.
    let decides = |line: &str| line.contains("if !exact_state =>");
    only_in("planner", &["flags.rs"], "the rule of a flag's set", decides);
    let desk: String = code_of("planner-daemon").into_values().collect();
    assert!(!desk.lines().any(decides), "the planner daemon decides no flag's set");
    assert!(!desk.contains("OperatorFlags::default()"), "the planner daemon keeps no flags of its own");
}
