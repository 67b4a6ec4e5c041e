//! Learning on a coupled product the learner was never tuned on: `tests/cells/capped-24-21` (`twinplan gen-cell capped
//! --parts 24 --seed 21`, one interaction group of 24 parts with caps that trap neighbours' fingers), planned by
//! search, against the twin's map by keys as the truth.
//!
//! The robot here repeats its times exactly (noise 0): with the paper's 2 % the plan needs two to three times as
//! many episodes (BENCHMARKS.md, "Learning at 24 coupled parts"), which a regression test cannot wait for. What is
//! checked is what must hold on any such cell: no infeasible skill and no dead end reaches the robot, every episode
//! is a complete assembly, and the measured times make the plan better than the twin's estimate alone, to within
//! 0.5 % of the proven optimum in ten episodes.

use controller_sim::TimingModel;
use ipc_types::cell;
use planner::nominal::assembly_time_bound;
use planner::{CellKey, EvaluationCache, Hyperparameters, ModelParams};
use planner_experiment::{ExperimentConfig, LocalTwin, Strategy, Truth, Variant, run_one};
use twin_sim::Twin;

#[test]
fn a_coupled_cell_not_tuned_on_is_learned_to_within_half_a_percent_without_an_infeasible_skill() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/cells/capped-24-21/cell.toml");
    let cell = cell::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).cell;
    assert_eq!(cell.part_count(), 24);
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let timing = TimingModel::new(&cell, 7).with_noise(0.0);
    let truth = Truth::build(CellKey::of(&cell), EvaluationCache::default(), &mut LocalTwin(&twin), &timing, 0.68);
    assert!(truth.optimum_proven(), "the truth's optimum is proven on 24 parts");
    let config = ExperimentConfig {
        runs: 1,
        seed: 7,
        episodes: 10,
        params: Hyperparameters::for_assembly_time(assembly_time_bound(timing.nominal_times())),
        phase1_max_episodes: 5000,
        strategies: vec![Strategy::Model],
        variants: vec![Variant::PretrainedParallel],
        model: ModelParams::default(),
    };
    let result = run_one(&truth, &timing, &config, Strategy::Model, Variant::PretrainedParallel, 0);
    let f = &result.figures;
    assert_eq!(f.infeasible_executed, 0);
    assert_eq!(f.dead_ends_entered, 0);
    assert_eq!(result.physical_rows.len(), 10);
    assert!(result.physical_rows.iter().all(|p| p.completed), "every episode a complete assembly");
    let prior = f.prior_regret_pct.unwrap_or_else(|| panic!("no regret of the twin's estimate"));
    let last = f.final_regret_pct.unwrap_or_else(|| panic!("no final regret"));
    assert!(prior > 1.0, "the twin's estimate alone is {prior:.2} % off: the cell leaves something to learn");
    assert!(last <= 0.5, "after 10 episodes the plan is {last:.2} % off the optimum");
}
