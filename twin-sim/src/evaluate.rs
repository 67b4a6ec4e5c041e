//! The twin's façade: one skill, or one transit, in one assembly state, evaluated in the scene of its interaction
//! set (`locality.rs`), the full scene when the part leaves its settling box, and inside a guard that makes a panic,
//! a time-out or a non-finite number an `error` naming the stage. The walks themselves are `walk.rs` (a skill) and
//! `transit.rs`. Everything depends only on the cell, the state and the skill.

// A failure is an ordinary answer, not an exceptional path: its evidence travels by value.
#![allow(clippy::result_large_err)]

use ipc_types::cell::Cell;
use ipc_types::{AssemblyState, Evidence, EvidenceKind, Outcome, PartId};

use crate::clearance::Clearance;
use crate::failure::Failure;
use crate::guard::{self, Stage};
use crate::locality::Locality;
use crate::shapes::{Shapes, TwinError};
use crate::transit::walk_transit;
use crate::walk::{Scope, Stop, walk_skill};

/// What the twin says about one skill or transit.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub outcome: Outcome,
    pub evidence: Evidence,
    /// Simulated time the skill took (to the failure, if it failed).
    pub sim_time_s: f64,
    /// The skill's part left the region its interaction set bounds (`Locality`) while it settled, so this
    /// answer comes from the full scene, and the skill's set does not hold (the evidence says so too).
    pub full_scene_fallback: bool,
    /// The smallest distance measured between a moving piece and what it must not touch, when one came within
    /// the twin's clearance horizon (`Twin::clearance_horizon`) on the way to the answer.
    pub clearance: Option<Clearance>,
}

impl Evaluation {
    /// What a worker thread that panicked leaves for its pair: an error, never a success.
    pub(crate) fn did_not_finish() -> Evaluation {
        Evaluation {
            outcome: Outcome::Error,
            evidence: Evidence::new(EvidenceKind::SimulationError, "the evaluation did not finish"),
            sim_time_s: 0.0,
            full_scene_fallback: false,
            clearance: None,
        }
    }
}

/// The digital twin of one cell: shapes are prepared once, every evaluation builds its world afresh.
#[derive(Clone)]
pub struct Twin<'a> {
    cell: &'a Cell,
    shapes: Shapes<'a>,
    /// The interaction sets: which parts each evaluation's scene holds.
    locality: Locality,
    /// The longest one evaluation may take (`guard`): past it, the evaluation is an error.
    time_bound: std::time::Duration,
    /// Distances under this are measured and reported (0: nothing is measured).
    clearance_horizon: f64,
    /// The cell's perturbed copies (`uncertainty.rs`), in sample order: empty without an uncertainty, and then
    /// every evaluation is the nominal one alone.
    samples: Vec<Shapes<'a>>,
    /// Walks simulated by this twin and its clones: what a sample costs, counted rather than timed.
    walks: std::sync::Arc<std::sync::atomic::AtomicUsize>,
}

impl std::fmt::Debug for Twin<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Twin").field("cell", &self.cell.name).finish_non_exhaustive()
    }
}

