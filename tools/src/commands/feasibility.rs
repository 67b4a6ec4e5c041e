//! `twinplan feasibility`: the twin's map by keys, with the figures and the rules of docs/commands.md.

use std::collections::BTreeMap;
use std::time::Instant;

use num_bigint::BigUint;
use serde::{Serialize, Serializer};

use ipc_types::{AssemblyState, Evidence, Outcome, PartId};
use twin_sim::key_map::{Counts, Figure, KeyedTransit, Limits, Rule, TransitWalk};
use twin_sim::{KeyMap, Twin, explore_by_keys};

mod robust;
pub(crate) mod tight;

use super::eval::ClearanceReport;
use super::load_cell;
use crate::Outcome as CommandOutcome;
use crate::cli::{FeasibilityArgs, Global};
use crate::exit::Failure;
use crate::output::emit;
use crate::progress::counter;

/// An exact count as a JSON number of any size (a reader such as Python's `json` reads it exactly; 24
/// independent parts have more orders than 2^64).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Count(BigUint);

impl Serialize for Count {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        if let Ok(small) = u64::try_from(&self.0) {
            return serializer.serialize_u64(small);
        }
        if let Ok(large) = u128::try_from(&self.0) {
            return serializer.serialize_u128(large);
        }
        let digits = serde_json::value::RawValue::from_string(self.0.to_string()).map_err(serde::ser::Error::custom)?;
        digits.serialize(serializer)
    }
}

