"""MAVSDK 4.x (`pip install mavsdk`), the native binding with its own API: its takeoff and
land flow, as its examples write it. A separate venv: it has the same import name as the
gRPC wrapper (`mavsdk<4`) that tests/python uses."""
import asyncio
import os
import pathlib
import sys

from mavsdk.asyncio import Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.component_type import ComponentType

ROOT = pathlib.Path(__file__).resolve().parents[2]
os.environ.setdefault("VTOL_SITL_BIN", str(ROOT / "target" / "release" / "vtol-sitl"))
try:
    import vtol_sitl_pytest
except ImportError:  # not installed in this venv: the repository's copy
    sys.path.insert(0, str(ROOT / "python"))
    import vtol_sitl_pytest


async def healthy_autopilot(mavsdk, port):
    """The autopilot on `port` (udpin), once its position and home are good; with its
    telemetry."""
    await mavsdk.add_any_connection(f"udpin://0.0.0.0:{port}")
    system = await mavsdk.first_autopilot(timeout_s=10.0)
    assert system is not None, "no autopilot"
    telemetry = TelemetryAsync(system)
    async for health in telemetry.subscribe_health():
        if health.is_global_position_ok and health.is_home_position_ok:
            break
    return system, telemetry


async def takeoff_and_land(port):
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        system, telemetry = await healthy_autopilot(mavsdk, port)
        action = ActionAsync(system)
        await action.set_takeoff_altitude(5.0)
        await action.arm()
        await action.takeoff()
        async for position in telemetry.subscribe_position():
            if position.relative_altitude_m > 4.5:
                break
        await action.land()
        async for in_air in telemetry.subscribe_in_air():
            if not in_air:
                break
        async for armed in telemetry.subscribe_armed():
            if not armed:
                break


def test_takeoff_and_land_with_the_native_binding():
    # A vehicle through the pytest plugin (free ports; the clock held on the ground until the
    # arm, as by default).
    with vtol_sitl_pytest.start_sitl(speedup=5, cwd=ROOT) as s:
        asyncio.run(asyncio.wait_for(takeoff_and_land(s.api_port), 90))


async def mission_with_gimbal_items(port):
    """MAVSDK 4.x's mission example's items: gimbal pitch and yaw set on each waypoint (MAVSDK
    writes DO_GIMBAL_MANAGER_CONFIGURE / _PITCHYAW items for them, which this vehicle accepts and
    passes over), a photo at one."""
    from mavsdk.asyncio.plugins.mission import MissionAsync, MissionItem, MissionPlan

    def item(north_m, pitch, camera):
        return MissionItem(latitude_deg=47.397742 + north_m / 111_195.0, longitude_deg=8.545594,
                           relative_altitude_m=5.0, speed_m_s=3.0, is_fly_through=True,
                           gimbal_pitch_deg=pitch, gimbal_yaw_deg=0.0, camera_action=camera,
                           loiter_time_s=float("nan"), camera_photo_interval_s=float("nan"),
                           acceptance_radius_m=1.0, yaw_deg=float("nan"),
                           camera_photo_distance_m=float("nan"),
                           vehicle_action=MissionItem.VehicleAction.NONE)

    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        system, telemetry = await healthy_autopilot(mavsdk, port)
        action, mission = ActionAsync(system), MissionAsync(system)
        plan = MissionPlan()
        plan.mission_items = [
            item(0.0, -45.0, MissionItem.CameraAction.NONE),
            item(10.0, -90.0, MissionItem.CameraAction.TAKE_PHOTO),
            item(0.0, 0.0, MissionItem.CameraAction.NONE),
        ]
        await mission.set_return_to_launch_after_mission(True)
        await mission.upload_mission(plan)
        await action.arm()
        await mission.start_mission()
        async for progress in mission.subscribe_mission_progress():
            if progress.current == progress.total:
                break
        async for armed in telemetry.subscribe_armed():
            if not armed:
                break


def test_a_mission_with_gimbal_and_camera_items_uploads_and_flies():
    with vtol_sitl_pytest.start_sitl(speedup=10, cwd=ROOT) as s:
        asyncio.run(asyncio.wait_for(mission_with_gimbal_items(s.api_port), 120))
