//! `twinplan experiment`: the learning experiments of docs/commands.md, over seeded runs.
//!
//! The twin maps the cell once (every reachable pair, and every transit into a feasible skill), the controller's
//! timing model is drawn from `--seed`, and then every run of every variant learns from scratch, its twin
//! requests answered from that map. Runs are spread over `--jobs` threads and collected by index, so the result
//! does not depend on the number of threads. Writes `summary.json`, `runs.json` (each run's figures) and one CSV
//! per run under `runs/`.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, anyhow};
use serde::Serialize;

use controller_sim::TimingModel;
use planner::nominal::assembly_time_bound;
use planner::{
    AfterStop, CellKey, Evaluated, EvaluationCache, ExploreRule, Hyperparameters, ModelParams, Phase1Variant,
};
use planner_experiment::{
    ExperimentConfig, LocalTwin, RunFigures, RunResult, SMALL_CELL_PARTS, Strategy, Summary, Truth, Variant,
    keyed_truth, summarize, twin_estimate_plan,
};
use twin_sim::{Twin, explore};

use super::load_cell;
use super::runs::{Work, run_work};
use crate::Outcome;
use crate::cli::{AfterStopMode, ExperimentArgs, ExploreMode, Global, Phase1Reading};
use crate::exit::Failure;
use crate::output::emit;
use crate::progress::counter;

#[derive(Debug, Serialize)]
struct RunEntry<'a> {
    strategy: &'static str,
    variant: &'static str,
    run: usize,
    seed: u64,
    #[serde(flatten)]
    figures: &'a RunFigures,
}

#[derive(Debug, Serialize)]
struct RunsFile<'a> {
    cell: String,
    fingerprint: String,
    seed: u64,
    runs: usize,
    episodes: usize,
    params: Hyperparameters,
    /// The twin's map the runs learned from.
    /// Walked states (None beyond the cells whose every state is walked: the truth is searched there).
    reachable_states: Option<usize>,
    dead_end_states: Option<usize>,
    evaluated_pairs: usize,
    evaluated_transits: usize,
    /// The plan that is best for the γ-discounted objective, and its true total time.
    discounted_optimal_plan: Vec<String>,
    discounted_optimal_plan_time_s: Option<f64>,
    slowest_plan_time_s: Option<f64>,
    truth_wall_s: f64,
    runs_wall_s: f64,
    results: Vec<RunEntry<'a>>,
}