impl std::fmt::Display for Count {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

#[derive(Debug, Serialize)]
struct FeasibilityReport {
    cell: String,
    fingerprint: String,
    parts: usize,
    /// The parts' names by id (a state's bit i is `part_names[i]`).
    part_names: Vec<String>,
    reachable_states: Option<Count>,
    reachable_states_bound: Count,
    feasible_pairs: Option<Count>,
    feasible_pairs_bound: Count,
    complete_sequences: Option<Count>,
    complete_sequences_bound: Count,
    /// Complete sequences whose every skill also succeeds under the cell's placement error (null without an
    /// `[uncertainty]`, or when the map under it was limited).
    robust_sequences: Option<Count>,
    /// The placement error the robust figures are judged under (null: none declared).
    uncertainty: Option<robust::UncertaintyReport>,
    pairs_on_complete_paths: Option<Count>,
    pairs_on_complete_paths_bound: Count,
    dead_end_states: Option<Count>,
    dead_end_states_bound: Count,
    /// Distinct keys evaluated (skills).
    evaluations: usize,
    /// The (reachable state, skill) pairs those keys answered.
    pairs_answered: Option<Count>,
    pairs_answered_bound: Count,
    /// Evaluated keys that failed, by outcome.
    failures_by_outcome: BTreeMap<&'static str, usize>,
    /// Transit keys on complete sequences (and from home), and the failing ones; null when unknown.
    transits_checked: Option<usize>,
    transit_failures: Vec<TransitReport>,
    /// Parts that never interact with the rest, each a list of names.
    groups: Vec<Vec<String>>,
    interaction_sets: Vec<SetReport>,
    rules: Vec<RuleReport>,
    /// What the map's limits stopped, one sentence each.
    limited: Vec<String>,
    /// Skills whose part left its interaction region, so that their set became the whole cell.
    full_scene_fallbacks: Vec<String>,
    jobs: usize,
    wall_ms: f64,
    /// Of `wall_ms`: the map of skills by keys, and within it the evaluations (the rest walks and counts states).
    map_ms: f64,
    evaluating_ms: f64,
    /// Without a complete sequence: why (null when there is one).
    no_complete_sequence: Option<NoCompleteReport>,
    clearance_margin_m: f64,
    clearance_horizon_m: f64,
    /// Each skill that passed within the horizon, or was `tight`, the least room first.
    clearances: Vec<SkillClearance>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pairs: Option<Vec<PairReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    transits: Option<Vec<TransitReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    transit_sets: Option<Vec<TransitSetReport>>,
}

#[derive(Debug, Serialize)]
struct SkillClearance {
    skill: String,
    /// The closest pass among the skill's successful keys (null: none came within the horizon).
    closest: Option<ClearanceReport>,
    /// The key of that pass.
    closest_assembled: Vec<String>,
    /// Keys where the skill was `tight`.
    tight_keys: usize,
    /// Keys where it succeeded (with `closest` null: each with more room than the horizon).
    successful_keys: usize,
}

#[derive(Debug, Serialize)]
struct SetReport {
    skill: String,
    parts: Vec<String>,
}

#[derive(Debug, Serialize)]
struct TransitSetReport {
    from: Option<String>,
    to: String,
    parts: Vec<String>,
}

#[derive(Debug, Serialize)]
struct RuleReport {
    skill: String,
    words: String,
    needs: Vec<String>,
    blocked_by: Vec<String>,
    also_fails_with: Vec<Vec<LiteralReport>>,
    never_succeeds: bool,
    known: bool,
    /// Keys where the skill succeeds in the nominal cell and fails under the declared placement error.
    fragile_keys: usize,
    /// The largest position error the skill survives in all its fragile keys, metres (null: no fragile key, or
    /// no uncertainty declared); `needs_accuracy_resolution_m` above it the bisection could not tell.
    needs_accuracy_m: Option<f64>,
    needs_accuracy_resolution_m: Option<f64>,
    /// The placed parts' error at the same share of the declared error, metres (0 without a placed error).
    needs_placed_accuracy_m: Option<f64>,
    /// The first fragile key's evidence under the error: which sample failed, and how.
    fragile_evidence: Option<String>,
}

#[derive(Debug, Serialize)]
struct LiteralReport {
    part: String,
    in_place: bool,
}

#[derive(Debug, Serialize)]
struct TransitReport {
    assembled: Vec<String>,
    from: Option<String>,
    to: String,
    outcome: Outcome,
    evidence: Evidence,
}

#[derive(Debug, Serialize)]
struct NoCompleteReport {
    /// Skills that succeed in no evaluated key.
    never_succeeds: Vec<NeverSucceedsReport>,
    /// Reachable, incomplete states where no skill succeeds, the most assembled first.
    stuck_states: Vec<Vec<String>>,
    /// With a margin and tight keys: the fewest tight skills that, allowed, give a complete sequence (null when
    /// none do, or there is no tight key).
    fewest_tight: Option<tight::FewestTight>,
}

#[derive(Debug, Serialize)]
struct NeverSucceedsReport {
    skill: String,
    most_common_outcome: Outcome,
    of_evaluations: String,
    first_assembled: Vec<String>,
    first_evidence: Evidence,
}

#[derive(Debug, Serialize)]
struct PairReport {
    assembled: Vec<String>,
    skill: String,
    outcome: Outcome,
    evidence: Evidence,
    sim_time_s: f64,
}

/// The most stuck states listed (the deepest first).
const STUCK_LISTED: usize = 1000;

pub fn run(global: &Global, args: &FeasibilityArgs) -> CommandOutcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    // A worker sees how close each skill passes, with or without a margin (docs/commands.md, `feasibility`).
    let uncertain = Twin::new(cell).map_err(|e| Failure::Internal(e.into()))?.reporting_clearance();
    // Every figure is the nominal cell's, as without an uncertainty; the robust ones come from a second map.
    let twin = uncertain.clone().nominal();
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let limits =
        Limits { states_per_group: args.max_states, states_kept_per_group: args.kept_states, ..Limits::default() };
    let progress = counter(global, "evaluating");
    let started = Instant::now();
    let map = explore_by_keys(&twin, jobs, &limits, &|done, known| progress.update(done, known));
    let map_ms = started.elapsed().as_secs_f64() * 1000.0;
    let mut limited = map.limited.clone();
    let transits = map.transits(&twin, TransitWalk::OnCompletePaths, jobs, &limits, &mut limited, &|done, known| {
        progress.update(done, known)
    });
    let listed_transits = args.list_transits.then(|| {
        map.transits(&twin, TransitWalk::Reachable, jobs, &limits, &mut limited, &|d, k| progress.update(d, k))
    });
    let robust = robust::map(&uncertain, &map, jobs, &limits, &|done, known| progress.update(done, known));
    let wall_ms = started.elapsed().as_secs_f64() * 1000.0;
    progress.finish();
    limited.dedup();

