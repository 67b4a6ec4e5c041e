//! `twinplan teach` against `twinplan controller-sim`, both as processes. The operator's hand is scripted: for each
//! waypoint a URScript program on the simulator's secondary interface moves the arm there and sets the gripper
//! output, as freedrive and the pendant's I/O tab would; once the simulator's run log shows it completed, Enter goes
//! to teach. The printed block, put in place of the part's skill in the reference cell and read by the real cell
//! parser, must give back the scripted path. Also: an unknown part (2) and an unreachable controller (3).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

use ipc_types::cell::builtin::{CRANFIELD_ORIGIN, CRANFIELD_TOML};
use ipc_types::cell::{Cell, Embedded, GripperAction, Pose, parse};
use robot_bridge::teach::splice_skill;
use twinplan_tests::controller::ControllerSimProcess;
use twinplan_tests::run;
use ur_proto::ControllerAddress;
use ur_proto::skill_program::{GRIPPER_OUTPUT, in_base, ur_pose};

use crate::TWINPLAN;

const PART: &str = "shaft";
const WAIT: Duration = Duration::from_secs(20);

/// One place the hand takes the tool to, in the world frame, and the gripper output it leaves there.
struct Stop {
    position: [f64; 3],
    rpy_deg: [f64; 3],
    closed: bool,
    /// What the taught skill must say the gripper does there.
    expect: GripperAction,
}

const fn stop(position: [f64; 3], rpy_deg: [f64; 3], closed: bool, expect: GripperAction) -> Stop {
    Stop { position, rpy_deg, closed, expect }
}

/// The shaft's pick and place as a hand would guide it: never quite on a round number, nor quite pointing down.
fn pick_and_place() -> Vec<Stop> {
    use GripperAction::{Close, Keep, Open};
    vec![
        stop([0.15012, -0.21987, 0.25031], [179.4321, 0.7654, -2.3456], false, Open),
        stop([0.14996, -0.22004, 0.09012], [-179.8888, -0.4321, 1.2345], false, Keep),
        stop([0.15003, -0.22001, 0.06007], [-179.8888, -0.4321, 1.2345], true, Close),
        stop([0.15, -0.22, 0.25], [180.0, 0.0, 0.0], true, Keep),
        stop([-0.09004, 0.00021, 0.24987], [178.7777, 3.3333, 88.8888], true, Keep),
        stop([-0.08999, -0.00007, 0.10206], [179.9, -0.1, 90.0001], true, Keep),
        stop([-0.09001, 0.00002, 0.07213], [179.9, -0.1, 90.0001], false, Open),
        stop([-0.09, 0.0, 0.25], [180.0, 0.0, 90.0], false, Keep),
    ]
}

fn load(text: &str) -> Cell {
    parse(text, Path::new(CRANFIELD_ORIGIN), &Embedded(&[])).unwrap_or_else(|e| panic!("{e}\n--- cell\n{text}")).cell
}

/// The stops' world poses as the cell parser reads them (so the script and the check share nothing with teach);
/// at least three stops.
fn world_poses(stops: &[Stop]) -> Vec<Pose> {
    let mut block = format!("[[skills]]\npart = \"{PART}\"\nwaypoints = [\n");
    for (j, s) in stops.iter().enumerate() {
        let motion = if j == 0 { "" } else { ", speed = 0.25, acceleration = 1.2" };
        let [x, y, z] = s.position;
        let [r, p, w] = s.rpy_deg;
        // Any valid grasp and release: only the poses are wanted here.
        let gripper = match j {
            0 => "open",
            1 => "close",
            _ if j + 1 == stops.len() => "open",
            _ => "keep",
        };
        block.push_str(&format!(
            "  {{ position = [{x:?}, {y:?}, {z:?}], rpy_deg = [{r:?}, {p:?}, {w:?}], gripper = \"{gripper}\"{motion} }},\n"
        ));
    }
    block.push_str("]\n");
    let cell = load(&splice_skill(CRANFIELD_TOML, PART, &block));
    cell.skill(cell.part_id(PART).unwrap()).waypoints.iter().map(|w| w.pose).collect()
}

