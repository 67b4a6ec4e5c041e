//! `twinplan run`: the whole process set on this machine, as children of this binary: the controller simulator
//! (with `--robot sim`, the default), the bridge, N twin simulators and the planner, each logging to its own file
//! under `DATA/logs/`, supervised as systemd would (a role that dies is restarted with back-off, and counted),
//! stopped cleanly at the end or on Ctrl-C. Then it says what a user wants to know: the demonstrated order and why
//! it fails, the learned plan, its time against the first physical episode's plan and (with the simulated robot)
//! against the optimum.
//!
//! With `--robot sim`, the controller simulator is seeded so that its robot is the one of
//! `twinplan experiment --seed S`'s run 0: the process set and the in-process experiment learn the same plan.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use controller_sim::TimingModel;
use ipc_types::{AssemblyState, PartId};
use planner::{CellKey, RunSeeds, Strategy};
use planner_daemon::{PHASE2_LOG, Phase2Line};
use planner_experiment::{CONVERGED_TOLERANCE, Truth, converged_from, keyed_truth, regret_pct};
use serde::Serialize;
use twin_sim::Twin;

use super::load_cell;
use super::planner::PlannerSummary;
use crate::Outcome;
use crate::cli::{Format, Global, Reset, Robot, RunArgs};
use crate::exit::Failure;
use crate::output::emit;
use crate::roles::{BridgeRole, Child, ControllerSimRole, GlobalOptions, PlannerRole, Role, SimRole};
use crate::supervisor::{Event, Restart, Supervisor, log_path};

#[derive(Debug, Serialize)]
struct RunReport {
    cell: String,
    data: String,
    strategy: String,
    seed: u64,
    phase1: Phase1Keys,
    phase2: Phase2Keys,
    plan: Vec<String>,
    plan_expected_time_s: Option<f64>,
    /// The first physical episode's greedy plan and its time: the paper's comparison.
    first_plan: Vec<String>,
    first_plan_expected_time_s: Option<f64>,
    /// Simulated robot only: the first plan's true expected time (what the improvement compares, with the final
    /// plan's true time).
    first_plan_true_time_s: Option<f64>,
    improvement_over_first_pct: Option<f64>,
    /// Simulated robot only: the fastest feasible plan's true expected time, and the learned plan's.
    optimal_time_s: Option<f64>,
    optimal_plan: Option<Vec<String>>,
    plan_true_time_s: Option<f64>,
    regret_pct: Option<f64>,
    /// Simulated robot only: the fastest plan that avoids every pair flagged by the end (by operators, or by the
    /// learning when a skill failed on the robot), and the learned plan against it: the learning band.
    optimal_allowed_time_s: Option<f64>,
    regret_allowed_pct: Option<f64>,
    /// Simulated robot, with supply lines only: the time the learned plan waits for parts per assembly, and the
    /// same for the plan that ignores arrivals (the fastest by the skills' times alone, followed blindly), with its
    /// time waits included.
    plan_waited_s: Option<f64>,
    ignoring_arrivals_waited_s: Option<f64>,
    ignoring_arrivals_time_s: Option<f64>,
    flagged_pairs: usize,
    demonstrated: Demonstrated,
    infeasible_executed: u64,
    dead_ends_entered: Option<u64>,
    /// Physical episodes that sent the robot no skill (a run that has any exits 1).
    empty_episodes: u64,
    /// Simulated robot only: whether the optimum above is proven (false: the best plan the search found in its
    /// limits, at most `optimum_gap_pct` above the true one).
    optimum_proven: Option<bool>,
    optimum_gap_pct: Option<f64>,
    /// The learner's proof for its plan under its own estimate: no plan is faster than this bound, and whether the
    /// plan is the fastest.
    plan_lower_bound_s: Option<f64>,
    plan_proven: Option<bool>,
    sim_restarts: u32,
    role_restarts: u32,
    evaluations_recorded_twice: u64,
    samples_recorded_twice: u64,
    /// Measured times the planner did not learn (failed their checks, or results it did not send), each with its
    /// reason in the journal (`twinplan journal`).
    samples_rejected: u64,
    /// Pairs the journal holds as `error` (the simulation could not run them), in words, with their cause.
    simulation_errors: Vec<String>,
    /// Every skill the controller stopped, in the order they happened.
    protective_stops: Vec<StopKeys>,
    /// How the planner ended (`no valid sequence` when the twin found no order that assembles every part).
    planner_end: String,
    wall_s: f64,
}

#[derive(Debug, Serialize)]
struct StopKeys {
    skill: String,
    assembled: Vec<String>,
    episode: u64,
}

#[derive(Debug, Serialize)]
struct Phase1Keys {
    evaluations: usize,
    episodes: u64,
}

