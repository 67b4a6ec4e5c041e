//! Bad requests over iceoryx2, as a buggy or foreign client could send them, to the real daemons: the bridge and the
//! planner's operator desk answer each with `malformed` or `cell_mismatch` and a detail that names the field, act on
//! none of them, and go on serving. (A simulator's refusals are checked in `sim.rs`.)

use std::time::{Duration, Instant};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use ipc_services::open::{self, BridgeClient, Node, OperatorService};
use ipc_types::{AssemblyState, Cell, PartId};
use ipc_wire::{
    BridgeQuery, BridgeReply, BridgeRequest, CellFingerprint, EVENT_REQUEST, MotionFingerprint, OperatorQuery,
    OperatorReply, OperatorRequest, ServiceNames, TransportStatus, read_text,
};
use planner::rng::SeededRng;
use planner_daemon::journal;
use twinplan_tests::controller::ControllerSimProcess;
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::Daemon;

use crate::TWINPLAN;

/// A controller nobody listens on: the bridge serves, disconnected, and keeps trying.
const UNREACHABLE: &str = "ur://127.0.0.1?dashboard=1&primary=1&secondary=1&rtde=1";
const ANSWER: Duration = Duration::from_secs(10);
/// Phase 1 to its first valid sequence with one simulator, on two busy cores.
const PHASE1: Duration = Duration::from_secs(180);

fn reference() -> Cell {
    ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
}

fn start(world: &IpcWorld, name: &str, args: &[&str]) -> Daemon {
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    Daemon::start(name, TWINPLAN, args, &env, &world.path(&format!("{name}.log")))
}

fn node(world: &IpcWorld, name: &str) -> Node {
    open::node(&world.prefix, Some(&world.root_str()), name).unwrap_or_else(|e| panic!("{e}"))
}

fn assert_serving(daemon: &mut Daemon) {
    assert!(daemon.wait_for_exit(Duration::ZERO).is_none(), "{} still runs:\n{}", daemon.name, daemon.log());
}

/// A caller of the bridge, as `twinplan ack` and the planner call it.
struct BridgeCaller {
    _node: Node,
    client: BridgeClient,
    notifier: Notifier<ipc::Service>,
}

impl BridgeCaller {
    fn new(world: &IpcWorld, cell: &Cell, name: &str) -> BridgeCaller {
        let node = node(world, name);
        let names = ServiceNames::new(&cell.name);
        let client = open::bridge_client(&node, &names).unwrap_or_else(|e| panic!("{e}"));
        let requested = open::bridge_event(&node, &names.bridge_requested()).unwrap_or_else(|e| panic!("{e}"));
        let notifier = requested.notifier_builder().create().unwrap_or_else(|e| panic!("notifier: {e:?}"));
        BridgeCaller { _node: node, client, notifier }
    }

    fn send(
        &self,
        request: BridgeRequest,
    ) -> iceoryx2::pending_response::PendingResponse<ipc::Service, BridgeRequest, (), BridgeReply, ()> {
        let pending = self.client.send_copy(request).unwrap_or_else(|e| panic!("send: {e:?}"));
        let _ = self.notifier.notify_with_custom_event_id(EventId::new(EVENT_REQUEST));
        pending
    }