fn number(x: f64) -> String {
    if x == 0.0 { "0".to_string() } else { format!("{x}") }
}

/// Moves the simulated arm to `world` and sets the gripper, the way a hand and the pendant would; returns once the
/// simulator's run log shows the program completed.
fn move_by_hand(sim: &ControllerSimProcess, cell: &Cell, k: usize, world: &Pose, closed: bool) {
    let address: ControllerAddress = sim.address.parse().unwrap();
    let pose: Vec<String> = ur_pose(&in_base(cell, world)).iter().map(|v| number(*v)).collect();
    let name = format!("freedrive_{k}");
    let program = format!(
        "def {name}():\n  movel(p[{}], a=1.2, v=0.25)\n  set_standard_digital_out({GRIPPER_OUTPUT}, {})\nend\n",
        pose.join(", "),
        if closed { "True" } else { "False" }
    );
    // The connection stays open until the program has run, so that closing it cannot race the program's arrival.
    let mut secondary = TcpStream::connect(address.socket(address.secondary)).unwrap();
    secondary.write_all(program.as_bytes()).unwrap();
    let deadline = Instant::now() + WAIT;
    loop {
        if let Some(r) = sim.runs().into_iter().find(|r| r["name"] == name.as_str()) {
            assert_eq!(r["outcome"], "completed", "{r}");
            return;
        }
        assert!(Instant::now() < deadline, "{name} did not complete; run log: {:?}", sim.runs());
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// `twinplan teach` with its stdin, stdout and stderr piped; killed when dropped.
struct Teach {
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Receiver<String>,
    stdout: Receiver<String>,
    said: Vec<String>,
}

impl Teach {
    fn start(args: &[&str]) -> Teach {
        let mut child = Command::new(TWINPLAN)
            .arg("teach")
            .args(args)
            .env_remove("TWINPLAN_CELL")
            .env_remove("TWINPLAN_IPC_PREFIX")
            .env_remove("TWINPLAN_LOG")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stdin = child.stdin.take();
        let (err_tx, stderr) = mpsc::channel();
        let err = BufReader::new(child.stderr.take().unwrap());
        std::thread::spawn(move || {
            for line in err.lines().map_while(Result::ok) {
                if err_tx.send(line).is_err() {
                    break;
                }
            }
        });
        let (out_tx, stdout) = mpsc::channel();
        let mut out = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            let mut text = String::new();
            let _ = out.read_to_string(&mut text);
            let _ = out_tx.send(text);
        });
        Teach { child, stdin, stderr, stdout, said: Vec::new() }
    }

    /// Waits until teach says something containing `needle` on stderr.
    fn wait_for(&mut self, needle: &str) {
        let deadline = Instant::now() + WAIT;
        loop {
            if self.said.iter().any(|l| l.contains(needle)) {
                return;
            }
            let left = deadline.saturating_duration_since(Instant::now());
            match self.stderr.recv_timeout(left) {
                Ok(line) => self.said.push(line),
                Err(_) => panic!("teach never said {needle:?}; it said:\n{}", self.said.join("\n")),
            }
        }
    }

    fn type_line(&mut self, line: &str) {
        let stdin = self.stdin.as_mut().unwrap();
        stdin.write_all(format!("{line}\n").as_bytes()).unwrap();
        stdin.flush().unwrap();
    }

    /// Waits for teach to exit; gives its status and stdout, with all of its stderr kept for messages.
    fn finish(&mut self) -> (Option<i32>, String) {
        let out =
            self.stdout.recv_timeout(WAIT).unwrap_or_else(|_| panic!("teach did not end:\n{}", self.said.join("\n")));
        let deadline = Instant::now() + WAIT;
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            assert!(Instant::now() < deadline, "teach did not exit");
            std::thread::sleep(Duration::from_millis(10));
        };
        self.said.extend(self.stderr.try_iter());
        while let Ok(line) = self.stderr.recv_timeout(Duration::from_millis(200)) {
            self.said.push(line);
        }
        (status.code(), out)
    }
}

