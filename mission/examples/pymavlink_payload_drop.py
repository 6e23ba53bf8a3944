#!/usr/bin/env python3
"""Fly mission/plans/payload-drop.waypoints with pymavlink and print the releases.

Start the SITL first:   cargo run --release -- run --speedup 10
then:                   python3 mission/examples/pymavlink_payload_drop.py
or let the script start its own vehicle on free ports (the pytest plugin in python/, with
VTOL_SITL_BIN or vtol-sitl on PATH):   python3 mission/examples/pymavlink_payload_drop.py --spawn

It sets the mode before it arms: with the vehicle's ground hold the flight is then the same
every run.
"""
import argparse
import pathlib
import sys
import time

from pymavlink import mavutil, mavwp

HERE = pathlib.Path(__file__).resolve().parent
parser = argparse.ArgumentParser()
parser.add_argument("--port", type=int, default=14550, help="UDP port the vehicle sends to")
parser.add_argument("--mission", default=str(HERE.parent / "plans" / "payload-drop.waypoints"))
parser.add_argument("--spawn", action="store_true", help="start a vehicle on free ports (pytest-vtol-sitl)")
args = parser.parse_args()

connection = f"udpin:0.0.0.0:{args.port}"
if args.spawn:
    try:
        import vtol_sitl_pytest
    except ImportError:  # not installed: the copy in this repository
        sys.path.insert(0, str(HERE.parents[1] / "python"))
        import vtol_sitl_pytest
    import atexit
    sitl = vtol_sitl_pytest.start_sitl(speedup=10)
    atexit.register(sitl.stop)
    connection = sitl.pymavlink

# Listen where the vehicle sends (it talks first).
master = mavutil.mavlink_connection(connection, source_system=255)
master.wait_heartbeat(timeout=30)
print(f"vehicle {master.target_system}: {master.flightmode}")

# Upload the WPL 110 file with the mission protocol.
wp = mavwp.MAVWPLoader(target_system=master.target_system, target_component=master.target_component)
wp.load(args.mission)
master.waypoint_count_send(wp.count())
while True:
    msg = master.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=10)
    if msg is None:
        sys.exit("mission upload stalled")
    if msg.get_type() == "MISSION_ACK":
        if msg.type != mavutil.mavlink.MAV_MISSION_ACCEPTED:
            sys.exit(f"mission refused: {msg.type}")
        break
    master.mav.send(wp.wp(msg.seq))
print(f"uploaded {wp.count()} items")

# The mode first (PX4's AUTO.MISSION: base mode custom, main mode 4, sub mode 4), then arm: the
# mission starts at the arm.
master.mav.command_long_send(master.target_system, master.target_component, mavutil.mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 4, 0, 0, 0, 0)
ack = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
if ack is None or ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
    sys.exit(f"mission mode refused: {ack}")
# Arm once the vehicle says it can (SYS_STATUS's pre-arm bit, as a PX4 user waits for: the
# onboard estimator must have aligned first), and check the answer.
PREARM = mavutil.mavlink.MAV_SYS_STATUS_PREARM_CHECK
deadline = time.time() + 30
while True:
    msg = master.recv_match(type="SYS_STATUS", blocking=True, timeout=1)
    if msg is not None and msg.onboard_control_sensors_health & PREARM:
        break
    if time.time() > deadline:
        sys.exit("the vehicle never became ready to arm")
master.arducopter_arm()
ack = master.recv_match(type="COMMAND_ACK", blocking=True, timeout=5)
if ack is None or ack.result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
    sys.exit(f"arming refused: {ack}")
master.motors_armed_wait()

# Follow it: print the releases, stop when it has landed and disarmed.
took_off = False
deadline = time.time() + 300
while time.time() < deadline:
    msg = master.recv_match(type=["STATUSTEXT", "GLOBAL_POSITION_INT", "HEARTBEAT"], blocking=True, timeout=1)
    if msg is None:
        continue
    if msg.get_type() == "STATUSTEXT" and msg.text.startswith("payload"):
        print(f"released: {msg.text.split()[1]}")
    elif msg.get_type() == "GLOBAL_POSITION_INT" and msg.relative_alt > 2000:
        took_off = True
    elif msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == master.target_system:
        if took_off and not msg.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
            print("landed and disarmed")
            sys.exit(0)
sys.exit("timed out")
