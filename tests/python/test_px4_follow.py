"""Follow-me as MAVSDK's follow_me example flies it (issue 11): the configuration (FLW_TGT_*
parameters), take-off, follow_me.start() (PX4's AUTO / FOLLOW_TARGET), target locations (its
first fake location), then a target that walks east: the vehicle keeps the distance behind it,
the height above home, its nose to the target; follow_me.stop() holds."""
import asyncio
import math

from mavsdk_grpc.follow_me import Config, TargetLocation

from test_mavsdk import collect_texts, connect, run, wait_for

FIRST = (47.398039859999997, 8.5455725400000002)
EARTH_M = 6371000.0


def metres(a_lat, a_lon, b_lat, b_lon):
    """(north, east) from a to b, flat earth."""
    n = math.radians(b_lat - a_lat) * EARTH_M
    e = math.radians(b_lon - a_lon) * EARTH_M * math.cos(math.radians(a_lat))
    return n, e


def test_follow_me_keeps_behind_a_walking_target(sitl):
    # 2x, not 5x: the target is reported every 0.1 s of wall time and the vehicle drops to
    # HOLD after 3 s of sim time without one, so the margin for a client stalled by a loaded
    # machine is 1.5 wall s here (0.6 s at 5x: CI failed on it once, on a shared machine).
    speedup = 2
    s = sitl(69, speedup=speedup)

    async def main():
        drone = await connect(s)
        await drone.action.arm()
        conf = Config(8.0, 3.0, 0.02, Config.FollowAltitudeMode.CONSTANT, 5.0, 180.0)
        await drone.follow_me.set_config(conf)
        assert abs(await drone.param.get_param_float("FLW_TGT_DST") - 3.0) < 1e-6
        assert abs(await drone.param.get_param_float("FLW_TGT_RS") - 0.02) < 1e-6
        await drone.action.takeoff()
        await wait_for(drone.telemetry.in_air(), lambda a: a)
        await asyncio.sleep(1.0)
        await drone.follow_me.start()
        await wait_for(drone.telemetry.flight_mode(), lambda m: str(m) == "FOLLOW_ME", timeout=10)
        target = list(FIRST)

        async def report():
            # More often than MAVSDK's own 1 Hz resend (wall clock): at 5x that is 5 s of
            # sim time, past the vehicle's 3 s target timeout.
            while True:
                await drone.follow_me.set_target_location(TargetLocation(target[0], target[1], 0.0, 0.0, 0.0, 0.0))
                await asyncio.sleep(0.1)
        reporter = asyncio.ensure_future(report())

        def near(p, dist, tol):
            n, e = metres(target[0], target[1], p.latitude_deg, p.longitude_deg)
            return abs(math.hypot(n, e) - dist) < tol and abs(p.relative_altitude_m - 8.0) < 1.0
        await wait_for(drone.telemetry.position(), lambda p: near(p, 3.0, 1.0), timeout=30)
        await asyncio.sleep(1.0)
        # Still there (a single sample a wall second later can catch the follow's settling
        # swing past 1 m: it did once in four runs after PX4's speeds came in).
        p = await wait_for(drone.telemetry.position(), lambda p: near(p, 3.0, 1.0), timeout=10)
        n, e = metres(p.latitude_deg, p.longitude_deg, target[0], target[1])
        yaw = (await wait_for(drone.telemetry.attitude_euler(), lambda _: True)).yaw_deg
        assert abs((math.degrees(math.atan2(e, n)) - yaw + 180.0) % 360.0 - 180.0) < 15.0, (n, e, yaw)

        # The target walks east at 1.5 m/s (sim time, from the vehicle's own clock).
        await drone.telemetry.set_rate_imu(50.0)
        t0 = (await wait_for(drone.telemetry.imu(), lambda _: True)).timestamp_us * 1e-6
        start = tuple(FIRST)
        deg_per_m = math.degrees(1.0 / (EARTH_M * math.cos(math.radians(FIRST[0]))))

        async def walk():
            async for imu in drone.telemetry.imu():
                t = imu.timestamp_us * 1e-6 - t0
                target[1] = start[1] + min(t, 30.0) * 1.5 * deg_per_m
        walker = asyncio.ensure_future(walk())
        # Behind it (west), 3 m, once it has walked a while.
        def behind(p):
            n, e = metres(target[0], target[1], p.latitude_deg, p.longitude_deg)
            return abs(n) < 1.5 and abs(e + 3.0) < 1.5 and abs(p.relative_altitude_m - 8.0) < 1.0
        await asyncio.sleep(15.0 / speedup)
        await wait_for(drone.telemetry.position(), behind, timeout=20)
        v = (await wait_for(drone.telemetry.position_velocity_ned(), lambda _: True)).velocity
        assert abs(v.east_m_s - 1.5) < 0.5 and abs(v.north_m_s) < 0.5, v
        walker.cancel()
        reporter.cancel()
        await drone.follow_me.stop()
        await wait_for(drone.telemetry.flight_mode(), lambda m: str(m) == "HOLD", timeout=10)
        await drone.action.land()
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=60)
    run(main())