pub fn run(global: &Global, args: &ExperimentArgs) -> Outcome {
    let config = config_of(args)?;
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    let key = CellKey::of(cell);
    let timing = TimingModel::new(cell, args.seed).with_noise(args.noise);
    let mut config = config;
    if args.mistake_weight.is_none() {
        config.params.mistake_weight =
            Hyperparameters::for_assembly_time(assembly_time_bound(timing.nominal_times())).mistake_weight;
    }
    config.check().map_err(|e| Failure::BadInput(e.into()))?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);

    // The truth: the twin's whole map, then the transits into every feasible skill.
    let started = Instant::now();
    let twin = Twin::new(cell).map_err(|e| Failure::Internal(e.into()))?;
    let mapping = counter(global, "mapping the twin");
    let gamma = config.params.phase2.gamma;
    // Small cells: every state walked (the whole map over worker threads, then the transits). Beyond: the map by
    // keys, and the optimum searched.
    let truth = if key.parts <= SMALL_CELL_PARTS {
        let map = explore(&twin, jobs, &|done, known| mapping.update(done, known));
        let mut known = EvaluationCache::default();
        for pair in &map.pairs {
            let result = Evaluated::failure(pair.evaluation.outcome, pair.evaluation.evidence.clone())
                .within(twin.locality().answer_set(pair.skill, pair.evaluation.full_scene_fallback));
            known.insert_skill(key.fingerprint, pair.state, pair.skill, result);
        }
        Truth::build(key, known, &mut LocalTwin(&twin), &timing, gamma)
    } else {
        keyed_truth(&twin, key, &timing, gamma, jobs, &|done, known| mapping.update(done, known))
    };
    // With supply lines every figure is by completion time, waits for parts included.
    let truth = truth.with_supply(planner::Supply::of(cell), &timing);
    mapping.finish();
    let truth_wall_s = started.elapsed().as_secs_f64();

    if let Some(grid) = &args.sweep {
        return super::sweep::run(global, args, &config, grid, &truth, &timing, jobs);
    }

    // The runs, spread over threads and collected by index.
    let work: Vec<Work> = config
        .strategies
        .iter()
        .flat_map(|&s| config.variants.iter().flat_map(move |&v| (0..config.runs).map(move |r| (0, s, v, r))))
        .collect();
    let started = Instant::now();
    let results = run_work(global, &truth, &timing, std::slice::from_ref(&config), &work, jobs)?;
    let runs_wall_s = started.elapsed().as_secs_f64();

    let names: Vec<String> = cell.parts.iter().map(|p| p.name.clone()).collect();
    let mut summary = summarize(&truth, &names, &results);
    summary.twin_estimate = twin_estimate_plan(&truth, &timing, &names);
    let discounted = truth.optimum.discounted.as_ref();
    let runs_file = RunsFile {
        cell: cell.name.clone(),
        fingerprint: cell.fingerprint.hex16(),
        seed: config.seed,
        runs: config.runs,
        episodes: config.episodes,
        params: config.params,
        reachable_states: truth.reachable_states(),
        dead_end_states: truth.dead_end_states(),
        evaluated_pairs: truth.world.read(EvaluationCache::skill_count),
        evaluated_transits: truth.world.read(EvaluationCache::transit_count),
        discounted_optimal_plan: discounted
            .map(|p| p.skills.iter().map(|k| names[k.index()].clone()).collect())
            .unwrap_or_default(),
        discounted_optimal_plan_time_s: discounted
            .map(|p| p.skills.iter().fold((0.0, None), |(t, last), &k| (t + timing.expected(last, k), Some(k))).0),
        slowest_plan_time_s: truth.optimum.slowest.as_ref().map(|p| p.cost),
        truth_wall_s,
        runs_wall_s,
        results: results
            .iter()
            .map(|r| RunEntry {
                strategy: r.strategy.name(),
                variant: r.variant.name(),
                run: r.run,
                seed: r.seed,
                figures: &r.figures,
            })
            .collect(),
    };
    write_out(&args.out, &summary, &runs_file, &results).map_err(Failure::Failed)?;
    if args.figures {
        super::figures::write(&args.out).map_err(Failure::Failed)?;
    }
    emit(global, &summary, |s| print_text(s, &args.out, runs_wall_s))
}