#[derive(Debug, Serialize)]
struct Phase2Keys {
    episodes: u64,
    converged_episode: Option<u64>,
}

#[derive(Debug, Serialize)]
struct Demonstrated {
    order: Vec<String>,
    feasible: bool,
    first_failure: Option<usize>,
    why: Option<String>,
}

/// The simulated robot's seed: the same as experiment run 0's.
fn controller_seeds(seed: u64) -> (u64, u64) {
    (seed, RunSeeds::of(seed, 0).robot_noise)
}

fn stop_flag() -> Result<Arc<AtomicBool>, Failure> {
    let flag = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&flag))
            .map_err(|e| Failure::Internal(anyhow!("cannot handle signal {signal}: {e}")))?;
    }
    Ok(flag)
}

fn internal(e: anyhow::Error) -> Failure {
    Failure::Internal(e)
}

/// Waits for the controller simulator's first stdout line, its address.
fn controller_address(stdout: &Path, sup: &mut Supervisor) -> Result<String, Failure> {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if let Ok(text) = std::fs::read_to_string(stdout)
            && let Some(line) = text.lines().next()
            && text.contains('\n')
        {
            return Ok(line.trim().to_string());
        }
        for e in sup.poll().map_err(internal)? {
            if let Event::Died { role, status } = e {
                return Err(Failure::Failed(anyhow!("{role} ended before listening ({status}); see its log")));
            }
        }
        if Instant::now() > deadline {
            return Err(Failure::Failed(anyhow!("the controller simulator printed no address in 30 s")));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn run(global: &Global, args: &RunArgs) -> Outcome {
    let started = Instant::now();
    let (loaded, source) = load_cell(global)?;
    let cell = &loaded.cell;
    let strategy: Strategy = args.strategy.into();
    if !(args.time_scale.is_finite() && args.time_scale > 0.0) {
        return Err(Failure::BadInput(anyhow!("--time-scale {}: give a positive factor", args.time_scale)));
    }
    if args.sims == 0 {
        return Err(Failure::BadInput(anyhow!("--sims 0: the planner needs at least one simulator")));
    }
    let data = match &args.data {
        Some(d) => d.clone(),
        None => PathBuf::from(format!("twinplan-run-{}", std::process::id())),
    };
    let logs = data.join("logs");
    std::fs::create_dir_all(&logs).with_context(|| format!("cannot create {}", logs.display())).map_err(internal)?;
    let binary = std::env::current_exe().context("cannot find this binary").map_err(internal)?;

    let mut env: Vec<(String, String)> = Vec::new();
    if let Ok(root) = std::env::var("TWINPLAN_IPC_ROOT") {
        env.push(("TWINPLAN_IPC_ROOT".into(), root));
    }
    // The roles' logs are files: they say what each did (info), unless the user chose otherwise.
    env.push(("TWINPLAN_LOG".into(), std::env::var("TWINPLAN_LOG").unwrap_or_else(|_| "info".into())));
    let stop = stop_flag()?;
    let mut sup = Supervisor::new(binary, env);

    let simulated = args.robot == Robot::Sim;
    if !simulated && !args.fault.is_empty() {
        return Err(Failure::BadInput(anyhow!("--fault: only the simulated robot (--robot sim) injects faults")));
    }
    let controller = if simulated {
        let out = logs.join("controller-sim.out");
        let role = controller_sim_child(global, args, &data).argv().map_err(internal)?;
        sup.start("controller-sim", role, log_path(&logs, "controller-sim"), Some(out.clone()), Restart::Never)
            .map_err(internal)?;
        controller_address(&out, &mut sup)?
    } else {
        args.robot.to_string()
    };
    tracing::info!(cell = %source, controller = %controller, data = %data.display(), "starting the process set");
    let bridge = bridge_child(global, controller, &data).argv().map_err(internal)?;
    sup.start("bridge", bridge, log_path(&logs, "bridge"), None, Restart::Always).map_err(internal)?;
    for i in 0..args.sims {
        let name = format!("sim-{i}");
        let sim = sim_child(global, i).argv().map_err(internal)?;
        sup.start(&name, sim, log_path(&logs, &name), None, Restart::Always).map_err(internal)?;
    }
    let planner_json = logs.join("planner.json");
    let planner = planner_child(global, args, &data).argv().map_err(internal)?;
    sup.start("planner", planner, log_path(&logs, "planner"), Some(planner_json.clone()), Restart::OnFailure)
        .map_err(internal)?;

    let bar = crate::progress::bar(global, "physical episodes", args.episodes);
    let terminal = global.format == Format::Text && std::io::stderr().is_terminal();
    let plain = crate::progress::plain(global);
    let phase2_log = data.join(PHASE2_LOG);
    if plain {
        eprintln!("twinplan run: phase 1: the twin learns which skill is possible where (logs in {})", logs.display());
    }
    let mut told = 0usize;
    let planner_status = loop {
        if stop.load(Ordering::Relaxed) {
            bar.finish_and_clear();
            sup.stop(&["planner", "bridge"]);
            return Err(Failure::Failed(anyhow!(
                "stopped by a signal; the data folder {} keeps the run",
                data.display()
            )));
        }
        let mut ended = None;
        for e in sup.poll().map_err(internal)? {
            match e {
                Event::Ended { role, status } if role == "planner" => ended = Some(status),
                Event::Ended { role, status } => {
                    bar.finish_and_clear();
                    sup.stop(&["planner", "bridge"]);
                    let log = log_path(&logs, &role);
                    if status.code() == Some(i32::from(crate::exit::EXHAUSTED)) {
                        return Err(Failure::Exhausted(anyhow!(
                            "{role} ran out of {} and was not restarted; see {}",
                            exhausted_resource(&data),
                            log.display()
                        )));
                    }
                    if status.code() == Some(4) {
                        return Err(Failure::Refused(anyhow!(
                            "{role} was refused (another process holds its service: a second run on this prefix?); see {}",
                            log.display()
                        )));
                    }
                    return Err(Failure::Failed(anyhow!("{role} ended ({status}); see {}", log.display())));
                }
                Event::Died { .. } => {}
            }
        }
        if let Some(status) = ended {
            break status;
        }
        if terminal {
            let done = std::fs::read_to_string(&phase2_log).map_or(0, |t| t.lines().count() as u64);
            bar.set_position(done);
        }
        if plain {
            told = tell_episodes(cell, &phase2_log, told, args.episodes);
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    bar.finish_and_clear();
    if plain {
        // The last episode's line may have come with the planner's end.
        tell_episodes(cell, &phase2_log, told, args.episodes);
    }
    sup.stop(&["bridge", "controller-sim"]);
    if planner_status.code() == Some(i32::from(crate::exit::EXHAUSTED)) {
        return Err(Failure::Exhausted(anyhow!(
            "the planner ran out of {}; what it journalled is kept; see {}",
            exhausted_resource(&data),
            log_path(&logs, "planner").display()
        )));
    }
    if planner_status.code() == Some(4) {
        return Err(Failure::Refused(anyhow!(
            "the planner was refused (another planner runs on this prefix or data folder); see {}",
            log_path(&logs, "planner").display()
        )));
    }
    // Exit 1 is the planner's verdict that no complete plan exists; its summary says so, and so does the report.
    if !planner_status.success() && planner_status.code() != Some(1) {
        return Err(Failure::Failed(anyhow!(
            "the planner ended {planner_status}; see {}",
            log_path(&logs, "planner").display()
        )));
    }
    let summary: PlannerSummary = std::fs::read_to_string(&planner_json)
        .map_err(anyhow::Error::from)
        .and_then(|t| serde_json::from_str(&t).map_err(anyhow::Error::from))
        .with_context(|| format!("the planner's summary {}", planner_json.display()))
        .map_err(internal)?;
    let report = build_report(cell, &data, args, strategy.name(), &summary, &sup, simulated, started)?;
    emit(global, &report, print_text)?;
    if let Some(why) = unfinished(&report) {
        return Err(Failure::shown(Failure::Failed(anyhow!(why))));
    }
    Ok(())
}

/// Why the run did not do its job, where it did not: no complete plan, or episodes that sent the robot nothing.
fn unfinished(r: &RunReport) -> Option<String> {
    if matches!(r.planner_end.as_str(), "no valid sequence" | "no complete plan") {
        return Some(format!("{}: the robot has no order that assembles every part", r.planner_end));
    }
    (r.empty_episodes > 0).then(|| format!("{} physical episodes sent the robot nothing", r.empty_episodes))
}

/// The global options every child gets: this run's cell and prefix; a child's own output is text unless it is read
/// as a document.
fn child_global(global: &Global, format: Format) -> GlobalOptions {
    GlobalOptions { cell: global.cell.clone(), format, ipc_prefix: global.ipc_prefix.clone() }
}

/// The simulated controller, on free ports, as the robot of `experiment --seed S`'s run 0.
fn controller_sim_child(global: &Global, args: &RunArgs, data: &Path) -> Child {
    let (seed, noise_seed) = controller_seeds(args.seed);
    Child {
        global: child_global(global, Format::Text),
        role: Role::ControllerSim(ControllerSimRole {
            listen: "127.0.0.1:0".into(),
            time_scale: args.time_scale,
            seed,
            noise_seed: Some(noise_seed),
            log: Some(data.join("controller-runs.jsonl")),
            fault: args.fault.clone(),
        }),
    }
}

fn bridge_child(global: &Global, controller: String, data: &Path) -> Child {
    Child {
        global: child_global(global, Format::Text),
        role: Role::Bridge(BridgeRole { controller, data: data.to_path_buf() }),
    }
}

fn sim_child(global: &Global, instance: u32) -> Child {
    Child { global: child_global(global, Format::Text), role: Role::Sim(SimRole { instance }) }
}

/// The planner, its summary a JSON document on stdout for the run's report.
/// Which resource a role that exited with the resource status most likely ran out of, in words: the disk when
/// the data folder's file system has (next to) nothing left, which the role itself may have had no room to log.
fn exhausted_resource(data: &Path) -> String {
    match rustix::fs::statvfs(data) {
        Ok(fs) if fs.f_bavail.saturating_mul(fs.f_frsize) < FULL_BELOW_BYTES => format!(
            "disk space: the file system of {} has {} bytes left",
            data.display(),
            fs.f_bavail.saturating_mul(fs.f_frsize)
        ),
        _ => "a resource (memory or open files; the data folder's disk has room)".to_string(),
    }
}

/// Free bytes under which a data folder's disk counts as full: less than a journal record and a log line need.
const FULL_BELOW_BYTES: u64 = 64 * 1024;

fn planner_child(global: &Global, args: &RunArgs, data: &Path) -> Child {
    Child {
        global: child_global(global, Format::Json),
        role: Role::Planner(PlannerRole {
            data: data.to_path_buf(),
            seed: args.seed,
            episodes: args.episodes,
            strategy: args.strategy,
            // The simulated robot's products are virtual; a real cell's come off by hand.
            reset: if args.robot == Robot::Sim { Reset::Auto } else { Reset::Operator },
        }),
    }
}

#[allow(clippy::too_many_arguments)]
fn build_report(
    cell: &ipc_types::Cell,
    data: &Path,
    args: &RunArgs,
    strategy: &str,
    summary: &PlannerSummary,
    sup: &Supervisor,
    simulated: bool,
    started: Instant,
) -> Result<RunReport, Failure> {
    let names = |plan: &[PartId]| plan.iter().map(|k| cell.part(*k).name.clone()).collect::<Vec<_>>();
    let lines: Vec<Phase2Line> = std::fs::read_to_string(data.join(PHASE2_LOG))
        .unwrap_or_default()
        .lines()
        .map(serde_json::from_str)
        .collect::<Result<_, _>>()
        .context("phase2.jsonl")
        .map_err(internal)?;
    let plan_of = |l: &Phase2Line| l.plan.iter().map(|&k| PartId(k)).collect::<Vec<_>>();

    // The twin's own verdict on the demonstrated order, and (simulated robot) the truth to measure against.
    let twin = Twin::new(cell).map_err(|e| internal(e.into()))?;
    let run_data = run_report::data::read(data).map_err(|e| internal(e.into()))?;
    let demonstrated = demonstrated(cell, &run_data, &twin);
    let timing = TimingModel::new(cell, controller_seeds(args.seed).0);
    let key = CellKey::of(cell);
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let gamma = planner::Hyperparameters::default().phase2.gamma;
    let supply = planner::Supply::of(cell);
    let truth = simulated.then(|| keyed_truth(&twin, key, &timing, gamma, jobs, &|_, _| ()));
    // The plan that ignores arrivals: the fastest by the skills' times alone, before the supply is known.
    let ignoring_arrivals = truth.as_ref().filter(|_| supply.waits()).and_then(|t| t.optimum.fastest.clone());
    let truth = truth.map(|t| t.with_supply(supply, &timing));
    let true_time = |plan: &[PartId]| truth.as_ref()?.expected_time(&timing, plan);
    let optimal = truth.as_ref().and_then(|t| t.optimum.fastest.clone());
    let flags: std::collections::BTreeSet<(AssemblyState, PartId)> = summary
        .phase2
        .as_ref()
        .map(|p| p.flags.iter().map(|(s, k)| (AssemblyState(*s), PartId(*k))).collect())
        .unwrap_or_default();
    let allowed = truth.as_ref().and_then(|t| t.fastest_without(&timing, &flags));
    let plan: Vec<PartId> = lines.last().map(plan_of).unwrap_or_default();
    let first_plan: Vec<PartId> = lines.first().map(plan_of).unwrap_or_default();
    let per_episode: Vec<Option<f64>> = lines.iter().map(|l| true_time(&plan_of(l))).collect();
    let converged = optimal.as_ref().and_then(|o| converged_from(&per_episode, o.cost, CONVERGED_TOLERANCE));
    let dead_ends =
        truth.as_ref().map(|t| lines.iter().filter(|l| t.entered_dead_end(&timing, &l.physical)).count() as u64);
    // The planner's daemon always runs the pre-trained variant (the twin's map first).
    let infeasible = lines.iter().map(|l| l.physical.infeasible_executed(true)).sum();
    let (p2, first_time) = (summary.phase2.as_ref(), true_time(&first_plan));
    let inspection = journal_integrity(data)?;
    let integrity = &inspection.integrity;
    let samples_rejected = inspection.samples_rejected;
    let plan_true = true_time(&plan);
    let measured_plan_time = p2.and_then(|p| p.plan_expected_time_s);
    // The first plan's time as the final one's: the planner's means of every time measured (the report's figure).
    let measured_first_time =
        run_report::data::completion_time(&run_data.timings(u64::MAX), &first_plan, &planner::Supply::of(cell));
    // The paper compares the final plan with the first episode's, both under the same clock: the truth when the
    // robot is simulated, the planner's measurements otherwise.
    let (final_t, first_t) = match (plan_true, first_time) {
        (Some(a), Some(b)) => (Some(a), Some(b)),
        _ => (measured_plan_time, measured_first_time),
    };
    Ok(RunReport {
        cell: cell.name.clone(),
        data: data.display().to_string(),
        strategy: strategy.to_string(),
        seed: args.seed,
        phase1: Phase1Keys {
            evaluations: summary.phase1.evaluations,
            episodes: p2.map_or(summary.phase1.episodes, |p| p.phase1_episodes),
        },
        phase2: Phase2Keys { episodes: p2.map_or(0, |p| p.episodes), converged_episode: converged },
        plan: names(&plan),
        plan_expected_time_s: measured_plan_time,
        first_plan: names(&first_plan),
        first_plan_expected_time_s: measured_first_time,
        first_plan_true_time_s: first_time,
        improvement_over_first_pct: final_t.zip(first_t).map(|(a, b)| 100.0 * (b - a) / b),
        optimal_time_s: optimal.as_ref().map(|o| o.cost),
        optimal_plan: optimal.as_ref().map(|o| names(&o.skills)),
        plan_true_time_s: plan_true,
        regret_pct: plan_true.zip(optimal.as_ref()).map(|(t, o)| regret_pct(t, o.cost)),
        optimal_allowed_time_s: allowed.as_ref().map(|o| o.cost),
        regret_allowed_pct: plan_true.zip(allowed.as_ref()).map(|(t, o)| regret_pct(t, o.cost)),
        plan_waited_s: truth.as_ref().filter(|_| ignoring_arrivals.is_some()).map(|t| t.waited(&timing, &plan)),
        ignoring_arrivals_waited_s: truth
            .as_ref()
            .zip(ignoring_arrivals.as_ref())
            .map(|(t, p)| t.waited(&timing, &p.skills)),
        ignoring_arrivals_time_s: truth
            .as_ref()
            .zip(ignoring_arrivals.as_ref())
            .map(|(t, p)| t.completion(&timing, &p.skills)),
        flagged_pairs: flags.len(),
        demonstrated,
        infeasible_executed: infeasible,
        dead_ends_entered: dead_ends,
        empty_episodes: lines.iter().filter(|l| l.physical.steps.is_empty()).count() as u64,
        optimum_proven: truth.as_ref().map(Truth::optimum_proven),
        optimum_gap_pct: truth.as_ref().and_then(Truth::optimum_gap_pct),
        plan_lower_bound_s: lines.last().and_then(|l| l.plan_lower_bound_s),
        plan_proven: lines.last().map(|l| l.plan_proven),
        sim_restarts: sup.restarts("sim-"),
        role_restarts: sup.restarts(""),
        evaluations_recorded_twice: integrity.evaluations_recorded_twice,
        samples_recorded_twice: integrity.samples_recorded_twice,
        samples_rejected,
        simulation_errors: run_report::simulation_errors(cell, &run_data),
        protective_stops: inspection
            .protective_stops
            .iter()
            .map(|p| StopKeys { skill: p.skill.clone(), assembled: p.assembled.clone(), episode: p.episode })
            .collect(),
        planner_end: summary.end.clone(),
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// Writes one plain line on stderr per physical episode in `phase2.jsonl` after the first `told` (and the start of
/// phase 2 before the first); returns how many are told. A line being written is left for the next look.
fn tell_episodes(cell: &ipc_types::Cell, phase2_log: &Path, told: usize, episodes: u64) -> usize {
    let Ok(text) = std::fs::read_to_string(phase2_log) else { return told };
    let whole = text.lines().take(text.matches('\n').count()).collect::<Vec<_>>();
    for line in whole.iter().skip(told) {
        let Ok(line) = serde_json::from_str::<Phase2Line>(line) else { continue };
        if line.episode == 1 {
            eprintln!("twinplan run: phase 2: the robot assembles, {episodes} episodes");
        }
        let plan: Vec<&str> =
            line.plan.iter().filter_map(|&k| cell.parts.get(usize::from(k))).map(|p| p.name.as_str()).collect();
        let how = if line.physical.completed { "assembled" } else { "not assembled" };
        eprintln!(
            "twinplan run: episode {} of {episodes}: {how} in {:.2} s; plan {}",
            line.episode,
            line.physical.total_time_s,
            plan.join(planner_daemon::PLAN_SEPARATOR)
        );
    }
    whole.len().max(told)
}

/// The demonstrated order, judged as the report judges it: the journal's answers, the twin's where it has none.
fn demonstrated(cell: &ipc_types::Cell, run: &run_report::data::RunData, twin: &Twin<'_>) -> Demonstrated {
    let order: Vec<String> = cell.demonstrated_order.iter().map(|k| cell.part(*k).name.clone()).collect();
    match run_report::demonstrated(cell, run, twin) {
        Some(f) => {
            let k = cell.demonstrated_order[f.index];
            Demonstrated {
                order,
                feasible: false,
                first_failure: Some(f.index),
                why: Some(format!("{} ({}): {}", cell.part(k).name, f.outcome, f.evidence.message)),
            }
        }
        None => Demonstrated { order, feasible: true, first_failure: None, why: None },
    }
}

/// The journal's integrity verdict, as `twinplan journal` gives it: a result is recorded once, whichever simulator
/// answered it, and a measured skill once, whatever was killed when.
fn journal_integrity(data: &Path) -> Result<planner_daemon::journal::Inspection, Failure> {
    let path = data.join(planner_daemon::journal::FILE_NAME);
    let seen = planner_daemon::journal::inspect(&path, None)
        .with_context(|| format!("reading {}", path.display()))
        .map_err(internal)?;
    for r in &seen.rejected {
        tracing::warn!(request = r.request_id, skill = %r.skill, seconds = r.seconds, reason = %r.reason,
            "a measured time was not learned");
    }
    Ok(seen)
}

fn print_text(r: &RunReport) {
    print!("{}", text(r));
}

/// The run's report for people: steps and episodes counted from 1 (the JSON document's `first_failure` is an
/// index), "not yet" and "-" where the document has null.
fn text(r: &RunReport) -> String {
    let mut out = format!("cell {} ({} strategy, seed {}), data in {}\n", r.cell, r.strategy, r.seed, r.data);
    let d = &r.demonstrated;
    out += &match (&d.why, d.first_failure) {
        (Some(why), Some(i)) => {
            format!(
                "demonstrated order {}: fails at step {} ({why})\n",
                d.order.join(planner_daemon::PLAN_SEPARATOR),
                i + 1
            )
        }
        _ => format!("demonstrated order {}: feasible\n", d.order.join(planner_daemon::PLAN_SEPARATOR)),
    };
    out += &format!(
        "phase 1: {} twin episodes, {} evaluations; phase 2: {} physical episodes\n",
        r.phase1.episodes, r.phase1.evaluations, r.phase2.episodes
    );
    if r.plan.is_empty() && matches!(r.planner_end.as_str(), "no valid sequence" | "no complete plan") {
        out += "learned plan: none: no complete sequence (the twin found no order that assembles every part; \
                `twinplan feasibility` names the skills that never succeed and why)\n";
    } else {
        out += &format!("learned plan: {}\n", r.plan.join(planner_daemon::PLAN_SEPARATOR));
    }
    if let Some(t) = r.plan_expected_time_s {
        out += &format!("  expected {t:.2} s (measured)\n");
    }
    match (r.first_plan_true_time_s, r.plan_true_time_s, r.first_plan_expected_time_s, r.improvement_over_first_pct) {
        (Some(first), Some(last), _, Some(gain)) => {
            out += &format!(
                "  {gain:.1} % faster than the first episode's plan (true times: {last:.2} s against {first:.2} s)\n"
            );
        }
        (None, _, Some(first), Some(gain)) => {
            out += &format!("  {gain:.1} % faster than the first episode's plan ({first:.2} s, measured)\n");
        }
        _ => {}
    }
    if let (Some(bound), Some(proven)) = (r.plan_lower_bound_s, r.plan_proven) {
        out += &match proven {
            true => "  the fastest plan under the learner's estimate (proven)\n".to_string(),
            false => format!("  no plan is faster than {bound:.2} s under the learner's estimate\n"),
        };
    }
    if let (Some(opt), Some(regret)) = (r.optimal_time_s, r.regret_pct) {
        let converged =
            r.phase2.converged_episode.map_or("converged: not yet".into(), |e| format!("converged at episode {e}"));
        let proof = match (r.optimum_proven, r.optimum_gap_pct) {
            (Some(false), Some(gap)) => format!(", not proven: it can be up to {gap:.2} % above the true one"),
            (Some(false), None) => ", not proven".to_string(),
            _ => String::new(),
        };
        out += &format!("  {regret:.2} % above the optimum ({opt:.2} s{proof}); {converged}\n");
    }
    if let (Some(waited), Some(blind_waited), Some(blind)) =
        (r.plan_waited_s, r.ignoring_arrivals_waited_s, r.ignoring_arrivals_time_s)
    {
        out += &format!(
            "  waits {waited:.2} s per assembly for parts; the plan that ignores arrivals waits {blind_waited:.2} s \
             ({blind:.2} s in all)\n"
        );
    }
    if r.empty_episodes > 0 {
        out += &format!("warning: {} physical episodes sent the robot nothing\n", r.empty_episodes);
    }
    out += &format!(
        "infeasible skills executed: {}; dead ends entered: {}; simulator restarts: {}\n",
        r.infeasible_executed,
        r.dead_ends_entered.map_or("-".into(), |d| d.to_string()),
        r.sim_restarts
    );
    if r.samples_rejected > 0 {
        out += &format!("measured times rejected (not learned; `twinplan journal` says why): {}\n", r.samples_rejected);
    }
    for p in &r.protective_stops {
        let assembled = if p.assembled.is_empty() { "nothing".to_string() } else { p.assembled.join(", ") };
        out += &format!(
            "protective stop in episode {}: {} with {assembled} assembled (the skill is flagged there)\n",
            p.episode, p.skill
        );
    }
    // A cell that spoils one part's every evaluation gives one line per state: the first few say it.
    const SHOWN: usize = 5;
    for e in r.simulation_errors.iter().take(SHOWN) {
        out += &format!("simulation error (counted infeasible): {e}\n");
    }
    if r.simulation_errors.len() > SHOWN {
        out += &format!(
            "  and {} more simulation errors (`--format json` lists them)\n",
            r.simulation_errors.len() - SHOWN
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::{Cli, Command, StrategyName};
    use crate::roles::parse::parse;

    /// `twinplan run LINE` as parsed, with no `TWINPLAN_*` variable around.
    fn cli(line: &[&str]) -> Cli {
        parse(["twinplan"].iter().chain(line), &Default::default()).unwrap()
    }

    /// Every child `run` starts, as `run` builds them, for the controller at `controller` (the simulated one's
    /// address when `run` starts it).
    fn children(cli: &Cli, controller: &str) -> Vec<Child> {
        let Command::Run(args) = &cli.command else { panic!("not a run: {cli:?}") };
        let data = Path::new("/tmp/the run");
        let mut children = Vec::new();
        if args.robot == Robot::Sim {
            children.push(controller_sim_child(&cli.global, args, data));
        }
        children.push(bridge_child(&cli.global, controller.to_string(), data));
        children.extend((0..args.sims).map(|i| sim_child(&cli.global, i)));
        children.push(planner_child(&cli.global, args, data));
        children
    }

    /// Each child's argv parses back into the same role with the same options.
    fn round_trip(children: &[Child]) {
        for child in children {
            let argv = child.argv().unwrap();
            let parsed = parse(std::iter::once("twinplan".into()).chain(argv.clone()), &Default::default())
                .unwrap_or_else(|e| panic!("{argv:?}:\n{e}"));
            assert_eq!(Child::parsed(&parsed).as_ref(), Some(child), "{argv:?}");
        }
    }

    #[test]
    fn argv_of_every_child_of_a_simulated_run_with_faults_parses_back_into_its_role() {
        let cli = cli(&[
            "run",
            "--sims",
            "3",
            "--strategy",
            "paper",
            "--episodes",
            "7",
            "--time-scale",
            "12.5",
            "--seed",
            "42",
            "--fault",
            "protective-stop@skill=3,segment=2",
            "--fault",
            "drop@skill=2",
            "--cell",
            "cells/cranfield/cell.toml",
            "--ipc-prefix",
            "launcher_",
            "--format",
            "json",
        ]);
        let children = children(&cli, "ur://127.0.0.1?dashboard=4000&primary=4001&secondary=4002&rtde=4004");
        round_trip(&children);

        let roles: Vec<&Role> = children.iter().map(|c| &c.role).collect();
        let [
            Role::ControllerSim(controller),
            Role::Bridge(bridge),
            Role::Sim(_),
            Role::Sim(_),
            Role::Sim(last),
            Role::Planner(planner),
        ] = roles[..]
        else {
            panic!("controller, bridge, three sims, planner: {roles:?}")
        };
        assert_eq!(controller.fault, ["protective-stop@skill=3,segment=2", "drop@skill=2"]);
        assert_eq!((controller.time_scale, controller.seed), (12.5, 42));
        assert_eq!(controller.noise_seed, Some(controller_seeds(42).1));
        assert_eq!(controller.log.as_deref(), Some(Path::new("/tmp/the run/controller-runs.jsonl")));
        assert!(bridge.controller.starts_with("ur://127.0.0.1?dashboard=4000"));
        assert_eq!(last.instance, 2);
        assert_eq!(
            (planner.seed, planner.episodes, planner.strategy, planner.reset),
            (42, 7, StrategyName::Paper, Reset::Auto)
        );
        for child in &children {
            assert_eq!(child.global.cell.as_deref(), Some(Path::new("cells/cranfield/cell.toml")));
            assert_eq!(child.global.ipc_prefix, "launcher_");
            // Only the planner's stdout is read as a document; the controller simulator's first line is its address.
            let format = if matches!(child.role, Role::Planner(_)) { Format::Json } else { Format::Text };
            assert_eq!(child.global.format, format, "{:?}", child.role);
        }
    }

    #[test]
    fn argv_of_every_child_of_a_run_on_a_real_controller_parses_back_into_its_role() {
        let cli = cli(&["run", "--robot", "ur://192.0.2.10", "--sims", "1"]);
        let children = children(&cli, &cli_robot(&cli));
        round_trip(&children);
        let roles: Vec<&Role> = children.iter().map(|c| &c.role).collect();
        let [Role::Bridge(bridge), Role::Sim(_), Role::Planner(planner)] = roles[..] else {
            panic!("bridge, one sim, planner, no controller simulator: {roles:?}")
        };
        assert_eq!(bridge.controller, "ur://192.0.2.10");
        assert_eq!(planner.reset, Reset::Operator, "a real cell's products come off by hand");
        assert!(children.iter().all(|c| c.global.cell.is_none() && c.global.ipc_prefix == "twinplan_"));
    }

    /// `--robot` as `run` hands it to the bridge.
    fn cli_robot(cli: &Cli) -> String {
        let Command::Run(args) = &cli.command else { panic!("not a run") };
        args.robot.to_string()
    }

    fn report(first_failure: Option<usize>, converged_episode: Option<u64>) -> RunReport {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        RunReport {
            cell: "cranfield".into(),
            data: "/tmp/run".into(),
            strategy: "model".into(),
            seed: 1,
            phase1: Phase1Keys { evaluations: 300, episodes: 60 },
            phase2: Phase2Keys { episodes: 5, converged_episode },
            plan: names(&["a", "b"]),
            plan_expected_time_s: Some(20.0),
            first_plan: names(&["b", "a"]),
            first_plan_expected_time_s: Some(22.0),
            first_plan_true_time_s: Some(22.0),
            improvement_over_first_pct: Some(9.1),
            optimal_time_s: Some(20.0),
            optimal_plan: Some(names(&["a", "b"])),
            plan_true_time_s: Some(20.0),
            regret_pct: Some(0.0),
            optimal_allowed_time_s: Some(20.0),
            regret_allowed_pct: Some(0.0),
            plan_waited_s: None,
            ignoring_arrivals_waited_s: None,
            ignoring_arrivals_time_s: None,
            flagged_pairs: 0,
            demonstrated: Demonstrated {
                order: names(&["b", "a"]),
                feasible: first_failure.is_none(),
                first_failure,
                why: first_failure.map(|_| "a (collision): finger against peg".into()),
            },
            infeasible_executed: 0,
            dead_ends_entered: None,
            empty_episodes: 0,
            optimum_proven: None,
            optimum_gap_pct: None,
            plan_lower_bound_s: None,
            plan_proven: None,
            sim_restarts: 0,
            role_restarts: 0,
            evaluations_recorded_twice: 0,
            samples_recorded_twice: 0,
            samples_rejected: 0,
            simulation_errors: Vec::new(),
            protective_stops: Vec::new(),
            planner_end: "phase2 done".into(),
            wall_s: 1.0,
        }
    }

    #[test]
    fn the_text_counts_from_one_and_says_not_yet_instead_of_none() {
        let t = text(&report(Some(1), Some(1)));
        assert!(t.contains("demonstrated order b > a: fails at step 2 (a (collision)"), "{t}");
        assert!(t.contains("converged at episode 1\n"), "{t}");
        assert!(t.contains("9.1 % faster than the first episode's plan (true times: 20.00 s against 22.00 s)"), "{t}");
        assert!(!t.contains("Some(") && !t.contains("None"), "{t}");

        let t = text(&report(None, None));
        assert!(t.contains("demonstrated order b > a: feasible"), "{t}");
        assert!(t.contains("converged: not yet\n"), "{t}");
        assert!(t.contains("dead ends entered: -;"), "{t}");
    }
}
