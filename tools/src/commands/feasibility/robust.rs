//! `twinplan feasibility` under the cell's placement error: the second map, which judges each nominal success again
//! in the perturbed samples, each skill's fragile keys and the accuracy they need, and the lines that say so.

use std::collections::BTreeMap;
use std::time::Instant;

use ipc_types::PartId;
use ipc_types::cell::Cell;
use serde::Serialize;
use twin_sim::key_map::Limits;
use twin_sim::{Accuracy, KeyMap, Twin};

use super::{FeasibilityReport, RuleReport};

#[derive(Debug, Serialize)]
pub(super) struct UncertaintyReport {
    position_m: f64,
    angle_deg: f64,
    /// How far a placed part may sit off its goal (0: at its goal).
    placed_position_m: f64,
    samples: u32,
    required_samples: u32,
    seed: u64,
    /// How `needs_accuracy_m` is found, in words.
    needs_accuracy_method: &'static str,
    /// Evaluations of the map under the error (each one the nominal and its samples).
    evaluations: usize,
    map_ms: f64,
}

/// How `needs_accuracy_m` is found.
const ACCURACY_METHOD: &str = "bisection over the scale of the declared error (kit position, angle and placed position \
                               together), six halvings, with the same seeded samples; the kit position at the scale \
                               survived, the smallest over the skill's fragile keys";

/// The map under the placement error and what it says of each skill.
pub(super) struct Robust {
    pub map: KeyMap,
    /// By skill.
    pub fragility: Vec<Fragility>,
    pub ms: f64,
}

/// One skill's keys that succeed nominally and fail under the placement error, and the accuracy they need.
#[derive(Debug, Clone, Default)]
pub(super) struct Fragility {
    pub keys: usize,
    pub needs: Option<Accuracy>,
    pub evidence: Option<String>,
}

/// The map of `uncertain` (None when it judges no uncertainty), seeded with the nominal map's failures: a nominal
/// failure is the answer under the error too, so only the nominal successes are evaluated again.
pub(super) fn map(
    uncertain: &Twin<'_>,
    nominal: &KeyMap,
    jobs: usize,
    limits: &Limits,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Option<Robust> {
    if !uncertain.judges_uncertainty() {
        return None;
    }
    let started = Instant::now();
    let known = nominal
        .keys
        .iter()
        .enumerate()
        .map(|(skill, keys)| {
            // A widened skill's keys are of the whole cell, not of its set: the map under the error finds its own.
            if nominal.widened.iter().any(|w| w.index() == skill) {
                return BTreeMap::new();
            }
            keys.iter().filter(|(_, e)| !e.outcome.is_success()).map(|(k, e)| (*k, e.clone())).collect()
        })
        .collect();
    let map = twin_sim::explore_by_keys_from(uncertain, known, jobs, limits, progress);
    let fragility = fragility(uncertain, nominal, &map);
    Some(Robust { map, fragility, ms: started.elapsed().as_secs_f64() * 1000.0 })
}

/// What the robust figures were judged under.
pub(super) fn report(cell: &Cell, robust: &Robust) -> Option<UncertaintyReport> {
    let u = cell.uncertainty.as_ref()?;
    Some(UncertaintyReport {
        position_m: u.position,
        angle_deg: u.angle.to_degrees(),
        placed_position_m: u.placed_position,
        samples: u.samples,
        required_samples: u.required_samples(),
        seed: u.seed,
        needs_accuracy_method: ACCURACY_METHOD,
        evaluations: robust.map.evaluations(),
        map_ms: robust.ms,
    })
}

/// Each skill's fragility: its nominal successes that the map under the error answered otherwise (or that it did
/// not reach, evaluated here), with the accuracy the least tolerant of them needs.
fn fragility(uncertain: &Twin<'_>, nominal: &KeyMap, robust: &KeyMap) -> Vec<Fragility> {
    nominal
        .keys
        .iter()
        .enumerate()
        .map(|(skill, keys)| {
            let id = PartId(u8::try_from(skill).unwrap_or(u8::MAX));
            let mut out = Fragility::default();
            for (key, e) in keys.iter().filter(|(_, e)| e.outcome.is_success()) {
                let under = match robust.keys.get(skill).and_then(|k| k.get(key)) {
                    Some(r) => r.clone(),
                    None => uncertain.evaluate_skill(*key, id),
                };
                if under.outcome.is_success() || !e.outcome.is_success() {
                    continue;
                }
                out.keys += 1;
                out.evidence.get_or_insert(under.evidence.message.clone());
                if let Some(needs) = uncertain.needs_accuracy(*key, id)
                    && out.needs.is_none_or(|n| needs.scale < n.scale)
                {
                    out.needs = Some(needs);
                }
            }
            out
        })
        .collect()
}

/// The robust count's line, under the complete sequences'.
pub(super) fn print_sequences(r: &FeasibilityReport) {
    if let Some(u) = &r.uncertainty {
        let robust = r
            .robust_sequences
            .as_ref()
            .map_or("unknown (the map under the error was limited)".into(), |n| n.to_string());
        let placed = if u.placed_position_m > 0.0 {
            format!(", placed parts by up to {:.2} mm", u.placed_position_m * 1000.0)
        } else {
            String::new()
        };
        println!(
            "  robust sequences        {robust} (kit poses off by up to {:.2} mm, {:.2}°{placed}; {} of {} samples must \
             succeed)",
            u.position_m * 1000.0,
            u.angle_deg,
            u.required_samples,
            u.samples
        );
    }
}

/// A line per fragile skill: how many keys, the accuracy it needs, and the first failing sample.
pub(super) fn print_fragile(rules: &[RuleReport]) {
    for rule in rules.iter().filter(|rule| rule.fragile_keys > 0) {
        let needs = match (rule.needs_accuracy_m, rule.needs_accuracy_resolution_m) {
            (Some(m), Some(res)) => {
                let mut words =
                    format!("survives a position error up to {:.2} mm (±{:.2} mm)", m * 1000.0, res * 1000.0);
                if let Some(placed) = rule.needs_placed_accuracy_m.filter(|p| *p > 0.0) {
                    words.push_str(&format!(" with placed parts off by up to {:.2} mm", placed * 1000.0));
                }
                words
            }
            _ => "its accuracy was not found".into(),
        };
        let keys = if rule.fragile_keys == 1 { "1 key".to_string() } else { format!("{} keys", rule.fragile_keys) };
        println!("fragile: {} fails under the placement error in {keys}; {needs}", rule.skill);
        if let Some(evidence) = &rule.fragile_evidence {
            println!("  {evidence}");
        }
    }
}