impl Drop for Teach {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

fn temp(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("twinplan-{name}-")).tempdir().unwrap()
}

#[test]
fn a_demonstration_by_hand_comes_back_as_the_skill_it_traced() {
    let dir = temp("teach");
    let sim = ControllerSimProcess::start(TWINPLAN, dir.path(), 10.0, 1, &[]);
    let reference = load(CRANFIELD_TOML);
    let stops = pick_and_place();
    let poses = world_poses(&stops);

    let mut teach = Teach::start(&["--controller", &sim.address, "--part", PART]);
    // Connected, and told the operator what to type: the arm may move now.
    teach.wait_for("now: tool at");
    for (k, (s, pose)) in stops.iter().zip(&poses).enumerate() {
        move_by_hand(&sim, &reference, k + 1, pose, s.closed);
        teach.type_line("");
        teach.wait_for(&format!("waypoint {} recorded", k + 1));
    }
    let line = teach.said.iter().find(|l| l.contains("waypoint 3 recorded")).unwrap().clone();
    assert!(line.contains("gripper closed") && line.contains("z 0.0601"), "{line}");
    // `done` ends the demonstration without the end of the input.
    teach.type_line("done");
    let (code, block) = teach.finish();
    assert_eq!(code, Some(0), "{}", teach.said.join("\n"));
    assert!(block.starts_with("[[skills]]\npart = \"shaft\"\n"), "{block}");
    assert!(!teach.said.iter().any(|l| l.starts_with("warning")), "{}", teach.said.join("\n"));

    let text = splice_skill(CRANFIELD_TOML, PART, &block);
    let taught_cell = load(&text);
    let taught = taught_cell.skill(taught_cell.part_id(PART).unwrap());
    assert_eq!(taught.waypoints.len(), stops.len(), "{block}");
    for (j, ((w, s), pose)) in taught.waypoints.iter().zip(&stops).zip(&poses).enumerate() {
        let offset = (w.pose.translation.vector - pose.translation.vector).norm();
        assert!(offset <= 1e-4, "waypoint {j}: {:.3} mm from the scripted position\n{block}", offset * 1e3);
        let angle = w.pose.rotation.angle_to(&pose.rotation).to_degrees();
        assert!(angle <= 0.01, "waypoint {j}: {angle} degrees from the scripted orientation\n{block}");
        assert_eq!(w.gripper, s.expect, "waypoint {j}\n{block}");
        assert_eq!(w.label.as_deref(), Some(format!("w{}", j + 1).as_str()));
        let motion = w.motion.map(|m| (m.speed, m.acceleration));
        let transit = (reference.robot.transit_speed, reference.robot.transit_acceleration);
        assert_eq!(motion, (j > 0).then_some(transit), "waypoint {j}: the cell's transit motion by default");
    }
    assert_eq!((taught.grasp, taught.release), (2, 6));

    // The file an integrator would paste it into is a valid cell for `twinplan check`.
    let file = dir.path().join("cell.toml");
    std::fs::write(&file, &text).unwrap();
    let check = run(TWINPLAN, &["check", "--cell", &file.display().to_string(), "--format", "json"]);
    assert_eq!(check.code, Some(0), "{}", check.stderr);
    assert_eq!(check.json()["cell"], "cranfield");
}

