"""pymavlink, as a user of it writes code: upload a WPL 110 mission with DO_SET_SERVO
releases, fly it in AUTO (PX4 MISSION mode), see both releases, land, disarm."""
import time

from pymavlink import mavutil

from conftest import upload_wpl, wait_ready_to_arm

MISSION = """QGC WPL 110
0\t0\t2\t178\t0\t3\t-1\t0\t0\t0\t0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t15\t1
2\t0\t3\t16\t1\t0\t0\t0\t47.397922\t8.545594\t15\t1
3\t0\t0\t183\t9\t1900\t0\t0\t0\t0\t0\t1
4\t0\t2\t93\t5\t0\t0\t0\t0\t0\t0\t1
5\t0\t0\t183\t10\t1900\t0\t0\t0\t0\t0\t1
6\t0\t3\t21\t0\t0\t0\t0\t0\t0\t0\t1
"""


def connect(port):
    m = mavutil.mavlink_connection(f"udpin:0.0.0.0:{port}", source_system=255)
    assert m.wait_heartbeat(timeout=10), "no heartbeat"
    return m


def upload(master, path):
    loaded, ack = upload_wpl(master, path, timeout=5)
    assert loaded == 7
    return ack


def test_wpl_mission_with_two_releases(sitl, tmp_path):
    s = sitl(21, speedup=20)
    master = connect(s.gcs_port)
    assert master.messages["HEARTBEAT"].autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    path = tmp_path / "drops.waypoints"
    path.write_text(MISSION)
    assert upload(master, path) == mavutil.mavlink.MAV_MISSION_ACCEPTED

    # Mode by name, the PX4 way pymavlink decodes it. Armed once the vehicle says it can.
    wait_ready_to_arm(master)
    master.arducopter_arm()
    ack = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
    assert ack.result == mavutil.mavlink.MAV_RESULT_ACCEPTED, ack
    master.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 4, 0, 0, 0, 0)
    texts, reached, servo9 = [], set(), 0
    landed_disarmed = False
    deadline = time.time() + 90
    saw_mission_mode = False
    while time.time() < deadline and not landed_disarmed:
        m = master.recv_match(blocking=True, timeout=1)
        if m is None:
            continue
        t = m.get_type()
        if t == "STATUSTEXT":
            texts.append(m.text)
        elif t == "MISSION_ITEM_REACHED":
            reached.add(m.seq)
        elif t == "SERVO_OUTPUT_RAW":
            servo9 = max(servo9, m.servo9_raw)
        elif t == "HEARTBEAT" and m.get_srcSystem() == 1:
            if master.flightmode == "MISSION":
                saw_mission_mode = True
            armed = m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            if 6 in reached and not armed:
                landed_disarmed = True
    assert saw_mission_mode, "pymavlink decodes the PX4 mode as MISSION"
    assert "payload right released" in texts, texts
    assert "payload left released" in texts, texts
    assert servo9 == 1900
    assert reached >= {1, 2, 3, 4, 5, 6}
    assert landed_disarmed, texts


def test_params_and_bad_input(sitl):
    s = sitl(22, speedup=5)
    master = connect(s.gcs_port)
    master.param_fetch_one("MIS_TAKEOFF_ALT")
    v = master.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
    assert v.param_id == "MIS_TAKEOFF_ALT" and abs(v.param_value - 2.5) < 1e-6
    master.param_set_send("MIS_TAKEOFF_ALT", 7.0)
    v = master.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
    assert abs(v.param_value - 7.0) < 1e-6
    # Garbage on the socket, a nonsense command: the vehicle answers and keeps going.
    master.write(b"\xfd\x09garbage\x00\x01")
    master.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_SET_SERVO, 0, float("nan"), 1e9, 0, 0, 0, 0, 0)
    ack = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
    assert ack.result == mavutil.mavlink.MAV_RESULT_DENIED
    assert master.wait_heartbeat(timeout=5)
