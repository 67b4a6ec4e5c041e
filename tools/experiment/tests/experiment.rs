//! A short experiment on the reference cell, with the real twin as the truth: with pre-training, no infeasible
//! skill and no dead end ever reaches the physical twin, and a run is a function of its seed.

use std::sync::{Arc, OnceLock};

use controller_sim::TimingModel;
use ipc_types::cell::builtin::cranfield;
use planner::nominal::assembly_time_bound;
use planner::search::SearchLimits;
use planner::{Answered, CellKey, DtAgent, EvaluationCache, Hyperparameters, LearningState, ModelParams, ReplayTwin};
use planner_experiment::{
    ExperimentConfig, LocalTwin, RunResult, Strategy, Truth, Variant, World, keyed_results_within, run_one,
};
use twin_sim::Twin;

/// The twin's truth about the reference cell and its simulated controller, built once for every test here.
fn world() -> &'static (Truth<'static>, TimingModel) {
    static WORLD: OnceLock<(Truth<'static>, TimingModel)> = OnceLock::new();
    WORLD.get_or_init(|| {
        let cell = cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let timing = TimingModel::new(&cell, 1);
        let truth = Truth::build(CellKey::of(&cell), EvaluationCache::default(), &mut LocalTwin(&twin), &timing, 0.68);
        (truth, timing)
    })
}

fn config(seed: u64, episodes: usize) -> ExperimentConfig {
    let (_, timing) = world();
    ExperimentConfig {
        runs: 2,
        seed,
        episodes,
        params: Hyperparameters::for_assembly_time(assembly_time_bound(timing.nominal_times())),
        phase1_max_episodes: 5000,
        strategies: vec![Strategy::Paper],
        variants: Variant::ALL.to_vec(),
        model: ModelParams::default(),
    }
}

fn run(config: &ExperimentConfig, variant: Variant, run: usize) -> RunResult {
    let (truth, timing) = world();
    run_one(truth, timing, config, Strategy::Paper, variant, run)
}

#[test]
fn the_truth_is_the_twins_map() {
    let (truth, _) = world();
    // 305 reachable (state, skill) pairs, answered by 156 distinct keys.
    assert_eq!(truth.world.read(EvaluationCache::skill_count), 156);
    assert_eq!(truth.reachable_states(), Some(72));
    assert_eq!(truth.dead_end_states(), Some(40));
    let fastest = truth.optimum.fastest.as_ref().unwrap_or_else(|| panic!("no plan"));
    assert_eq!(fastest.skills.len(), 9);
    assert!(truth.feasible(&fastest.skills));
    assert!(truth.optimum.spread_pct().is_some_and(|s| s > 0.0));
}

#[test]
fn a_map_that_walks_no_group_leaves_the_truth_unchanged() {
    // The map may walk no state at all: every skill is then answered on the subsets of its set, and no transit is
    // recorded up front. The truth asks the twin for each transit its search reaches, and proves the same optimum
    // as the walk of every state; a world that could not ask would find no plan at all.
    let (walked, timing) = world();
    let cell = cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let key = CellKey::of(&cell);
    let limits = twin_sim::key_map::Limits { states_per_group: 1, ..twin_sim::key_map::Limits::default() };
    let (results, skills_complete) = keyed_results_within(&twin, key, 2, &limits, &|_, _| {});
    assert_eq!(results.transit_count(), 0);
    assert!(skills_complete);
    let limits = SearchLimits::default();
    let blind = Truth::searched(key, results.clone(), timing, 0.68, limits);
    assert!(blind.optimum.fastest.is_none());
    let world = Arc::new(World::asking(&twin, results, skills_complete));
    let asked = Truth::searched_in(key, world, timing, 0.68, limits);
    let (fastest, expected) = (asked.optimum.fastest.as_ref(), walked.optimum.fastest.as_ref());
    let (fastest, expected) =
        (fastest.unwrap_or_else(|| panic!("no plan")), expected.unwrap_or_else(|| panic!("none")));
    assert!(asked.optimum_proven());
    assert!((fastest.cost - expected.cost).abs() < 1e-9, "{} against {}", fastest.cost, expected.cost);
    assert!(walked.feasible(&fastest.skills));
    assert!(asked.world.read(EvaluationCache::transit_count) > 0);
}

#[test]
fn with_pre_training_nothing_infeasible_and_no_dead_end_reaches_the_robot() {
    let config = config(1, 40);
    for variant in [Variant::PretrainedParallel, Variant::PretrainedSequential] {
        for r in 0..config.runs {
            let result = run(&config, variant, r);
            let f = &result.figures;
            assert_eq!(f.infeasible_executed, 0, "{variant:?} run {r}");
            assert_eq!(f.dead_ends_entered, 0, "{variant:?} run {r}");
            assert!(f.first_valid_episode.is_some());
            assert_eq!(result.physical_rows.len(), 40);
            assert!(result.physical_rows.iter().all(|p| p.completed && p.greedy_expected_s.is_some()));
        }
    }
    // Without pre-training the robot makes the mistakes itself.
    let result = run(&config, Variant::NoPretraining, 0);
    assert!(result.figures.infeasible_executed > 0);
    assert!(result.figures.first_valid_episode.is_none());
}

#[test]
fn a_run_is_a_function_of_its_seed() {
    let a = run(&config(7, 30), Variant::PretrainedParallel, 0);
    let b = run(&config(7, 30), Variant::PretrainedParallel, 0);
    assert_eq!(a.figures, b.figures);
    assert_eq!(a.twin_rows, b.twin_rows);
    assert_eq!(a.physical_rows, b.physical_rows);
    assert_eq!(a.csv().unwrap(), b.csv().unwrap());
    // Another seed breaks ties differently.
    let c = run(&config(8, 30), Variant::PretrainedParallel, 0);
    assert_ne!(a.twin_rows, c.twin_rows);
}

#[test]
fn a_restored_snapshot_continues_exactly() {
    let (truth, timing) = world();
    let params = Hyperparameters::for_assembly_time(assembly_time_bound(timing.nominal_times()));
    let dt = DtAgent::new(&params);
    let results = truth.world.snapshot();
    let mut twin = ReplayTwin::new(&results, truth.cell.fingerprint);
    let mut ls = LearningState::new(truth.cell, params, 99);
    for _ in 0..60 {
        dt.episode(&mut ls, &mut twin, None).answered();
    }
    let json = serde_json::to_string(&ls).unwrap_or_else(|e| panic!("{e}"));
    let mut restored: LearningState = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
    let go_on = |ls: &mut LearningState, twin: &mut ReplayTwin<'_>| -> Vec<_> {
        (0..60).map(|_| dt.episode(ls, twin, None).answered()).collect()
    };
    let mut twin2 = ReplayTwin::new(&results, truth.cell.fingerprint);
    assert_eq!(go_on(&mut ls, &mut twin), go_on(&mut restored, &mut twin2));
    assert_eq!(ls.pp, restored.pp);
}