impl<'a> Twin<'a> {
    pub fn new(cell: &'a Cell) -> Result<Twin<'a>, TwinError> {
        // Convex decomposition happens in parry: a shape it cannot handle is this cell's error, not a crash.
        guard::catch(guard::TIME_BOUND, || Twin::prepare(cell)).unwrap_or_else(|why| {
            Err(TwinError::Shape { name: "the cell's shapes".into(), why: format!("parry panicked: {why}") })
        })
    }

    fn prepare(cell: &'a Cell) -> Result<Twin<'a>, TwinError> {
        let shapes = Shapes::prepare(cell)?;
        let locality = Locality::compute(&shapes);
        let samples = match &cell.uncertainty {
            Some(u) => (0..u.samples).map(|i| crate::uncertainty::perturbed(&shapes, u, i, 1.0)).collect(),
            None => Vec::new(),
        };
        let mut twin = Twin {
            cell,
            shapes,
            locality,
            time_bound: guard::TIME_BOUND,
            clearance_horizon: 0.0,
            samples,
            walks: Default::default(),
        };
        if cell.tolerances.clearance > 0.0 {
            twin = twin.reporting_clearance();
        }
        Ok(twin)
    }

    /// The interaction set of every skill and transit (`locality`).
    pub fn locality(&self) -> &Locality {
        &self.locality
    }

    pub fn cell(&self) -> &Cell {
        self.cell
    }

    /// The same twin measuring every evaluation's clearance up to the cell's margin plus the locality's own margin
    /// (`locality::MARGIN`), even when the cell asks for no margin: what `eval` and `feasibility` show a worker.
    /// Only a clearance under the cell's margin is a failure; the horizon stops where the interaction sets do, so
    /// that a measured clearance is a function of the key too.
    pub fn reporting_clearance(mut self) -> Twin<'a> {
        self.clearance_horizon = self.cell.tolerances.clearance + crate::locality::MARGIN;
        self
    }

    /// The same twin measuring clearance up to `horizon` (never below [`Self::reporting_clearance`]'s): for one
    /// state in the full scene (`evaluate_skill_in_full_scene`), where no interaction set bounds what is near,
    /// as a report asks how near a flagged skill came. Outcomes do not change: only a pass under the cell's
    /// margin fails.
    pub fn measuring_clearance_up_to(self, horizon: f64) -> Twin<'a> {
        let mut twin = self.reporting_clearance();
        twin.clearance_horizon = twin.clearance_horizon.max(horizon);
        twin
    }

    /// Distances under this are measured (0: none).
    pub fn clearance_horizon(&self) -> f64 {
        self.clearance_horizon
    }

