"""What PX4 SITL users reach for (issue 11), through the real clients: long status texts in
chunks, the log list, the version with the commit's hash, and the messages sent on request
(the IMU, odometry, system time, altitude), as MAVSDK's own examples ask for them."""
import asyncio
import subprocess
import time
import tomllib

import pytest
from mavsdk_grpc import System
from mavsdk_grpc.log_files import LogFilesError, LogFilesResult
from pymavlink import mavutil

from conftest import ROOT
from test_mavsdk import connect, run, take_off, wait_for

# MAV_CMD_DO_VTOL_TRANSITION on the ground is refused with a reason longer than one STATUSTEXT
# (50 bytes): the chunks are checked through pymavlink (test_px4_vtol.py flies MAVSDK's calls).
REFUSAL = "VTOL transition denied: not in the air: take off as a multicopter first"


def test_a_long_status_text_comes_in_chunks_that_join(sitl):
    s = sitl(52, speedup=5)
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{s.gcs_port}", source_system=255)
    m.wait_heartbeat(timeout=10)
    m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_DO_VTOL_TRANSITION, 0, 4, 0, 0, 0, 0, 0, 0)
    chunks = {}
    end = time.time() + 10
    while time.time() < end:
        t = m.recv_match(type="STATUSTEXT", blocking=True, timeout=1)
        if t is None or t.id == 0:
            continue
        chunks[t.chunk_seq] = t.text
        # As MAVProxy joins them: a chunk shorter than 50 characters is the last.
        if len(t.text) < 50:
            break
    m.close()
    assert sorted(chunks) == list(range(len(chunks))) and len(chunks) == 2, chunks
    assert "".join(chunks[k] for k in sorted(chunks)) == REFUSAL


def test_the_log_list_is_empty_not_a_time_out(sitl):
    async def main():
        drone = await connect(sitl(53, speedup=5))
        started = time.monotonic()
        # MAVSDK's answer to an empty list (LOG_ENTRY with num_logs 0), not its time-out.
        with pytest.raises(LogFilesError) as e:
            await drone.log_files.get_entries()
        assert e.value._result.result == LogFilesResult.Result.NO_LOGFILES, e.value
        assert time.monotonic() - started < 5
    run(main())


def test_the_version_names_the_commit(sitl):
    async def main():
        drone = await connect(sitl(54, speedup=5))
        v = await drone.info.get_version()
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        if head.returncode == 0:
            # The binary was built from this checkout (scripts/test builds it first).
            # MAVSDK 3.x shows the hash's first nine digits (its string is cut there).
            shown = v.flight_sw_git_hash.rstrip("\x00 ")
            assert len(shown) >= 8 and head.stdout.startswith(shown), (shown, head.stdout)
        with open(ROOT / "Cargo.toml", "rb") as f:
            version = tomllib.load(f)["workspace"]["package"]["version"]
        assert f"{v.flight_sw_major}.{v.flight_sw_minor}.{v.flight_sw_patch}" == version.split("-")[0]
    run(main())


def test_the_messages_sent_on_request(sitl):
    async def main():
        drone = await connect(sitl(55, speedup=5))
        for setter in (drone.telemetry.set_rate_imu, drone.telemetry.set_rate_scaled_imu,
                       drone.telemetry.set_rate_odometry, drone.telemetry.set_rate_unix_epoch_time,
                       drone.telemetry.set_rate_altitude):
            await setter(10.0)
        imu = await wait_for(drone.telemetry.imu(), lambda i: True, timeout=20)
        # At rest on the ground: the accelerometer reads 1 g up (FRD: down is negative).
        assert abs(imu.acceleration_frd.down_m_s2 + 9.81) < 0.3, imu
        assert abs(imu.magnetic_field_frd.forward_gauss) > 0.1, imu
        scaled = await wait_for(drone.telemetry.scaled_imu(), lambda i: True, timeout=20)
        assert abs(scaled.acceleration_frd.down_m_s2 + 9.81) < 0.3, scaled
        odo = await wait_for(drone.telemetry.odometry(), lambda o: True, timeout=20)
        assert abs(odo.position_body.z_m) < 0.5, odo
        t = await wait_for(drone.telemetry.unix_epoch_time(), lambda t: t > 0, timeout=20)
        # The vehicle's clock on the tlogs' epoch (2026-01-01), not the wall clock.
        assert 1_767_225_600_000_000 <= t < 1_767_225_600_000_000 + 3600 * 1_000_000, t
        alt = await wait_for(drone.telemetry.altitude(), lambda a: True, timeout=20)
        assert abs(alt.altitude_amsl_m - 488.0) < 1.0, alt
    run(main())


