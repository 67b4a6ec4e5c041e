//! The tree draws the crate graph: every crate's folder lies under the top-level folder of the layer its normal
//! dependencies put it in, as `cargo metadata` reads the workspace. A reader who opens `twin-sim/` finds only what
//! the twin needs; a crate that joins the twin, the planner and the robot lives under `tools/`, never under one of
//! the layers it joins.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// Where a top-level folder stands. The shared descriptions are the base; the twin, the planner and the robot are
/// peers that know the base only; the tools join the peers; the tests may use everything.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Layer {
    Base,
    Peer,
    Glue,
    Tests,
}

/// The user's top-level folders and the layer each one is.
const LAYERS: [(&str, Layer); 6] = [
    ("ipc-types", Layer::Base),
    ("twin-sim", Layer::Peer),
    ("planner", Layer::Peer),
    ("robot-bridge", Layer::Peer),
    ("tools", Layer::Glue),
    ("tests", Layer::Tests),
];

fn layer_of(folder: &str) -> Option<Layer> {
    LAYERS.iter().find(|(name, _)| *name == folder).map(|(_, layer)| *layer)
}

/// Each workspace crate's top-level folder, the workspace crates among its normal dependencies, and the folder of
/// its library's or binary's root file.
pub(crate) struct Workspace {
    pub folder: BTreeMap<String, String>,
    pub depends_on: BTreeMap<String, BTreeSet<String>>,
    pub source_root: BTreeMap<String, PathBuf>,
}

pub(crate) fn workspace() -> Workspace {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    // The cargo that built these tests; --no-deps: the workspace's own packages, nothing resolved or fetched.
    let output = Command::new(env!("CARGO"))
        .args(["metadata", "--frozen", "--no-deps", "--format-version", "1", "--manifest-path", manifest])
        .output()
        .unwrap_or_else(|e| panic!("cargo metadata: {e}"));
    assert!(output.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&output.stderr));
    let metadata: Value = serde_json::from_slice(&output.stdout).expect("cargo metadata prints JSON");
    let root = Path::new(metadata["workspace_root"].as_str().expect("a workspace root"));
    let packages = metadata["packages"].as_array().expect("a list of packages");
    let names: BTreeSet<String> =
        packages.iter().map(|package| package["name"].as_str().expect("a package name").to_string()).collect();
    let mut folder = BTreeMap::new();
    let mut depends_on = BTreeMap::new();
    let mut source_root = BTreeMap::new();
    for package in packages {
        let name = package["name"].as_str().expect("a package name").to_string();
        let manifest = Path::new(package["manifest_path"].as_str().expect("a manifest path"));
        let relative =
            manifest.strip_prefix(root).unwrap_or_else(|_| panic!("{name}'s manifest is outside the workspace"));
        let top = relative.components().next().expect("a manifest path has a folder");
        let top = top.as_os_str().to_string_lossy().to_string();
        assert!(top != "Cargo.toml", "{name} is the workspace root's package; every crate has a folder of its own");
        let dependencies: BTreeSet<String> = package["dependencies"]
            .as_array()
            .expect("a list of dependencies")
            .iter()
            // A normal dependency has no kind; dev- and build-dependencies do not join the crates' graph.
            .filter(|dependency| dependency["kind"].is_null())
            .map(|dependency| dependency["name"].as_str().expect("a dependency name").to_string())
            .filter(|dependency| names.contains(dependency))
            .collect();
        // The library's root when there is one, else the binary's: the file its modules hang from.
        let targets = package["targets"].as_array().expect("a list of targets");
        let kind_of =
            |target: &Value, kind: &str| target["kind"].as_array().is_some_and(|k| k.iter().any(|x| x == kind));
        let root = targets
            .iter()
            .find(|t| kind_of(t, "lib"))
            .or_else(|| targets.iter().find(|t| kind_of(t, "bin")))
            .and_then(|t| t["src_path"].as_str())
            .and_then(|path| Path::new(path).parent())
            .unwrap_or_else(|| panic!("{name} has neither a library nor a binary"));
        source_root.insert(name.clone(), root.to_path_buf());
        folder.insert(name.clone(), top);
        depends_on.insert(name, dependencies);
    }
    Workspace { folder, depends_on, source_root }
}

/// Why `package`, in its folder, may not depend on what it does; `None` when its folder is the layer its
/// dependencies put it in.
fn misplaced(workspace: &Workspace, package: &str) -> Option<String> {
    let own = &workspace.folder[package];
    let Some(own_layer) = layer_of(own) else {
        return Some(format!("{package} lies in {own}/, which is none of the top-level folders {LAYERS:?}"));
    };
    let mut peers = BTreeSet::new();
    for dependency in &workspace.depends_on[package] {
        let theirs = &workspace.folder[dependency];
        let their_layer = layer_of(theirs)?;
        if their_layer > own_layer {
            return Some(format!("{package} in {own}/ depends on {dependency} in {theirs}/, a layer above it"));
        }
        if their_layer == Layer::Peer {
            peers.insert(theirs.clone());
        }
    }
    // A peer knows the base and its own folder only; a crate that joins two peers is a tool.
    if own_layer == Layer::Peer && peers.iter().any(|peer| peer != own) {
        return Some(format!("{package} in {own}/ joins the peers {peers:?}: it belongs under tools/"));
    }
    None
}

#[test]
fn every_crate_lies_in_the_folder_of_the_layer_its_dependencies_put_it_in() {
    let workspace = workspace();
    // The table names folders that hold crates, so that a folder renamed or emptied is noticed here.
    for (folder, _) in LAYERS {
        assert!(workspace.folder.values().any(|f| f == folder), "no crate lies in {folder}/: {:?}", workspace.folder);
    }
    // The peers' crates are read at all: the twin's daemon depends on the twin, the harness on all three peers.
    assert!(workspace.depends_on["twin-sim-daemon"].contains("twin-sim"), "{:?}", workspace.depends_on);
    let misplaced: Vec<String> = workspace.folder.keys().filter_map(|package| misplaced(&workspace, package)).collect();
    assert!(misplaced.is_empty(), "crates in the wrong folder:\n{}", misplaced.join("\n"));
}

#[test]
fn a_crate_that_joins_the_peers_under_a_peer_is_found() {
    let mut workspace = workspace();
    workspace.folder.insert("planner-experiment".to_string(), "planner".to_string());
    let why =
        misplaced(&workspace, "planner-experiment").expect("the harness joins the twin, the planner and the robot");
    assert!(why.contains("belongs under tools/"), "{why}");
    workspace.folder.insert("ipc-types".to_string(), "twin-sim".to_string());
    let why = misplaced(&workspace, "planner").expect("the planner would depend on the twin's folder");
    assert!(why.contains("twin-sim"), "{why}");
}