    /// The same twin judging the nominal cell alone, whatever its uncertainty: what the cell's figures were
    /// without one. Its interaction sets stay dilated by the uncertainty, so its keys are the uncertain twin's.
    pub fn nominal(mut self) -> Twin<'a> {
        self.samples.clear();
        self
    }

    /// How many walks (a skill or a transit in one copy of the cell, nominal or perturbed) this twin and its
    /// clones have simulated: a key under placement error is one or more of them.
    pub fn walks(&self) -> usize {
        self.walks.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Whether evaluations are also judged under the cell's placement error.
    pub fn judges_uncertainty(&self) -> bool {
        !self.samples.is_empty()
    }

    /// The same twin with another time bound per evaluation (the default, [`TIME_BOUND`](crate::TIME_BOUND), is
    /// far above what a plausible cell needs).
    pub fn with_time_bound(mut self, bound: std::time::Duration) -> Twin<'a> {
        self.time_bound = bound;
        self
    }

    /// Evaluates `skill` (the skill of that part) starting in `state`: in the scene of its interaction set, so the
    /// answer is that of the key `locality().skill_key(state, skill)`, the same as the full scene's.
    pub fn evaluate_skill(&self, state: AssemblyState, skill: PartId) -> Evaluation {
        self.evaluate_skill_after(state, skill, || {})
    }

    /// Evaluates `skill` in `state` in the scene of every part: the reference that locality is proved against.
    pub fn evaluate_skill_in_full_scene(&self, state: AssemblyState, skill: PartId) -> Evaluation {
        let nominal = self.full_scene_skill(&self.shapes, state, skill);
        let placed = self.skill_key(state, skill);
        self.under_samples(skill, placed, nominal, |shapes| self.full_scene_skill(shapes, state, skill))
    }

    fn full_scene_skill(&self, shapes: &Shapes<'_>, state: AssemblyState, skill: PartId) -> Evaluation {
        let settling = self.locality.skill_interaction(skill).and_then(|i| i.settling);
        let scope = Scope { members: AssemblyState::full(self.cell.part_count()), settling };
        self.evaluate_skill_scoped(shapes, state, skill, &scope, || {})
            .unwrap_or_else(|| self.unbounded(shapes, state, skill))
    }

    /// Evaluates `skill` in `state` with `first` run inside the evaluation's guard, before the scene is built: the
    /// simulator's test hook that panics there, as a library's bug would.
    pub fn evaluate_skill_after(&self, state: AssemblyState, skill: PartId, first: impl FnOnce()) -> Evaluation {
        let nominal = self.keyed_skill(&self.shapes, state, skill, first);
        let placed = self.skill_key(state, skill);
        self.under_samples(skill, placed, nominal, |shapes| self.keyed_skill(shapes, state, skill, || {}))
    }

    /// Every sample's evaluation of `skill` in `state`, whatever the nominal one answers, with the skill's part's
    /// offset (and the key's placed parts', under a placed error) in words: what `eval` shows. Empty without an
    /// uncertainty.
    pub fn sample_evaluations(&self, state: AssemblyState, skill: PartId) -> Vec<SampleEvaluation> {
        let Some(u) = &self.cell.uncertainty else { return Vec::new() };
        let placed = self.skill_key(state, skill);
        (0u32..)
            .zip(&self.samples)
            .map(|(index, shapes)| {
                let mut offset = crate::uncertainty::describe(u, index, skill.index(), 1.0);
                let moved = crate::uncertainty::describe_placed(self.cell, u, index, placed);
                if !moved.is_empty() {
                    offset = format!("{offset}; {moved}");
                }
                SampleEvaluation { index, offset, evaluation: self.keyed_skill(shapes, state, skill, || {}) }
            })
            .collect()
    }

    /// The largest position error `skill` survives in `state`, found by bisection of the scale of the declared
    /// error (kit position, angle and placed position alike) over the same seeded samples (`Accuracy`); None without an
    /// uncertainty.
    pub fn needs_accuracy(&self, state: AssemblyState, skill: PartId) -> Option<Accuracy> {
        let u = self.cell.uncertainty?;
        let nominal = self.keyed_skill(&self.shapes, state, skill, || {}).outcome.is_success();
        let required = u.required_samples();
        let survives = |scale: f64| -> bool {
            if !nominal || scale == 0.0 {
                return nominal;
            }
            // In sample order, stopping as soon as the count is decided either way: the answer is all samples'.
            let (mut passed, mut failed) = (0u32, 0u32);
            for i in 0..u.samples {
                let shapes = crate::uncertainty::perturbed(&self.shapes, &u, i, scale);
                if self.keyed_skill(&shapes, state, skill, || {}).outcome.is_success() {
                    passed += 1;
                } else {
                    failed += 1;
                }
                if passed >= required || failed > u.samples - required {
                    break;
                }
            }
            passed >= required
        };
        if !survives(0.0) {
            return Some(Accuracy::at(&u, 0.0, 0.0, false));
        }
        if survives(1.0) {
            return Some(Accuracy::at(&u, 1.0, 0.0, true));
        }
        let (mut good, mut bad) = (0.0f64, 1.0f64);
        for _ in 0..ACCURACY_STEPS {
            let mid = (good + bad) / 2.0;
            if survives(mid) {
                good = mid;
            } else {
                bad = mid;
            }
        }
        Some(Accuracy::at(&u, good, bad - good, false))
    }

    /// The placed parts `skill`'s evaluation in `state` sees: those of its key.
    fn skill_key(&self, state: AssemblyState, skill: PartId) -> AssemblyState {
        match self.locality.skill_interaction(skill) {
            Some(interaction) => AssemblyState(state.0 & interaction.set.0),
            None => state,
        }
    }

    /// The nominal evaluation judged again in every sample: it stands when enough samples succeed, and is
    /// otherwise the first failing sample's answer, saying so (with where the key's `placed` parts sit in it). A
    /// nominal failure is the answer as it is.
    fn under_samples(
        &self,
        skill: PartId,
        placed: AssemblyState,
        nominal: Evaluation,
        each: impl Fn(&Shapes<'a>) -> Evaluation,
    ) -> Evaluation {
        let Some(u) = &self.cell.uncertainty else { return nominal };
        if self.samples.is_empty() || !nominal.outcome.is_success() {
            return nominal;
        }
        // In sample order, stopping once so many have failed that the required share cannot be reached: the
        // outcome and the first failing sample are those of all samples, only the count of failures is of the
        // samples evaluated. A success needs every sample: its clearance is the least over all of them.
        let required = u.required_samples() as usize;
        let may_fail = self.samples.len().saturating_sub(required);
        let mut results: Vec<Evaluation> = Vec::with_capacity(self.samples.len());
        let mut failures = 0;
        for shapes in &self.samples {
            let e = each(shapes);
            failures += usize::from(!e.outcome.is_success());
            results.push(e);
            if failures > may_fail {
                break;
            }
        }
        let evaluated = results.len();
        let fallback = nominal.full_scene_fallback || results.iter().any(|e| e.full_scene_fallback);
        let failed: Vec<(usize, &Evaluation)> =
            results.iter().enumerate().filter(|(_, e)| !e.outcome.is_success()).collect();
        let passed = results.len() - failed.len();
        if passed >= required {
            // The least room among the nominal and the succeeding samples: the first of equal ones.
            let clearance = std::iter::once(&nominal)
                .chain(results.iter().filter(|e| e.outcome.is_success()))
                .filter_map(|e| e.clearance.clone())
                .fold(None, |best: Option<Clearance>, c| match best {
                    Some(b) if b.distance <= c.distance => Some(b),
                    _ => Some(c),
                });
            return Evaluation { full_scene_fallback: fallback, clearance, ..nominal };
        }
        let Some((index, first)) = failed.first() else { return nominal };
        let mut evaluation = (*first).clone();
        evaluation.full_scene_fallback = fallback;
        let mut offsets = format!(
            "{}'s {}",
            self.cell.parts.get(skill.index()).map_or("the part", |p| p.name.as_str()),
            crate::uncertainty::describe(u, *index as u32, skill.index(), 1.0),
        );
        let placed = crate::uncertainty::describe_placed(self.cell, u, *index as u32, placed);
        if !placed.is_empty() {
            offsets = format!("{offsets}; {placed}");
        }
        let count = if evaluated < self.samples.len() {
            format!(
                "stopped after {evaluated} of {} samples: {} failed, so fewer than {required} can succeed",
                u.samples,
                failed.len()
            )
        } else {
            format!("{} of {} samples failed; {required} must succeed", failed.len(), u.samples)
        };
        evaluation.evidence.message = format!(
            "under placement error, sample {} of {} ({offsets}): {} ({count})",
            index + 1,
            u.samples,
            evaluation.evidence.message,
        );
        evaluation
    }

    fn keyed_skill(
        &self,
        shapes: &Shapes<'_>,
        state: AssemblyState,
        skill: PartId,
        first: impl FnOnce(),
    ) -> Evaluation {
        let scope = match self.locality.skill_interaction(skill) {
            Some(interaction) => Scope { members: interaction.set, settling: interaction.settling },
            None => Scope { members: AssemblyState::full(self.cell.part_count()), settling: None },
        };
        let key = AssemblyState(state.0 & scope.members.0);
        self.evaluate_skill_scoped(shapes, key, skill, &scope, first)
            .unwrap_or_else(|| self.unbounded(shapes, state, skill))
    }

    /// The evaluation of a part that left its settling box: the full scene, and a settling world of every solid.
    fn unbounded(&self, shapes: &Shapes<'_>, state: AssemblyState, skill: PartId) -> Evaluation {
        tracing::debug!(skill = skill.0, state = state.0, "the part left its interaction region: full scene");
        let scope = Scope { members: AssemblyState::full(self.cell.part_count()), settling: None };
        let mut evaluation =
            self.evaluate_skill_scoped(shapes, state, skill, &scope, || {}).unwrap_or_else(unreachable_region);
        evaluation.full_scene_fallback = true;
        let note = "simulated in the full scene: the part left the region its interaction set bounds";
        if evaluation.evidence.kind == EvidenceKind::None {
            evaluation.evidence = Evidence::new(EvidenceKind::None, note);
        } else {
            evaluation.evidence.message = format!("{} ({note})", evaluation.evidence.message);
        }
        evaluation
    }

    /// None when the part left `scope`'s settling box: the answer needs a wider scene.
    fn evaluate_skill_scoped(
        &self,
        shapes: &Shapes<'_>,
        state: AssemblyState,
        skill: PartId,
        scope: &Scope,
        first: impl FnOnce(),
    ) -> Option<Evaluation> {
        self.walks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let stage = std::cell::Cell::new(Stage::Scene);
        let mut sim_time = 0.0;
        let closest = std::cell::RefCell::new(None);
        let run = guard::catch(self.time_bound, || {
            first();
            walk_skill(shapes, self.clearance_horizon, state, skill, scope, &mut sim_time, &stage, &closest)
        });
        let run = match run {
            Ok(Err(Stop::LeftRegion)) => return None,
            Ok(Err(Stop::Failed(failure))) => Ok(Err(failure)),
            Ok(Ok(())) => Ok(Ok(())),
            Err(panic) => Err(panic),
        };
        Some(conclude(run, sim_time, stage.get(), closest.into_inner()))
    }

    /// Evaluates the straight transit from the end of `from` (or from home) to the start of `to`, in `state`, in
    /// the scene of its interaction set.
    pub fn evaluate_transit(&self, state: AssemblyState, from: Option<PartId>, to: PartId) -> Evaluation {
        let members = self.locality.transit_set(from, to);
        let key = AssemblyState(state.0 & members.0);
        let nominal = self.evaluate_transit_scoped(&self.shapes, key, from, to, members);
        self.under_samples(to, key, nominal, |shapes| self.evaluate_transit_scoped(shapes, key, from, to, members))
    }

    /// Evaluates the transit in the scene of every part: the reference that locality is proved against.
    pub fn evaluate_transit_in_full_scene(&self, state: AssemblyState, from: Option<PartId>, to: PartId) -> Evaluation {
        let members = AssemblyState::full(self.cell.part_count());
        let nominal = self.evaluate_transit_scoped(&self.shapes, state, from, to, members);
        let placed = AssemblyState(state.0 & self.locality.transit_set(from, to).0);
        self.under_samples(to, placed, nominal, |shapes| self.evaluate_transit_scoped(shapes, state, from, to, members))
    }

    fn evaluate_transit_scoped(
        &self,
        shapes: &Shapes<'_>,
        state: AssemblyState,
        from: Option<PartId>,
        to: PartId,
        members: AssemblyState,
    ) -> Evaluation {
        self.walks.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut sim_time = 0.0;
        let mut closest = None;
        let run = guard::catch(self.time_bound, || {
            walk_transit(shapes, self.clearance_horizon, state, from, to, members, &mut sim_time, &mut closest)
        });
        conclude(run, sim_time, Stage::Transit, closest)
    }
}

