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
use planner::{RunSeeds, Strategy};
use planner_daemon::{PHASE2_LOG, Phase2Line};

use super::load_cell;
use super::planner::PlannerSummary;
use crate::Outcome;
use crate::cli::{Format, Global, Reset, Robot, RunArgs};
use crate::exit::Failure;
use crate::output::emit;
use crate::roles::{BridgeRole, Child, ControllerSimRole, GlobalOptions, PlannerRole, Role, SimRole};
use crate::supervisor::{Event, Restart, Supervisor, log_path};

mod random_arrivals;
mod summary;

use summary::{build_report, print_text, unfinished};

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
    // The simulated supply's spread, refused before anything starts rather than by the simulator's child.
    super::controller_sim::arrivals(args.arrivals, args.arrival_seed, args.late_probability, args.late_mean)?;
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
    // On the simulated robot the summary measures the plan against the controller's optimum: the twin's map and a
    // search, seconds on a small cell, minutes at 96 parts (BENCHMARKS.md), after the robot's work is done.
    if simulated && plain {
        eprintln!(
            "twinplan run: the robot is done; searching the simulated controller's optimum to measure the plan by"
        );
    }
    let optimum = simulated
        .then(|| crate::progress::counter(global, "the simulated controller's optimum, to measure the plan by"));
    let progress = |done: usize, found: usize| optimum.iter().for_each(|o| o.update(done, found));
    let report = build_report(cell, &data, args, strategy.name(), &summary, &sup, simulated, started, &progress);
    optimum.iter().for_each(crate::progress::Found::finish);
    let report = report?;
    emit(global, &report, print_text)?;
    if let Some(why) = unfinished(&report) {
        return Err(Failure::shown(Failure::Failed(anyhow!(why))));
    }
    Ok(())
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
            arrivals: args.arrivals,
            arrival_seed: args.arrival_seed,
            late_probability: args.late_probability,
            late_mean: args.late_mean,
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
}
