//! Generated bad input for the evaluator: the reference cells perturbed as a new user's mistakes and a
//! fuzzer's extremes would perturb them (sizes and positions scaled by 1e-6 to 1e6, poses rotated, masses and
//! frictions extreme, shapes made degenerate). For every such cell, `check` (the loader) refuses it with a finding,
//! or every evaluation of it returns an outcome within the time bound: never a panic, never a hang.
//!
//! `PROPTEST_CASES=N` sets how many cells are tried (default 48, to keep the suite fast on two cores); the test
//! prints what became of them (BENCHMARKS.md records a long run).

use std::path::Path;
use std::time::{Duration, Instant};

use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{self, CellError, Embedded};
use ipc_types::{AssemblyState, Outcome};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use toml::{Table, Value};
use twin_sim::Twin;

const SAFE_GRASP: &str = include_str!("../../cells/cranfield-safe-grasp/cell.toml");

/// The time bound the test gives each evaluation, and how far past it a single physics call may run.
const BOUND: Duration = Duration::from_secs(2);
const MARGIN: Duration = Duration::from_secs(2);

#[derive(Debug, Clone)]
enum Perturbation {
    /// Every length of one part's shape times `factor`.
    ScaleSizes {
        part: usize,
        factor: f64,
    },
    /// One part's initial and goal positions times `factor`.
    ScalePositions {
        part: usize,
        factor: f64,
    },
    /// Every waypoint position of one skill times `factor`.
    ScaleWaypoints {
        skill: usize,
        factor: f64,
    },
    /// Every length and position of the whole cell times `factor` (a file written in other units throughout).
    ScaleAll {
        factor: f64,
    },
    /// One part's goal (or initial pose) rotated.
    Rotate {
        part: usize,
        goal: bool,
        rpy: [f64; 3],
    },
    Mass {
        part: usize,
        kg: f64,
    },
    Friction {
        part: usize,
        mu: f64,
    },
    /// One length of one part's shape made tiny, so that the piece is nearly flat.
    Flatten {
        part: usize,
        index: usize,
        factor: f64,
    },
}

fn factor() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::sample::select(vec![1e-6, 1e-3, 0.1, 0.5, 2.0, 10.0, 1e3, 1e6]),
        (-6.0f64..6.0).prop_map(|e| 10f64.powf(e)),
    ]
}

fn extreme() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::sample::select(vec![1e-9, 1e-6, 1e-3, 0.0, 1e3, 1e6, 1e9]),
        (-9.0f64..9.0).prop_map(|e| 10f64.powf(e))
    ]
}

fn perturbation() -> impl Strategy<Value = Perturbation> {
    let part = 0usize..9;
    prop_oneof![
        (part.clone(), factor()).prop_map(|(part, factor)| Perturbation::ScaleSizes { part, factor }),
        (part.clone(), factor()).prop_map(|(part, factor)| Perturbation::ScalePositions { part, factor }),
        (part.clone(), factor()).prop_map(|(skill, factor)| Perturbation::ScaleWaypoints { skill, factor }),
        factor().prop_map(|factor| Perturbation::ScaleAll { factor }),
        (part.clone(), any::<bool>(), prop::array::uniform3(-360.0f64..360.0))
            .prop_map(|(part, goal, rpy)| Perturbation::Rotate { part, goal, rpy }),
        (part.clone(), extreme()).prop_map(|(part, kg)| Perturbation::Mass { part, kg }),
        (part.clone(), extreme()).prop_map(|(part, mu)| Perturbation::Friction { part, mu }),
        (part, 0usize..3, prop::sample::select(vec![1e-3, 1e-6, 1e-9, 1e-12]))
            .prop_map(|(part, index, factor)| Perturbation::Flatten { part, index, factor }),
    ]
}

/// Every float in `v` (recursively) times `factor`.
fn scale(v: &mut Value, factor: f64) {
    match v {
        Value::Float(f) => *f *= factor,
        Value::Integer(i) => *v = Value::Float(*i as f64 * factor),
        Value::Array(a) => a.iter_mut().for_each(|x| scale(x, factor)),
        Value::Table(t) => t.iter_mut().for_each(|(_, x)| scale(x, factor)),
        _ => {}
    }
}

/// The `position` arrays in `v` (recursively) times `factor`.
fn scale_positions(v: &mut Value, factor: f64) {
    match v {
        Value::Table(t) => {
            for (k, x) in t.iter_mut() {
                if k == "position" {
                    scale(x, factor);
                } else {
                    scale_positions(x, factor);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|x| scale_positions(x, factor)),
        _ => {}
    }
}

/// The first `size` array in `v` (depth first).
fn first_size(v: &mut Value) -> Option<&mut Vec<Value>> {
    match v {
        Value::Table(t) => {
            if t.contains_key("size") {
                return t.get_mut("size").and_then(Value::as_array_mut);
            }
            t.iter_mut().find_map(|(_, x)| first_size(x))
        }
        Value::Array(a) => a.iter_mut().find_map(first_size),
        _ => None,
    }
}

fn nth<'t>(table: &'t mut Table, key: &str, i: usize) -> Option<&'t mut Table> {
    table.get_mut(key)?.as_array_mut()?.get_mut(i)?.as_table_mut()
}