    let name = |p: PartId| cell.part(p).name.clone();
    let names = |state: AssemblyState| state.parts().map(name).collect::<Vec<_>>();
    let transit_report = |t: &KeyedTransit| TransitReport {
        assembled: names(t.key),
        from: t.from.map(name),
        to: name(t.to),
        outcome: t.evaluation.outcome,
        evidence: t.evaluation.evidence.clone(),
    };
    let counts = map.counts();
    let exact = |f: &Figure| f.exact.clone().map(Count);
    let bound = |f: &Figure| Count(f.bound.clone());
    let mut failures_by_outcome = BTreeMap::new();
    for (_, _, e) in map.evaluated().filter(|(_, _, e)| !e.outcome.is_success()) {
        *failures_by_outcome.entry(e.outcome.name()).or_insert(0) += 1;
    }
    let rules = map.rules();
    let robust_counts = robust.as_ref().map(|r| r.map.counts());
    let clearances = skill_clearances(&map, &names, &name);
    let report = FeasibilityReport {
        cell: cell.name.clone(),
        fingerprint: cell.fingerprint.hex16(),
        parts: map.parts,
        part_names: cell.parts.iter().map(|p| p.name.clone()).collect(),
        reachable_states: exact(&counts.reachable_states),
        reachable_states_bound: bound(&counts.reachable_states),
        feasible_pairs: exact(&counts.feasible_pairs),
        feasible_pairs_bound: bound(&counts.feasible_pairs),
        complete_sequences: exact(&counts.complete_sequences),
        complete_sequences_bound: bound(&counts.complete_sequences),
        robust_sequences: robust_counts.as_ref().and_then(|c| exact(&c.complete_sequences)),
        uncertainty: robust.as_ref().and_then(|r| robust::report(cell, r)),
        pairs_on_complete_paths: exact(&counts.pairs_on_complete_paths),
        pairs_on_complete_paths_bound: bound(&counts.pairs_on_complete_paths),
        dead_end_states: exact(&counts.dead_end_states),
        dead_end_states_bound: bound(&counts.dead_end_states),
        evaluations: map.evaluations(),
        pairs_answered: exact(&counts.pairs_answered),
        pairs_answered_bound: bound(&counts.pairs_answered),
        failures_by_outcome,
        transits_checked: transits.as_ref().map(Vec::len),
        transit_failures: transits
            .iter()
            .flatten()
            .filter(|t| !t.evaluation.outcome.is_success())
            .map(transit_report)
            .collect(),
        groups: map.groups.iter().map(|g| names(g.parts)).collect(),
        interaction_sets: cell
            .part_ids()
            .map(|s| SetReport { skill: name(s), parts: names(map.locality.skill_set(s)) })
            .collect(),
        rules: rules
            .iter()
            .map(|(skill, rule)| {
                let fragile = robust.as_ref().and_then(|r| r.fragility.get(skill.index())).cloned().unwrap_or_default();
                rule_report(&name(*skill), rule, &name, fragile)
            })
            .collect(),
        limited,
        full_scene_fallbacks: map.widened.iter().map(|s| name(*s)).collect(),
        jobs,
        wall_ms,
        map_ms,
        evaluating_ms: map.evaluating_s * 1000.0,
        no_complete_sequence: no_complete_sequence(&map, &counts, &rules, &names)
            .map(|why| NoCompleteReport { fewest_tight: tight::fewest(&twin, &map, jobs, &limits), ..why }),
        clearance_margin_m: cell.tolerances.clearance,
        clearance_horizon_m: twin.clearance_horizon(),
        clearances,
        pairs: args.list.then(|| {
            map.evaluated()
                .map(|(skill, key, e)| PairReport {
                    assembled: names(key),
                    skill: name(skill),
                    outcome: e.outcome,
                    evidence: e.evidence.clone(),
                    sim_time_s: e.sim_time_s,
                })
                .collect()
        }),
        transits: listed_transits.as_ref().map(|t| t.iter().flatten().map(transit_report).collect()),
        transit_sets: args.list_transits.then(|| {
            std::iter::once(None)
                .chain(cell.part_ids().map(Some))
                .flat_map(|from| cell.part_ids().filter(move |to| Some(*to) != from).map(move |to| (from, to)))
                .map(|(from, to)| TransitSetReport {
                    from: from.map(name),
                    to: name(to),
                    parts: names(map.locality.transit_set(from, to)),
                })
                .collect()
        }),
    };
    for why in &report.limited {
        tracing::warn!(why = %why, "the map reached a limit");
    }
    emit(global, &report, print_text)?;
    // A figure that needs a group the walk could not hold is only a bound: the document says which and why, and the
    // exit status says the count was not done (docs/commands.md).
    if report.reachable_states.is_none() {
        return Err(Failure::shown(Failure::Failed(anyhow::anyhow!("a group was not walked: the figures are bounds"))));
    }
    Ok(())
}