def test_a_mavsdk_mission_with_gimbal_and_camera_items_flies(sitl):
    """MAVSDK writes gimbal (DO_GIMBAL_MANAGER_PITCHYAW / _CONFIGURE) and camera items into a
    mission; they are accepted and passed over, each kind said once, and the mission flies."""
    from mavsdk_grpc.mission import MissionItem, MissionPlan

    def item(north_m, alt_m, camera, pitch):
        return MissionItem(47.397742 + north_m / 111_195.0, 8.545594, alt_m, 3.0, True, pitch, 0.0,
                           camera, float("nan"), float("nan"), 1.0, float("nan"), float("nan"),
                           MissionItem.VehicleAction.NONE)

    async def main():
        drone = await connect(sitl(58, speedup=10))
        texts = []

        async def collect():
            async for t in drone.telemetry.status_text():
                texts.append(t.text)

        task = asyncio.ensure_future(collect())
        plan = MissionPlan([
            item(0.0, 5.0, MissionItem.CameraAction.NONE, -45.0),
            item(10.0, 5.0, MissionItem.CameraAction.TAKE_PHOTO, -90.0),
            item(0.0, 5.0, MissionItem.CameraAction.NONE, 0.0),
        ])
        await drone.mission.set_return_to_launch_after_mission(True)
        await drone.mission.upload_mission(plan)
        await drone.action.arm()
        await drone.mission.start_mission()
        await wait_for(drone.mission.mission_progress(), lambda p: p.current == p.total, timeout=90)
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=90)
        task.cancel()
        skipped = [t for t in texts if "skipped" in t]
        assert any("gimbal not on this vehicle" in t for t in skipped), texts
        assert len(skipped) == len(set(s.split(": ", 1)[1] for s in skipped)), skipped
    run(main())


def test_offboard_velocity_in_the_body_frame_follows_the_heading(sitl):
    """MAVSDK's offboard_velocity_body flow: `set_velocity_body` sends MAV_FRAME_BODY_NED, which
    PX4 turns by the heading. Facing east, 'forward' flies east."""
    from mavsdk_grpc.offboard import PositionNedYaw, VelocityBodyYawspeed

    async def main():
        drone = await connect(sitl(59, speedup=2))
        await take_off(drone, 4.0)
        # Turn to face east, holding the take-off point.
        await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -4.0, 90.0))
        await drone.offboard.start()
        for _ in range(60):
            await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -4.0, 90.0))
            await asyncio.sleep(0.05)
        att = await wait_for(drone.telemetry.attitude_euler(), lambda a: abs(a.yaw_deg - 90.0) < 5.0, timeout=30)
        start = await wait_for(drone.telemetry.position_velocity_ned(), lambda p: True)
        for _ in range(60):
            await drone.offboard.set_velocity_body(VelocityBodyYawspeed(2.0, 0.0, 0.0, 0.0))
            await asyncio.sleep(0.05)
        end = await wait_for(drone.telemetry.position_velocity_ned(), lambda p: True)
        moved_e = end.position.east_m - start.position.east_m
        moved_n = end.position.north_m - start.position.north_m
        assert moved_e > 2.0 and abs(moved_n) < 0.5 * moved_e, (moved_n, moved_e, att)
        await drone.offboard.stop()
        await drone.action.land()
        await wait_for(drone.telemetry.in_air(), lambda a: not a)
    run(main())
