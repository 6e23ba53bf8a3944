"""Fixtures: a `vtol-sitl run` per test (through the pytest plugin in python/), stopped afterwards."""
import os
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BINARY = os.environ.get("VTOL_SITL_BIN", str(ROOT / "target" / "release" / "vtol-sitl"))


try:
    import vtol_sitl_pytest
except ImportError:  # the plugin not installed (scripts/test installs it): the repository's copy
    sys.path.insert(0, str(ROOT / "python"))
    import vtol_sitl_pytest

os.environ.setdefault("VTOL_SITL_BIN", BINARY)


def pytest_configure(config):
    # mavsdk-grpc 3.17.4 finds its mavsdk_server with importlib.resources.path (deprecated in
    # Python 3.11): its code, not ours, and harmless until Python removes that function; filtered
    # here for that reason rather than shown once per MAVSDK test.
    config.addinivalue_line(
        "filterwarnings",
        "ignore:path is deprecated:DeprecationWarning:mavsdk_grpc.system",
    )


class Sitl:
    """A vehicle through the pytest plugin (free ports), with the clock running from boot as
    these tests were written for (`--no-hold`; the plugin's own tests cover the hold).
    `instance` only numbers a test's MAVSDK gRPC port; `gcs_port` / `api_port` are where the
    vehicle sends first (listen there with udpin)."""

    def __init__(self, instance, speedup, args=()):
        self.instance = instance
        self.sitl = vtol_sitl_pytest.Sitl(speedup=speedup, args=args, hold=False, cwd=ROOT)
        self.gcs_port = self.sitl.ground_port
        self.api_port = self.sitl.api_port
        self.proc = self.sitl.proc

    def stop(self):
        self.sitl.stop()


def wait_ready_to_arm(master, timeout=30):
    """Waits for SYS_STATUS's pre-arm bit, as a PX4 user must before arming: the onboard
    estimator aligns first (under a second of sim time after start)."""
    import time

    from pymavlink import mavutil

    prearm = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK
    deadline = time.time() + timeout
    while time.time() < deadline:
        m = master.recv_match(type="SYS_STATUS", blocking=True, timeout=1)
        if m is not None and m.onboard_control_sensors_health & prearm:
            return
    raise AssertionError("the vehicle never became ready to arm")


def upload_wpl(master, path, timeout=10):
    """Uploads a WPL 110 file with pymavlink's loader and the mission protocol; returns (items
    loaded, the MISSION_ACK type)."""
    from pymavlink import mavwp

    wp = mavwp.MAVWPLoader(target_system=master.target_system, target_component=master.target_component)
    loaded = wp.load(str(path))
    master.waypoint_count_send(wp.count())
    while True:
        msg = master.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=timeout)
        assert msg is not None, "upload stalled"
        if msg.get_type() == "MISSION_ACK":
            return loaded, msg.type
        master.mav.send(wp.wp(msg.seq))


@pytest.fixture
def sitl(request):
    """`sitl(instance, speedup, args)` starts one; all are stopped when the test ends."""
    started = []

    def start(instance, speedup=10, args=()):
        s = Sitl(instance, speedup, args)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()


def _descendants(pid):
    """The pids of `pid`'s descendants with their command names (from /proc; empty where there
    is no /proc)."""
    children = {}
    for d in pathlib.Path("/proc").glob("[0-9]*"):
        try:
            fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            name = (d / "comm").read_text().strip()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append((int(d.name), name))
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child[0])
    return out


@pytest.fixture(autouse=True)
def no_mavsdk_server_outlives_its_test():
    """Stops every mavsdk_server the test started. MAVSDK-Python stops its server when the
    System is collected or at exit, after the interpreter has joined its threads, and one of
    those threads reads the server's output until the server ends: a System a failed test's
    traceback keeps alive would hang pytest at exit (and a CI run with it)."""
    yield
    import signal

    for pid, name in _descendants(os.getpid()):
        if name == "mavsdk_server":
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
