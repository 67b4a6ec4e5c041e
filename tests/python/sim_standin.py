#!/usr/bin/env python3
"""A minimal twinplan simulator stand-in, written from docs/wire.md alone.

It serves `twinplan/<cell>/twin/<instance>/eval` like `twinplan sim --instance <instance>`, but answers from tables
instead of physics: the keyed pairs of `twinplan feasibility --list --format json` and the keyed transits of
`twinplan feasibility --list-transits --format json` (one file may carry both). A key is the state masked by the
skill's (or the transit's) interaction set, which the same documents list: a request's state is masked the same
way before it is looked up. Every layout, code, service name and
quality-of-service setting below comes from docs/wire.md.

A request it cannot validate is answered `malformed`; a request for another cell `cell_mismatch`; a valid request
that is not in its tables (the phase-1 agent never asks one) `busy`, with a line `not in the table` on stderr, so
that the planner asks elsewhere and a test can see it.

Needs iceoryx2's Python package, the version of the Rust side, as tests/setup/requirements.txt pins it (the test
command runs this with TWINPLAN_TEST_PYTHON).
"""

import argparse
import ctypes
import json
import os
import sys
import time

try:
    import iceoryx2 as iox2
except ImportError as error:  # the test reports this line
    sys.stderr.write(f"sim_standin: the iceoryx2 Python package is missing ({error}); run it with the tests' Python\n")
    sys.exit(3)

u8, u16, u32, u64, f64 = ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_uint64, ctypes.c_double


def wire_type(name, type_name, size, fields):
    """A ctypes.Structure with docs/wire.md's fields, checked against the table's offsets and size."""
    cls = type(name, (ctypes.Structure,), {"_fields_": [(f, t) for (_, f, t) in fields]})
    cls.type_name = classmethod(lambda _cls: type_name)  # what iceoryx2.get_type_name() asks for
    for offset, field, _ in fields:
        actual = getattr(cls, field).offset
        assert actual == offset, f"{name}.{field} at {actual}, docs/wire.md says {offset}"
    assert ctypes.sizeof(cls) == size, f"{name} is {ctypes.sizeof(cls)} bytes, docs/wire.md says {size}"
    assert ctypes.alignment(cls) == 8, f"{name} must be 8-aligned"
    return cls


# docs/wire.md, "Types". (offset, field, type)
EvalRequest = wire_type(
    "EvalRequest",
    "twinplan.EvalRequest.v2",
    40,
    [
        (0, "request_id", u64),
        (8, "cell_fingerprint", u64),
        (16, "state", u64 * 2),
        (32, "kind", u8),
        (33, "skill", u8),
        (34, "previous", u8),
        (35, "reserved", u8 * 5),
    ],
)
WireEvidence = wire_type(
    "WireEvidence",
    "twinplan.WireEvidence.v2",
    640,
    [
        (0, "time_of_impact", f64),
        (8, "depth", f64),
        (16, "gripper_opening", f64),
        (24, "position_error", f64),
        (32, "angle_error", f64),
        (40, "gripper_pose", f64 * 7),
        (96, "part_pose", f64 * 7),
        (152, "present", u32),
        (156, "segment", u16),
        (158, "waypoint", u16),
        (160, "kind", u8),
        (161, "reserved", u8 * 7),
        (168, "pair_first", u8 * 48),
        (216, "pair_second", u8 * 48),
        (264, "segment_label", u8 * 48),
        (312, "message", u8 * 320),
        (632, "clearance", f64),
    ],
)
EvalResult = wire_type(
    "EvalResult",
    "twinplan.EvalResult.v4",
    712,
    [
        (0, "request_id", u64),
        (8, "cell_fingerprint", u64),
        (16, "state", u64 * 2),
        (32, "server_pid", u32),
        (36, "server_instance", u32),
        (40, "sim_time_s", f64),
        (48, "evidence", WireEvidence),
        (688, "kind", u8),
        (689, "skill", u8),
        (690, "previous", u8),
        (691, "status", u8),
        (692, "outcome", u8),
        (693, "reserved", u8 * 3),
        (696, "interaction_set", u64 * 2),
    ],
)
SimAnnouncement = wire_type(
    "SimAnnouncement",
    "twinplan.SimAnnouncement.v1",
    24,
    [(0, "cell_fingerprint", u64), (8, "started_unix_ns", u64), (16, "pid", u32), (20, "instance", u32)],
)

