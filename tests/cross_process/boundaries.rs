//! The crate boundaries ARCHITECTURE.md states, as the build resolves them: each crate's normal dependencies (its
//! whole tree, as `cargo tree -e normal` prints it) hold none of the crates it must not know. A `use` of a crate
//! that is not a dependency does not compile, so a dependency that is not in the tree cannot be reached.

use std::collections::BTreeSet;
use std::process::Command;

/// The crates in `package`'s tree of normal dependencies, itself included.
fn tree(package: &str) -> BTreeSet<String> {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    // The cargo that built these tests; --frozen: the lock file as committed, and no network.
    let output = Command::new(env!("CARGO"))
        .args(["tree", "--frozen", "--manifest-path", manifest, "-p", package, "-e", "normal"])
        .args(["--prefix", "none", "--format", "{p}"])
        .output()
        .unwrap_or_else(|e| panic!("cargo tree -p {package}: {e}"));
    assert!(output.status.success(), "cargo tree -p {package}: {}", String::from_utf8_lossy(&output.stderr));
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .filter_map(|line| line.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

/// `package`'s tree holds `expected` (so the tree was read at all) and none of `forbidden`.
fn holds(package: &str, expected: &str, forbidden: &[&str]) {
    let crates = tree(package);
    assert!(crates.contains(package) && crates.contains(expected), "{package}'s tree lacks {expected}: {crates:?}");
    let found: Vec<&&str> = forbidden.iter().filter(|f| crates.contains(**f)).collect();
    assert!(found.is_empty(), "{package} must not depend on {found:?} (ARCHITECTURE.md)");
}

const PHYSICS: [&str; 2] = ["rapier3d-f64", "parry3d-f64"];

#[test]
fn the_learning_core_knows_no_physics_engine_no_ipc_and_no_controller() {
    let mut forbidden =
        vec!["iceoryx2", "ipc-wire", "ipc-services", "twin-sim", "robot-bridge", "ur-proto", "controller-sim"];
    forbidden.extend(PHYSICS);
    forbidden.extend(["planner-daemon", "planner-experiment"]);
    holds("planner", "ipc-types", &forbidden);
}

#[test]
fn the_planner_daemon_does_not_depend_on_the_experiment_harness_or_the_simulators() {
    let mut forbidden = vec!["planner-experiment", "twin-sim", "controller-sim", "robot-bridge", "ur-proto"];
    forbidden.extend(PHYSICS);
    holds("planner-daemon", "iceoryx2", &forbidden);
}

#[test]
fn the_shared_descriptions_carry_no_transport() {
    let mut forbidden = vec!["iceoryx2", "iceoryx2-cal", "iceoryx2-bb-posix", "sd-notify", "ipc-services"];
    forbidden.extend(PHYSICS);
    holds("ipc-wire", "ipc-types", &forbidden);
    // The cell model knows no message at all, not even iceoryx2's marker trait.
    forbidden.extend(["ipc-wire", "iceoryx2-bb-elementary-traits", "iceoryx2-bb-derive-macros"]);
    holds("ipc-types", "blake3", &forbidden);
}

#[test]
fn the_ur_codecs_the_bridge_and_the_controller_simulator_stay_apart() {
    let apart = ["iceoryx2", "ipc-wire", "ipc-services", "robot-bridge", "controller-sim", "signal-hook"];
    holds("ur-proto", "ipc-types", &apart);
    holds("controller-sim", "ur-proto", &["iceoryx2", "ipc-wire", "ipc-services", "robot-bridge", "planner"]);
    holds("robot-bridge", "ur-proto", &["controller-sim", "planner", "twin-sim", "rapier3d-f64"]);
}

#[test]
fn the_twin_knows_no_planner_and_no_controller() {
    holds("twin-sim", "rapier3d-f64", &["planner", "robot-bridge", "ur-proto", "controller-sim"]);
}

#[test]
fn the_twin_does_no_io_its_daemon_does() {
    holds("twin-sim", "parry3d-f64", &["iceoryx2", "ipc-wire", "ipc-services", "twin-sim-daemon"]);
    holds("twin-sim-daemon", "iceoryx2", &["planner", "robot-bridge", "controller-sim"]);
}