/// One sample's evaluation, for a worker reading which perturbation a skill does not survive.
#[derive(Debug, Clone)]
pub struct SampleEvaluation {
    /// From 0, in the order the cell's seed draws them.
    pub index: u32,
    /// The skill's part's offset in this sample, and the key's placed parts' under a placed error, in words.
    pub offset: String,
    pub evaluation: Evaluation,
}

/// How much placement error one skill in one key survives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    /// The largest kit position error (the declared one scaled, the angle and the placed position with it) under
    /// which enough samples succeed, metres; the declared position when the skill survives all of it, 0 when it
    /// fails nominally.
    pub position_m: f64,
    /// How far above `position_m` the bisection could not tell (0 at either end).
    pub resolution_m: f64,
    /// The placed parts' error at the same scale, metres (0 without a placed error).
    pub placed_position_m: f64,
    /// The share of the declared error survived, in [0, 1]: what tells two keys' needs apart whichever of the
    /// errors is declared.
    pub scale: f64,
    pub survives_declared: bool,
}

impl Accuracy {
    /// The declared error `u` scaled by `scale`, the bisection unable to tell `resolution` (a scale) above it.
    fn at(u: &ipc_types::cell::Uncertainty, scale: f64, resolution: f64, survives_declared: bool) -> Accuracy {
        Accuracy {
            position_m: scale * u.position,
            resolution_m: resolution * u.position,
            placed_position_m: scale * u.placed_position,
            scale,
            survives_declared,
        }
    }
}