#[test]
fn json_undo_and_the_end_of_the_input() {
    let dir = temp("teach-json");
    let sim = ControllerSimProcess::start(TWINPLAN, dir.path(), 10.0, 1, &[]);
    let reference = load(CRANFIELD_TOML);
    let stops = [
        stop([0.15, -0.22, 0.25], [180.0, 0.0, 0.0], false, GripperAction::Open),
        stop([0.2, -0.1, 0.2], [170.0, 5.0, 10.0], true, GripperAction::Close),
        stop([0.15, -0.22, 0.06], [180.0, 0.0, 0.0], true, GripperAction::Close),
        stop([0.15, -0.22, 0.2], [180.0, 0.0, 0.0], false, GripperAction::Open),
    ];
    let poses = world_poses(&stops);
    let mut teach = Teach::start(&["--controller", &sim.address, "--part", PART, "--speed", "0.2", "--format", "json"]);
    teach.wait_for("now: tool at");
    for (k, (s, pose)) in stops.iter().zip(&poses).enumerate() {
        move_by_hand(&sim, &reference, k + 1, pose, s.closed);
        teach.type_line("");
        if k == 1 {
            // The second stop was a mistake: dropped, and the next one takes its label.
            teach.wait_for("waypoint 2 recorded");
            teach.type_line("undo");
            teach.wait_for("waypoint w2 dropped");
            teach.type_line("what");
            teach.wait_for("is not an instruction");
        }
    }
    teach.wait_for("waypoint 3 recorded");
    drop(teach.stdin.take());
    let (code, out) = teach.finish();
    assert_eq!(code, Some(0), "{}", teach.said.join("\n"));
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert_eq!(doc["part"], PART);
    assert_eq!(doc["findings"], serde_json::json!([]));
    assert_eq!(doc["loads"], true);
    let waypoints = doc["waypoints"].as_array().unwrap();
    let labels: Vec<&str> = waypoints.iter().map(|w| w["label"].as_str().unwrap()).collect();
    assert_eq!(labels, ["w1", "w2", "w3"]);
    let grippers: Vec<&str> = waypoints.iter().map(|w| w["gripper"].as_str().unwrap()).collect();
    assert_eq!(grippers, ["open", "close", "open"]);
    assert_eq!(waypoints[0]["speed"], serde_json::Value::Null);
    assert_eq!(waypoints[1]["speed"], 0.2);
    assert_eq!(waypoints[1]["acceleration"], reference.robot.transit_acceleration);
    assert_eq!(waypoints[1]["position"], serde_json::json!([0.15, -0.22, 0.06]));
    let block = doc["skill_toml"].as_str().unwrap();
    let taught_cell = load(&splice_skill(CRANFIELD_TOML, PART, block));
    let taught = taught_cell.skill(taught_cell.part_id(PART).unwrap());
    for (w, pose) in taught.waypoints.iter().zip([&poses[0], &poses[2], &poses[3]]) {
        assert!((w.pose.translation.vector - pose.translation.vector).norm() <= 1e-4, "{block}");
        assert!(w.pose.rotation.angle_to(&pose.rotation).to_degrees() <= 0.01, "{block}");
    }

    // One waypoint is no skill: status 2 and an error document that says why.
    let mut short = Teach::start(&["--controller", &sim.address, "--part", PART, "--format", "json"]);
    short.wait_for("now: tool at");
    short.type_line("");
    short.wait_for("waypoint 1 recorded");
    drop(short.stdin.take());
    let (code, out) = short.finish();
    assert_eq!(code, Some(2), "{}", short.said.join("\n"));
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"));
    assert!(doc["error"].as_str().unwrap().contains("needs at least 2"), "{doc}");
}

#[test]
fn unknown_parts_and_missing_controllers_have_their_exit_statuses() {
    let unknown = run(TWINPLAN, &["teach", "--controller", "ur://127.0.0.1", "--part", "no_such_part"]);
    assert_eq!(unknown.code, Some(2), "{}", unknown.stderr);
    assert!(unknown.stderr.contains("faceplate_bottom, square_peg_left"), "the known parts: {}", unknown.stderr);
    let gone = run(
        TWINPLAN,
        &["teach", "--controller", "ur://127.0.0.1?dashboard=1&primary=1&secondary=1&rtde=1", "--part", PART],
    );
    assert_eq!(gone.code, Some(3), "{}", gone.stderr);
    assert!(gone.stdout.is_empty(), "{}", gone.stdout);
    let bad = run(TWINPLAN, &["teach", "--controller", "ur://127.0.0.1", "--part", PART, "--speed=-1"]);
    assert_eq!(bad.code, Some(2), "{}", bad.stderr);
}