fn model_config(seed: u64, episodes: usize) -> ExperimentConfig {
    ExperimentConfig { strategies: vec![Strategy::Model], ..config(seed, episodes) }
}

#[test]
fn the_model_strategy_never_sends_an_infeasible_skill_nor_enters_a_dead_end() {
    let (truth, timing) = world();
    let config = model_config(1, 25);
    for variant in [Variant::PretrainedParallel, Variant::PretrainedSequential] {
        for r in 0..config.runs {
            let result = run_one(truth, timing, &config, Strategy::Model, variant, r);
            let f = &result.figures;
            assert_eq!(f.infeasible_executed, 0, "{variant:?} run {r}");
            assert_eq!(f.dead_ends_entered, 0, "{variant:?} run {r}");
            assert_eq!(result.physical_rows.len(), 25);
            assert!(result.physical_rows.iter().all(|p| p.completed && p.greedy_expected_s.is_some()));
            // Every pair and every transit the map needs, asked once: no more than the truth holds.
            assert!(f.skill_evaluations <= truth.world.read(EvaluationCache::skill_count) as u64);
            assert!(f.transit_evaluations <= truth.world.read(EvaluationCache::transit_count) as u64);
            assert!(f.prior_regret_pct.is_some());
        }
    }
    // With the complete map first, phase 1 ends before the robot moves, and every reachable pair is known.
    let result = run_one(truth, timing, &config, Strategy::Model, Variant::PretrainedSequential, 0);
    assert_eq!(result.figures.skill_evaluations, truth.world.read(EvaluationCache::skill_count) as u64);
    assert!(result.twin_rows.iter().all(|r| r.physical_episode == 0));
    assert!(result.figures.phase1_converged_episode.is_some());
}