/// Halvings of the declared error's scale `needs_accuracy` makes: to 1/64 of the declared position.
const ACCURACY_STEPS: usize = 6;

/// The full scene has no settling box, so its evaluation always answers.
fn unreachable_region() -> Evaluation {
    Evaluation {
        outcome: Outcome::Error,
        evidence: Evidence::new(EvidenceKind::SimulationError, "the full scene's evaluation asked for a wider scene"),
        sim_time_s: 0.0,
        full_scene_fallback: true,
        clearance: None,
    }
}

/// The evaluation's answer from how its run ended: a panic, or a non-finite number in what it would answer, is an
/// `error` that names the stage, never a result built on it.
fn conclude(
    run: Result<Result<(), Failure>, String>,
    sim_time_s: f64,
    stage: Stage,
    clearance: Option<Clearance>,
) -> Evaluation {
    if let Some(bound) = guard::timed_out() {
        return stage_error(
            stage,
            format!("the evaluation ran past its time bound of {} s while {stage}", bound.as_secs_f64()),
        );
    }
    let (outcome, evidence) = match run {
        Ok(Ok(())) => (Outcome::Success, Evidence::none()),
        Ok(Err(failure)) => failure,
        Err(panic) => return stage_error(stage, format!("the simulation panicked while {stage}: {panic}")),
    };
    if let Some((name, value)) = guard::first_non_finite(numbers(sim_time_s, &evidence)) {
        return stage_error(stage, format!("the simulation produced a non-finite {name} ({value}) while {stage}"));
    }
    if let Some(c) = &clearance
        && !c.distance.is_finite()
    {
        return stage_error(
            stage,
            format!("the simulation produced a non-finite clearance ({}) while {stage}", c.distance),
        );
    }
    Evaluation { outcome, evidence, sim_time_s, full_scene_fallback: false, clearance }
}

