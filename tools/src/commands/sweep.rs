//! `twinplan experiment --sweep`: the paper's hyper-parameter search (its section 4.6) over the simulated robot.
//!
//! The paper tried phase 2's α, γ and ε exhaustively on a dummy robot (a reward linear in the trajectory's length,
//! plus noise) and kept the fastest-converging set, Table 2 (α = 0.88, γ = 0.68, ε = 0.01). Here the dummy is the
//! in-process simulated controller of the timing model of docs/controller.md, the learner is the paper's strategy, and every
//! combination of the grid runs `--runs` seeded runs of `--episodes` physical episodes on the same seeds. The
//! combinations are ranked by median convergence (`experiment`'s `converged_episode`, a run that never converges
//! counting as infinitely late), then by how many runs converged, then by the median discounted convergence and
//! the median final regret; `sweep.json` holds the ranking.

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::anyhow;
use serde::Serialize;

use controller_sim::TimingModel;
use planner_experiment::{ExperimentConfig, RunFigures, RunResult, Strategy, Truth, Variant, median};

use super::runs::{Work, run_work};
use crate::Outcome;
use crate::cli::{ExperimentArgs, Global};
use crate::exit::Failure;
use crate::output::emit;

/// The default grid: 4 × 3 × 3 = 36 combinations, Table 2's among them.
const DEFAULT_GRID: &str = "alpha=0.1,0.3,0.5,0.88;gamma=0.68,0.9,1.0;epsilon=0.0,0.01,0.05";

/// Table 2's phase-2 values.
const TABLE_2: (f64, f64, f64) = (0.88, 0.68, 0.01);

/// The values of each parameter, in the order given.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    pub alpha: Vec<f64>,
    pub gamma: Vec<f64>,
    pub epsilon: Vec<f64>,
}

/// Parses `alpha=A,B;gamma=G;epsilon=E,F` (`default`: [`DEFAULT_GRID`]); a name left out keeps `base`'s value.
pub fn parse_grid(spec: &str, base: (f64, f64, f64)) -> Result<Grid, String> {
    let spec = if spec.trim() == "default" { DEFAULT_GRID } else { spec };
    let mut grid = Grid { alpha: vec![base.0], gamma: vec![base.1], epsilon: vec![base.2] };
    let mut seen = Vec::new();
    for part in spec.split(';').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, values) = part
            .split_once('=')
            .ok_or_else(|| format!("{part:?} is not NAME=V1,V2,.. (names: alpha, gamma, epsilon)"))?;
        let name = name.trim();
        let values: Vec<f64> = values
            .split(',')
            .map(str::trim)
            .filter(|v| !v.is_empty())
            .map(|v| v.parse::<f64>().map_err(|_| format!("{name}: {v:?} is not a number")))
            .collect::<Result<_, _>>()?;
        if values.is_empty() {
            return Err(format!("{name}: no value"));
        }
        if seen.contains(&name.to_string()) {
            return Err(format!("{name} is given twice"));
        }
        seen.push(name.to_string());
        match name {
            "alpha" => grid.alpha = values,
            "gamma" => grid.gamma = values,
            "epsilon" => grid.epsilon = values,
            other => return Err(format!("there is no parameter {other:?} (names: alpha, gamma, epsilon)")),
        }
    }
    Ok(grid)
}

/// One combination's medians over its runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point {
    pub rank: usize,
    pub alpha: f64,
    pub gamma: f64,
    pub epsilon: f64,
    pub table_2: bool,
    pub converged_episode: Option<f64>,
    /// Runs whose greedy plan stayed within 0.5 % of the optimum to the end.
    pub converged_runs: usize,
    pub converged_episode_tight: Option<f64>,
    /// Against the optimum of this combination's own γ-discounted objective.
    pub converged_episode_discounted: Option<f64>,
    pub final_regret_pct: Option<f64>,
    /// The share of the second half's episodes with the greedy plan within 0.5 % of the optimum.
    pub share_converged_second_half: Option<f64>,
    pub infeasible_executed: Option<f64>,
}

#[derive(Debug, Serialize)]
struct SweepFile<'a> {
    grid: &'a Grid,
    runs: usize,
    episodes: usize,
    seed: u64,
    noise: f64,
    variants: Vec<&'static str>,
    optimal_time_s: Option<f64>,
    wall_s: f64,
    /// Best first.
    ranking: Vec<Point>,
}

