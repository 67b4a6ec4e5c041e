//! What measuring clearance and judging placement error cost: the map by keys of each cell given as an argument,
//! without a margin, with one, without one but reporting clearance as `feasibility` and `eval` do, and under a
//! placement error of `SAMPLES` perturbations (with and without the margin, and of kit and placed poses), in the
//! same run.
//!
//! Run with `cargo bench -p twin-sim --bench clearance -- CELL.toml...` (cells of `twinplan gen-cell`, or `cells/`;
//! absolute paths: a bench runs in its package's folder).
//! The margin is `MARGIN` and the error `POSITION` with `SAMPLES` samples, written into the loaded cell. Either can
//! change outcomes, and the error dilates the interaction sets, so the keys the map needs may differ: the cost is
//! compared per evaluated key as well as per map (a key under the error is the nominal evaluation and, when that
//! succeeds, one per sample, until the required share is out of reach: `walks` counts them). Each variant's map is
//! made `REPEATS` times,
//! the variants taking turns, and the fastest of each is kept. It measures; it asserts nothing.

use std::time::Instant;

use ipc_types::cell::Cell;
use twin_sim::key_map::Limits;
use twin_sim::{Twin, explore_by_keys};

const MARGIN: f64 = 0.002;
const POSITION: f64 = 0.001;
const SAMPLES: u32 = 8;
// One worker: the cost of an evaluation, less disturbed by whatever else shares the machine.
const JOBS: usize = 1;
const REPEATS: usize = 7;

/// The map's wall seconds, its evaluations, its complete sequences, its tight keys and the walks it simulated.
type Run = (f64, usize, String, usize, usize);

fn map(twin: &Twin<'_>) -> Run {
    let walks = twin.walks();
    let started = Instant::now();
    let keyed = explore_by_keys(twin, JOBS, &Limits::default(), &|_, _| {});
    let seconds = started.elapsed().as_secs_f64();
    let complete = keyed.counts().complete_sequences;
    let sequences = complete.exact.map_or_else(|| format!("at most {}", complete.bound), |n| n.to_string());
    let tight = keyed.evaluated().filter(|(_, _, e)| e.outcome == ipc_types::Outcome::Tight).count();
    (seconds, keyed.evaluations(), sequences, tight, twin.walks() - walks)
}

fn twin(cell: &Cell) -> Twin<'_> {
    Twin::new(cell).unwrap_or_else(|e| {
        eprintln!("no twin: {e}");
        std::process::exit(2);
    })
}

fn main() {
    let paths: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if paths.is_empty() {
        eprintln!("usage: cargo bench -p twin-sim --bench clearance -- CELL.toml...");
        std::process::exit(2);
    }
    println!(
        "| cell | parts | variant | evaluations | walks | map s | evaluations/s | per evaluation vs no margin | map vs \
         no margin | tight keys | complete sequences |"
    );
    println!("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for path in paths {
        let path = std::path::PathBuf::from(path);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            eprintln!("{}: {e}", path.display());
            std::process::exit(2);
        });
        let folder = path.parent().map(std::path::Path::to_path_buf).unwrap_or_default();
        let loaded = ipc_types::cell::parse(&text, &path, &ipc_types::cell::Directory(folder)).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2);
        });
        let none = loaded.cell;
        let mut with_margin = none.clone();
        with_margin.tolerances.clearance = MARGIN;
        let error = ipc_types::cell::Uncertainty {
            position: POSITION,
            angle: 0.0,
            placed_position: 0.0,
            samples: SAMPLES,
            required_fraction: 1.0,
            seed: 0,
        };
        let mut uncertain = none.clone();
        uncertain.uncertainty = Some(error);
        let mut both = with_margin.clone();
        both.uncertainty = Some(error);
        // Placed parts off by as much, within the goal tolerance as a cell file must be.
        let mut placed = none.clone();
        placed.uncertainty = Some(ipc_types::cell::Uncertainty {
            placed_position: POSITION.min(none.tolerances.goal_position),
            ..error
        });
        let variants: [(&str, Twin<'_>); 6] = [
            ("no margin", twin(&none)),
            ("no margin, measuring under 1 mm", twin(&none).reporting_clearance()),
            ("margin 2 mm", twin(&with_margin)),
            ("8 perturbations of 1 mm", twin(&uncertain)),
            ("margin 2 mm, 8 perturbations of 1 mm", twin(&both)),
            ("8 perturbations of 1 mm, placed parts too", twin(&placed)),
        ];
        let mut runs: Vec<Option<Run>> = vec![None; variants.len()];
        for _ in 0..REPEATS {
            for ((_, twin), best) in variants.iter().zip(runs.iter_mut()) {
                let run = map(twin);
                if best.as_ref().is_none_or(|b| run.0 < b.0) {
                    *best = Some(run);
                }
            }
        }
        let mut base_per_evaluation = None;
        let mut base_map = None;
        for ((name, _), run) in variants.iter().zip(runs) {
            let Some((seconds, evaluations, sequences, tight, walks)) = run else { continue };
            let per = seconds / evaluations.max(1) as f64;
            let ratio = per / *base_per_evaluation.get_or_insert(per);
            let map_ratio = seconds / *base_map.get_or_insert(seconds);
            println!(
                "| {} | {} | {name} | {evaluations} | {walks} | {seconds:.3} | {:.0} | {ratio:.2} | {map_ratio:.2} | {tight} | \
                 {sequences} |",
                none.name,
                none.part_count(),
                evaluations as f64 / seconds
            );
        }
    }
}
