//! `twinplan exec-skill` against `twinplan controller-sim`, both as processes: the documented keys, the measured
//! duration against the simulator's own run log, and the exit statuses of a failed skill, a stop the controller
//! holds, an unreachable controller and bad arguments.

use twinplan_tests::controller::ControllerSimProcess;
use twinplan_tests::run;

use crate::TWINPLAN;

fn temp(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("twinplan-{name}-")).tempdir().unwrap()
}

#[test]
fn a_skill_reports_the_controllers_duration_and_the_final_pose() {
    let dir = temp("exec-skill");
    let sim = ControllerSimProcess::start(TWINPLAN, dir.path(), 50.0, 3, &[]);
    let out = run(
        TWINPLAN,
        &["exec-skill", "--controller", &sim.address, "--skill", "faceplate_bottom", "--home", "--format", "json"],
    );
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let doc = out.json();
    assert_eq!(doc["outcome"], "completed");
    let runs = sim.runs_at_least(2, std::time::Duration::from_secs(10));
    assert_eq!(runs.len(), 2, "home, then the skill");
    let logged = runs[1]["end"].as_f64().unwrap() - runs[1]["start"].as_f64().unwrap();
    let measured = doc["duration_s"].as_f64().unwrap();
    assert!((measured - logged).abs() <= 2e-3, "{measured} vs {logged}");
    assert_eq!(doc["final_pose"].as_array().unwrap().len(), 6);
    assert_eq!(doc["home_first"]["outcome"], "completed");
}

#[test]
fn failures_stops_and_missing_controllers_have_their_exit_statuses() {
    let dir = temp("exec-skill-faults");
    let sim = ControllerSimProcess::start(
        TWINPLAN,
        dir.path(),
        50.0,
        3,
        &["--fault", "runtime-exception@skill=1", "--fault", "protective-stop@skill=2"],
    );
    let exec = |skill: &str| {
        run(TWINPLAN, &["exec-skill", "--controller", &sim.address, "--skill", skill, "--format", "json"])
    };
    let failed = exec("square_peg_left");
    assert_eq!(failed.code, Some(1), "{}", failed.stderr);
    assert_eq!(failed.json()["outcome"], "runtime_exception");

    let stopped = exec("square_peg_right");
    assert_eq!(stopped.code, Some(1), "{}", stopped.stderr);
    assert_eq!(stopped.json()["outcome"], "protective_stop");
    // The stop stays until acknowledged: the next exec-skill refuses without sending anything. The simulated
    // controller logs a program's run as it ends, which may come just after exec-skill has its verdict: both runs
    // so far are waited for, so that a late line is not taken for a new program.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while sim.runs().len() < 2 && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let before = sim.runs().len();
    assert_eq!(before, 2, "the failed and the stopped program are logged");
    let refused = exec("faceplate_bottom");
    assert_eq!(refused.code, Some(4), "{}", refused.stderr);
    assert!(refused.stderr.contains("protective stop"), "{}", refused.stderr);
    // Refused by the bridge's state, before any program: a program it had sent would have been refused by the
    // stopped controller, which logs a refusal at once, before exec-skill could have its verdict and exit.
    assert!(refused.stderr.contains("cannot run a motion"), "{}", refused.stderr);
    assert_eq!(sim.runs().len(), before, "nothing was sent");

    drop(sim);
    let gone = run(
        TWINPLAN,
        &[
            "exec-skill",
            "--controller",
            "ur://127.0.0.1?dashboard=1&primary=1&secondary=1&rtde=1",
            "--skill",
            "faceplate_bottom",
        ],
    );
    assert_eq!(gone.code, Some(3), "{}", gone.stderr);
    let bad = run(TWINPLAN, &["exec-skill", "--controller", "tcp://x", "--skill", "faceplate_bottom"]);
    assert_eq!(bad.code, Some(2), "{}", bad.stderr);
    let unknown = run(TWINPLAN, &["exec-skill", "--controller", "ur://127.0.0.1", "--skill", "no_such_part"]);
    assert_eq!(unknown.code, Some(2), "{}", unknown.stderr);
}