    /// Sends `request` and waits for its answer (the reply that `answers` it).
    fn ask(&self, request: BridgeRequest, bridge: &Daemon) -> BridgeReply {
        let pending = self.send(request);
        let deadline = Instant::now() + ANSWER;
        while Instant::now() < deadline {
            while let Some(response) = pending.receive().unwrap_or_else(|e| panic!("receive: {e:?}")) {
                if response.payload().answers(&request) {
                    return *response.payload();
                }
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        panic!("the bridge did not answer {request:?} within {ANSWER:?}:\n{}", bridge.log());
    }
}

/// A caller of the planner's operator desk, as `twinplan flag` calls it.
struct DeskCaller {
    _node: Node,
    _service: OperatorService,
    client: iceoryx2::port::client::Client<ipc::Service, OperatorRequest, (), OperatorReply, ()>,
}

type DeskPending = iceoryx2::pending_response::PendingResponse<ipc::Service, OperatorRequest, (), OperatorReply, ()>;

impl DeskCaller {
    fn new(world: &IpcWorld, cell: &Cell, name: &str) -> DeskCaller {
        let node = node(world, name);
        let service = open::planner_commands(&node, &ServiceNames::new(&cell.name)).unwrap_or_else(|e| panic!("{e}"));
        let client = service.client_builder().create().unwrap_or_else(|e| panic!("client: {e:?}"));
        DeskCaller { _node: node, _service: service, client }
    }

    fn send(&self, request: OperatorRequest) -> DeskPending {
        self.client.send_copy(request).unwrap_or_else(|e| panic!("send: {e:?}"))
    }

    /// The answer to `request` on `pending`, if it comes within `limit`.
    fn wait(pending: &DeskPending, request: &OperatorRequest, limit: Duration) -> Option<OperatorReply> {
        let deadline = Instant::now() + limit;
        loop {
            while let Some(response) = pending.receive().unwrap_or_else(|e| panic!("receive: {e:?}")) {
                if response.payload().request_id == request.request_id {
                    return Some(*response.payload());
                }
            }
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn ask(&self, request: OperatorRequest, planner: &Daemon) -> OperatorReply {
        let pending = self.send(request);
        DeskCaller::wait(&pending, &request, ANSWER)
            .unwrap_or_else(|| panic!("the planner did not answer {request:?} within {ANSWER:?}:\n{}", planner.log()))
    }
}

/// What an operator reply says about itself, read field by field: a refusal echoes the request's command as it came,
/// known or not, so it is read without the decoder's check of that code.
fn refusal(reply: &OperatorReply) -> (Option<TransportStatus>, bool, String) {
    let detail = read_text(&reply.detail, "detail").unwrap_or_else(|e| panic!("{e}: {reply:?}"));
    (TransportStatus::from_code(reply.status), reply.accepted == 1, detail)
}

#[test]
fn the_bridge_refuses_bad_requests_and_keeps_serving() {
    let world = IpcWorld::new("bad-bridge");
    let cell = reference();
    let parts = cell.part_count();
    let (fp, motion) = (CellFingerprint::of(&cell), MotionFingerprint::of(&cell));
    let data = world.path("bridge-data").display().to_string();
    let mut bridge = start(&world, "bridge", &["bridge", "--controller", UNREACHABLE, "--data", &data]);
    assert!(bridge.wait_for_log("bridge serving", Duration::from_secs(20)), "the bridge starts:\n{}", bridge.log());
    let caller = BridgeCaller::new(&world, &cell, "test-bad-bridge");

    let collect = BridgeRequest::new(1, fp, motion, 0, BridgeQuery::Collect);
    let execute = BridgeRequest::new(
        2,
        fp,
        motion,
        1,
        BridgeQuery::Execute { skill: PartId(5), previous: Some(PartId(0)), assembled: AssemblyState(1) },
    );
    let cases = [
        (
            "an unknown command",
            BridgeRequest { request_id: 10, command: 77, ..collect },
            TransportStatus::Malformed,
            "field command: unknown code 77",
        ),
        (
            "skill 200",
            BridgeRequest { request_id: 11, skill: 200, ..execute },
            TransportStatus::Malformed,
            "field skill: 200 is out of range",
        ),
        (
            "previous 9",
            BridgeRequest { request_id: 12, previous: 9, ..execute },
            TransportStatus::Malformed,
            "field previous: 9 is out of range",
        ),
        (
            "state bits beyond the parts",
            BridgeRequest { request_id: 13, assembled: [1 | 1 << 9 | 1 << 63, 1 << 40], ..execute },
            TransportStatus::Malformed,
            "field state: bits 0x100000000008000000000000200",
        ),
        (
            "another cell",
            BridgeRequest { request_id: 14, cell_fingerprint: CellFingerprint(fp.0 ^ 1), ..collect },
            TransportStatus::CellMismatch,
            &format!("{fp:016x}"),
        ),
        (
            "other motions",
            BridgeRequest { request_id: 15, motion_fingerprint: MotionFingerprint(motion.0 ^ 1), ..execute },
            TransportStatus::CellMismatch,
            &format!("{motion:016x}"),
        ),
        (
            "another cell and an unknown command",
            BridgeRequest { request_id: 16, cell_fingerprint: CellFingerprint(fp.0 ^ 1), command: 200, ..collect },
            TransportStatus::CellMismatch,
            "the bridge runs cell",
        ),
    ];
    for (what, request, status, detail) in &cases {
        let reply = caller.ask(*request, &bridge);
        let answer = reply.decode(parts).unwrap_or_else(|e| panic!("{what}: an unreadable reply ({e}): {reply:?}"));
        assert_eq!(answer.status, *status, "{what}: {}", answer.detail);
        assert!(answer.detail.contains(detail), "{what}: the detail says why: {:?}", answer.detail);
        assert_eq!(answer.result, None, "{what}");
        assert_eq!((reply.cell_fingerprint, reply.bridge_pid, answer.pending), (fp, bridge.pid(), 0), "{what}");
    }

    // Arbitrary fields under the right fingerprints: every request gets a readable answer, none a result (the
    // controller is unreachable, so nothing runs).
    let mut rng = SeededRng::from_seed(0xbad);
    let byte = |rng: &mut SeededRng| rng.below(256) as u8;
    for n in 0..40u64 {
        let request = BridgeRequest {
            request_id: 1000 + n,
            cell_fingerprint: fp,
            motion_fingerprint: motion,
            episode: rng.below(usize::MAX) as u64,
            assembled: [
                (rng.below(usize::MAX) as u64) >> rng.below(64),
                (rng.below(usize::MAX) as u64) >> rng.below(64),
            ],
            subject: rng.below(usize::MAX) as u64,
            command: if n % 2 == 0 { byte(&mut rng) % 8 } else { byte(&mut rng) },
            skill: byte(&mut rng) % 12,
            previous: byte(&mut rng),
            reserved: [byte(&mut rng); 5],
            // Now and then an arrival no part has: a malformed execute.
            part_arrival_s: if n % 5 == 0 { -1.0 } else { f64::NAN },
        };
        let reply = caller.ask(request, &bridge);
        let answer = reply.decode(parts).unwrap_or_else(|e| panic!("{request:?}: an unreadable reply ({e})"));
        let expected = if request.decode(parts).is_err() {
            vec![TransportStatus::Malformed]
        } else {
            vec![TransportStatus::Ok, TransportStatus::Busy]
        };
        assert!(expected.contains(&answer.status), "{request:?}: answered {:?} ({})", answer.status, answer.detail);
        assert_eq!(answer.result, None, "{request:?}");
    }

    // A caller that goes away before its answer, once with its request only, once with its whole node.
    drop(caller.send(BridgeRequest { request_id: 20, command: 99, ..collect }));
    {
        let gone = BridgeCaller::new(&world, &cell, "test-bad-bridge-gone");
        drop(gone.send(BridgeRequest { request_id: 21, ..collect }));
    }
    // Requests of one client are served in order: an answer to the next one comes after the bridge took those in.
    caller.ask(BridgeRequest { request_id: 29, ..collect }, &bridge);

    let reply = caller.ask(BridgeRequest { request_id: 30, ..collect }, &bridge);
    let answer = reply.decode(parts).unwrap_or_else(|e| panic!("an unreadable reply ({e})"));
    assert_eq!((answer.status, answer.result, answer.pending), (TransportStatus::Ok, None, 0), "{}", answer.detail);
    assert_serving(&mut bridge);
    let log = bridge.log();
    assert!(log.contains("malformed bridge request"), "the bridge logs what it refused:\n{log}");
    assert!(log.contains("request for another cell or motion"), "{log}");
    assert!(!log.contains("result stored"), "nothing ran:\n{log}");
}

/// A refusal as the tests expect it: its status, its detail naming the field, nothing accepted.
fn assert_refused(what: &str, request: &OperatorRequest, reply: &OperatorReply, status: TransportStatus, detail: &str) {
    let fp = CellFingerprint::of(&reference());
    let (got, accepted, why) = refusal(reply);
    assert_eq!(got, Some(status), "{what}: {why}");
    assert!(!accepted, "{what}");
    assert!(why.contains(detail), "{what}: the detail says why: {why:?}");
    assert_eq!((reply.cell_fingerprint, reply.command, reply.count), (fp, request.command, 0), "{what}");
}

fn wait_for_log(daemon: &mut Daemon, needles: &[&str], limit: Duration) {
    let deadline = Instant::now() + limit;
    while !needles.iter().any(|n| daemon.log().contains(n)) {
        assert!(Instant::now() < deadline, "{} logs one of {needles:?}:\n{}", daemon.name, daemon.log());
        assert_serving(daemon);
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Flags the planner must refuse, from request id `first_id` on: what each is, the request, what the detail says.
fn bad_flags(flag: &OperatorRequest, first_id: u64) -> Vec<(&'static str, OperatorRequest, &'static str)> {
    let mut not_text = OperatorRequest { request_id: first_id + 2, ..*flag };
    not_text.reason[..3].copy_from_slice(&[b'j', 0xff, b'g']);
    vec![
        (
            "a flag with skill 99",
            OperatorRequest { request_id: first_id, skill: 99, ..*flag },
            "field skill: 99 is out of range",
        ),
        (
            "a flag with state bits beyond the parts",
            OperatorRequest { request_id: first_id + 1, state: [1 << 9, 0], ..*flag },
            "field state: bits 0x200",
        ),
        ("a flag whose reason is not text", not_text, "field reason: not UTF-8"),
        (
            "a flag clear with skill 255",
            OperatorRequest { request_id: first_id + 3, command: 1, skill: 255, ..*flag },
            "field skill: 255 is out of range",
        ),
    ]
}

#[test]
fn the_planners_operator_desk_refuses_bad_requests_and_keeps_serving() {
    let world = IpcWorld::new("bad-desk");
    let cell = reference();
    let parts = cell.part_count();
    let fp = CellFingerprint::of(&cell);
    let sim = start(&world, "sim", &["sim", "--instance", "0"]);
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(20)), "the simulator starts:\n{}", sim.log());
    let data = world.path("planner-data");
    let data_arg = data.display().to_string();
    // Two episodes, so that after the first the planner waits for reset-done, taking flags meanwhile.
    let mut planner =
        start(&world, "planner", &["planner", "--data", &data_arg, "--episodes", "2", "--reset", "operator"]);
    wait_for_log(&mut planner, &["waiting for a bridge", "waiting for the bridge"], PHASE1);
    let caller = DeskCaller::new(&world, &cell, "test-bad-desk");

    let plan = OperatorRequest::new(1, fp, &OperatorQuery::Plan);
    let flag = OperatorRequest::new(
        2,
        fp,
        &OperatorQuery::FlagFail {
            state: AssemblyState(1),
            skill: PartId(5),
            reason: "finger hits the jig".into(),
            exact_state: false,
        },
    );
    // While the planner waits for a bridge: what is not a flag is answered at once.
    let cases = [
        (
            "an unknown command",
            OperatorRequest { request_id: 10, command: 77, ..plan },
            TransportStatus::Malformed,
            "field command: unknown code 77",
        ),
        (
            "a plan for another cell",
            OperatorRequest { request_id: 11, cell_fingerprint: CellFingerprint(fp.0 ^ 1), ..plan },
            TransportStatus::CellMismatch,
            &format!("{fp:016x}"),
        ),
        (
            "a flag for another cell",
            OperatorRequest { request_id: 12, cell_fingerprint: CellFingerprint(!fp.0), ..flag },
            TransportStatus::CellMismatch,
            &format!("{fp:016x}"),
        ),
        (
            "a bad flag for another cell",
            OperatorRequest { request_id: 13, cell_fingerprint: CellFingerprint(!fp.0), skill: 99, ..flag },
            TransportStatus::CellMismatch,
            &format!("{fp:016x}"),
        ),
    ];
    for (what, request, status, detail) in &cases {
        assert_refused(what, request, &caller.ask(*request, &planner), *status, detail);
    }
    // Flags are taken between skills, but a malformed one is refused at once; the answers are read below, after the
    // robot ran (each caller may have two requests in flight) ...
    let held: Vec<_> = bad_flags(&flag, 100)
        .into_iter()
        .enumerate()
        .map(|(i, (what, request, detail))| {
            let patient = DeskCaller::new(&world, &cell, &format!("test-bad-desk-flag-{i}"));
            let pending = patient.send(request);
            (what, request, detail, patient, pending)
        })
        .collect();
    // ... and one whose caller gives up and goes away before the planner answers it.
    {
        let gone = DeskCaller::new(&world, &cell, "test-bad-desk-gone");
        drop(gone.send(OperatorRequest { request_id: 150, skill: 99, ..flag }));
        drop(gone.send(OperatorRequest { request_id: 151, ..plan }));
    }

    // Arbitrary fields under the right fingerprint, leaving out flags and supply changes that could be taken (they
    // wait) and resets (they would be obeyed): each is answered, malformed unless it decodes.
    let mut rng = SeededRng::from_seed(0xde5c);
    let mut sent = 0;
    for n in 0..400u64 {
        let mut request = OperatorRequest {
            request_id: 1000 + n,
            cell_fingerprint: fp,
            state: [(rng.below(usize::MAX) as u64) >> rng.below(64), (rng.below(usize::MAX) as u64) >> rng.below(64)],
            offset: rng.below(64) as u32,
            command: rng.below(if n % 2 == 0 { 8 } else { 256 }) as u8,
            skill: rng.below(if n % 3 == 0 { 256 } else { 12 }) as u8,
            exact_state: rng.below(256) as u8,
            reserved: [rng.below(256) as u8; 1],
            reason: [0; ipc_wire::REASON_LEN],
            // A supply change with a negative time is malformed, answered at once; a valid one would wait.
            eta_s: -1.0,
        };
        for b in request.reason.iter_mut().take(rng.below(20)) {
            *b = rng.below(256) as u8;
        }
        if [0, 1, 3, 6].contains(&request.command) {
            continue;
        }
        sent += 1;
        let reply = caller.ask(request, &planner);
        match request.decode(parts) {
            Ok(_) => {
                let answer = reply.decode(parts).unwrap_or_else(|e| panic!("{request:?}: an unreadable reply ({e})"));
                assert_eq!((answer.status, answer.accepted), (TransportStatus::Ok, true), "{request:?}");
            }
            Err(e) => assert_refused("arbitrary", &request, &reply, TransportStatus::Malformed, &e.to_string()),
        }
        if sent == 24 {
            break;
        }
    }
    assert_eq!(sent, 24);
    let answer = caller.ask(OperatorRequest { request_id: 30, ..plan }, &planner).decode(parts);
    let answer = answer.unwrap_or_else(|e| panic!("an unreadable reply ({e})"));
    assert_eq!((answer.status, answer.accepted), (TransportStatus::Ok, true), "{}", answer.detail);
    assert_serving(&mut planner);

    // A robot: the planner runs its first episode, then waits for reset-done; the bad flags' refusals are all there.
    let robot = ControllerSimProcess::start(TWINPLAN, &world.dir, 100.0, 4, &[]);
    let outbox = world.path("bridge-data").display().to_string();
    let _bridge = start(&world, "bridge", &["bridge", "--controller", &robot.address, "--data", &outbox]);
    for (what, request, detail, _patient, pending) in &held {
        let reply = DeskCaller::wait(pending, request, PHASE1)
            .unwrap_or_else(|| panic!("{what}: never answered:\n{}", planner.log()));
        assert_refused(what, request, &reply, TransportStatus::Malformed, detail);
    }
    wait_for_log(&mut planner, &["waiting for an operator's reset-done"], PHASE1);
    for (what, request, detail) in bad_flags(&flag, 200) {
        assert_refused(what, &request, &caller.ask(request, &planner), TransportStatus::Malformed, detail);
    }
    let answer = caller.ask(OperatorRequest { request_id: 300, ..plan }, &planner).decode(parts);
    let answer = answer.unwrap_or_else(|e| panic!("an unreadable reply ({e})"));
    assert_eq!((answer.status, answer.accepted), (TransportStatus::Ok, true), "{}", answer.detail);
    assert_eq!(answer.plan.len(), parts, "after an episode, the plan has every skill: {answer:?}");
    let list = OperatorRequest::new(301, fp, &OperatorQuery::FlagList { offset: 0 });
    let answer = caller.ask(list, &planner).decode(parts).unwrap_or_else(|e| panic!("an unreadable reply ({e})"));
    assert_eq!((answer.status, answer.total, answer.flags), (TransportStatus::Ok, 0, vec![]), "no flag was taken");
    assert_serving(&mut planner);
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap_or_else(|e| panic!("{e}"));
    assert!(!records.iter().any(|r| r.flag_change().is_some()), "no refused flag is journalled");
}