fn rule_report(skill: &str, rule: &Rule, name: &dyn Fn(PartId) -> String, fragile: robust::Fragility) -> RuleReport {
    let names = |set: AssemblyState| set.parts().map(name).collect::<Vec<_>>();
    let (needs, blocked_by, also_fails_with) = match rule {
        Rule::Succeeds { needs, blocked_by, also_fails } => (
            names(*needs),
            names(*blocked_by),
            also_fails
                .iter()
                .map(|term| term.iter().map(|l| LiteralReport { part: name(l.part), in_place: l.in_place }).collect())
                .collect(),
        ),
        Rule::Never { .. } | Rule::Unknown => (Vec::new(), Vec::new(), Vec::new()),
    };
    RuleReport {
        skill: skill.to_string(),
        words: rule.words(skill, name),
        needs,
        blocked_by,
        also_fails_with,
        never_succeeds: matches!(rule, Rule::Never { .. }),
        known: !matches!(rule, Rule::Unknown),
        fragile_keys: fragile.keys,
        needs_accuracy_m: fragile.needs.map(|n| n.position_m),
        needs_accuracy_resolution_m: fragile.needs.map(|n| n.resolution_m),
        needs_placed_accuracy_m: fragile.needs.map(|n| n.placed_position_m),
        fragile_evidence: fragile.evidence,
    }
}

/// Each skill's closest pass over its successful keys and its count of `tight` keys, the least room first: a
/// skill that is only ever tight, then by distance; skills that never came within the horizon are left out.
fn skill_clearances(
    map: &KeyMap,
    names: &dyn Fn(AssemblyState) -> Vec<String>,
    name: &dyn Fn(PartId) -> String,
) -> Vec<SkillClearance> {
    let mut out: Vec<SkillClearance> = Vec::new();
    for (skill, keys) in map.keys.iter().enumerate() {
        let skill = PartId(u8::try_from(skill).unwrap_or(u8::MAX));
        let tight_keys = keys.values().filter(|e| e.outcome == Outcome::Tight).count();
        let successful_keys = keys.values().filter(|e| e.outcome.is_success()).count();
        // Keys ascend: of equal distances the first key is kept.
        let closest = keys
            .iter()
            .filter(|(_, e)| e.outcome.is_success())
            .filter_map(|(key, e)| e.clearance.as_ref().map(|c| (*key, c)))
            .fold(None, |best: Option<(AssemblyState, &twin_sim::Clearance)>, (key, c)| match best {
                Some((_, b)) if b.distance <= c.distance => best,
                _ => Some((key, c)),
            });
        if closest.is_none() && tight_keys == 0 {
            continue;
        }
        out.push(SkillClearance {
            skill: name(skill),
            closest: closest.map(|(_, c)| ClearanceReport::of(c)),
            closest_assembled: closest.map_or_else(Vec::new, |(key, _)| names(key)),
            tight_keys,
            successful_keys,
        });
    }
    // Never succeeding first, then by the closest pass, then succeeding with more room than the horizon.
    out.sort_by(|a, b| {
        let room = |s: &SkillClearance| match &s.closest {
            Some(c) => c.distance,
            None if s.successful_keys == 0 => f64::NEG_INFINITY,
            None => f64::INFINITY,
        };
        room(a).total_cmp(&room(b))
    });
    out
}