def test_follow_me_example_flow_with_a_target_at_ground_level_keeps_the_safety_altitude(sitl):
    """MAVSDK's follow_me example as it is (its configuration, its timings, at real time):
    TARGET_GPS altitude mode, the target at 480 m AMSL (8 m below home's 488 m), follow height
    8 m, so the follow altitude is home's ground. PX4 keeps its minimum safety altitude (1 m
    above home) and only climbs or descends while more than 3 m from the follow altitude; the
    flight ends landed, with no crash. Before that guard this flow ended in 'crash: touchdown'
    (lowest height -0.38 m)."""
    s = sitl(74, speedup=1)

    async def main():
        drone = await connect(s)
        texts = []
        collector = asyncio.ensure_future(collect_texts(drone, texts))
        lowest = [math.inf]

        async def watch():
            async for p in drone.telemetry.position():
                lowest[0] = min(lowest[0], p.relative_altitude_m)
        await drone.action.arm()
        conf = Config(8.0, 2.0, 0.02, Config.FollowAltitudeMode.TARGET_GPS, 10, 0)
        await drone.follow_me.set_config(conf)
        await drone.action.takeoff()
        await asyncio.sleep(8)
        watcher = asyncio.ensure_future(watch())
        await drone.follow_me.start()
        await asyncio.sleep(8)
        fake_location = [
            [47.398039859999997, 8.5455725400000002],
            [47.398036222362471, 8.5450146439425509],
            [47.397825620791885, 8.5450092830163271],
        ]
        target = TargetLocation(0, 0, 0, 0, 0, 0)
        start = await wait_for(drone.telemetry.position(), lambda _: True)
        for latitude, longitude in fake_location:
            target.latitude_deg = latitude
            target.longitude_deg = longitude
            target.absolute_altitude_m = 480.0
            await drone.follow_me.set_target_location(target)
            await asyncio.sleep(2)
        moved = await wait_for(drone.telemetry.position(), lambda _: True)
        await drone.follow_me.stop()
        await asyncio.sleep(5)
        watcher.cancel()
        await drone.action.land()
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=60)
        collector.cancel()
        # It went after the target (the first fake location is 33 m north of home) steadily:
        # at least 5 m nearer in these 6 s. (Flown at the safety altitude itself, as the
        # follow altitude was clamped before, the vehicle dipped under it every few steps and
        # stopped each time: 4.8-12 m, run to run.)
        n0, _ = metres(start.latitude_deg, start.longitude_deg, *fake_location[0])
        n1, _ = metres(moved.latitude_deg, moved.longitude_deg, *fake_location[0])
        print(f"follow: {n0:.1f} m -> {n1:.1f} m, lowest {lowest[0]:.2f} m, texts {texts}")
        assert n1 < n0 - 5.0, (n0, n1)
        # ...never lower than the safety altitude (1 m; the follow altitude is clamped 0.5 m
        # above it), and landed intact.
        assert lowest[0] > 1.0, lowest[0]
        assert not [t for t in texts if "crash" in t.lower()], texts
    run(main())
