"""The pytest plugin (python/, pytest-vtol-sitl): the fixture, the helpers, a flight through
pymavlink that is the same every run, and the package installed in a fresh venv."""
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from conftest import BINARY, ROOT, upload_wpl, wait_ready_to_arm
from test_mavsdk import GRPC_BASE

pytest.importorskip("vtol_sitl_pytest")
import vtol_sitl_pytest  # noqa: E402

HOP = ROOT / "mission" / "plans" / "hop.waypoints"


def connect(sitl):
    m = mavutil.mavlink_connection(sitl.pymavlink, source_system=255)
    assert m.wait_heartbeat(timeout=15), "no heartbeat"
    # As on PX4: the estimator aligns first (under a second of sim time); an arm before the
    # pre-arm bit is DENIED (this test once raced it in CI).
    wait_ready_to_arm(m)
    return m


def upload(m, path):
    _, ack = upload_wpl(m, path)
    assert ack == 0, ack


def command(m, cmd, *p):
    p = list(p) + [0] * (7 - len(p))
    m.mav.command_long_send(m.target_system, m.target_component, cmd, 0, *p)
    ack = m.recv_match(type="COMMAND_ACK", condition=f"COMMAND_ACK.command=={cmd}", blocking=True, timeout=5)
    assert ack is not None and ack.result == 0, ack


def fly_hop(sitl):
    """Upload, mission mode, arm; every GLOBAL_POSITION_INT from the arm to the disarm."""
    m = connect(sitl)
    upload(m, HOP)
    command(m, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 4)
    # Wall-clock pauses before the arm change nothing: the vehicle's clock is held.
    time.sleep(0.3)
    command(m, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    track, took_off = [], False
    end = time.time() + 120
    while time.time() < end:
        msg = m.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=1)
        if msg is None:
            continue
        if msg.get_type() == "GLOBAL_POSITION_INT":
            track.append((msg.time_boot_ms, msg.lat, msg.lon, msg.relative_alt, msg.vx, msg.vy, msg.vz))
            took_off |= msg.relative_alt > 2000
        elif took_off and not msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            m.close()
            return track
    raise AssertionError("the hop did not end")


def test_a_pymavlink_flight_is_the_same_every_run():
    tracks = []
    for _ in range(2):
        with vtol_sitl_pytest.start_sitl(speedup=20, cwd=ROOT) as s:
            tracks.append(fly_hop(s))
    assert len(tracks[0]) > 100
    assert tracks[0] == tracks[1]


def test_the_fixture_gives_a_vehicle_and_the_helpers_read_its_release(vtol_sitl):
    assert vtol_sitl.pymavlink.startswith("udpin:127.0.0.1:")
    assert vtol_sitl.mavsdk.startswith("udpin://127.0.0.1:")
    assert vtol_sitl.ports["ground_peer"].endswith(str(vtol_sitl.ground_port))
    m = connect(vtol_sitl)
    upload(m, HOP)
    command(m, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, 4, 4)
    command(m, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    t_ms, station = vtol_sitl_pytest.wait_for_release(m, timeout_s=60)
    assert station == "right"
    excursion = vtol_sitl_pytest.release_excursion(m, t_ms, window_s=2)
    assert 0.0 <= excursion < 0.2, excursion


@pytest.mark.vtol_sitl(speedup=5, args=["--controller", "cascade"])
def test_the_marker_sets_how_the_vehicle_starts(vtol_sitl):
    assert vtol_sitl.proc.poll() is None
    assert "--controller" in vtol_sitl.proc.args and "5" in vtol_sitl.proc.args


def test_the_plugin_installs_in_a_fresh_venv(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    pip = subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", str(ROOT / "python")],
                         capture_output=True, text=True, timeout=600)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    (tmp_path / "test_it.py").write_text(
        "def test_vehicle(vtol_sitl):\n"
        "    assert vtol_sitl.proc.poll() is None and vtol_sitl.ports['ground']\n"
    )
    r = subprocess.run([str(py), "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path / "test_it.py")],
                       capture_output=True, text=True, timeout=120, env={"VTOL_SITL_BIN": BINARY, "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0 and "1 passed" in r.stdout, r.stdout + r.stderr


def test_a_mavsdk_flight_is_the_same_every_run():
    """MAVSDK (mavsdk-grpc): upload, start the mission (MISSION mode), arm; the positions the
    vehicle reports from the arm to the disarm are the same twice."""
    import asyncio

    mavsdk = pytest.importorskip("mavsdk_grpc")
    from mavsdk_grpc.mission_raw import MissionItem

    items = []
    for line in HOP.read_text().splitlines()[1:]:
        f = line.split()
        seq, current, frame, cmd = (int(v) for v in f[:4])
        p1, p2, p3, p4, x, y, z = (float(v) for v in f[4:11])
        if frame in (0, 3):
            x, y = round(x * 1e7), round(y * 1e7)
        items.append(MissionItem(seq, frame, cmd, current, int(f[11]), p1, p2, p3, p4, int(x), int(y), z, 0))

    async def fly(s, grpc_port):
        drone = mavsdk.System(port=grpc_port)
        await drone.connect(system_address=s.mavsdk)
        async for st in drone.core.connection_state():
            if st.is_connected:
                break
        async for h in drone.telemetry.health():
            if h.is_global_position_ok and h.is_home_position_ok:
                break
        await drone.mission_raw.upload_mission(items)
        await drone.mission_raw.start_mission()
        await asyncio.sleep(0.3)  # wall time before the arm changes nothing
        track = []

        async def record():
            async for p in drone.telemetry.position():
                track.append((p.latitude_deg, p.longitude_deg, p.relative_altitude_m))

        rec = asyncio.ensure_future(record())
        await drone.action.arm()
        took_off = False
        async for a in drone.telemetry.in_air():
            took_off |= a
            if took_off and not a:
                break
        rec.cancel()
        return track

    tracks = []
    for k in range(2):
        with vtol_sitl_pytest.start_sitl(speedup=10, cwd=ROOT) as s:
            tracks.append(asyncio.run(asyncio.wait_for(fly(s, GRPC_BASE + 48 + k), 120)))
    # The same positions in the same order; only where the recording stopped (after the
    # landing, on the wall clock) may differ.
    a, b = sorted(tracks, key=len)
    assert len(a) > 100, len(a)
    assert len(a) > 0.9 * len(b), (len(a), len(b))
    assert b[: len(a)] == a


def test_a_servo_set_on_the_ground_still_releases_while_the_clock_is_held(vtol_sitl):
    """The held clock runs for the steps the plant needs to see a new output, then holds
    again: a release on the ground arrives, and time stands still after it."""
    m = connect(vtol_sitl)

    def latest():
        """The newest position report (what was queued before it is dropped)."""
        time.sleep(0.5)
        last = None
        while True:
            x = m.recv_match(type="GLOBAL_POSITION_INT", blocking=False)
            if x is None:
                return last or m.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=5)
            last = x

    g = latest()
    g2 = latest()
    assert g.time_boot_ms == g2.time_boot_ms, "held while disarmed"
    command(m, mavutil.mavlink.MAV_CMD_DO_SET_SERVO, 9, 1900)
    text = m.recv_match(type="STATUSTEXT", condition="'released' in STATUSTEXT.text", blocking=True, timeout=10)
    assert text is not None and "right" in text.text
    a = latest()
    b = latest()
    assert g.time_boot_ms < a.time_boot_ms < g.time_boot_ms + 1000, (g.time_boot_ms, a.time_boot_ms)
    assert b.time_boot_ms == a.time_boot_ms, "held again"