/// Why a map whose groups were all walked has no complete sequence; None when it has one or is not known.
fn no_complete_sequence(
    map: &KeyMap,
    counts: &Counts,
    rules: &[(PartId, Rule)],
    names: &dyn Fn(AssemblyState) -> Vec<String>,
) -> Option<NoCompleteReport> {
    if counts.complete_sequences.exact.as_ref().is_none_or(|c| *c != BigUint::ZERO) {
        return None;
    }
    let never_succeeds = rules
        .iter()
        .filter_map(|(skill, rule)| {
            let Rule::Never { most_common, of } = rule else { return None };
            // The first key: fewest parts assembled, then the lowest.
            let (key, first) = map.keys[skill.index()].iter().min_by_key(|(k, _)| (k.count(), k.0))?;
            let count = map.keys[skill.index()].values().filter(|e| e.outcome == *most_common).count();
            Some(NeverSucceedsReport {
                skill: names(AssemblyState::EMPTY.with(*skill)).concat(),
                most_common_outcome: *most_common,
                of_evaluations: format!("{count} of {of}"),
                first_assembled: names(*key),
                first_evidence: first.evidence.clone(),
            })
        })
        .collect();
    Some(NoCompleteReport {
        never_succeeds,
        stuck_states: map.stuck_states(STUCK_LISTED).into_iter().map(names).collect(),
        fewest_tight: None,
    })
}

