//! The files of a crate import one way: no file reaches, through `crate::` or `super::` paths, a file that reaches
//! it back, so each file can be read knowing only the files below it. A module's use of the modules it declares
//! itself (`mod walk;` then `walk::...`) is how Rust nests files and is not an import between rooms.
//!
//! Checked here for every crate of the workspace.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::layout::workspace;

/// The crates whose files import one way.
const ONE_WAY: [&str; 15] = [
    "ipc-types",
    "planner",
    "cell-gen",
    "run-report",
    "twin-sim",
    "twin-sim-daemon",
    "ipc-services",
    "planner-daemon",
    "ur-proto",
    "robot-bridge",
    "controller-sim",
    "planner-experiment",
    "twinplan",
    "child-process",
    "twinplan-tests",
];

type Module = Vec<String>;

/// Every `.rs` file below `dir`.
pub(crate) fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The module a file is, from its path below the crate's root: `a/b.rs` and `a/b/mod.rs` are `a::b`, the root
/// file is the empty path.
fn module_of(root: &Path, file: &Path) -> Module {
    let relative = file.strip_prefix(root).expect("a file below its crate's root");
    let mut module: Module = relative.iter().map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string()).collect();
    if module.last().is_some_and(|last| last == "mod")
        || module.len() == 1 && (module[0] == "lib" || module[0] == "main")
    {
        module.pop();
    }
    module
}

/// The file's code without its comments and without its test module, which may reach anything.
pub(crate) fn production_code(text: &str) -> String {
    let code = text.find("\n#[cfg(test)]\nmod ").map_or(text, |end| &text[..end]);
    code.lines().filter(|line| !line.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

fn is_identifier(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The paths written at `at` (just after `crate::` or a `super::`): `a::b::C`, or each path of a `{...}` group.
fn paths_at(code: &str, at: usize, prefix: &[String], out: &mut Vec<Module>) {
    let rest = &code[at..];
    if let Some(group) = rest.strip_prefix('{') {
        let mut depth = 0;
        let mut start = 0;
        for (i, c) in group.char_indices() {
            match c {
                '{' => depth += 1,
                '}' if depth == 0 => {
                    paths_at(&group[start..i], 0, prefix, out);
                    return;
                }
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    paths_at(&group[start..i], 0, prefix, out);
                    start = i + 1;
                }
                _ => {}
            }
        }
        return;
    }
    let rest = rest.trim_start();
    let mut path = prefix.to_vec();
    let mut cursor = rest;
    loop {
        let end = cursor.find(|c: char| !is_identifier(c)).unwrap_or(cursor.len());
        if end == 0 {
            break;
        }
        path.push(cursor[..end].to_string());
        cursor = &cursor[end..];
        match cursor.strip_prefix("::") {
            Some(group) if group.starts_with('{') => {
                paths_at(group, 0, &path, out);
                return;
            }
            Some(next) => cursor = next,
            None => break,
        }
    }
    out.push(path);
}

/// The modules of the crate at `root` that each of its modules names through `crate::` or `super::`.
fn imports(root: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let mut files = Vec::new();
    sources(root, &mut files);
    let modules: BTreeMap<Module, String> = files
        .iter()
        .map(|file| {
            let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            (module_of(root, file), production_code(&text))
        })
        .collect();
    let mut graph = BTreeMap::new();
    for (module, code) in &modules {
        let mut named = Vec::new();
        for (at, _) in code.match_indices("crate::") {
            if at == 0 || !is_identifier(code[..at].chars().next_back().unwrap_or(' ')) {
                paths_at(code, at + "crate::".len(), &[], &mut named);
            }
        }
        for (at, _) in code.match_indices("super::") {
            let before = code[..at].chars().next_back().unwrap_or(' ');
            if is_identifier(before) || before == ':' {
                continue;
            }
            let mut base = module.clone();
            let mut cursor = at;
            while code[cursor..].starts_with("super::") {
                base.pop();
                cursor += "super::".len();
            }
            paths_at(code, cursor, &base, &mut named);
        }
        let targets = named
            .into_iter()
            .filter_map(|path| (0..=path.len()).rev().map(|n| path[..n].to_vec()).find(|p| modules.contains_key(p)))
            .filter(|target| target != module)
            .collect();
        graph.insert(module.clone(), targets);
    }
    graph
}

/// The sets of modules that reach each other (Tarjan's strongly connected components of more than one module).
fn circles(graph: &BTreeMap<Module, BTreeSet<Module>>) -> Vec<Vec<String>> {
    struct Walk<'g> {
        graph: &'g BTreeMap<Module, BTreeSet<Module>>,
        index: BTreeMap<&'g Module, usize>,
        low: BTreeMap<&'g Module, usize>,
        stack: Vec<&'g Module>,
        found: Vec<Vec<String>>,
    }
    fn visit<'g>(walk: &mut Walk<'g>, module: &'g Module) {
        let n = walk.index.len();
        walk.index.insert(module, n);
        walk.low.insert(module, n);
        walk.stack.push(module);
        for next in walk.graph.get(module).into_iter().flatten() {
            if !walk.index.contains_key(next) {
                visit(walk, next);
                let low = walk.low[module].min(walk.low[next]);
                walk.low.insert(module, low);
            } else if walk.stack.contains(&next) {
                let low = walk.low[module].min(walk.index[next]);
                walk.low.insert(module, low);
            }
        }
        if walk.low[module] == walk.index[module] {
            let mut component = Vec::new();
            while let Some(top) = walk.stack.pop() {
                component.push(if top.is_empty() { "(root)".to_string() } else { top.join("::") });
                if top == module {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                walk.found.push(component);
            }
        }
    }
    let mut walk = Walk { graph, index: BTreeMap::new(), low: BTreeMap::new(), stack: Vec::new(), found: Vec::new() };
    for module in graph.keys() {
        if !walk.index.contains_key(module) {
            visit(&mut walk, module);
        }
    }
    walk.found
}

#[test]
fn the_files_of_each_crate_import_one_way() {
    let workspace = workspace();
    let mut found = Vec::new();
    for package in ONE_WAY {
        let root = workspace.source_root.get(package).unwrap_or_else(|| panic!("no crate {package}"));
        let graph = imports(root);
        assert!(!graph.is_empty(), "{package}: no modules read from {}", root.display());
        found.extend(circles(&graph).into_iter().map(|circle| format!("{package}: {}", circle.join(" <-> "))));
    }
    assert!(found.is_empty(), "files that import each other:\n{}", found.join("\n"));
}

#[test]
fn a_circle_through_crate_and_super_paths_is_found() {
    let dir = tempfile::tempdir().unwrap();
    let write = |path: &str, text: &str| {
        let path = dir.path().join(path);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    };
    write("lib.rs", "//! A crate.\nmod a;\nmod b;\nmod c;\n");
    write("a.rs", "use crate::{b::Thing, c};\n");
    write("b/mod.rs", "mod inner;\npub struct Thing;\n");
    write("b/inner.rs", "// crate::a here is a comment, not an import.\nuse super::super::c::Other;\n");
    write("c.rs", "pub struct Other;\n#[cfg(test)]\nmod tests {\n    use crate::a;\n}\n");
    let graph = imports(dir.path());
    assert_eq!(graph[&vec!["a".to_string()]].len(), 2, "{graph:?}");
    assert!(circles(&graph).is_empty(), "{graph:?}");
    write("c.rs", "pub struct Other;\nfn f(_: crate::a::Thing) {}\n");
    let found = circles(&imports(dir.path()));
    assert_eq!(found, vec![vec!["a".to_string(), "c".to_string()]]);
}
