use ipc_types::{AssemblyState, PartId};

use super::*;
use crate::caches::TimingCache;
use crate::learning::tests::{FP, tiny_state, tiny_world};
use crate::physical::{Execution, PhysicalTwin};
use crate::rng::SeededRng;
use crate::supply::Supply;

/// The stopping rule's question at a tolerance of 0.5 %.
fn ask(plan: &[PartId], samples: usize, confidence: Option<f64>) -> StopQuestion<'_> {
    StopQuestion { plan, tolerance: 0.005, samples, confidence }
}
use crate::tables::EtState;
use crate::twin::{Answered, ReplayTwin};

const P0: PartId = PartId(0);
const P1: PartId = PartId(1);
const P2: PartId = PartId(2);

/// The tiny world's graph: part 0 first, then 1 and 2 in either order.
fn tiny_graph() -> StateGraph {
    StateGraph::build(3, |at| match at.state.0 {
        0b000 => vec![(P0, true)],
        0b001 => vec![(P1, true), (P2, true)],
        0b011 => vec![(P2, true)],
        0b101 => vec![(P1, true)],
        _ => vec![],
    })
}

/// Estimates with the given means and standard deviations per pair (others free and certain).
fn estimates(pairs: &[(Option<PartId>, PartId, f64, f64)]) -> Estimates {
    let n = 4 * 3;
    let mut e = Estimates {
        parts: 3,
        mean: vec![0.0; n],
        sd: vec![0.0; n],
        measured: vec![0; n],
        noise: 0.02,
        spread: 0.03,
        measurements: vec![crate::caches::Welford::default(); n],
        joint: None,
    };
    for &(last, k, m, s) in pairs {
        let p = pair_index(3, last, k);
        e.mean[p] = m;
        e.sd[p] = s;
    }
    e
}

#[test]
fn the_cached_graph_follows_a_flag_cleared_and_another_set_in_its_place() {
    let world = tiny_world();
    let mut ls = crate::learning::tests::learned(&world);
    let mut twin = ReplayTwin::new(&world, FP);
    for (state, last, k) in
        [(0b000, None, P0), (0b001, Some(P0), P1), (0b001, Some(P0), P2), (0b011, Some(P1), P2), (0b101, Some(P2), P1)]
    {
        assert!(ls.transit(&mut twin, AssemblyState(state), last, k).answered().is_success());
    }
    let mut learner = ModelLearner::new(ModelParams::default(), None, true);
    let s0 = AssemblyState(0b001);
    // Flag A: 2 after 0 fails on the robot, so the only way is 0, 1, 2.
    assert!(ls.flag_fail(s0, P2));
    assert_eq!(learner.greedy_plan(&mut ls, &mut twin).answered().map(|p| p.0), Some(vec![P0, P1, P2]));
    // Clear A, flag B (1 after 0): as many flags as before, and the only way is now 0, 2, 1. A graph cached by
    // counts still routed through B here.
    assert!(ls.flag_clear(s0, P2));
    assert!(ls.flag_fail(s0, P1));
    assert_eq!(learner.greedy_plan(&mut ls, &mut twin).answered().map(|p| p.0), Some(vec![P0, P2, P1]));
    assert_eq!(
        learner.greedy_plan(&mut ls, &mut twin).answered().map(|p| p.0),
        Some(vec![P0, P2, P1]),
        "and cached, it stays right"
    );
}