fn print_text(r: &FeasibilityReport) {
    let figure = |exact: &Option<Count>, bound: &Count| match exact {
        Some(n) => n.to_string(),
        None => format!("unknown (at most {bound})"),
    };
    println!(
        "cell {} ({} parts, {} groups), {} evaluations in {:.0} ms with {} jobs (map {:.0} ms: {:.0} ms evaluating, \
         {:.0} ms walking and counting states)",
        r.cell,
        r.parts,
        r.groups.len(),
        r.evaluations,
        r.wall_ms,
        r.jobs,
        r.map_ms,
        r.evaluating_ms,
        r.map_ms - r.evaluating_ms,
    );
    println!("  reachable states        {}", figure(&r.reachable_states, &r.reachable_states_bound));
    println!("  feasible pairs          {}", figure(&r.feasible_pairs, &r.feasible_pairs_bound));
    println!("  complete sequences      {}", figure(&r.complete_sequences, &r.complete_sequences_bound));
    robust::print_sequences(r);
    println!("  pairs on complete paths {}", figure(&r.pairs_on_complete_paths, &r.pairs_on_complete_paths_bound));
    println!("  dead-end states         {}", figure(&r.dead_end_states, &r.dead_end_states_bound));
    println!("  pairs answered          {}", figure(&r.pairs_answered, &r.pairs_answered_bound));
    for (outcome, n) in &r.failures_by_outcome {
        println!("  {outcome:<23} {n} keys");
    }
    match r.transits_checked {
        Some(n) => println!("  transits on complete paths: {n} keys checked, {} failed", r.transit_failures.len()),
        None => println!("  transits on complete paths: not checked (a group's states were not walked or not kept)"),
    }
    for t in &r.transit_failures {
        println!("    {}", t.evidence.message);
    }
    println!("rules:");
    for rule in &r.rules {
        println!("  {}", rule.words);
    }
    robust::print_fragile(&r.rules);
    let margin = if r.clearance_margin_m > 0.0 {
        format!("margin {:.2} mm", r.clearance_margin_m * 1000.0)
    } else {
        "no margin".to_string()
    };
    println!(
        "clearance ({margin}; passes under {:.2} mm are measured), the least room first:",
        r.clearance_horizon_m * 1000.0
    );
    if r.clearances.is_empty() {
        println!("  no skill passes that close");
    }
    for c in &r.clearances {
        let closest = match &c.closest {
            Some(p) => {
                let state =
                    if c.closest_assembled.is_empty() { "-".to_string() } else { c.closest_assembled.join(",") };
                format!("{} with [{state}] assembled", p.words())
            }
            None if c.successful_keys == 0 => "never succeeds".to_string(),
            None => format!("more room in its {} successful keys", c.successful_keys),
        };
        let tight = match c.tight_keys {
            0 => String::new(),
            1 => "; tight in 1 key".to_string(),
            n => format!("; tight in {n} keys"),
        };
        println!("  {:<18} {closest}{tight}", c.skill);
    }
    for why in &r.limited {
        println!("limit: {why}");
    }
    for skill in &r.full_scene_fallbacks {
        println!("note: {skill}'s part left its interaction region; it was mapped in the full scene");
    }
    if let Some(why) = &r.no_complete_sequence {
        println!("no complete sequence:");
        for n in &why.never_succeeds {
            let first = if n.first_assembled.is_empty() {
                "with nothing assembled".to_string()
            } else {
                format!("with [{}] assembled", n.first_assembled.join(","))
            };
            println!(
                "  {} never succeeds: mostly {} ({}); first, {first}: {}",
                n.skill, n.most_common_outcome, n.of_evaluations, n.first_evidence.message
            );
        }
        // The deepest states say where the search got stuck; the JSON lists more.
        const SHOWN: usize = 5;
        for s in why.stuck_states.iter().take(SHOWN) {
            println!("  stuck with [{}] assembled: no skill succeeds there", s.join(","));
        }
        if why.stuck_states.len() > SHOWN {
            println!("  and {} more stuck states (`--format json` lists them)", why.stuck_states.len() - SHOWN);
        }
        if let Some(fewest) = &why.fewest_tight {
            let sequences = fewest.complete_sequences.as_ref().map_or("some".to_string(), Count::to_string);
            let names: Vec<&str> = fewest.skills.iter().map(|s| s.skill.as_str()).collect();
            println!("  the fewest tight skills to allow: {} ({sequences} complete sequences then)", names.join(", "));
            for s in &fewest.skills {
                let room = s.clearance_m.map_or(String::new(), |c| format!(", {:.2} mm at the closest", c * 1000.0));
                println!("    {}: tight in {} keys{room}: {}", s.skill, s.tight_keys, s.message);
            }
            let listed: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
            println!("  to accept them as they are: `allow_tight = [{}]` under [tolerances]", listed.join(", "));
        }
    }
    if let Some(pairs) = &r.pairs {
        for p in pairs {
            let state = if p.assembled.is_empty() { "-".to_string() } else { p.assembled.join(",") };
            println!("  [{state}] {} {} {}", p.skill, p.outcome, p.evidence.message);
        }
    }
    if let Some(transits) = &r.transits {
        for t in transits {
            let state = if t.assembled.is_empty() { "-".to_string() } else { t.assembled.join(",") };
            let from = t.from.as_deref().unwrap_or("home");
            println!("  [{state}] {from} -> {} {} {}", t.to, t.outcome, t.evidence.message);
        }
    }
}