# docs/wire.md, "Codes".
OUTCOMES = [
    "success",
    "precondition failed",
    "collision",
    "waypoint timeout",
    "postcondition failed",
    "error",
    "tight",
]
OUTCOME_ERROR = 5
STATUS_OK, STATUS_CELL_MISMATCH, STATUS_BUSY, STATUS_MALFORMED = 0, 1, 2, 3
KIND_SKILL, KIND_TRANSIT = 0, 1
NO_PREVIOUS = 255
EVERY_PART = (1 << 128) - 1
EVIDENCE_KINDS = [
    "none",
    "already assembled",
    "initial pose blocked",
    "contact",
    "out of reach",
    "segment too slow",
    "grasp missed",
    "not at goal",
    "not at rest",
    "simulation error",
    "previous not assembled",
    "clearance",
]
MAX_SIMULATORS = 32


def from_words(words):
    """A set of parts from the wire's two words, the low one first (docs/wire.md, "Conventions")."""
    return words[0] | words[1] << 64


def to_words(bits):
    return (u64 * 2)(bits & (1 << 64) - 1, bits >> 64)

# docs/wire.md, "Quality of service".
EVAL_QOS = dict(
    max_servers=2, max_clients=4, max_nodes=8, max_active_requests_per_client=4, max_response_buffer_size=4
)
EVENT_QOS = dict(max_notifiers=36, max_listeners=4, max_nodes=40, event_id_max_value=33)
ANNOUNCE_QOS = dict(
    history_size=32, subscriber_max_buffer_size=32, max_publishers=36, max_subscribers=8, max_nodes=40
)


def code_of(names, name, what):
    """The code of a name as the CLI's JSON spells it (snake_case of docs/wire.md's names)."""
    spelled = [n.replace(" ", "_") for n in names]
    if name not in spelled:
        raise SystemExit(f"sim_standin: unknown {what} {name!r} in the table")
    return spelled.index(name)


def write_text(field, text):
    """UTF-8, NUL-padded, cut at a character boundary."""
    data = text.encode("utf-8")[: len(field)]
    while data:
        try:
            data.decode("utf-8")
            break
        except UnicodeDecodeError:
            data = data[:-1]
    ctypes.memset(ctypes.addressof(field), 0, len(field))
    ctypes.memmove(ctypes.addressof(field), data, len(data))


class Tables:
    """(kind, state, skill, previous) -> (outcome, evidence kind, message, sim_time_s)."""

    def __init__(self, pairs_file, transits_file):
        pairs_doc = json.load(open(pairs_file, encoding="utf-8"))
        transits_doc = json.load(open(transits_file, encoding="utf-8"))
        self.part_names = pairs_doc["part_names"]
        if transits_doc["part_names"] != self.part_names:
            raise SystemExit("sim_standin: the pairs and the transits are of different cells")
        self.ids = {name: i for i, name in enumerate(self.part_names)}
        self.cell = pairs_doc.get("cell")
        self.fingerprint = pairs_doc.get("fingerprint")
        self.answers = {}
        # What each skill's and each transit's outcome can depend on (docs/commands.md, `feasibility`).
        self.skill_sets = {self.ids[s["skill"]]: self.state(s["parts"]) for s in pairs_doc["interaction_sets"]}
        self.transit_sets = {
            (NO_PREVIOUS if t["from"] is None else self.ids[t["from"]], self.ids[t["to"]]): self.state(t["parts"])
            for t in transits_doc["transit_sets"]
        }
        for p in pairs_doc["pairs"]:
            key = (KIND_SKILL, self.state(p["assembled"]), self.ids[p["skill"]], NO_PREVIOUS)
            self.answers[key] = self.answer(p, p.get("sim_time_s", 0.0))
        for t in transits_doc["transits"]:
            previous = NO_PREVIOUS if t["from"] is None else self.ids[t["from"]]
            key = (KIND_TRANSIT, self.state(t["assembled"]), self.ids[t["to"]], previous)
            self.answers[key] = self.answer(t, 0.0)
        self.pairs = len(pairs_doc["pairs"])
        self.transits = len(transits_doc["transits"])

    def interaction_set(self, kind, skill, previous):
        """The set an answer was keyed by: the planner is told it, so that the answer stands for every state with
        the same key (docs/wire.md, `interaction_set`); every bit (the exact state) where the tables list none."""
        if kind == KIND_SKILL:
            return self.skill_sets.get(skill, EVERY_PART)
        return self.transit_sets.get((previous, skill), EVERY_PART)

    def key(self, kind, state, skill, previous):
        """The request's state masked by the interaction set its answer was keyed by."""
        return state & self.interaction_set(kind, skill, previous)

    def state(self, names):
        bits = 0
        for name in names:
            bits |= 1 << self.ids[name]
        return bits

    @staticmethod
    def answer(entry, sim_time_s):
        evidence = entry["evidence"]
        return (
            code_of(OUTCOMES, entry["outcome"], "outcome"),
            code_of(EVIDENCE_KINDS, evidence["kind"], "evidence kind"),
            evidence.get("message", ""),
            float(sim_time_s),
        )


