//! The seeded runs of `experiment` and of its `--sweep`, spread over worker threads and collected by index, so that
//! what either reports does not depend on the number of threads.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::anyhow;

use controller_sim::TimingModel;
use planner_experiment::{ExperimentConfig, RunResult, Strategy, Truth, Variant, run_one};

use crate::cli::Global;
use crate::exit::Failure;
use crate::progress::bar;

/// One run to do: the index of its configuration, the strategy, the variant and the run's index.
pub(crate) type Work = (usize, Strategy, Variant, usize);

/// Runs `work` over `jobs` threads and returns the results in the order of `work`, whatever order they finished
/// in: the result does not depend on the number of threads.
pub(crate) fn run_work(
    global: &Global,
    truth: &Truth,
    timing: &TimingModel,
    configs: &[ExperimentConfig],
    work: &[Work],
    jobs: usize,
) -> Result<Vec<RunResult>, Failure> {
    let progress = bar(global, "learning", work.len() as u64);
    let slots: Vec<Mutex<Option<RunResult>>> = work.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(work.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(c, strategy, variant, run)) = work.get(i) else {
                        break;
                    };
                    let Some(config) = configs.get(c) else {
                        break;
                    };
                    let result = run_one(truth, timing, config, strategy, variant, run);
                    if let Ok(mut slot) = slots[i].lock() {
                        *slot = Some(result);
                    }
                    progress.inc(1);
                }
            });
        }
    });
    progress.finish_and_clear();
    let results: Vec<RunResult> = slots.into_iter().filter_map(|s| s.into_inner().ok().flatten()).collect();
    if results.len() != work.len() {
        return Err(Failure::Internal(anyhow!("{} of {} runs did not finish", work.len() - results.len(), work.len())));
    }
    Ok(results)
}