#[test]
fn with_a_late_part_the_graph_plans_by_completion_time() {
    let g = tiny_graph();
    // 0, 1, 2 costs 1 + 5 + 1 = 7 by the skills' times; 0, 2, 1 costs 1 + 2 + 4.5 = 7.5. With part 2 in its kit
    // only at 6 s, 0, 1, 2 ends at max(6, 6) + 1 = 7 and 0, 2, 1 at max(1, 6) + 2 + 4.5 = 12.5: the order stays.
    // With part 1 late instead (at 6 s), 0, 1, 2 ends at 6 + 5 + 1 = 12 and 0, 2, 1 at max(3, 6) + 4.5 = 10.5: the
    // order turns, filling the wait with part 2.
    let cost = |e: &Edge| match e.pair as usize {
        p if p == pair_index(3, None, P0) => 1.0,
        p if p == pair_index(3, Some(P0), P1) => 5.0,
        p if p == pair_index(3, Some(P0), P2) => 2.0,
        p if p == pair_index(3, Some(P1), P2) => 1.0,
        _ => 4.5,
    };
    let late = |part: PartId| {
        let mut arrivals = vec![0.0; 3];
        arrivals[part.index()] = 6.0;
        Supply::new(arrivals)
    };
    let (plan, time) = g.best_plan_supplied(EtState::START, &late(P2), cost).unwrap();
    assert_eq!((plan, time), (vec![P0, P1, P2], 7.0));
    let (plan, time) = g.best_plan_supplied(EtState::START, &late(P1), cost).unwrap();
    assert_eq!((plan, time), (vec![P0, P2, P1], 10.5));
    assert_eq!(g.least_completion(EtState::START, &late(P1), cost), 10.5);
    // From the state after 0 (1 s in), the supply as seen from then.
    let after = EtState::START.after(P0);
    assert_eq!(
        g.best_plan_supplied(after, &late(P1).since(1.0), cost).map(|(p, t)| (p, t + 1.0)),
        Some((vec![P2, P1], 10.5))
    );
    // Without a late part, the sums of before.
    assert_eq!(g.best_plan_supplied(EtState::START, &Supply::none(), cost), g.best_plan(cost));
}

#[test]
fn the_dynamic_program_finds_the_cheapest_order_on_the_estimates() {
    let g = tiny_graph();
    // 0, 1, 2 costs 1 + 5 + 1 = 7; 0, 2, 1 costs 1 + 2 + 4.5 = 7.5.
    let est = estimates(&[
        (None, P0, 1.0, 0.0),
        (Some(P0), P1, 5.0, 0.0),
        (Some(P0), P2, 2.0, 3.0),
        (Some(P1), P2, 1.0, 0.0),
        (Some(P2), P1, 4.5, 0.0),
    ]);
    let (plan, cost) = g.best_plan(|e: &Edge| est.mean[e.pair as usize]).unwrap();
    assert_eq!(plan, vec![P0, P1, P2]);
    assert!((cost - 7.0).abs() < 1e-12);
    // Optimism: the uncertain pair (2 after 0) looks 3 s cheaper at beta = 1, and the other order wins.
    let optimistic = est.optimistic(1.0);
    let (plan, cost) = g.best_plan(|e: &Edge| optimistic[e.pair as usize]).unwrap();
    assert_eq!(plan, vec![P0, P2, P1]);
    assert!((cost - 5.5).abs() < 1e-12);
    // An unusable edge is never taken; without any usable completion there is no plan.
    let banned = pair_index(3, Some(P0), P1) as u32;
    let (plan, _) = g.best_plan(|e: &Edge| if e.pair == banned { f64::INFINITY } else { 1.0 }).unwrap();
    assert_eq!(plan, vec![P0, P2, P1]);
    assert_eq!(g.best_plan(|_: &Edge| f64::INFINITY), None);
    assert_eq!(plan_pairs(3, &[P0, P2, P1]), vec![0, 3 + 2, 3 * 3 + 1]);
}

