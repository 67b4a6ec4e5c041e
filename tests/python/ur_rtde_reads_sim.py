#!/usr/bin/env python3
"""ur_rtde, an RTDE client written outside this project (SDU Robotics), against `twinplan controller-sim`.

ur_rtde's RTDEReceiveInterface always dials port 30004, so the simulator gets its own loopback address with the
standard RTDE port and free ports for the other interfaces:
    twinplan controller-sim --listen 'ur://127.0.0.9?dashboard=0&primary=0&secondary=0'
Then: the receive interface reads `timestamp` and `actual_TCP_pose` (a recipe of its own and its default recipe of
every variable it knows); ur_rtde's Dashboard client talks to the Dashboard; a `movel` sent on the secondary
interface moves the pose ur_rtde reads to the target, with timestamps that bracket the run-log entry of the program.

Usage: ur_rtde_reads_sim.py TWINPLAN_BINARY. Exit 0 and a last line `ur_rtde_reads_sim: ok` on success.
Needs: ur_rtde, as tests/setup/requirements.txt pins it (the test command runs this with TWINPLAN_TEST_PYTHON).
"""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse

try:
    import dashboard_client
    import rtde_receive
except ImportError as error:  # the Rust test reports this line
    sys.stderr.write(f"ur_rtde_reads_sim: ur_rtde is missing ({error}); run it with the tests' TWINPLAN_TEST_PYTHON\n")
    sys.exit(3)

HOST = "127.0.0.9"
HOME = [0.0, 0.2, 0.4, math.pi, 0.0, 0.0]  # the Cranfield cell's home, in the robot's base frame
TARGET = [0.1, 0.2, 0.3, math.pi, 0.0, 0.0]
A, V = 1.2, 0.25


def trapezoid(length, v, a):
    """The duration of a straight move under the trapezoidal profile (ipc_types::trajectory::Trapezoid)."""
    if length >= v * v / a:
        return length / v + v / a
    return 2.0 * math.sqrt(length / a)


def wait_until(done, what, limit=10.0):
    """Polls `done` until it holds, failing with `what` after `limit` seconds."""
    deadline = time.monotonic() + limit
    while not done():
        assert time.monotonic() < deadline, f"{what}: not within {limit} s"
        time.sleep(0.01)


def close(a, b, tol=1e-9):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def main():
    binary = sys.argv[1]
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "runs.jsonl")
        sim = subprocess.Popen(
            [binary, "controller-sim", "--listen", f"ur://{HOST}?dashboard=0&primary=0&secondary=0", "--log", log],
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            run(sim, log)
        finally:
            sim.send_signal(signal.SIGTERM)
            code = sim.wait(timeout=10)
        assert code == 0, f"controller-sim exited with {code} on SIGTERM"
    print("ur_rtde_reads_sim: ok")


def run(sim, log):
    address = sim.stdout.readline().strip()
    assert address.startswith(f"ur://{HOST}?"), f"the first line is the address, not {address!r}"
    ports = {k: int(v[0]) for k, v in urllib.parse.parse_qs(urllib.parse.urlparse(address).query).items()}
    assert ports["rtde"] == 30004, address

    # ur_rtde's full default recipe: every variable it knows must be one the controller documents.
    full = rtde_receive.RTDEReceiveInterface(HOST)
    wait_until(lambda: full.isConnected() and full.getRobotMode() == 7, "the full recipe's stream")
    assert full.getRobotMode() == 7 and full.getSafetyMode() == 1 and full.getRuntimeState() == 1
    assert close(full.getActualTCPPose(), HOME), full.getActualTCPPose()
    full.disconnect()

    r = rtde_receive.RTDEReceiveInterface(HOST, 500.0, ["timestamp", "actual_TCP_pose", "runtime_state"])
    t1 = r.getTimestamp()
    assert t1 >= 0.0, t1
    wait_until(lambda: r.getTimestamp() > t1, "the controller clock advancing")
    assert close(r.getActualTCPPose(), HOME), r.getActualTCPPose()

    dash = dashboard_client.DashboardClient(HOST, ports["dashboard"])
    dash.connect()
    assert dash.robotmode() == "Robotmode: RUNNING", dash.robotmode()
    assert dash.isInRemoteControl()
    assert not dash.running()

    program = "def probe_1():\n  movel(p[%s], a=%s, v=%s)\nend\n" % (", ".join(repr(x) for x in TARGET), A, V)
    with socket.create_connection((HOST, ports["secondary"]), timeout=5) as s:
        s.sendall(program.encode())
        samples = []
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            samples.append((r.getTimestamp(), r.getRuntimeState(), r.getActualTCPPose()))
            if any(x[1] == 2 for x in samples) and samples[-1][1] == 1:
                break
            time.sleep(0.002)
    playing = [x for x in samples if x[1] == 2]
    assert playing, "ur_rtde never saw the program running"
    end = samples[-1]
    assert end[1] == 1, "ur_rtde never saw the program stop"
    assert close(end[2], TARGET), end[2]
    # Mid-move poses lie on the straight line from home to the target.
    for _, _, pose in playing:
        f = (HOME[2] - pose[2]) / (HOME[2] - TARGET[2])
        assert -1e-9 <= f <= 1 + 1e-9 and abs(pose[0] - 0.1 * f) < 1e-9, pose
    assert not dash.running()
    dash.disconnect()
    r.disconnect()

    with open(log) as f:
        records = [json.loads(line) for line in f if line.strip()]
    assert len(records) == 1 and records[0]["outcome"] == "completed", records
    rec = records[0]
    expected = trapezoid(math.dist(HOME[:3], TARGET[:3]), V, A)
    assert abs((rec["end"] - rec["start"]) - expected) < 1e-9, (rec, expected)
    # ur_rtde's timestamps bracket the program's start and end on the controller clock.
    assert samples[0][0] <= rec["start"] <= playing[0][0], (samples[0][0], rec, playing[0][0])
    assert playing[-1][0] <= rec["end"] <= end[0], (playing[-1][0], rec, end[0])


if __name__ == "__main__":
    main()
