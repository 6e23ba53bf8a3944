"""PX4's multi-vehicle SITL ports: every instance sends its ground link to one port (14550 by
default; here a free port given with --ground-peer, so the test runs beside anything) and is
system N + 1 (MAV_SYS_ID), so one pymavlink listener sees the fleet and commands each vehicle by
its system id without disturbing the others. pymavlink's udpin sends every message to every
vehicle it has heard: each must act only on what is addressed to it."""
import socket
import struct
import subprocess
import time

from pymavlink import mavutil

from conftest import BINARY, ROOT

INSTANCES = (201, 202, 203)


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_three_instances_on_one_ground_port_are_told_apart_and_commanded_by_system_id():
    port = free_udp_port()
    master = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    procs = [
        subprocess.Popen(
            [BINARY, "run", "--instance", str(n), "--speedup", "5", "--duration", "600",
             "--ground-peer", f"127.0.0.1:{port}"],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for n in INSTANCES
    ]
    try:
        want = {n + 1 for n in INSTANCES}
        heard = set()
        ready = set()
        deadline = time.time() + 60
        prearm = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK
        while time.time() < deadline and ready != want:
            m = master.recv_match(type=["HEARTBEAT", "SYS_STATUS"], blocking=True, timeout=1)
            if m is None or m.get_srcComponent() != 1:
                continue
            sysid = m.get_srcSystem()
            heard.add(sysid)
            if (sysid in want and m.get_type() == "SYS_STATUS"
                    and m.onboard_control_sensors_health & prearm):
                ready.add(sysid)
        # A free port may already be the ground peer of another test's vehicle (system 1, from
        # the plugin, which also picks free ports): such a stranger is heard too, and ignores
        # what this test sends to 202-204. The fleet itself is exactly want.
        assert want <= heard, heard
        assert heard - want <= {1}, heard
        assert ready == want, ready
        assert len(master.clients) >= 3, master.clients

        def to(sysid):
            master.target_system = sysid
            master.target_component = 1

        def ack_from(sysid, command, timeout=10):
            end = time.time() + timeout
            while time.time() < end:
                m = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=1)
                if m is not None and m.get_srcSystem() == sysid and m.command == command:
                    return m.result
            return None

        # MAV_SYS_ID reads back as the id each is heard with.
        for sysid in want:
            to(sysid)
            master.param_fetch_one("MAV_SYS_ID")
            end = time.time() + 10
            value = None
            while time.time() < end and value is None:
                m = master.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
                if m is not None and m.get_srcSystem() == sysid and m.param_id == "MAV_SYS_ID":
                    # An INT32 parameter, its bytes in the float (PX4's encoding).
                    value = struct.unpack("<i", struct.pack("<f", m.param_value))[0]
            assert value == sysid, (sysid, value)

        # 203 armed and taken off by its id (the commands reach all three); 202 and 204 do
        # not answer them and stay disarmed on the ground.
        arm = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        master.mav.command_long_send(203, 1, arm, 0, 1, 0, 0, 0, 0, 0, 0)
        # Answers for a wall second (5 s of the vehicles' time: PX4 disarms an armed vehicle
        # that has not taken off after COM_DISARM_PRFLT, 10 s).
        answers = {}
        end = time.time() + 1
        while time.time() < end:
            m = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=1)
            if m is not None and m.command == arm:
                answers[m.get_srcSystem()] = m.result
        assert answers == {203: mavutil.mavlink.MAV_RESULT_ACCEPTED}, answers
        takeoff = mavutil.mavlink.MAV_CMD_NAV_TAKEOFF
        master.mav.command_long_send(203, 1, takeoff, 0, 0, 0, 0, float("nan"), float("nan"), float("nan"), float("nan"))
        assert ack_from(203, takeoff) == mavutil.mavlink.MAV_RESULT_ACCEPTED
        heights = {s: 0.0 for s in want}
        armed = {s: False for s in want}
        end = time.time() + 30
        while time.time() < end and heights[203] < 2.0:
            m = master.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=1)
            if m is None or m.get_srcSystem() not in want or m.get_srcComponent() != 1:
                continue
            if m.get_type() == "HEARTBEAT":
                armed[m.get_srcSystem()] = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            else:
                heights[m.get_srcSystem()] = max(heights[m.get_srcSystem()], m.relative_alt / 1000.0)
        assert heights[203] >= 2.0, heights
        assert not armed[202] and not armed[204], armed
        assert heights[202] < 0.2 and heights[204] < 0.2, heights
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        master.close()