fn apply(table: &mut Table, p: &Perturbation) {
    match *p {
        Perturbation::ScaleSizes { part, factor } => {
            if let Some(shape) = nth(table, "parts", part).and_then(|t| t.get_mut("shape")) {
                // Lengths only: the children's pose positions are lengths too.
                scale(shape, factor);
            }
        }
        Perturbation::ScalePositions { part, factor } => {
            if let Some(t) = nth(table, "parts", part) {
                for key in ["initial", "goal"] {
                    if let Some(v) = t.get_mut(key) {
                        scale_positions(v, factor);
                    }
                }
            }
        }
        Perturbation::ScaleWaypoints { skill, factor } => {
            if let Some(v) = nth(table, "skills", skill).and_then(|t| t.get_mut("waypoints")) {
                scale_positions(v, factor);
            }
        }
        Perturbation::ScaleAll { factor } => {
            for key in ["parts", "fixtures", "skills"] {
                if let Some(v) = table.get_mut(key) {
                    scale_positions(v, factor);
                }
            }
            for key in ["parts", "fixtures"] {
                for item in table.get_mut(key).and_then(Value::as_array_mut).into_iter().flatten() {
                    if let Some(shape) = item.as_table_mut().and_then(|t| t.get_mut("shape")) {
                        scale(shape, factor);
                    }
                }
            }
        }
        Perturbation::Rotate { part, goal, rpy } => {
            if let Some(pose) = nth(table, "parts", part).and_then(|t| t.get_mut(if goal { "goal" } else { "initial" }))
                && let Some(pose) = pose.as_table_mut()
            {
                pose.insert("rpy_deg".into(), Value::Array(rpy.iter().map(|a| Value::Float(*a)).collect()));
            }
        }
        Perturbation::Mass { part, kg } => {
            if let Some(t) = nth(table, "parts", part) {
                t.insert("mass".into(), Value::Float(kg));
            }
        }
        Perturbation::Friction { part, mu } => {
            if let Some(t) = nth(table, "parts", part) {
                t.insert("friction".into(), Value::Float(mu));
            }
        }
        Perturbation::Flatten { part, index, factor } => {
            if let Some(size) = nth(table, "parts", part).and_then(|t| t.get_mut("shape")).and_then(first_size)
                && let Some(v) = size.get_mut(index)
            {
                scale(v, factor);
            }
        }
    }
}

#[derive(Debug, Default)]
struct Tally {
    cells: usize,
    refused: usize,
    evaluated: usize,
    evaluations: usize,
    errors: usize,
    caught_panics: usize,
    timeouts: usize,
    slowest: Duration,
}

#[test]
fn perturbed_cells_are_refused_or_every_evaluation_returns_an_outcome_in_time() {
    let cases = std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(48);
    let mut runner = TestRunner::new(Config { cases, failure_persistence: None, ..Config::default() });
    let strategy = (any::<bool>(), prop::collection::vec(perturbation(), 1..4));
    let tally = std::cell::RefCell::new(Tally::default());
    let result = runner.run(&strategy, |(safe_grasp, perturbations)| {
        let reference = if safe_grasp { SAFE_GRASP } else { CRANFIELD_TOML };
        let mut table: Table = reference.parse().map_err(|e| TestCaseError::fail(format!("{e}")))?;
        for p in &perturbations {
            apply(&mut table, p);
        }
        let text = toml::to_string(&table).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let mut tally = tally.borrow_mut();
        tally.cells += 1;
        let loaded = match cell::parse(&text, Path::new("perturbed.toml"), &Embedded(&[])) {
            Ok(loaded) => loaded,
            Err(CellError::Invalid { diagnostics }) => {
                prop_assert!(!diagnostics.is_empty(), "refused without a finding");
                tally.refused += 1;
                return Ok(());
            }
            Err(e) => return Err(TestCaseError::fail(format!("{e}"))),
        };
        let cell = &loaded.cell;
        let twin = match Twin::new(cell) {
            Ok(twin) => twin.with_time_bound(BOUND),
            Err(e) => {
                return Err(TestCaseError::fail(format!("a cell that loads has a twin: {e} ({perturbations:?})")));
            }
        };
        tally.evaluated += 1;
        // Each skill where nothing is assembled, each demonstrated step in its state, each transit from home.
        let mut queries: Vec<(AssemblyState, Option<Option<ipc_types::PartId>>, ipc_types::PartId)> = Vec::new();
        let mut state = AssemblyState::EMPTY;
        for &k in &cell.demonstrated_order {
            queries.push((AssemblyState::EMPTY, None, k));
            queries.push((state, None, k));
            queries.push((AssemblyState::EMPTY, Some(None), k));
            state = state.with(k);
        }
        for (state, transit, skill) in queries {
            let started = Instant::now();
            let evaluation = match transit {
                None => twin.evaluate_skill(state, skill),
                Some(from) => twin.evaluate_transit(state, from, skill),
            };
            let took = started.elapsed();
            tally.slowest = tally.slowest.max(took);
            tally.evaluations += 1;
            prop_assert!(took <= BOUND + MARGIN, "an evaluation took {took:?} ({perturbations:?})");
            if evaluation.outcome == Outcome::Error {
                tally.errors += 1;
                let m = &evaluation.evidence.message;
                tally.caught_panics += usize::from(m.contains("panicked"));
                tally.timeouts += usize::from(m.contains("time bound"));
            }
            // Determinism: the same pair gives the same answer again (skipped past the time bound, which is
            // wall-clock).
            if !evaluation.evidence.message.contains("time bound") {
                let again = match transit {
                    None => twin.evaluate_skill(state, skill),
                    Some(from) => twin.evaluate_transit(state, from, skill),
                };
                prop_assert_eq!(&again, &evaluation, "{:?}", perturbations);
            }
        }
        Ok(())
    });
    let tally = tally.into_inner();
    eprintln!("perturbed cells: {tally:?}");
    if let Err(e) = result {
        panic!("{e}");
    }
    assert_eq!(tally.cells, cases as usize);
    assert!(tally.refused > 0 && tally.evaluated > 0, "the generator reaches both sides: {tally:?}");
}
