//! `twinplan supply late|arrived` against a running process set: the word reaches the planner mid-run, is refused
//! when it names no part or no time, is journalled before it is acknowledged, shows in `twinplan status`, re-plans
//! the episode in progress with the part's new arrival (the bridge holds the part's skill until then), and a
//! planner killed right after taking it replays it at the same point.

use std::path::Path;
use std::time::{Duration, Instant};

use planner_daemon::Phase2Line;
use planner_daemon::journal::{self, Record};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::{kill, logged_pid};
use twinplan_tests::run_process::{RunProcess, role_logs};

use crate::TWINPLAN;

const LIMIT: Duration = Duration::from_secs(300);
const ETA_S: f64 = 120.0;

fn lines(data: &Path) -> Vec<Phase2Line> {
    std::fs::read_to_string(data.join("phase2.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

#[test]
fn a_part_said_late_mid_run_re_plans_that_episode_is_held_by_the_bridge_and_survives_a_planner_restart() {
    let world = IpcWorld::new("supply-late");
    let args = ["--episodes", "10", "--time-scale", "20"];
    let mut run = RunProcess::start(&world, TWINPLAN, "run", &args, &[]);
    let data = run.data.clone();
    let deadline = Instant::now() + LIMIT;
    while lines(&data).len() < 3 {
        assert!(Instant::now() < deadline, "three episodes in time:\n{}\n{}", run.daemon.log(), role_logs(&data));
        std::thread::sleep(Duration::from_millis(50));
    }

    // Bad input is refused before anything is asked, naming the option.
    for (bad, option) in [
        (&["--part", "nosuch", "--eta", "5"][..], "--part"),
        (&["--part", "pendulum", "--eta", "-3"][..], "--eta"),
        (&["--part", "pendulum", "--eta", "NaN"][..], "--eta"),
    ] {
        let (code, _, err) = world.operator(TWINPLAN, &[&["supply", "late"][..], bad].concat());
        assert_eq!(code, Some(2), "{bad:?}: {err}");
        assert!(err.contains(option), "{bad:?} names {option}: {err}");
    }

    // The part the learned plan puts last: whatever step the planner is at, it is still to come.
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let plan = lines(&data).last().unwrap().plan.clone();
    let late = *plan.last().unwrap();
    let name = cell.parts[usize::from(late)].name.clone();
    let (code, out, err) = world.operator(TWINPLAN, &["supply", "late", "--part", &name, "--eta", &ETA_S.to_string()]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    let answer: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!((answer["accepted"].as_bool(), answer["part"].as_str()), (Some(true), Some(name.as_str())), "{answer}");

    // Acknowledged means journalled.
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    let journalled: Vec<_> = records.iter().filter_map(Record::supply_change).collect();
    assert_eq!(journalled.len(), 1, "{journalled:?}");
    assert_eq!((journalled[0].0.part.0, journalled[0].0.eta_s), (late, ETA_S));

    // The status shows the part's new arrival while the assembly waits for it.
    let mut shown = None;
    while shown.is_none() {
        assert!(Instant::now() < deadline, "the status shows the change:\n{}", role_logs(&data));
        let (_, out, _) = world.operator(TWINPLAN, &["status"]);
        let status: serde_json::Value = serde_json::from_str(&out).unwrap_or_default();
        shown = status["supply"]
            .as_array()
            .and_then(|all| all.iter().find(|s| s["part"] == name.as_str() && s["changed"] == true).cloned());
    }
    let shown = shown.unwrap();
    assert!(shown["arrival_s"].as_f64().unwrap() >= ETA_S, "{shown}");
    assert_eq!(shown["arrived"], false);

    // Killed with the change taken and (most likely) its episode not done: the next life replays it.
    let planner = logged_pid(&data.join("logs").join("planner.log"), "planner started").unwrap();
    kill(planner);

    let doc = run.finish(LIMIT);
    assert!(doc["role_restarts"].as_u64().unwrap() >= 1, "{doc}");
    assert_eq!(doc["samples_recorded_twice"], 0, "{doc}");
    let changes = doc["supply_changes"].as_array().unwrap();
    assert_eq!(changes.len(), 1, "one change, taken once whatever the restart: {doc}");
    assert_eq!((changes[0]["part"].as_str(), changes[0]["arrived"].as_bool()), (Some(name.as_str()), Some(false)));

    // The episode that took it planned the rest with it: its time and waits are the part's new arrival's.
    let episode = changes[0]["episode"].as_u64().unwrap();
    let all = lines(&data);
    let line = all.iter().find(|l| l.episode == episode).unwrap();
    let taken = line.physical.supply_changes.first().unwrap_or_else(|| panic!("{:?}", line.physical));
    let steps = &line.physical.steps;
    assert!(line.physical.completed, "{:?}", line.physical);
    let before: f64 = steps[..taken.after_steps as usize].iter().filter_map(|s| s.duration_s).sum();
    assert!((taken.arrival_s - (before + ETA_S)).abs() < 1e-6, "{taken:?} after {before} s");
    let (mut t, mut waited) = (0.0, 0.0);
    for (i, s) in steps.iter().enumerate() {
        let d = s.duration_s.unwrap();
        if s.skill.0 == late && i >= taken.after_steps as usize {
            waited += (taken.arrival_s - t).max(0.0);
            t = t.max(taken.arrival_s);
        }
        t += d;
    }
    assert!(waited > 1.0, "the part waited for: {:?}", line.physical);
    assert!((line.physical.waited_s - waited).abs() < 1e-6, "{} against {waited}", line.physical.waited_s);
    assert!((line.physical.total_time_s - t).abs() < 1e-6, "{} against {t}", line.physical.total_time_s);
    // Only that assembly: the cell's supply holds again in the next one.
    assert!(all.iter().filter(|l| l.episode != episode).all(|l| l.physical.waited_s == 0.0));

    // The bridge was told: it held the part's skill on the controller clock.
    let bridge = std::fs::read_to_string(data.join("logs").join("bridge.log")).unwrap();
    let held = bridge.lines().filter(|l| l.contains("waited for the part") && l.contains(name.as_str()));
    assert!(held.count() >= 1, "{}", role_logs(&data));

    // The report's history lists the word in its episode, with what the episode did next.
    let out = world.path("report");
    let report = std::process::Command::new(TWINPLAN)
        .args(["report", "--data"])
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .args(["--format", "json"])
        .output()
        .unwrap();
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let page: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    let listed = page["supply_changes"].as_array().unwrap_or_else(|| panic!("{page}"));
    assert_eq!(listed.len(), 1, "{page}");
    assert_eq!((listed[0]["part"].as_str(), listed[0]["episode"].as_u64()), (Some(name.as_str()), Some(episode)));
    assert!((listed[0]["arrival_s"].as_f64().unwrap() - taken.arrival_s).abs() < 1e-9, "{page}");
    assert_eq!(listed[0]["assembled"].as_array().map(Vec::len), Some(taken.after_steps as usize), "{page}");
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains(&format!("data-event=\"part late\" data-skill=\"{name}\"")), "the history's row");
}

/// The reference cell where the pendulum reaches its kit 400 s after an assembly starts.
fn cell_with_a_very_late_pendulum(world: &IpcWorld) -> String {
    let mut text = std::fs::read_to_string(twinplan_tests::cell("cranfield")).expect("the reference cell");
    let line = "name = \"pendulum\"\n";
    assert!(text.contains(line));
    text = text.replacen(line, &format!("{line}available_at = 400.0\n"), 1);
    let path = world.path("cell.toml");
    std::fs::write(&path, text).expect("write");
    path.display().to_string()
}

/// The controller-clock seconds each "waited for the part" line of the bridge's log gives for the pendulum.
fn bridge_waits(data: &Path) -> Vec<f64> {
    let bridge = std::fs::read_to_string(data.join("logs").join("bridge.log")).unwrap_or_default();
    bridge
        .lines()
        .filter(|l| l.contains("waited for the part") && l.contains("pendulum"))
        .filter_map(|l| {
            let at = l.find("waited_s=")? + "waited_s=".len();
            l[at..].split(|c: char| c != '.' && !c.is_ascii_digit()).next()?.parse().ok()
        })
        .collect()
}

#[test]
fn a_part_said_arrived_while_the_bridge_holds_its_skill_is_run_at_once_and_only_that_assembly_is_changed() {
    let world = IpcWorld::new("supply-arrived");
    let cell = cell_with_a_very_late_pendulum(&world);
    let args = ["--cell", &cell, "--episodes", "2", "--time-scale", "20"];
    let mut run = RunProcess::start(&world, TWINPLAN, "run", &args, &[]);
    let data = run.data.clone();
    let deadline = Instant::now() + LIMIT;
    let planner_log = data.join("logs").join("planner.log");
    while !std::fs::read_to_string(&planner_log).unwrap_or_default().contains("the bridge holds the skill") {
        assert!(
            Instant::now() < deadline,
            "the bridge holds the pendulum:\n{}\n{}",
            run.daemon.log(),
            role_logs(&data)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let (code, out, err) = world.operator(TWINPLAN, &["--cell", &cell, "supply", "arrived", "--part", "pendulum"]);
    assert_eq!(code, Some(0), "{out}\n{err}");

    run.finish(LIMIT);

    // Taken while the bridge held the skill, and journalled so.
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    let journalled: Vec<_> = records.iter().filter_map(Record::supply_change).collect();
    assert_eq!(journalled.len(), 1, "{journalled:?}");
    assert!(journalled[0].0.arrived() && journalled[0].1, "{journalled:?}");

    // The bridge stopped holding the first assembly's pendulum when told, well before its 400 s (the skills before
    // it take about 40 s); the second assembly's waited for the cell's arrival again.
    let waits = bridge_waits(&data);
    assert_eq!(waits.len(), 2, "{waits:?}\n{}", role_logs(&data));
    assert!(waits[0] < 300.0 && waits[1] > 300.0, "{waits:?}");
    let all = lines(&data);
    assert_eq!(all.len(), 2);
    let (first, second) = (&all[0].physical, &all[1].physical);
    assert_eq!(first.supply_changes.len(), 1, "{first:?}");
    assert!(first.supply_changes[0].arrived);
    // Told while the skill was held, the episode counts the part there when the skill started.
    assert_eq!(first.waited_s, 0.0, "{first:?}");
    assert!(second.supply_changes.is_empty() && second.waited_s > 300.0, "{second:?}");
}

/// The reference cell with the pendulum's kit signalled on the controller's digital input 2.
fn cell_with_a_signalled_pendulum(world: &IpcWorld) -> String {
    let mut text = std::fs::read_to_string(twinplan_tests::cell("cranfield")).expect("the reference cell");
    let line = "name = \"pendulum\"\n";
    assert!(text.contains(line));
    text = text.replacen(line, &format!("{line}present_input = 2\n"), 1);
    let path = world.path("cell.toml");
    std::fs::write(&path, text).expect("write");
    path.display().to_string()
}

/// The simulated controller's pendulum arrivals in assemblies 1..=n under `arrivals` (assembly 0 is before the
/// first move home), as `controller-sim` draws them.
fn simulated_arrivals(cell: &str, arrivals: controller_sim::Arrivals, n: usize) -> Vec<f64> {
    let text = std::fs::read_to_string(cell).expect("the cell");
    let loaded = ipc_types::cell::parse(&text, Path::new(cell), &ipc_types::cell::Embedded(&[])).expect("it loads");
    let mut kits = controller_sim::Kits::new(&loaded.cell, arrivals);
    (1..=n)
        .map(|i| {
            kits.new_cycle(i as f64 * 1e4);
            kits.cycle().1[0].1
        })
        .collect()
}

#[test]
fn a_part_with_a_presence_input_is_held_until_the_controller_raises_it_and_its_measured_arrival_is_journalled() {
    const EPISODES: usize = 3;
    let world = IpcWorld::new("supply-input");
    let cell = cell_with_a_signalled_pendulum(&world);
    // The planner expects the pendulum from the start (no available_at); the simulated supply brings it late in
    // every assembly, by an exponential delay. A seed whose draws include a pendulum far later than the skills
    // before it take (about 40 s) and none so late that the run takes long.
    let random = |seed| controller_sim::Arrivals::Random { seed, late_probability: 1.0, late_mean_s: 60.0 };
    let (seed, expected) = (1..1000)
        .map(|seed| (seed, simulated_arrivals(&cell, random(seed), EPISODES)))
        .find(|(_, a)| a.iter().any(|t| *t > 80.0) && a.iter().all(|t| *t < 160.0))
        .expect("a seed among a thousand");
    let seed_arg = seed.to_string();
    let episodes = EPISODES.to_string();
    let args = [
        "--cell",
        &cell,
        "--episodes",
        &episodes,
        "--time-scale",
        "20",
        "--arrivals",
        "random",
        "--arrival-seed",
        &seed_arg,
        "--late-probability",
        "1",
        "--late-mean",
        "60",
    ];
    let mut run = RunProcess::start(&world, TWINPLAN, "run", &args, &[]);
    let data = run.data.clone();
    let doc = run.finish(LIMIT);

    // One measured arrival per assembly, journalled, each the controller's: the input rose at the drawn arrival
    // after the move home, which the bridge counts from the assembly's first skill a little later (the planner's
    // turn between the two, at 20 times wall time), and reads within an RTDE sample. Had the bridge not waited for
    // the input, the rise would be unseen and the arrival 0.
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    let measured: Vec<f64> = records.iter().filter_map(Record::part_arrival).map(|(_, t)| t).collect();
    assert_eq!(measured.len(), EPISODES, "{measured:?}\n{}", role_logs(&data));
    for (m, e) in measured.iter().zip(&expected) {
        assert!(*m <= e + 0.5 && *m >= e - 8.0, "measured {measured:?} against the controller's {expected:?}");
    }
    assert!(records.iter().filter_map(Record::part_arrival).all(|(p, _)| p.index() == 6), "the pendulum's");

    // The bridge held the pendulum's skill in the assembly whose pendulum came late, and said why.
    let late = expected.iter().filter(|t| **t > 80.0).count();
    assert!(bridge_waits(&data).len() >= late, "{:?} against {expected:?}\n{}", bridge_waits(&data), role_logs(&data));
    let planner = std::fs::read_to_string(data.join("logs").join("planner.log")).unwrap_or_default();
    assert!(planner.contains("its input 2 is low"), "{}", role_logs(&data));

    // The summary lists them as the journal holds them.
    let listed = &doc["measured_arrivals"];
    assert_eq!(listed.as_array().map(Vec::len), Some(1), "{doc}");
    assert_eq!(listed[0]["part"], "pendulum");
    let listed: Vec<f64> = listed[0]["arrival_s"].as_array().unwrap().iter().filter_map(|v| v.as_f64()).collect();
    assert_eq!(listed, measured);
}

#[test]
fn a_learned_arrival_is_planned_for_from_the_measured_ones_changes_the_plan_and_is_replayed_after_a_restart() {
    const EPISODES: usize = 3;
    let world = IpcWorld::new("supply-learned");
    let mut text = std::fs::read_to_string(twinplan_tests::cell("cranfield")).expect("the reference cell");
    let line = "name = \"pendulum\"\n";
    text = text.replacen(line, &format!("{line}available_at = \"learned\"\npresent_input = 2\n"), 1);
    let cell = world.path("cell.toml").display().to_string();
    std::fs::write(&cell, &text).expect("write");
    // The first assembly's pendulum comes far later than the skills that may go before it take (about 45 s).
    let random = |seed| controller_sim::Arrivals::Random { seed, late_probability: 1.0, late_mean_s: 60.0 };
    let (seed, drawn) = (1..1000)
        .map(|seed| (seed, simulated_arrivals(&cell, random(seed), EPISODES)))
        .find(|(_, a)| a[0] > 100.0 && a.iter().all(|t| *t < 160.0))
        .expect("a seed among a thousand");
    let (seed_arg, episodes) = (seed.to_string(), EPISODES.to_string());
    let args = [
        "--cell",
        &cell,
        "--episodes",
        &episodes,
        "--time-scale",
        "20",
        "--arrivals",
        "random",
        "--arrival-seed",
        &seed_arg,
        "--late-probability",
        "1",
        "--late-mean",
        "60",
    ];
    let mut run = RunProcess::start(&world, TWINPLAN, "run", &args, &[]);
    let data = run.data.clone();
    // Killed once the second assembly is done: the third is planned by the next life, from the journal.
    let deadline = Instant::now() + LIMIT;
    while lines(&data).len() < 2 {
        assert!(Instant::now() < deadline, "two episodes in time:\n{}\n{}", run.daemon.log(), role_logs(&data));
        std::thread::sleep(Duration::from_millis(20));
    }
    kill(logged_pid(&data.join("logs").join("planner.log"), "planner started").unwrap());
    let doc = run.finish(LIMIT);
    assert!(doc["role_restarts"].as_u64().unwrap() >= 1, "{doc}");

    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    let measured: Vec<f64> = records.iter().filter_map(Record::part_arrival).map(|(_, t)| t).collect();
    assert!(measured.len() >= EPISODES, "{measured:?}");
    assert!(measured[0] > drawn[0] - 8.0, "the first pendulum came late: {measured:?} against {drawn:?}");
    let all = lines(&data);
    let episode = |e: u64| all.iter().find(|l| l.episode == e).unwrap_or_else(|| panic!("episode {e}: {all:?}"));
    let assumed = |e: u64| {
        let a = &episode(e).assumed_arrivals;
        assert_eq!(a.len(), 1, "{a:?}");
        (a[0].arrival_s, a[0].measured)
    };
    // Nothing measured: planned from 0, so nothing waited on the planner's clock.
    assert_eq!(assumed(1), (0.0, 0));
    assert_eq!(episode(1).physical.waited_s, 0.0, "{:?}", episode(1).physical);
    // Then the mean of what was measured, the restart's replay included.
    assert_eq!(assumed(2), (measured[0], 1));
    let (third, n) = assumed(3);
    assert_eq!(n, 2);
    assert!((third - (measured[0] + measured[1]) / 2.0).abs() < 1e-9, "{third} against {measured:?}");

    // The plan after each episode is made for that episode's arrival: a pendulum expected that late goes after
    // every part that may go before it (five of them). The episode itself may explore another order; it waits for
    // the pendulum on the planner's clock either way.
    let pendulum = 6u8;
    let at = |e: u64| episode(e).plan.iter().position(|k| *k == pendulum).unwrap();
    assert!(at(1) < 5 && at(2) == 5, "pendulum at step {} then {}", at(1), at(2));
    assert!(episode(2).physical.waited_s > 1.0, "{:?}", episode(2).physical);

    // The summary says what was assumed, episode by episode.
    let listed = doc["assumed_arrivals"].as_array().unwrap();
    assert_eq!(listed.len(), EPISODES, "{doc}");
    assert_eq!((listed[1]["part"].as_str(), listed[1]["arrival_s"].as_f64()), (Some("pendulum"), Some(measured[0])));
}

#[test]
fn an_operators_word_runs_a_signalled_part_whose_input_stays_low_and_no_arrival_is_measured() {
    let world = IpcWorld::new("supply-stuck");
    let cell = cell_with_a_signalled_pendulum(&world);
    // A supply whose first pendulum comes after hours: to the bridge, an input that stays low.
    let random = |seed| controller_sim::Arrivals::Random { seed, late_probability: 1.0, late_mean_s: 1.0e6 };
    let seed =
        (1..1000).find(|&seed| simulated_arrivals(&cell, random(seed), 1)[0] > 1.0e4).expect("a seed among a thousand");
    let seed_arg = seed.to_string();
    let args = [
        "--cell",
        &cell,
        "--episodes",
        "1",
        "--time-scale",
        "20",
        "--arrivals",
        "random",
        "--arrival-seed",
        &seed_arg,
        "--late-probability",
        "1",
        "--late-mean",
        "1000000",
    ];
    let mut run = RunProcess::start(&world, TWINPLAN, "run", &args, &[]);
    let data = run.data.clone();
    let deadline = Instant::now() + LIMIT;
    let planner_log = data.join("logs").join("planner.log");
    while !std::fs::read_to_string(&planner_log).unwrap_or_default().contains("its input 2 is low") {
        assert!(
            Instant::now() < deadline,
            "the bridge holds the pendulum:\n{}\n{}",
            run.daemon.log(),
            role_logs(&data)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // A late word changes the plan, not the input the bridge waits for (checked below: the pendulum ran only after
    // the operator's "arrived"; `--eta 0` would be an "arrived").
    let (code, out, err) =
        world.operator(TWINPLAN, &["--cell", &cell, "supply", "late", "--part", "pendulum", "--eta", "5"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    let (code, out, err) = world.operator(TWINPLAN, &["--cell", &cell, "supply", "arrived", "--part", "pendulum"]);
    assert_eq!(code, Some(0), "{out}\n{err}");

    run.finish(LIMIT);
    let all = lines(&data);
    assert!(all.len() == 1 && all[0].physical.completed, "{:?}", all.first().map(|l| &l.physical));
    let episode = &all[0].physical;
    let said: Vec<(bool, u32)> = episode.supply_changes.iter().map(|c| (c.arrived, c.after_steps)).collect();
    let pendulum_step = episode.steps.iter().position(|s| s.skill.index() == 6).expect("the pendulum ran");
    assert_eq!(said.iter().map(|c| c.0).collect::<Vec<_>>(), [false, true], "late, then arrived: {episode:?}");
    assert!(said.iter().all(|c| c.1 as usize == pendulum_step), "both taken while it was held: {episode:?}");
    let bridge = std::fs::read_to_string(data.join("logs").join("bridge.log")).unwrap_or_default();
    assert!(bridge.contains("while its input is low"), "the bridge says it ran on the operator's word:\n{bridge}");
    // The input never rose: nothing measured, so a learned arrival learns nothing false.
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    assert_eq!(records.iter().filter_map(Record::part_arrival).count(), 0, "{}", role_logs(&data));
}