/// An `error` whose evidence names the stage where the simulation could not go on: no time, no clearance.
fn stage_error(stage: Stage, message: String) -> Evaluation {
    let mut e = Evidence::new(EvidenceKind::SimulationError, message);
    e.segment = stage.segment();
    e.waypoint = stage.waypoint();
    Evaluation { outcome: Outcome::Error, evidence: e, sim_time_s: 0.0, full_scene_fallback: false, clearance: None }
}

/// Every number an evaluation answers, named as an operator reads it.
fn numbers(sim_time_s: f64, e: &Evidence) -> Vec<(&'static str, f64)> {
    let mut out = vec![("simulated time", sim_time_s)];
    let optional = [
        ("time of impact", e.time_of_impact),
        ("penetration depth", e.depth),
        ("gripper opening", e.gripper_opening),
        ("position error", e.position_error),
        ("angle error", e.angle_error),
        ("clearance", e.clearance),
    ];
    out.extend(optional.into_iter().filter_map(|(name, v)| v.map(|v| (name, v))));
    for (name, pose) in [("gripper pose", e.gripper_pose), ("part pose", e.part_pose)] {
        if let Some(p) = pose {
            out.extend(p.position.iter().chain(&p.quaternion_wxyz).map(|v| (name, *v)));
        }
    }
    out
}
