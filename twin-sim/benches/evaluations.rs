//! Wall time per twin evaluation, by outcome, over every pair of the Cranfield feasibility map.
//!
//! Run with `cargo bench -p twin-sim --bench evaluations`. It measures; it asserts nothing. Each pair is
//! evaluated `ROUNDS` times on one thread and the median of its rounds is kept, so that a noisy neighbour on a
//! shared machine shifts few samples.

use std::collections::BTreeMap;
use std::time::Instant;

use twin_sim::{Twin, explore};

const ROUNDS: usize = 3;
/// Evaluations slower than this are listed by name.
const SLOW_MS: f64 = 50.0;

fn main() {
    let loaded = match ipc_types::cell::builtin::cranfield() {
        Ok(loaded) => loaded,
        Err(e) => {
            eprintln!("the reference cell does not load: {e}");
            std::process::exit(2);
        }
    };
    let twin = match Twin::new(&loaded.cell) {
        Ok(twin) => twin,
        Err(e) => {
            eprintln!("no twin: {e}");
            std::process::exit(2);
        }
    };
    let started = Instant::now();
    let map = explore(&twin, 1, &|_, _| {});
    let map_ms = started.elapsed().as_secs_f64() * 1000.0;
    let mut by_outcome: BTreeMap<&'static str, Vec<f64>> = BTreeMap::new();
    for pair in &map.pairs {
        let mut rounds: Vec<f64> = (0..ROUNDS)
            .map(|_| {
                let t = Instant::now();
                let again = twin.evaluate_skill(pair.state, pair.skill);
                let ms = t.elapsed().as_secs_f64() * 1000.0;
                assert_eq!(again, pair.evaluation, "an evaluation changed between runs");
                ms
            })
            .collect();
        rounds.sort_by(f64::total_cmp);
        if rounds[ROUNDS / 2] > SLOW_MS {
            let names: Vec<&str> = pair.state.parts().map(|id| loaded.cell.part(id).name.as_str()).collect();
            println!(
                "slow: {:.1} ms  [{}] {}: {}",
                rounds[ROUNDS / 2],
                names.join(","),
                loaded.cell.part(pair.skill).name,
                pair.evaluation.evidence.message
            );
        }
        by_outcome.entry(pair.evaluation.outcome.name()).or_default().push(rounds[ROUNDS / 2]);
    }
    println!("cranfield map: {} evaluations, {map_ms:.0} ms on 1 thread", map.pairs.len());
    println!("{:<22} {:>6} {:>10} {:>10} {:>10}", "outcome", "count", "median ms", "p95 ms", "max ms");
    let mut all = Vec::new();
    for (outcome, mut times) in by_outcome {
        times.sort_by(f64::total_cmp);
        all.extend_from_slice(&times);
        println!(
            "{outcome:<22} {:>6} {:>10.2} {:>10.2} {:>10.2}",
            times.len(),
            quantile(&times, 0.5),
            quantile(&times, 0.95),
            times[times.len() - 1]
        );
    }
    all.sort_by(f64::total_cmp);
    println!(
        "{:<22} {:>6} {:>10.2} {:>10.2} {:>10.2}",
        "all",
        all.len(),
        quantile(&all, 0.5),
        quantile(&all, 0.95),
        all[all.len() - 1]
    );
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}
