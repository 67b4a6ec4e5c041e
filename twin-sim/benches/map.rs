//! The map by keys against the map of every pair in the full scene, on cell files given as arguments.
//!
//! Run with `cargo bench -p twin-sim --bench map -- CELL.toml...` (cells of `twinplan gen-cell`, or `cells/`). For
//! each cell: the full map (every reachable (state, skill) pair in the full scene, the path before locality) when
//! the cell has at most `FULL_UP_TO` parts, then the map by keys, both on 2 threads, in the same run. It measures;
//! it asserts nothing but that both give the same number of complete sequences.

use std::time::Instant;

use twin_sim::key_map::Limits;
use twin_sim::{Twin, explore_by_keys, explore_in_full_scene};

/// Beyond this many parts the full map takes hours.
const FULL_UP_TO: usize = 12;
const JOBS: usize = 2;

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if paths.is_empty() {
        eprintln!("usage: cargo bench -p twin-sim --bench map -- CELL.toml...");
        std::process::exit(2);
    }
    println!(
        "| cell | parts | groups | full: evaluations | full: s | keys: evaluations | keys: s | speed-up | complete sequences |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for path in paths {
        let path = std::path::PathBuf::from(path);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) => {
                eprintln!("{}: {e}", path.display());
                std::process::exit(2);
            }
        };
        let loaded = match ipc_types::cell::parse(&text, &path, &ipc_types::cell::Embedded(&[])) {
            Ok(loaded) => loaded,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(2);
            }
        };
        let cell = &loaded.cell;
        let twin = match Twin::new(cell) {
            Ok(twin) => twin,
            Err(e) => {
                eprintln!("no twin: {e}");
                std::process::exit(2);
            }
        };
        let full = (cell.part_count() <= FULL_UP_TO).then(|| {
            let started = Instant::now();
            let map = explore_in_full_scene(&twin, JOBS, &|_, _| {});
            (map.pairs.len(), started.elapsed().as_secs_f64(), map.summary().complete_sequences)
        });
        let started = Instant::now();
        let keyed = explore_by_keys(&twin, JOBS, &Limits::default(), &|_, _| {});
        let keyed_s = started.elapsed().as_secs_f64();
        let complete = keyed.counts().complete_sequences;
        let sequences = complete.exact.map_or_else(|| format!("at most {}", complete.bound), |n| n.to_string());
        if let Some((_, _, full_sequences)) = &full {
            assert_eq!(sequences, full_sequences.to_string(), "{}: the maps disagree", cell.name);
        }
        let (full_evaluations, full_s, speed_up) = match full {
            Some((n, s, _)) => (n.to_string(), format!("{s:.2}"), format!("{:.1}", s / keyed_s)),
            None => ("-".into(), "-".into(), "-".into()),
        };
        println!(
            "| {} | {} | {} | {full_evaluations} | {full_s} | {} | {keyed_s:.2} | {speed_up} | {sequences} |",
            cell.name,
            cell.part_count(),
            keyed.groups.len(),
            keyed.evaluations()
        );
        for why in &keyed.limited {
            println!("|   limit: {why} |");
        }
    }
}