#[test]
fn the_stopping_rule_waits_for_the_evidence() {
    let g = tiny_graph();
    let mut rng = SeededRng::from_seed(5);
    // The two orders differ by 0.5 s in 7: far beyond 0.5 % if the estimates are sure.
    let sure = estimates(&[
        (None, P0, 1.0, 0.01),
        (Some(P0), P1, 5.0, 0.01),
        (Some(P0), P2, 2.5, 0.01),
        (Some(P1), P2, 1.0, 0.01),
        (Some(P2), P1, 4.0, 0.01),
    ]);
    let c = stop_check(&g, &sure, &Supply::none(), ask(&[P0, P1, P2], 200, None), &mut rng);
    assert!(c.p_within > 0.99, "{c:?}");
    assert!(c.expected_regret_pct < 0.01);
    // The wrong plan: certainly 0.5 s worse.
    let c = stop_check(&g, &sure, &Supply::none(), ask(&[P0, P2, P1], 200, None), &mut rng);
    assert!(c.p_within < 0.01, "{c:?}");
    assert!((c.expected_regret_pct - 100.0 * 0.5 / 7.0).abs() < 0.1);
    // The same means, but the pair that decides (2 after 0) barely known: the rule cannot stop yet.
    let unsure = estimates(&[
        (None, P0, 1.0, 0.01),
        (Some(P0), P1, 5.0, 0.01),
        (Some(P0), P2, 2.5, 1.0),
        (Some(P1), P2, 1.0, 0.01),
        (Some(P2), P1, 4.0, 0.01),
    ]);
    let c = stop_check(&g, &unsure, &Supply::none(), ask(&[P0, P1, P2], 400, None), &mut rng);
    assert!(c.p_within > 0.5 && c.p_within < 0.8, "{c:?}");
}

#[test]
fn estimates_start_from_the_twin_and_follow_the_measurements() {
    let mut ls = tiny_state(1);
    // The twin says 10 s for everything after home and 4 s otherwise; the robot is 10 % slower on part 0.
    let prior = DurationPrior::new(3, |last, _| if last.is_none() { 7.0 } else { 1.0 }, |_| 3.0);
    let params = ModelParams::default();
    let fresh = Estimates::new(&ls.timings, 1, 3, Some(&prior), &params);
    assert!((fresh.mean[pair_index(3, None, P1)] - 10.0).abs() < 1e-9);
    assert!((fresh.mean[pair_index(3, Some(P2), P1)] - 4.0).abs() < 1e-9);
    assert!(fresh.sd[pair_index(3, Some(P2), P1)] > 0.1);
    for _ in 0..3 {
        ls.timings.record(1, AssemblyState::EMPTY, None, P0, 11.0);
    }
    ls.timings.record(1, AssemblyState(0b110), Some(P1), P0, 4.4);
    let est = Estimates::new(&ls.timings, 1, 3, Some(&prior), &params);
    // Measured: close to the measurement. Unmeasured pairs of part 0 inherit its offset; others the global one.
    assert!((est.mean[pair_index(3, None, P0)] - 11.0).abs() < 0.2, "{est:?}");
    let unmeasured = est.mean[pair_index(3, Some(P2), P0)];
    assert!(unmeasured > 4.3 && unmeasured < 5.6, "{unmeasured}");
    assert!(est.sd[pair_index(3, None, P0)] < fresh.sd[pair_index(3, None, P0)]);
    assert!(est.mean[pair_index(3, Some(P0), P1)] > 4.0);
    assert_eq!(est.measured[pair_index(3, None, P0)], 3);
    // Without a twin: a measured pair is mostly its measurement, a skill never measured gets the mean of
    // every measured pair; with nothing measured at all, everything is free.
    let bare = Estimates::new(&ls.timings, 1, 3, None, &params);
    let m = bare.mean[pair_index(3, None, P0)];
    assert!(m > 10.0 && m <= 11.0 + 1e-9, "{m}");
    assert!((bare.mean[pair_index(3, None, P1)] - 7.7).abs() < 1e-9);
    let nothing = Estimates::new(&TimingCache::default(), 1, 3, None, &params);
    assert!(nothing.mean.iter().chain(&nothing.sd).all(|&x| x == 0.0));
}

/// A noise-free robot: skill k takes 10 + k seconds, and part 1 right after part 0 one second more (a
/// joint-space effect the twin cannot see).
struct Robot;

impl PhysicalTwin for Robot {
    type Stop = std::convert::Infallible;

