#!/usr/bin/env python3
"""Fly mission/plans/payload-drop.waypoints with MAVSDK-Python's gRPC API and print the releases
(`pip install mavsdk-grpc`, its name since 3.17.4; the older `mavsdk<4` works too).

Start the SITL first:   cargo run --release -- run --speedup 10
then:                   python3 mission/examples/mavsdk_payload_drop.py
or let the script start its own vehicle on free ports (the pytest plugin in python/, with
VTOL_SITL_BIN or vtol-sitl on PATH):   python3 mission/examples/mavsdk_payload_drop.py --spawn

It starts the mission (MISSION mode) before it arms: with the vehicle's ground hold the flight
is then the same every run.
"""
import argparse
import asyncio
import pathlib
import sys

try:  # the gRPC wrapper's package name now (mavsdk-grpc)
    from mavsdk_grpc import System
    from mavsdk_grpc.mission_raw import MissionItem
except ImportError:  # its name before 3.17.4 (mavsdk<4)
    from mavsdk import System
    from mavsdk.mission_raw import MissionItem

HERE = pathlib.Path(__file__).resolve().parent


def read_wpl(path):
    """WPL 110 lines -> MissionRaw items (x, y in degE7 for the global frames)."""
    items = []
    for line in pathlib.Path(path).read_text().splitlines()[1:]:
        f = line.split()
        if len(f) != 12:
            continue
        seq, current, frame, command = (int(v) for v in f[:4])
        p1, p2, p3, p4, x, y, z = (float(v) for v in f[4:11])
        if frame in (0, 3, 5, 6):
            x, y = int(round(x * 1e7)), int(round(y * 1e7))
        items.append(MissionItem(seq, frame, command, current, int(f[11]), p1, p2, p3, p4, int(x), int(y), z, 0))
    # MAVSDK wants exactly one current item.
    if items and not any(i.current for i in items):
        items[0].current = 1
    return items


async def run(address, grpc_port, mission):
    drone = System(port=grpc_port)
    await drone.connect(system_address=address)
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok:
            break

    async def print_releases():
        async for text in drone.telemetry.status_text():
            if text.text.startswith("payload"):
                print(f"released: {text.text.split()[1]}", flush=True)

    printer = asyncio.ensure_future(print_releases())
    await drone.mission_raw.upload_mission(read_wpl(mission))
    print("uploaded", flush=True)
    await drone.mission_raw.start_mission()
    await drone.action.arm()
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    await asyncio.sleep(0.5)
    printer.cancel()
    print("landed and disarmed", flush=True)


parser = argparse.ArgumentParser()
parser.add_argument("--port", type=int, default=14540, help="UDP port the vehicle sends to (MAVSDK's)")
parser.add_argument("--grpc-port", type=int, default=50051)
parser.add_argument("--mission", default=str(HERE.parent / "plans" / "payload-drop.waypoints"))
parser.add_argument("--spawn", action="store_true", help="start a vehicle on free ports (pytest-vtol-sitl)")
a = parser.parse_args()
address = f"udpin://0.0.0.0:{a.port}"
sitl = None
if a.spawn:
    try:
        import vtol_sitl_pytest
    except ImportError:  # not installed: the copy in this repository
        sys.path.insert(0, str(HERE.parents[1] / "python"))
        import vtol_sitl_pytest
    sitl = vtol_sitl_pytest.start_sitl(speedup=10)
    address = sitl.mavsdk
try:
    asyncio.run(asyncio.wait_for(run(address, a.grpc_port, a.mission), 300))
finally:
    if sitl:
        sitl.stop()