fn point_of(alpha: f64, gamma: f64, epsilon: f64, figures: &[&RunFigures]) -> Point {
    let m = |f: &dyn Fn(&RunFigures) -> Option<f64>| median(figures.iter().map(|r| f(r)));
    let as_f64 = |v: Option<u64>| v.map(|x| x as f64);
    Point {
        rank: 0,
        alpha,
        gamma,
        epsilon,
        table_2: (alpha, gamma, epsilon) == TABLE_2,
        converged_episode: m(&|r| as_f64(r.converged_episode)),
        converged_runs: figures.iter().filter(|r| r.converged_episode.is_some()).count(),
        converged_episode_tight: m(&|r| as_f64(r.converged_episode_tight)),
        converged_episode_discounted: m(&|r| as_f64(r.converged_episode_discounted)),
        final_regret_pct: m(&|r| r.final_regret_pct),
        share_converged_second_half: m(&|r| r.share_converged_second_half),
        infeasible_executed: m(&|r| Some(r.infeasible_executed as f64)),
    }
}

/// Best first: median convergence (missing last), more converged runs, median discounted convergence, median
/// final regret; the grid's order among equals.
fn rank(points: &mut [Point]) {
    let late = |v: Option<f64>| v.unwrap_or(f64::INFINITY);
    points.sort_by(|a, b| {
        late(a.converged_episode)
            .total_cmp(&late(b.converged_episode))
            .then(b.converged_runs.cmp(&a.converged_runs))
            .then(late(a.converged_episode_discounted).total_cmp(&late(b.converged_episode_discounted)))
            .then(late(a.final_regret_pct).total_cmp(&late(b.final_regret_pct)))
    });
    for (i, p) in points.iter_mut().enumerate() {
        p.rank = i + 1;
    }
}

pub fn run(
    global: &Global,
    args: &ExperimentArgs,
    base: &ExperimentConfig,
    spec: &str,
    truth: &Truth,
    timing: &TimingModel,
    jobs: usize,
) -> Outcome {
    if args.strategy.is_some_and(|s| Strategy::from(s) != Strategy::Paper) {
        return Err(Failure::BadInput(anyhow!(
            "--sweep searches the paper's Q-learning parameters: it runs --strategy paper only"
        )));
    }
    let p2 = base.params.phase2;
    let grid =
        parse_grid(spec, (p2.alpha, p2.gamma, p2.epsilon)).map_err(|e| Failure::BadInput(anyhow!("--sweep: {e}")))?;
    let variants = if args.variant.is_empty() { vec![Variant::PretrainedParallel] } else { base.variants.clone() };
    let mut configs = Vec::new();
    for &alpha in &grid.alpha {
        for &gamma in &grid.gamma {
            for &epsilon in &grid.epsilon {
                let mut c = base.clone();
                c.strategies = vec![Strategy::Paper];
                c.variants.clone_from(&variants);
                c.params.phase2.alpha = alpha;
                c.params.phase2.gamma = gamma;
                c.params.phase2.epsilon = epsilon;
                c.check().map_err(|e| Failure::BadInput(anyhow!("--sweep: {e}")))?;
                configs.push(c);
            }
        }
    }
    // Each γ has its own discounted optimum: the runs of one γ learn against the truth solved with it.
    let started = Instant::now();
    let mut by_gamma: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for (i, c) in configs.iter().enumerate() {
        by_gamma.entry(c.params.phase2.gamma.to_bits()).or_default().push(i);
    }
    let mut results: Vec<(usize, RunResult)> = Vec::new();
    for (bits, members) in by_gamma {
        let truth = truth.with_gamma(timing, f64::from_bits(bits));
        let work: Vec<Work> = members
            .iter()
            .flat_map(|&i| variants.iter().flat_map(move |&v| (0..base.runs).map(move |r| (i, Strategy::Paper, v, r))))
            .collect();
        let done = run_work(global, &truth, timing, &configs, &work, jobs)?;
        results.extend(work.iter().map(|w| w.0).zip(done));
    }
    let wall_s = started.elapsed().as_secs_f64();
    let mut points: Vec<Point> = configs
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let figures: Vec<&RunFigures> = results.iter().filter(|(j, _)| *j == i).map(|(_, r)| &r.figures).collect();
            point_of(c.params.phase2.alpha, c.params.phase2.gamma, c.params.phase2.epsilon, &figures)
        })
        .collect();
    rank(&mut points);
    let file = SweepFile {
        grid: &grid,
        runs: base.runs,
        episodes: base.episodes,
        seed: base.seed,
        noise: args.noise,
        variants: variants.iter().map(|v| v.name()).collect(),
        optimal_time_s: truth.optimum.fastest.as_ref().map(|p| p.cost),
        wall_s,
        ranking: points,
    };
    std::fs::create_dir_all(&args.out)
        .and_then(|()| {
            let text = serde_json::to_string_pretty(&file).map_err(std::io::Error::other)? + "\n";
            std::fs::write(args.out.join("sweep.json"), text)
        })
        .map_err(|e| Failure::Failed(anyhow!("cannot write {}: {e}", args.out.join("sweep.json").display())))?;
    emit(global, &file, |f| print_text(f, &args.out))
}