class StandIn:
    def __init__(self, args, tables):
        self.tables = tables
        self.parts = len(tables.part_names)
        self.fingerprint = int(args.fingerprint, 16)
        self.instance = args.instance
        self.pid = os.getpid()
        self.served = 0
        self.unknown = 0

        prefix = os.environ.get("TWINPLAN_IPC_PREFIX", "twinplan_")
        root = os.environ.get("TWINPLAN_IPC_ROOT")
        config = iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(prefix)
        if root:
            config.global_cfg.root_path = iox2.Path.new(root)
        self.node = (
            iox2.NodeBuilder.new()
            .config(config)
            .name(iox2.NodeName.new(f"twinplan-sim-standin-{self.instance}"))
            .create(iox2.ServiceType.Ipc)
        )

        base = f"twinplan/{args.cell_name}/twin"
        self.eval_service = self.request_response(f"{base}/{self.instance}/eval")
        self.server = self.eval_service.server_builder().create()
        self.requested_service = self.event(f"{base}/{self.instance}/eval/requested")
        self.listener = self.requested_service.listener_builder().create()
        self.answered_service = self.event(f"{base}/answered")
        self.answered = self.answered_service.notifier_builder().create()
        self.announce_service = self.announcements(f"{base}/announce")
        self.publisher = self.announce_service.publisher_builder().create()
        self.announced_service = self.event(f"{base}/announced")
        self.announced = self.announced_service.notifier_builder().create()
        self.event_id = iox2.EventId.new(self.instance + 1)
        self.announcement = SimAnnouncement(
            cell_fingerprint=self.fingerprint, started_unix_ns=time.time_ns(), pid=self.pid, instance=self.instance
        )

    def request_response(self, name):
        builder = self.node.service_builder(iox2.ServiceName.new(name)).request_response(EvalRequest, EvalResult)
        for setting, value in EVAL_QOS.items():
            builder = getattr(builder, setting)(value)
        return builder.open_or_create()

    def event(self, name):
        builder = self.node.service_builder(iox2.ServiceName.new(name)).event()
        for setting, value in EVENT_QOS.items():
            builder = getattr(builder, setting)(value)
        return builder.open_or_create()

    def announcements(self, name):
        builder = self.node.service_builder(iox2.ServiceName.new(name)).publish_subscribe(SimAnnouncement)
        for setting, value in ANNOUNCE_QOS.items():
            builder = getattr(builder, setting)(value)
        return builder.open_or_create()

    def announce(self):
        self.publisher.send_copy(self.announcement)
        self.announced.notify_with_custom_event_id(self.event_id)

    def respond(self, request):
        """The EvalResult for one request: it echoes the query, and carries a status (and, if ok, a result)."""
        state = from_words(request.state)
        result = EvalResult(
            request_id=request.request_id,
            cell_fingerprint=self.fingerprint,
            state=request.state,
            server_pid=self.pid,
            server_instance=self.instance,
            sim_time_s=0.0,
            kind=request.kind,
            skill=request.skill,
            previous=request.previous,
            outcome=OUTCOME_ERROR,
            interaction_set=to_words(EVERY_PART),
        )
        if request.cell_fingerprint != self.fingerprint:
            result.status = STATUS_CELL_MISMATCH
            return result
        full = (1 << self.parts) - 1
        valid = (
            request.kind in (KIND_SKILL, KIND_TRANSIT)
            and state & ~full == 0
            and request.skill < self.parts
            and (request.kind == KIND_SKILL or request.previous == NO_PREVIOUS or request.previous < self.parts)
        )
        if not valid:
            sys.stderr.write(f"sim_standin: malformed request {request.request_id}\n")
            result.status = STATUS_MALFORMED
            return result
        # `previous` means nothing for a skill.
        previous = NO_PREVIOUS if request.kind == KIND_SKILL else request.previous
        key = self.tables.key(request.kind, state, request.skill, previous)
        found = self.tables.answers.get((request.kind, key, request.skill, previous))
        if found is None:
            self.unknown += 1
            sys.stderr.write(
                f"sim_standin: not in the table: kind {request.kind} state {state:#x} "
                f"skill {request.skill} previous {request.previous}\n"
            )
            result.status = STATUS_BUSY
            return result
        outcome, evidence_kind, message, sim_time_s = found
        result.status = STATUS_OK
        result.interaction_set = to_words(self.tables.interaction_set(request.kind, request.skill, previous))
        result.outcome = outcome
        result.sim_time_s = sim_time_s
        result.evidence.kind = evidence_kind
        write_text(result.evidence.message, message)
        return result

    def drain(self):
        """Answers every waiting request; returns how many."""
        count = 0
        while True:
            active = self.server.receive()
            if active is None:
                return count
            request = EvalRequest.from_buffer_copy(active.payload().contents)
            active.send_copy(self.respond(request))
            active.delete()
            count += 1

    def serve(self, tick):
        self.announce()
        sys.stderr.write(
            f"sim_standin: simulator serving instance={self.instance} pid={self.pid} "
            f"fingerprint={self.fingerprint:016x} pairs={self.tables.pairs} transits={self.tables.transits}\n"
        )
        waitset = iox2.WaitSetBuilder.new().create(iox2.ServiceType.Ipc)
        guards = [waitset.attach_notification(self.listener), waitset.attach_interval(tick)]
        stop = (iox2.WaitSetRunResult.TerminationRequest, iox2.WaitSetRunResult.Interrupt)
        try:
            while True:
                _, run = waitset.wait_and_process_with_timeout(tick)
                if run in stop:
                    break
                self.listener.try_wait()  # empty the listener; the requests are drained either way
                answered = self.drain()
                if answered:
                    self.served += answered
                    self.answered.notify_with_custom_event_id(self.event_id)
                self.announce()
        except KeyboardInterrupt:
            pass
        del guards
        sys.stderr.write(f"sim_standin: stopping served={self.served} unknown={self.unknown}\n")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cell-name", required=True, help="the cell's name, as in its service names")
    parser.add_argument("--fingerprint", required=True, help="16 hex digits, as `twinplan check` prints them")
    parser.add_argument("--instance", type=int, default=0, help="this simulator's instance number")
    parser.add_argument("--pairs", required=True, help="JSON of `twinplan feasibility --list --format json`")
    parser.add_argument(
        "--transits", required=True, help="JSON of `twinplan feasibility --list-transits --format json`"
    )
    parser.add_argument("--tick-ms", type=int, default=250, help="longest wait between two looks at the server")
    args = parser.parse_args()
    if not 0 <= args.instance < MAX_SIMULATORS:
        parser.error(f"--instance must be below {MAX_SIMULATORS}")
    if len(args.fingerprint) != 16:
        parser.error("--fingerprint takes 16 hex digits")
    tables = Tables(args.pairs, args.transits)
    if tables.fingerprint is not None and tables.fingerprint != args.fingerprint.lower():
        sys.stderr.write(f"sim_standin: the tables are of cell {tables.fingerprint}, serving as {args.fingerprint}\n")
    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    StandIn(args, tables).serve(iox2.Duration.from_millis(args.tick_ms))


if __name__ == "__main__":
    main()
