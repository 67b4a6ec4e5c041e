//! A short experiment on the reference cell, with the real twin as the truth: with pre-training, no infeasible
//! skill and no dead end ever reaches the physical twin, and a run is a function of its seed.

use std::sync::OnceLock;

use ipc_types::cell::builtin::cranfield;
use ipc_types::{AssemblyState, PartId};
use planner::experiment::{ExperimentConfig, RunResult, Strategy, Truth, Variant, assembly_time_bound, run_one};
use planner::{
    CellKey, DtAgent, Evaluated, EvaluationCache, Hyperparameters, LearningState, ReplayTwin, TwinEvaluator,
};
use robot_bridge::TimingModel;
use twin_sim::Twin;

struct LiveTwin<'t, 'c>(&'t Twin<'c>);

impl TwinEvaluator for LiveTwin<'_, '_> {
    fn evaluate_skill(&mut self, state: AssemblyState, skill: PartId) -> Evaluated {
        let e = self.0.evaluate_skill(state, skill);
        Evaluated { outcome: e.outcome, evidence: e.evidence }
    }

    fn evaluate_transit(&mut self, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Evaluated {
        let e = self.0.evaluate_transit(state, last, skill);
        Evaluated { outcome: e.outcome, evidence: e.evidence }
    }
}

/// The twin's truth about the reference cell and its simulated controller, built once for every test here.
fn world() -> &'static (Truth, TimingModel) {
    static WORLD: OnceLock<(Truth, TimingModel)> = OnceLock::new();
    WORLD.get_or_init(|| {
        let cell = cranfield().unwrap_or_else(|e| panic!("{e}")).cell;
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let timing = TimingModel::new(&cell, 1);
        let truth = Truth::build(CellKey::of(&cell), EvaluationCache::default(), &mut LiveTwin(&twin), &timing, 0.68);
        (truth, timing)
    })
}

fn config(seed: u64, episodes: usize) -> ExperimentConfig {
    let (_, timing) = world();
    ExperimentConfig {
        runs: 2,
        seed,
        episodes,
        params: Hyperparameters::for_assembly_time(assembly_time_bound(timing)),
        phase1_max_episodes: 5000,
        strategies: vec![Strategy::Paper],
        variants: Variant::ALL.to_vec(),
    }
}

fn run(config: &ExperimentConfig, variant: Variant, run: usize) -> RunResult {
    let (truth, timing) = world();
    run_one(truth, timing, config, Strategy::Paper, variant, run)
}

#[test]
fn the_truth_is_the_twins_map() {
    let (truth, _) = world();
    assert_eq!(truth.results.skill_count(), 305);
    assert_eq!(truth.reachable.len(), 72);
    assert_eq!(truth.dead_end_states(), 40);
    let fastest = truth.optimum.fastest.as_ref().unwrap_or_else(|| panic!("no plan"));
    assert_eq!(fastest.skills.len(), 9);
    assert!(truth.feasible(&fastest.skills));
    assert!(truth.optimum.spread_pct().is_some_and(|s| s > 0.0));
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
    assert_eq!(a.csv(), b.csv());
    // Another seed breaks ties differently.
    let c = run(&config(8, 30), Variant::PretrainedParallel, 0);
    assert_ne!(a.twin_rows, c.twin_rows);
}

#[test]
fn a_restored_snapshot_continues_exactly() {
    let (truth, timing) = world();
    let params = Hyperparameters::for_assembly_time(assembly_time_bound(timing));
    let dt = DtAgent::new(&params);
    let mut twin = ReplayTwin::new(&truth.results, truth.cell.fingerprint);
    let mut ls = LearningState::new(truth.cell, params, 99);
    for _ in 0..60 {
        dt.episode(&mut ls, &mut twin, None);
    }
    let json = serde_json::to_string(&ls).unwrap_or_else(|e| panic!("{e}"));
    let mut restored: LearningState = serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
    let go_on = |ls: &mut LearningState, twin: &mut ReplayTwin<'_>| -> Vec<_> {
        (0..60).map(|_| dt.episode(ls, twin, None)).collect()
    };
    let mut twin2 = ReplayTwin::new(&truth.results, truth.cell.fingerprint);
    assert_eq!(go_on(&mut ls, &mut twin), go_on(&mut restored, &mut twin2));
    assert_eq!(ls.pp, restored.pp);
}
