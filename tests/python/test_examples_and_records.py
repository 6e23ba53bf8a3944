"""The example scripts in mission/examples run as a user would run them, and the ground
tool's flight.tlog opens with pymavlink."""
import json
import pathlib
import subprocess
import sys

from pymavlink import mavutil

from conftest import BINARY, ROOT
from test_mavsdk import GRPC_BASE

EXAMPLES = ROOT / "mission" / "examples"


def run_example(name, *args):
    p = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stdout + p.stderr
    return p.stdout


def test_pymavlink_example(sitl):
    s = sitl(44, speedup=20)
    out = run_example("pymavlink_payload_drop.py", "--port", str(s.gcs_port))
    assert "released: right" in out and "released: left" in out and "landed and disarmed" in out, out


def test_mavsdk_example(sitl):
    s = sitl(45, speedup=10)
    out = run_example("mavsdk_payload_drop.py", "--port", str(s.api_port), "--grpc-port", str(GRPC_BASE + 45))
    assert "released: right" in out and "released: left" in out and "landed and disarmed" in out, out


def test_fly_tlog_opens_with_pymavlink(tmp_path):
    out = tmp_path / "records"
    p = subprocess.run(
        [BINARY, "fly", str(ROOT / "mission/plans/payload-drop.waypoints"), "--spawn", "--speedup", "20", "--out", str(out), "--quiet"],
        capture_output=True, text=True, timeout=240, cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    log = mavutil.mavlink_connection(str(out / "flight.tlog"))
    heartbeats, first, last, total, ours, stamps = 0, None, None, 0, 0, []
    while True:
        m = log.recv_match()
        if m is None:
            break
        total += 1
        stamps.append(m._timestamp)
        ours += m.get_srcSystem() == 255
        if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1:
            heartbeats += 1
        if m.get_type() == "GLOBAL_POSITION_INT":
            first = m.time_boot_ms if first is None else first
            last = m.time_boot_ms
    assert total > 1000
    # One heartbeat per second of vehicle time, over the whole recording.
    span_s = (last - first) / 1000.0
    assert abs(heartbeats - span_s) <= 3, (heartbeats, span_s)
    assert span_s >= summary["sim_time_s"] - 1
    # Both directions: the tool's own frames (its arm command, its heartbeats) are there too.
    assert ours >= summary["sim_time_s"] - 3, ours
    # Stamped with the vehicle's clock: the log spans the flight, not the wall time it took.
    assert abs((stamps[-1] - stamps[0]) - summary["sim_time_s"]) < 2, (stamps[0], stamps[-1])


def test_pymavlink_example_starts_its_own_vehicle_with_the_plugin():
    out = run_example("pymavlink_payload_drop.py", "--spawn")
    assert "released: right" in out and "released: left" in out and "landed and disarmed" in out, out


def test_mavsdk_example_starts_its_own_vehicle_with_the_plugin():
    out = run_example("mavsdk_payload_drop.py", "--spawn", "--grpc-port", str(GRPC_BASE + 47))
    assert "released: right" in out and "released: left" in out and "landed and disarmed" in out, out
