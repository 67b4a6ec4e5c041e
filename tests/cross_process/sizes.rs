//! One job per room: no source file of a crate is longer than [`MOST_LINES`] lines before its unit tests, unless
//! its header says why it is one job (a grammar both sides of a protocol share, the command line's declarations).
//! The tests' own crate is exempt: its files are scenarios, not rooms.

use std::path::{Path, PathBuf};

use crate::layout::workspace;

/// The most lines a file's code may take before its `#[cfg(test)]` module.
const MOST_LINES: usize = 600;

/// What a longer file's header must say, in these words, with the reason beside them.
const ONE_JOB: &str = "one job";

fn source_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.unwrap_or_else(|e| panic!("{}: {e}", dir.display())).path();
        if path.is_dir() {
            source_files(&path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
}

/// The lines before the file's unit tests, and whether its header (the leading `//!` lines) says it is one job.
fn measure(text: &str) -> (usize, bool) {
    let code = text.lines().take_while(|line| !line.starts_with("#[cfg(test)]")).count();
    let header: String =
        text.lines().take_while(|line| line.starts_with("//!")).collect::<Vec<_>>().join(" ").to_lowercase();
    (code, header.contains(ONE_JOB))
}

#[test]
fn no_source_file_is_longer_than_its_job_allows() {
    let mut long = Vec::new();
    for (package, root) in workspace().source_root {
        if package == "twinplan-tests" {
            continue;
        }
        let mut files = Vec::new();
        source_files(&root, &mut files);
        for file in files {
            let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            let (code, one_job) = measure(&text);
            if code > MOST_LINES && !one_job {
                long.push(format!("{}: {code} lines", file.display()));
            }
        }
    }
    assert!(long.is_empty(), "files longer than {MOST_LINES} lines whose header says no one job:\n{}", long.join("\n"));
}

#[test]
fn a_long_file_is_found_and_a_header_that_says_its_one_job_excuses_it() {
    let long = "fn f() {}\n".repeat(MOST_LINES + 1);
    assert_eq!(measure(&long), (MOST_LINES + 1, false));
    let excused = format!("//! The grammar both sides share: one job, in one file so that they cannot drift.\n{long}");
    assert_eq!(measure(&excused), (MOST_LINES + 2, true));
    let tested = format!("{}#[cfg(test)]\nmod tests {{}}\n{long}", "fn f() {}\n".repeat(10));
    assert_eq!(measure(&tested), (10, false));
}
