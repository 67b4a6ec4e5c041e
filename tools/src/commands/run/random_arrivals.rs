//! `run --arrivals random` on the simulated robot: the assembly's expected time with waits under the simulated
//! supply, for the learned plan and for the static optimum followed blindly (the fastest by the skills' true times
//! alone), over the controller simulator's own draws.
//!
//! The draws are the simulator's (`controller_sim::Kits`, the same seed and spread), cycle by cycle, many more
//! than the run's episodes so that the mean holds still; the skills' times are the simulated controller's true
//! expected ones, so the figure is the plan's, not one run's luck or the planner's thinking time between skills.

use controller_sim::{Arrivals, Kits, TimingModel};
use ipc_types::{Cell, PartId};
use planner::Supply;
use planner::optimum::step_costs;
use serde::Serialize;

/// How many assemblies' draws the means are over.
pub(super) const DRAWS: u32 = 10_000;

/// The two plans' expected times under the random supply.
#[derive(Debug, Clone, Serialize)]
pub(super) struct RandomArrivals {
    pub draws: u32,
    pub plan_time_s: f64,
    pub plan_waited_s: f64,
    pub static_optimum_time_s: f64,
    pub static_optimum_waited_s: f64,
}

/// The figures for `plan` against `static_optimum`, `None` unless the supply is random.
pub(super) fn judge(
    cell: &Cell,
    arrivals: Arrivals,
    timing: &TimingModel,
    plan: &[PartId],
    static_optimum: &[PartId],
) -> Option<RandomArrivals> {
    if !matches!(arrivals, Arrivals::Random { .. }) || plan.is_empty() || static_optimum.is_empty() {
        return None;
    }
    let mut kits = Kits::new(cell, arrivals);
    let costs = |p: &[PartId]| step_costs(p, &|at, k| timing.expected(at.last, k));
    let (plan_costs, static_costs) = (costs(plan), costs(static_optimum));
    let (mut sums, n) = ([0.0; 4], f64::from(DRAWS));
    for i in 1..=DRAWS {
        kits.new_cycle(f64::from(i));
        let mut due: Vec<f64> = cell.parts.iter().map(|p| p.available_at).collect();
        for (part, t) in kits.cycle().1 {
            if let Some(slot) = due.get_mut(part.index()) {
                *slot = t;
            }
        }
        let supply = Supply::new(due);
        let steps = |p: &[PartId], c: &[f64]| p.iter().copied().zip(c.iter().copied()).collect::<Vec<_>>();
        let (a, b) = (steps(plan, &plan_costs), steps(static_optimum, &static_costs));
        sums[0] += supply.completion(a.iter().copied());
        sums[1] += supply.waited(a);
        sums[2] += supply.completion(b.iter().copied());
        sums[3] += supply.waited(b);
    }
    Some(RandomArrivals {
        draws: DRAWS,
        plan_time_s: sums[0] / n,
        plan_waited_s: sums[1] / n,
        static_optimum_time_s: sums[2] / n,
        static_optimum_waited_s: sums[3] / n,
    })
}