#[test]
fn a_model_run_is_a_function_of_its_seed_and_the_papers_runs_do_not_change_with_it() {
    let (truth, timing) = world();
    let a = run_one(truth, timing, &model_config(3, 15), Strategy::Model, Variant::PretrainedParallel, 1);
    let b = run_one(truth, timing, &model_config(3, 15), Strategy::Model, Variant::PretrainedParallel, 1);
    assert_eq!(a.figures, b.figures);
    assert_eq!(a.twin_rows, b.twin_rows);
    assert_eq!(a.physical_rows, b.physical_rows);
    assert_eq!(a.csv().unwrap(), b.csv().unwrap());
    // The paper's strategy on the same seed is the same whether the model runs beside it or not.
    let alone = run_one(truth, timing, &config(3, 15), Strategy::Paper, Variant::PretrainedParallel, 1);
    let beside = run_one(truth, timing, &model_config(3, 15), Strategy::Paper, Variant::PretrainedParallel, 1);
    assert_eq!(alone.physical_rows, beside.physical_rows);
}

#[test]
fn with_a_late_part_the_model_learns_a_plan_that_fills_the_wait() {
    // The pendulum reaches its kit 50 s into the assembly. The fastest order by the skills' times alone places it
    // fourth and then stands still; the learner, planning by completion time, ends within the tolerance of the
    // optimum with waits, and waits less than that order followed blindly.
    let (static_truth, timing) = world();
    let cell = cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
    let Some(pendulum) = cell.part_id("pendulum") else { panic!("no pendulum") };
    let mut arrivals = vec![0.0; cell.part_count()];
    arrivals[pendulum.index()] = 50.0;
    let supply = planner::Supply::new(arrivals);
    let truth = static_truth.clone().with_supply(supply, timing);
    let blind = static_truth.optimum.fastest.as_ref().unwrap_or_else(|| panic!("no static optimum"));
    let optimum = truth.optimum.fastest.as_ref().unwrap_or_else(|| panic!("no optimum with waits"));
    let blind_time = truth.completion(timing, &blind.skills);
    assert!(truth.waited(timing, &blind.skills) > 10.0, "the static optimum must wait for the pendulum");
    assert!(optimum.cost < blind_time - 5.0, "{} against {blind_time}", optimum.cost);
    assert!((truth.completion(timing, &optimum.skills) - optimum.cost).abs() < 1e-9);
    let config = model_config(1, 25);
    for variant in [Variant::PretrainedParallel, Variant::PretrainedSequential] {
        let result = run_one(&truth, timing, &config, Strategy::Model, variant, 0);
        let f = &result.figures;
        let regret = f.final_regret_pct.unwrap_or_else(|| panic!("{variant:?}: no final regret"));
        assert!(regret <= 0.5, "{variant:?}: {regret} % above the optimum with waits");
        assert!(f.stopped_episode.is_some(), "{variant:?}: the stopping rule never fired");
        let plan: Vec<ipc_types::PartId> = f.final_plan.iter().map(|&k| ipc_types::PartId(k)).collect();
        assert!(truth.waited(timing, &plan) < truth.waited(timing, &blind.skills) - 5.0, "{variant:?}: {plan:?}");
        // Every episode's time is the assembly's, waits included.
        let last = result.physical_rows.last().unwrap_or_else(|| panic!("no episodes"));
        assert!(last.completed && last.total_time_s >= optimum.cost * 0.9, "{}", last.total_time_s);
    }
}
