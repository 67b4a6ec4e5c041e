//! `twinplan controller-sim` as a process: the address comes first on stdout, the interfaces answer,
//! SIGTERM stops it with status 0, bad flags give status 2; and an RTDE client written elsewhere, the Python package
//! ur_rtde, reads `timestamp` and `actual_TCP_pose` from it (`tests/python/ur_rtde_reads_sim.py`; what that checks of
//! the protocols: docs/ur-protocols.md).
//!
//! The ur_rtde test runs the Python the test command's setup provides (`TWINPLAN_TEST_PYTHON`: a virtual
//! environment with `tests/setup/requirements.txt`), and needs 127.0.0.9:30004 free (ur_rtde's receive interface
//! always dials port 30004).

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::process::Command;
use std::time::Duration;

use twinplan_tests::process::{Daemon, Signal};
use twinplan_tests::{provisioned, run, workspace};
use ur_proto::ControllerAddress;

use crate::TWINPLAN;

fn address_of(sim: &Daemon) -> ControllerAddress {
    assert!(sim.wait_for_log("ur://", Duration::from_secs(20)), "no address printed:\n{}", sim.log());
    let log = sim.log();
    let first = log.lines().next().unwrap_or_default();
    first.parse().unwrap_or_else(|e| panic!("the first stdout line {first:?} is not an address: {e}"))
}

#[test]
fn controller_sim_prints_its_address_first_and_stops_on_sigterm() {
    let dir = std::env::temp_dir().join(format!("twinplan-controller-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut sim = Daemon::start(
        "controller-sim",
        TWINPLAN,
        &["controller-sim", "--listen", "127.0.0.1:0", "--time-scale", "10"],
        &[],
        &dir.join("sim.log"),
    );
    let a = address_of(&sim);
    assert_eq!(a.host, "127.0.0.1");
    assert!(!a.is_standard());
    let s = TcpStream::connect(a.socket(a.dashboard)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let mut w = s.try_clone().unwrap();
    let mut r = BufReader::new(s);
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    assert_eq!(line.trim_end(), "Connected: Universal Robots Dashboard Server");
    w.write_all(b"robotmode\n").unwrap();
    line.clear();
    r.read_line(&mut line).unwrap();
    assert_eq!(line.trim_end(), "Robotmode: RUNNING");
    sim.signal(Signal::TERM);
    let status = sim.wait_for_exit(Duration::from_secs(5)).expect("controller-sim did not stop on SIGTERM");
    assert_eq!(status.code(), Some(0), "{}", sim.log());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn controller_sim_refuses_bad_flags_with_status_2() {
    for args in [
        &["controller-sim", "--listen", "127.0.0.1:4000"][..],
        &["controller-sim", "--listen", "127.0.0.1:0", "--fault", "explode@skill=1"],
        &["controller-sim", "--listen", "127.0.0.1:0", "--time-scale", "0"],
        &["controller-sim", "--listen", "ur://127.0.0.1?rtde=99999"],
    ] {
        let out = run(TWINPLAN, args);
        assert_eq!(out.code, Some(2), "{args:?}: {}", out.stderr);
        assert!(out.stdout.is_empty(), "{args:?} printed {}", out.stdout);
    }
}

#[test]
fn ur_rtde_reads_timestamp_and_tcp_pose_from_the_simulator() {
    let python = provisioned("TWINPLAN_TEST_PYTHON");
    let script = workspace().join("tests/python/ur_rtde_reads_sim.py");
    let out = Command::new(&python).arg(&script).arg(TWINPLAN).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success() && stdout.contains("ur_rtde_reads_sim: ok"), "{script:?} failed:\n{stdout}\n{stderr}");
}
