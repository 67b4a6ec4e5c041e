//! Time to the proven optimum, and the search's memory, on cell files given as arguments.
//!
//! Run with `cargo bench -p planner-experiment --bench optimum -- CELL.toml...` (cells of `twinplan gen-cell`, or
//! `cells/`). For each cell, under the simulated controller of seed 1: the map by keys (every reachable key of every
//! skill and transit, 2 threads), then the best-first search to the proven optimum over its answers; and, where the
//! cell has at most 12 parts, the dynamic program over every walked state in the same run, as the baseline. It
//! measures; it asserts nothing but that both optima agree.

use std::time::Instant;

use controller_sim::TimingModel;
use planner::search::SearchLimits;
use planner::{CellKey, EvaluationCache};
use planner_experiment::{LocalTwin, SMALL_CELL_PARTS, Truth, World, keyed_results};
use twin_sim::Twin;

const JOBS: usize = 2;

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if paths.is_empty() {
        eprintln!("usage: cargo bench -p planner-experiment --bench optimum -- CELL.toml...");
        std::process::exit(2);
    }
    println!(
        "| cell | parts | walked + dynamic program: s | map by keys: s | search: s | expanded | stored | proven | gap % | optimum s |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: |");
    for path in paths {
        let loaded = match ipc_types::cell::load(std::path::Path::new(&path)) {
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
        let key = CellKey::of(cell);
        let timing = TimingModel::new(cell, 1);
        let walked = (cell.part_count() <= SMALL_CELL_PARTS).then(|| {
            let started = Instant::now();
            let truth = Truth::build(key, EvaluationCache::default(), &mut LocalTwin(&twin), &timing, 1.0);
            (truth.optimum.fastest.map(|p| p.cost), started.elapsed().as_secs_f64())
        });
        let started = Instant::now();
        let (results, skills_complete) = keyed_results(&twin, key, JOBS, &|_, _| {});
        let map_s = started.elapsed().as_secs_f64();
        let started = Instant::now();
        let world = std::sync::Arc::new(World::asking(&twin, results, skills_complete));
        let truth = Truth::searched_in(key, world, &timing, 1.0, SearchLimits::default());
        let search_s = started.elapsed().as_secs_f64();
        let Some(found) = truth.search.as_ref() else { continue };
        let optimum = truth.optimum.fastest.as_ref().map(|p| p.cost);
        if let Some((Some(dp), _)) = walked {
            let agree = optimum.is_some_and(|o| (o - dp).abs() <= 1e-9 * dp.max(1.0));
            if !agree {
                eprintln!("{}: dynamic program {dp} s, search {optimum:?}", cell.name);
                std::process::exit(1);
            }
        }
        println!(
            "| {} | {} | {} | {map_s:.2} | {search_s:.3} | {} | {} | {} | {} | {} |",
            cell.name,
            cell.part_count(),
            walked.map_or("-".to_string(), |(_, s)| format!("{s:.2}")),
            found.expanded,
            found.stored,
            if found.proven { "yes" } else { "no" },
            found.gap_pct().map_or("-".to_string(), |g| format!("{g:.2}")),
            optimum.map_or("-".to_string(), |o| format!("{o:.2}")),
        );
    }
}