fn print_text(f: &SweepFile<'_>, out: &std::path::Path) {
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    println!(
        "{:>4} {:>5} {:>5} {:>7} {:>9} {:>9} {:>8} {:>10} {:>8} {:>7}",
        "rank", "alpha", "gamma", "epsilon", "converged", "conv runs", "tight", "discounted", "regret%", "share"
    );
    for p in &f.ranking {
        println!(
            "{:>4} {:>5} {:>5} {:>7} {:>9} {:>9} {:>8} {:>10} {:>8} {:>7}{}",
            p.rank,
            p.alpha,
            p.gamma,
            p.epsilon,
            fmt(p.converged_episode),
            p.converged_runs,
            fmt(p.converged_episode_tight),
            fmt(p.converged_episode_discounted),
            p.final_regret_pct.map_or("-".into(), |x| format!("{x:.2}")),
            p.share_converged_second_half.map_or("-".into(), |x| format!("{x:.2}")),
            if p.table_2 { "  <- Table 2" } else { "" }
        );
    }
    println!(
        "{} combinations x {} runs x {} episodes ({:.1} s); sweep.json in {}",
        f.ranking.len(),
        f.runs,
        f.episodes,
        f.wall_s,
        out.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_names_its_values_and_keeps_the_rest() {
        let g = parse_grid("alpha=0.5,0.88; gamma=1.0", TABLE_2).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(g, Grid { alpha: vec![0.5, 0.88], gamma: vec![1.0], epsilon: vec![0.01] });
        let d = parse_grid("default", TABLE_2).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(d.alpha.len() * d.gamma.len() * d.epsilon.len(), 36);
        assert!(d.alpha.contains(&TABLE_2.0) && d.gamma.contains(&TABLE_2.1) && d.epsilon.contains(&TABLE_2.2));
        assert!(parse_grid("beta=1", TABLE_2).is_err());
        assert!(parse_grid("alpha=x", TABLE_2).is_err());
        assert!(parse_grid("alpha", TABLE_2).is_err());
        assert!(parse_grid("alpha=0.1;alpha=0.2", TABLE_2).is_err());
        assert!(parse_grid("alpha=", TABLE_2).is_err());
    }

    #[test]
    fn converged_points_rank_first_and_a_missing_median_last() {
        let p = |alpha: f64, conv: Option<f64>, runs: usize| Point {
            rank: 0,
            alpha,
            gamma: 1.0,
            epsilon: 0.0,
            table_2: false,
            converged_episode: conv,
            converged_runs: runs,
            converged_episode_tight: None,
            converged_episode_discounted: None,
            final_regret_pct: None,
            share_converged_second_half: None,
            infeasible_executed: None,
        };
        let mut points = vec![p(0.1, None, 14), p(0.2, Some(300.0), 20), p(0.3, None, 15), p(0.4, Some(100.0), 16)];
        rank(&mut points);
        let order: Vec<f64> = points.iter().map(|p| p.alpha).collect();
        assert_eq!(order, vec![0.4, 0.2, 0.3, 0.1]);
        assert_eq!(points.iter().map(|p| p.rank).collect::<Vec<_>>(), vec![1, 2, 3, 4]);
    }
}