    fn execute(
        &mut self,
        _: &crate::learning::LearningState,
        _: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Execution, Self::Stop> {
        let slow = if last == Some(P0) && skill == P1 { 1.0 } else { 0.0 };
        Ok(Execution::Completed { duration_s: 10.0 + f64::from(skill.0) + slow })
    }
}

/// Learns the tiny world with the twin's estimate 10 + k for every pair: both orders tie for the twin (34 s
/// against 33 s on the robot: 0, 2, 1 is faster). Returns each episode's plan, the greedy plan after it, and
/// the episode after which the rule fired.
type Learned = (Vec<Vec<PartId>>, Vec<Option<Vec<PartId>>>, Option<u64>);

fn learn_tiny(seed: u64) -> Learned {
    let world = tiny_world();
    let mut ls = tiny_state(seed);
    let mut twin = ReplayTwin::new(&world, FP);
    let mut map = TwinMap::default();
    while !map.is_complete(&ls) {
        map.episode(&mut ls, &mut twin).answered();
    }
    let prior = DurationPrior::new(3, |_, _| 2.0, |k| 8.0 + f64::from(k.0));
    let mut learner = ModelLearner::new(ModelParams::default(), Some(prior), true);
    // The twin's own plan: the tie goes to the lowest id.
    assert_eq!(learner.greedy_plan(&mut ls, &mut twin).answered().map(|(p, _)| p), Some(vec![P0, P1, P2]));
    let (mut plans, mut greedy) = (Vec::new(), Vec::new());
    for e in 1..=30 {
        let ep = learner.episode(&mut ls, &mut twin, &mut Robot).answered();
        assert!(ep.completed && ep.steps.iter().all(|s| !s.unvetted && !s.failed));
        plans.push(ep.steps.iter().map(|s| s.skill).collect());
        greedy.push(learner.review(&mut ls, &mut twin, e, true).answered().greedy);
    }
    (plans, greedy, learner.stopped_at)
}

#[test]
fn the_learner_measures_what_could_be_better_stops_and_then_exploits() {
    let (plans, greedy, stopped) = learn_tiny(4);
    // The twin's plan first: its pair of part 1 after part 0 is slow, so optimism tries the other order, whose
    // pairs are still unmeasured, and keeps it.
    assert_eq!(plans[0], vec![P0, P1, P2]);
    assert_eq!(plans[1], vec![P0, P2, P1]);
    assert!(greedy[1..].iter().all(|g| g.as_deref() == Some(&[P0, P2, P1][..])), "{greedy:?}");
    let stopped = stopped.unwrap_or_else(|| panic!("the rule never fired: {greedy:?}"));
    assert!(stopped < 30);
    // Exploit-only after the stop: the greedy plan every time.
    assert!(plans[stopped as usize..].iter().all(|p| p == &[P0, P2, P1]));
    // A function of its seed.
    assert_eq!(learn_tiny(4), (plans, greedy, Some(stopped)));
}

#[test]
fn the_stopping_rule_stops_drawing_once_it_cannot_fire() {
    let g = tiny_graph();
    let est = estimates(&[
        (None, P0, 1.0, 0.01),
        (Some(P0), P1, 5.0, 0.01),
        (Some(P0), P2, 2.5, 0.01),
        (Some(P1), P2, 1.0, 0.01),
        (Some(P2), P1, 4.0, 0.01),
    ]);
    let (mut a, mut b) = (SeededRng::from_seed(9), SeededRng::from_seed(9));
    let all = stop_check(&g, &est, &Supply::none(), ask(&[P0, P2, P1], 200, None), &mut a);
    let early = stop_check(&g, &est, &Supply::none(), ask(&[P0, P2, P1], 200, Some(0.95)), &mut b);
    assert_eq!((all.p_within, early.p_within), (0.0, 0.0));
    // Eleven draws outside the tolerance are more than 5 % of 200 may be: the rule has its answer.
    assert!(b.position() < a.position() / 10, "{} {}", b.position(), a.position());
}

#[test]
fn the_map_is_complete_after_a_few_twin_episodes_and_evaluates_everything_once() {
    let world = tiny_world();
    let mut ls = tiny_state(2);
    let mut twin = ReplayTwin::new(&world, FP);
    let mut map = TwinMap::default();
    let mut episodes = Vec::new();
    while !map.is_complete(&ls) {
        episodes.push(map.episode(&mut ls, &mut twin).answered());
        assert!(episodes.len() < 10);
    }
    // Every skill once, and the transits from each skill that can have come last (5 of the world's 7).
    assert_eq!(twin.skill_requests, world.skill_count());
    assert_eq!(twin.transit_requests, 5);
    assert_eq!(ls.counters.transit_evaluations, 5);
    assert_eq!(episodes.iter().map(|e| e.failures).sum::<u32>(), 2);
    assert!(episodes[0].valid, "{episodes:?}");
    // Both orders of the tiny world, one per episode.
    assert_eq!(episodes.len(), 2);
}

/// The correlation of two pairs' times over `n` posterior draws.
fn draw_correlation(est: &Estimates, a: usize, b: usize, n: usize, rng: &mut SeededRng) -> f64 {
    let mut draw = vec![0.0; est.mean.len()];
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for _ in 0..n {
        est.draw(rng, &mut draw);
        xs.push(draw[a]);
        ys.push(draw[b]);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (mx, my) = (mean(&xs), mean(&ys));
    let cov: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let vx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let vy: f64 = ys.iter().map(|y| (y - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

#[test]
fn posterior_draws_move_the_pairs_of_one_skill_together() {
    // No transits: a pair's time is its skill's motion times the skill's factor, plus its own term.
    let prior = DurationPrior::new(3, |_, _| 0.0, |k| 8.0 + f64::from(k.0));
    let params = ModelParams::default();
    let est = Estimates::new(&TimingCache::default(), 1, 3, Some(&prior), &params);
    let mut rng = SeededRng::from_seed(3);
    let same_skill = draw_correlation(&est, pair_index(3, None, P1), pair_index(3, Some(P0), P1), 4000, &mut rng);
    let other_skill = draw_correlation(&est, pair_index(3, None, P1), pair_index(3, Some(P0), P2), 4000, &mut rng);
    // The prior: same skill 0.05² + 0.03² of 0.05² + 0.03² + 0.03² (0.79); other skills share only the common
    // 0.05² (0.58). Independent draws would give 0 for both.
    assert!((same_skill - 0.79).abs() < 0.06, "{same_skill}");
    assert!((other_skill - 0.58).abs() < 0.06, "{other_skill}");
    let mut ls = tiny_state(1);
    for (last, k, t) in [(None, P1, 9.0), (Some(P0), P1, 9.5), (None, P0, 8.0)] {
        ls.timings.record(1, AssemblyState::EMPTY, last, k, t);
    }
    let without_twin = Estimates::new(&ls.timings, 1, 3, None, &params);
    let r = draw_correlation(&without_twin, pair_index(3, None, P1), pair_index(3, Some(P0), P1), 4000, &mut rng);
    assert!(r.abs() < 0.06, "without the twin the draws are independent: {r}");
}

#[test]
fn the_knowledge_gradient_measures_the_plan_that_could_change_the_choice() {
    let world = tiny_world();
    let mut ls = tiny_state(6);
    let mut twin = ReplayTwin::new(&world, FP);
    let mut map = TwinMap::default();
    while !map.is_complete(&ls) {
        map.episode(&mut ls, &mut twin).answered();
    }
    let prior = DurationPrior::new(3, |_, _| 2.0, |_| 8.0);
    let params = ModelParams::default();
    let graph = StateGraph::vetted(&ls);
    // The order 0, 1, 2 measured ten times at the twin's 10 s a pair; 0, 2, 1 never.
    for _ in 0..10 {
        for (state, last, k) in [(0b000, None, P0), (0b001, Some(P0), P1), (0b011, Some(P1), P2)] {
            ls.timings.record(1, AssemblyState(state), last, k, 10.0);
        }
    }
    let est = Estimates::new(&ls.timings, 1, 3, Some(&prior), &params);
    let chosen =
        most_informative_plan(&graph, &est, Some(&prior), &params, EtState::START, &Supply::none(), &mut ls.rng);
    assert_eq!(chosen, Some(vec![P0, P2, P1]), "measuring the known order again changes nothing");
    // Once the other order is known to be 5 % slower, no measurement is expected to change the choice: the
    // optimistic plan, which is the known order.
    for _ in 0..10 {
        for (state, last, k) in [(0b001, Some(P0), P2), (0b101, Some(P2), P1)] {
            ls.timings.record(1, AssemblyState(state), last, k, 10.5);
        }
    }
    let est = Estimates::new(&ls.timings, 1, 3, Some(&prior), &params);
    let chosen =
        most_informative_plan(&graph, &est, Some(&prior), &params, EtState::START, &Supply::none(), &mut ls.rng);
    assert_eq!(chosen, Some(vec![P0, P1, P2]));
}

#[test]
fn the_guided_map_walks_the_cheap_order_first() {
    let world = tiny_world();
    for (cheap, dear) in [(P2, P1), (P1, P2)] {
        let mut ls = tiny_state(7);
        let mut twin = ReplayTwin::new(&world, FP);
        let mut costs = vec![1.0; 4 * 3];
        costs[pair_index(3, Some(P0), dear)] = 5.0;
        let mut map = TwinMap::default();
        let ep = map.guided_episode(&mut ls, &mut twin, &costs).answered();
        assert!(ep.valid, "{ep:?}");
        let walked = |first: PartId, second: PartId| {
            ls.known_transit(AssemblyState::EMPTY.with(P0).with(first), Some(first), second).is_some()
        };
        assert!(walked(cheap, dear) && !walked(dear, cheap), "{cheap:?} first");
    }
}

/// A 14-part world beyond the state graph, answered by key: every skill depends on itself alone, except part 13,
/// which needs part 0 (set {0, 13}), and part 12, a finger trap that fails once part 11 is in (set {11, 12}).
fn keyed_world(parts: usize) -> crate::caches::EvaluationCache {
    use crate::caches::Evaluated;
    use ipc_types::{Evidence, EvidenceKind, Outcome};
    let mut w = crate::caches::EvaluationCache::default();
    let fail = || Evaluated::failure(Outcome::Collision, Evidence::new(EvidenceKind::Contact, "hit"));
    for k in 0..parts {
        let k = PartId(u8::try_from(k).unwrap_or(0));
        let own = AssemblyState::EMPTY.with(k);
        match k.0 {
            13 => {
                let set = own.with(P0);
                w.insert_skill(FP, AssemblyState::EMPTY.with(P0), k, Evaluated::success().within(set));
                w.insert_skill(FP, AssemblyState::EMPTY, k, fail().within(set));
            }
            12 => {
                let set = own.with(PartId(11));
                w.insert_skill(FP, AssemblyState::EMPTY, k, Evaluated::success().within(set));
                w.insert_skill(FP, AssemblyState::EMPTY.with(PartId(11)), k, fail().within(set));
            }
            _ => {
                w.insert_skill(FP, AssemblyState::EMPTY, k, Evaluated::success().within(own));
            }
        }
        for last in
            std::iter::once(None).chain((0..parts).filter_map(|j| u8::try_from(j).ok()).map(|j| Some(PartId(j))))
        {
            if last != Some(k) {
                w.insert_transit(FP, AssemblyState::EMPTY, last, k, Evaluated::success().within(own));
            }
        }
    }
    w
}

#[test]
fn beyond_the_state_graph_the_learner_searches_by_key_and_never_sends_an_impossible_skill() {
    let parts = 14;
    let world = keyed_world(parts);
    let key = crate::learning::CellKey { fingerprint: FP, motion_fingerprint: 1, parts };
    let mut ls = crate::learning::LearningState::new(key, crate::params::Hyperparameters::default(), 3);
    assert!(by_search(&ls));
    let mut twin = ReplayTwin::new(&world, FP);
    let mut map = TwinMap::default();
    assert!(!map.is_complete(&ls));
    let first = map.episode(&mut ls, &mut twin).answered();
    assert!(first.valid && map.is_complete(&ls));
    let prior = DurationPrior::new(parts, |_, _| 2.0, |k| 8.0 + f64::from(k.0));
    let mut learner = ModelLearner::new(ModelParams::default(), Some(prior), true);
    for e in 1..=6 {
        let ep = learner.episode(&mut ls, &mut twin, &mut Robot).answered();
        assert!(ep.completed, "episode {e}");
        assert!(ep.steps.iter().all(|s| !s.unvetted && !s.failed), "episode {e}");
        let order: Vec<PartId> = ep.steps.iter().map(|s| s.skill).collect();
        let at = |p: u8| order.iter().position(|k| k.0 == p).unwrap_or(usize::MAX);
        assert!(at(0) < at(13) && at(12) < at(11), "episode {e}: {order:?}");
        let review = learner.review(&mut ls, &mut twin, e, true).answered();
        assert!(review.greedy.is_some_and(|g| g.len() == parts));
    }
    // Every answer came by key: a few dozen, not one per state.
    assert!(twin.skill_requests <= 2 * parts, "{} skill requests", twin.skill_requests);
}

/// The noise-free robot whose operators say, once the first skill is done, that part 2 is `eta_s` seconds away.
struct LateRobot {
    eta_s: f64,
    told: bool,
}

impl PhysicalTwin for LateRobot {
    type Stop = std::convert::Infallible;

    fn execute(
        &mut self,
        known: &crate::learning::LearningState,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Execution, Self::Stop> {
        Robot.execute(known, state, last, skill)
    }

    fn supply_changes(&mut self, elapsed_s: f64) -> Result<Vec<crate::supply::SupplyChange>, Self::Stop> {
        if elapsed_s == 0.0 || self.told {
            return Ok(Vec::new());
        }
        self.told = true;
        Ok(vec![crate::supply::SupplyChange { part: P2, eta_s: self.eta_s }])
    }
}

#[test]
fn a_part_said_late_mid_episode_re_plans_the_rest_of_that_episode_around_it() {
    let world = tiny_world();
    let mut ls = tiny_state(4);
    let mut twin = ReplayTwin::new(&world, FP);
    let mut map = TwinMap::default();
    while !map.is_complete(&ls) {
        map.episode(&mut ls, &mut twin).answered();
    }
    let prior = DurationPrior::new(3, |_, _| 2.0, |k| 8.0 + f64::from(k.0));
    let mut learner = ModelLearner::new(ModelParams::default(), Some(prior), true);
    for e in 1..=30 {
        learner.episode(&mut ls, &mut twin, &mut Robot).answered();
        learner.review(&mut ls, &mut twin, e, true).answered();
    }
    let learned = learner.greedy_plan(&mut ls, &mut twin).answered().map(|(p, _)| p);
    assert_eq!(learned, Some(vec![P0, P2, P1]), "the learned order puts part 2 second");
    // Part 2 is 100 s away once part 0 is in (10 s in): part 1 fills the wait, then part 2 arrives at 110 s.
    let mut robot = LateRobot { eta_s: 100.0, told: false };
    let cell_supply = ls.supply.clone();
    let ep = learner.episode(&mut ls, &mut twin, &mut robot).answered();
    assert!(ls.supply.waits(), "the change holds to the episode's end");
    // What `Session::physical` does after each episode: the next assembly starts from the cell's supply.
    ls.supply = cell_supply;
    let order: Vec<PartId> = ep.steps.iter().map(|s| s.skill).collect();
    assert_eq!(order, vec![P0, P1, P2], "the rest of the episode re-planned");
    assert!(ep.completed);
    assert_eq!(ep.supply_changes.len(), 1);
    assert_eq!((ep.supply_changes[0].arrival_s, ep.supply_changes[0].after_steps), (110.0, 1));
    assert!((ep.total_time_s - (110.0 + 12.0)).abs() < 1e-9, "{}", ep.total_time_s);
    assert!((ep.waited_s - (110.0 - 10.0 - 12.0)).abs() < 1e-9, "{}", ep.waited_s);
    // Told nothing, the same learner follows its order.
    let ep = learner.episode(&mut ls, &mut twin, &mut Robot).answered();
    assert_eq!(ep.steps.iter().map(|s| s.skill).collect::<Vec<_>>(), vec![P0, P2, P1]);
}
