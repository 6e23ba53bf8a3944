"""MAVSDK-Python (the gRPC API, `mavsdk-grpc`, formerly `mavsdk<4`; its wheel ships mavsdk_server), used the way its
own examples use it."""
import asyncio
import json

from mavsdk_grpc import System
from mavsdk_grpc.offboard import PositionNedYaw


# mavsdk_server's gRPC port: GRPC_BASE + the instance. Below the kernel's ephemeral range
# (32768-60999 on Linux): MAVSDK's default 50051 lies inside it, and a client socket that
# happened to take 50051 + N stopped that test's mavsdk_server from starting (connect hung).
GRPC_BASE = 21051


async def connect(sitl_instance):
    drone = System(port=GRPC_BASE + sitl_instance.instance)
    await drone.connect(system_address=f"udpin://0.0.0.0:{sitl_instance.api_port}")
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok and health.is_armable:
            break
    return drone


async def wait_for(agen, pred, timeout=60):
    async def inner():
        async for v in agen:
            if pred(v):
                return v
    return await asyncio.wait_for(inner(), timeout)


async def collect_texts(drone, texts):
    async for t in drone.telemetry.status_text():
        texts.append(t.text)


async def take_off(drone, alt_m):
    """Arms and takes off to `alt_m`, until the vehicle is within half a metre of it."""
    await drone.action.set_takeoff_altitude(alt_m)
    await drone.action.arm()
    await drone.action.takeoff()
    await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > alt_m - 0.5)


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 120))


def test_takeoff_and_land(sitl):
    async def main():
        drone = await connect(sitl(31, speedup=5))
        await drone.action.set_takeoff_altitude(5.0)
        await drone.action.arm()
        await drone.action.takeoff()
        await wait_for(drone.telemetry.in_air(), lambda a: a)
        pos = await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > 4.5)
        assert abs(pos.latitude_deg - 47.397742) < 1e-4
        await drone.action.land()
        await wait_for(drone.telemetry.in_air(), lambda a: not a)
        await wait_for(drone.telemetry.armed(), lambda a: not a)
    run(main())


PLAN = {
    "fileType": "Plan",
    "version": 1,
    "groundStation": "QGroundControl",
    "geoFence": {"circles": [], "polygons": [], "version": 2},
    "rallyPoints": {"points": [], "version": 2},
    "mission": {
        "version": 2,
        "firmwareType": 12,
        "vehicleType": 2,
        "cruiseSpeed": 3,
        "hoverSpeed": 3,
        "plannedHomePosition": [47.397742, 8.545594, 488],
        "items": [
            {"type": "SimpleItem", "command": 22, "frame": 3, "autoContinue": True, "doJumpId": 1, "params": [0, 0, 0, None, 0, 0, 10]},
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": 2, "params": [1, 0, 0, None, 47.397922, 8.545594, 10]},
            {"type": "SimpleItem", "command": 183, "frame": 2, "autoContinue": True, "doJumpId": 3, "params": [9, 1900, 0, 0, 0, 0, 0]},
            {"type": "SimpleItem", "command": 93, "frame": 2, "autoContinue": True, "doJumpId": 4, "params": [3, 0, 0, 0, 0, 0, 0]},
            {"type": "SimpleItem", "command": 183, "frame": 2, "autoContinue": True, "doJumpId": 5, "params": [10, 1900, 0, 0, 0, 0, 0]},
            {"type": "SimpleItem", "command": 21, "frame": 3, "autoContinue": True, "doJumpId": 6, "params": [0, 0, 0, None, 0, 0, 0]},
        ],
    },
}


def test_mission_raw_import_upload_download_fly(sitl, tmp_path):
    async def main():
        drone = await connect(sitl(32, speedup=10))
        texts = []
        collector = asyncio.ensure_future(collect_texts(drone, texts))
        path = tmp_path / "drops.plan"
        path.write_text(json.dumps(PLAN))
        imported = await drone.mission_raw.import_qgroundcontrol_mission(str(path))
        items = imported.mission_items
        assert len(items) == 6
        await drone.mission_raw.upload_mission(items)
        back = await drone.mission_raw.download_mission()
        assert [(i.command, i.x, i.y, i.param1, i.param2) for i in back] == [(i.command, i.x, i.y, i.param1, i.param2) for i in items]
        await drone.action.arm()
        await drone.mission_raw.start_mission()
        await wait_for(drone.mission_raw.mission_progress(), lambda p: p.total == 6 and p.current == 6, timeout=90)
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=60)
        await asyncio.sleep(0.5)
        collector.cancel()
        assert "payload right released" in texts, texts
        assert "payload left released" in texts, texts
    run(main())


def test_params(sitl):
    async def main():
        drone = await connect(sitl(33, speedup=2))
        assert abs(await drone.param.get_param_float("MIS_TAKEOFF_ALT") - 2.5) < 1e-6
        await drone.param.set_param_float("MIS_TAKEOFF_ALT", 6.5)
        assert abs(await drone.param.get_param_float("MIS_TAKEOFF_ALT") - 6.5) < 1e-6
        assert await drone.param.get_param_int("PLD_RIGHT_OUT") == 9
        await drone.param.set_param_int("PLD_LEFT_OUT", 11)
        assert await drone.param.get_param_int("PLD_LEFT_OUT") == 11
        names = [p.name for p in (await drone.param.get_all_params()).float_params]
        assert "RTL_RETURN_ALT" in names
    run(main())


def test_offboard_hold(sitl):
    async def main():
        drone = await connect(sitl(34, speedup=2))
        await take_off(drone, 4.0)
        await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -6.0, 0.0))
        await drone.offboard.start()
        mode = await wait_for(drone.telemetry.flight_mode(), lambda m: str(m) == "OFFBOARD", timeout=20)
        assert str(mode) == "OFFBOARD"
        for _ in range(20):
            await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -6.0, 0.0))
            await asyncio.sleep(0.05)
        pos = await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > 5.0, timeout=30)
        assert pos.relative_altitude_m < 7.0
        await drone.offboard.stop()
        await drone.action.land()
        await wait_for(drone.telemetry.in_air(), lambda a: not a)
    run(main())


def test_gripper_release(sitl):
    async def main():
        drone = await connect(sitl(35, speedup=2))
        texts = []
        collector = asyncio.ensure_future(collect_texts(drone, texts))
        await drone.gripper.release(1)
        for _ in range(100):
            if "payload right released" in texts:
                break
            await asyncio.sleep(0.05)
        collector.cancel()
        assert "payload right released" in texts, texts
    run(main())
