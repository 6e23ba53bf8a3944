"""MAVProxy, driven the way a user types at its prompt (MAVLINK.md's command list)."""
import re
import subprocess
import sys
import pathlib
import time

MISSION = """QGC WPL 110
0\t0\t2\t178\t0\t3\t-1\t0\t0\t0\t0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1
2\t0\t0\t183\t9\t1900\t0\t0\t0\t0\t0\t1
3\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1
"""


def mavproxy_session(port, tmp_path, script):
    """Types `script` ((wait s, command) pairs) at MAVProxy's prompt; returns what it printed."""
    mavproxy = pathlib.Path(sys.executable).parent / "mavproxy.py"
    p = subprocess.Popen(
        [sys.executable, str(mavproxy), f"--master=udpin:127.0.0.1:{port}", "--nowait",
         "--default-modules=param,wp,cmdlong,arm,mode,relay,misc", f"--state-basedir={tmp_path}"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path,
    )
    for delay, cmd in script:
        time.sleep(delay)
        if cmd:
            p.stdin.write(cmd + "\n")
            p.stdin.flush()
    try:
        # MAVProxy asks before it exits: give it a moment, then stop it.
        p.wait(timeout=3)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
    return p.stdout.read()


def test_mavproxy_takeoff_land_and_reboot(sitl, tmp_path):
    # `takeoff 15` sends 15 in NAV_TAKEOFF's param 7, which PX4 reads as AMSL: below home, so
    # the minimum take-off altitude, said. `land` sends DO_LAND_START: no mission landing, so
    # land here. `reboot` on the ground starts the vehicle afresh.
    s = sitl(43, speedup=5)
    out = mavproxy_session(s.gcs_port, tmp_path, [
        (4.0, "arm throttle"),
        (1.0, "takeoff 15"),
        (4.0, "land"),
        (8.0, "reboot"),
        (3.0, "exit"),
    ])
    for want in [
        "NAV_TAKEOFF: ACCEPTED",
        "Using minimum takeoff altitude: 2.50 m",
        "DO_LAND_START: ACCEPTED",
        "Disarmed",
        "PREFLIGHT_REBOOT_SHUTDOWN: ACCEPTED",
        "Rebooted",
    ]:
        assert want in out, f"{want!r} not in MAVProxy output:\n{out}"


def test_mavproxy_session(sitl, tmp_path):
    s = sitl(42, speedup=2)
    wp = tmp_path / "drop.waypoints"
    wp.write_text(MISSION)
    script = [
        (4.0, "param show MIS_TAKEOFF_ALT"),
        (1.0, f"wp load {wp}"),
        (3.0, "wp list"),
        (2.0, "servo set 10 1900"),
        (1.0, "arm throttle"),
        (1.0, "long DO_SET_MODE 1 4 4"),
        (8.0, "exit"),
    ]
    out = mavproxy_session(s.gcs_port, tmp_path, script)
    # The whole parameter list (MAVFTP refused at once, then PARAM_VALUEs): 96 today.
    got = re.search(r"Received (\d+) parameters", out)
    assert got and int(got.group(1)) >= 90, f"parameter list not received:\n{out}"
    for want in [
        "MIS_TAKEOFF_ALT  2.5",
        "Got MISSION_ACK: TYPE_MISSION: ACCEPTED",
        "183 0 0.0000000000 0.0000000000 0.000000 p1=9.0 p2=1900.0",
        "payload left released",            # servo set 10 1900
        "COMPONENT_ARM_DISARM: ACCEPTED",
        "Mode MISSION",
        "payload right released",           # the mission's DO_SET_SERVO
    ]:
        assert want in out, f"{want!r} not in MAVProxy output:\n{out}"