fn config_of(args: &ExperimentArgs) -> Result<ExperimentConfig, Failure> {
    let strategies = match args.strategy {
        None => Strategy::ALL.to_vec(),
        Some(name) => vec![name.into()],
    };
    let variants = if args.variant.is_empty() {
        Variant::ALL.to_vec()
    } else {
        args.variant
            .iter()
            .map(|name| {
                Variant::ALL.into_iter().find(|v| v.name() == name).ok_or_else(|| {
                    let known: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
                    Failure::BadInput(anyhow!(
                        "--variant: there is no variant {name:?} (variants: {})",
                        known.join(", ")
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?
    };
    let mut params = Hyperparameters::default();
    let set = |slot: &mut f64, value: Option<f64>| {
        if let Some(v) = value {
            *slot = v;
        }
    };
    set(&mut params.phase1.alpha, args.phase1_alpha);
    set(&mut params.phase1.gamma, args.phase1_gamma);
    set(&mut params.phase1.epsilon, args.phase1_epsilon);
    set(&mut params.phase2.alpha, args.alpha);
    set(&mut params.phase2.gamma, args.gamma);
    set(&mut params.phase2.epsilon, args.epsilon);
    set(&mut params.mistake_weight, args.mistake_weight);
    params.phase1_variant = match args.phase1_reading {
        Phase1Reading::Terminal => Phase1Variant::Terminal,
        Phase1Reading::Continue => Phase1Variant::Continue,
    };
    params.twin_episodes_per_physical = args.twin_episodes;
    if !(args.noise.is_finite() && (0.0..0.5).contains(&args.noise)) {
        return Err(Failure::BadInput(anyhow!("--noise must be in [0, 0.5), not {}", args.noise)));
    }
    let model = ModelParams {
        explore: match args.model_explore {
            ExploreMode::KnowledgeGradient => ExploreRule::KnowledgeGradient,
            ExploreMode::Optimism => ExploreRule::Optimism,
        },
        beta: args.model_beta,
        tolerance: args.model_tolerance,
        confidence: args.model_confidence,
        after_stop: match args.after_stop {
            AfterStopMode::Exploit => AfterStop::Exploit,
            AfterStopMode::Explore => AfterStop::Explore,
        },
        ..ModelParams::default()
    };
    Ok(ExperimentConfig {
        runs: args.runs,
        seed: args.seed,
        episodes: args.episodes,
        params,
        phase1_max_episodes: args.phase1_max_episodes,
        strategies,
        variants,
        model,
    })
}

fn write_out(dir: &Path, summary: &Summary, runs: &RunsFile<'_>, results: &[RunResult]) -> anyhow::Result<()> {
    let runs_dir = dir.join("runs");
    std::fs::create_dir_all(&runs_dir).with_context(|| format!("cannot create {}", runs_dir.display()))?;
    let write = |path: &Path, text: &str| {
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
    };
    write(&dir.join("summary.json"), &(serde_json::to_string_pretty(summary)? + "\n"))?;
    write(&dir.join("runs.json"), &(serde_json::to_string_pretty(runs)? + "\n"))?;
    for r in results {
        let text = r.csv().with_context(|| format!("cannot write {} as CSV", r.csv_name()))?;
        write(&runs_dir.join(r.csv_name()), &text)?;
    }
    Ok(())
}

fn print_text(s: &Summary, out: &Path, wall_s: f64) {
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.1}"));
    println!(
        "optimum {} s ({}), spread {} %",
        fmt(s.optimal_time_s),
        s.optimal_plan.join(planner_daemon::PLAN_SEPARATOR),
        s.spread_pct.map_or("-".into(), |x| format!("{x:.2}"))
    );
    println!(
        "{:<8} {:<22} {:>11} {:>10} {:>10} {:>8} {:>10} {:>10} {:>9} {:>8}",
        "strategy",
        "variant",
        "p1 valid",
        "p1 conv",
        "p2 conv",
        "tight",
        "discounted",
        "infeasible",
        "dead ends",
        "regret%"
    );
    for (strategy, variants) in &s.strategies {
        for (variant, v) in variants {
            println!(
                "{:<8} {:<22} {:>11} {:>10} {:>10} {:>8} {:>10} {:>10} {:>9} {:>8}",
                strategy,
                variant,
                fmt(v.phase1.first_valid_episode),
                fmt(v.phase1.converged_episode),
                fmt(v.phase2.converged_episode),
                fmt(v.phase2.converged_episode_tight),
                fmt(v.phase2.converged_episode_discounted),
                fmt(v.phase2.infeasible_executed),
                fmt(v.phase2.dead_ends_entered),
                v.phase2.final_regret_pct.map_or("-".into(), |x| format!("{x:.2}")),
            );
        }
    }
    if let Some(t) = &s.twin_estimate {
        println!(
            "the twin's estimate alone (before any physical episode): {:.1} s estimated, {} s expected, regret {} % \
             ({})",
            t.estimated_time_s,
            fmt(t.expected_time_s),
            t.regret_pct.map_or("-".into(), |x| format!("{x:.2}")),
            t.plan.join(planner_daemon::PLAN_SEPARATOR)
        );
    }
    let stops: Vec<_> = s
        .strategies
        .iter()
        .flat_map(|(name, variants)| variants.iter().map(move |(v, f)| (name, v, f)))
        .filter_map(|(name, v, f)| f.stopping.as_ref().map(|st| (name, v, st)))
        .collect();
    if !stops.is_empty() {
        println!(
            "{:<8} {:<22} {:>12} {:>8} {:>14} {:>15} {:>15}",
            "strategy", "variant", "stopped at", "runs", "within 0.5 %", "regret@stop %", "prior regret %"
        );
        for (name, v, st) in stops {
            let pct = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.2}"));
            println!(
                "{:<8} {:<22} {:>12} {:>8} {:>14} {:>15} {:>15}",
                name,
                v,
                fmt(st.stopped_episode),
                st.stopped_runs,
                st.stopped_within_tolerance,
                pct(st.regret_at_stop_pct),
                pct(st.prior_regret_pct)
            );
        }
    }
    println!("medians over the runs ({wall_s:.1} s); summary.json, runs.json and runs/*.csv in {}", out.display());
}
