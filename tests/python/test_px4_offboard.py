"""Offboard as MAVSDK's examples fly it (issue 11): body velocity with a yaw rate, acceleration,
attitude and body rates (SET_ATTITUDE_TARGET). The thrust of an attitude setpoint is a
fraction of the rotors' largest collective thrust, as PX4 reads it; this vehicle hovers at
about 0.46 of it, so the flows below ask for thrusts relative to the hover thrust they read
from the vehicle's parameters instead of the examples' 0.6-0.7 (which on this vehicle climb
at 3-5 m/s^2)."""
import asyncio

from mavsdk_grpc.offboard import AccelerationNed, Attitude, AttitudeRate, PositionNedYaw, VelocityBodyYawspeed

from test_mavsdk import connect, run, take_off, wait_for


async def hover_fraction(drone):
    """m g over the four rotors' thrust at ROT_W_MAX."""
    p = drone.param
    mass = await p.get_param_float("VEH_MASS")
    g = await p.get_param_float("VEH_GRAVITY")
    k = await p.get_param_float("ROT_K")
    w = await p.get_param_float("ROT_W_MAX")
    return mass * g / (4 * k * w * w)


async def hold_for(seconds, send, period=0.05):
    for _ in range(int(seconds / period)):
        await send()
        await asyncio.sleep(period)


async def hold_and_watch(seconds, send, agen, value):
    """`hold_for`, collecting `value` of what `agen` streams meanwhile."""
    seen = []

    async def watch():
        async for v in agen:
            seen.append(value(v))
    task = asyncio.ensure_future(watch())
    try:
        await hold_for(seconds, send)
    finally:
        task.cancel()
    return seen


async def now(agen):
    return await wait_for(agen, lambda _: True)


async def sim_s(drone):
    """The vehicle's clock (HIGHRES_IMU's time, sim time): wall sleeps do not measure it."""
    return (await now(drone.telemetry.imu())).timestamp_us * 1e-6


def heading_change_deg(a, b):
    return (b - a + 180.0) % 360.0 - 180.0


def test_body_velocity_with_a_yaw_rate_turns_while_it_flies(sitl):
    async def main():
        drone = await connect(sitl(60, speedup=2))
        await take_off(drone, 5.0)
        await drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        await drone.offboard.start()
        await drone.telemetry.set_rate_imu(20.0)
        alt0 = (await now(drone.telemetry.position())).relative_altitude_m
        # 30 deg/s, no translation: once turning, the heading changes at that rate.
        await hold_for(0.5, lambda: drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0)))
        before, t0 = await now(drone.telemetry.attitude_euler()), await sim_s(drone)
        await hold_for(1.0, lambda: drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0)))
        after, t1 = await now(drone.telemetry.attitude_euler()), await sim_s(drone)
        rate = heading_change_deg(before.yaw_deg, after.yaw_deg) / (t1 - t0)
        assert 25.0 < rate < 35.0, (before.yaw_deg, after.yaw_deg, t0, t1)
        # Zero velocity asked on every axis: it stays where it was (no position hold, no drift
        # beyond what the velocity loop lets through).
        alt1 = (await now(drone.telemetry.position())).relative_altitude_m
        assert abs(alt1 - alt0) < 0.5, (alt0, alt1)
        # Yaw rate 0 again: the heading stops turning.
        await hold_for(1.0, lambda: drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)))
        a = await now(drone.telemetry.attitude_euler())
        await hold_for(1.0, lambda: drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0)))
        b = await now(drone.telemetry.attitude_euler())
        assert abs(heading_change_deg(a.yaw_deg, b.yaw_deg)) < 3.0, (a.yaw_deg, b.yaw_deg)
        await drone.offboard.stop()
        await drone.action.land()
        await wait_for(drone.telemetry.in_air(), lambda a: not a)
    run(main())


async def hold_sim(drone, seconds, send, period=0.05):
    """Sends `send()` every `period` wall seconds for `seconds` of the vehicle's clock."""
    end = await sim_s(drone) + seconds
    while await sim_s(drone) < end:
        await send()
        await asyncio.sleep(period)


def test_body_velocity_example_flow_at_5x_reaches_its_velocities(sitl):
    """MAVSDK's offboard_velocity_body flow at speed-up 5 (its phases counted on the vehicle's
    clock, so a loaded machine does not shorten them): arm on the ground, offboard from a zero
    setpoint, climb at 1 m/s turning at 60 deg/s, then a circle at 5 m/s forward and 30 deg/s.
    Each velocity is reached within PX4's offboard tolerances (0.5 m/s, 5 deg/s of yaw rate)."""
    async def main():
        drone = await connect(sitl(79, speedup=5))
        await drone.telemetry.set_rate_imu(20.0)
        await drone.telemetry.set_rate_position_velocity_ned(20.0)
        async for h in drone.telemetry.health():
            if h.is_global_position_ok and h.is_home_position_ok:
                break
        await drone.action.arm()
        await drone.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        await drone.offboard.start()

        def body(f, r, d, yaw):
            return lambda: drone.offboard.set_velocity_body(VelocityBodyYawspeed(f, r, d, yaw))

        async def rates(seconds, send):
            """(vertical speed up, horizontal speed, yaw rate) over the last `seconds`."""
            a, pa, ta = (await now(drone.telemetry.attitude_euler()), await now(drone.telemetry.position_velocity_ned()), await sim_s(drone))
            await hold_sim(drone, seconds, send)
            b, pb, tb = (await now(drone.telemetry.attitude_euler()), await now(drone.telemetry.position_velocity_ned()), await sim_s(drone))
            climb = (pa.position.down_m - pb.position.down_m) / (tb - ta)
            v = pb.velocity
            return climb, (v.north_m_s ** 2 + v.east_m_s ** 2) ** 0.5, heading_change_deg(a.yaw_deg, b.yaw_deg) / (tb - ta)

        # Climb and turn: once under way (2 s), 1 m/s up and 60 deg/s.
        await hold_sim(drone, 2.0, body(0.0, 0.0, -1.0, 60.0))
        climb, _, yaw_rate = await rates(2.0, body(0.0, 0.0, -1.0, 60.0))
        assert abs(climb - 1.0) < 0.5 and abs(yaw_rate - 60.0) < 5.0, (climb, yaw_rate)
        await hold_sim(drone, 2.0, body(0.0, 0.0, 0.0, 0.0))
        # The circle: 5 m/s forward turning at 30 deg/s.
        await hold_sim(drone, 5.0, body(5.0, 0.0, 0.0, 30.0))
        climb, speed, yaw_rate = await rates(2.0, body(5.0, 0.0, 0.0, 30.0))
        assert abs(speed - 5.0) < 0.5 and abs(yaw_rate - 30.0) < 5.0 and abs(climb) < 0.5, (speed, yaw_rate, climb)
        await hold_sim(drone, 3.0, body(0.0, 0.0, 0.0, 0.0))
        await drone.offboard.stop()
        await drone.action.land()
        await wait_for(drone.telemetry.in_air(), lambda a: not a)
    run(main())


def test_an_acceleration_setpoint_speeds_the_vehicle_up(sitl):
    async def main():
        drone = await connect(sitl(61, speedup=2))
        await take_off(drone, 5.0)
        await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0))
        await drone.offboard.start()
        await drone.telemetry.set_rate_imu(20.0)
        await hold_for(1.0, lambda: drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -5.0, 0.0)))
        # 1 m/s^2 north: once the vehicle has tilted, its north speed grows at that rate
        # (nothing holds the other axes but the acceleration asked of them, 0).
        await hold_for(0.5, lambda: drone.offboard.set_acceleration_ned(AccelerationNed(1.0, 0.0, 0.0)))
        v0, t0 = (await now(drone.telemetry.position_velocity_ned())).velocity.north_m_s, await sim_s(drone)
        await hold_for(1.0, lambda: drone.offboard.set_acceleration_ned(AccelerationNed(1.0, 0.0, 0.0)))
        pv, t1 = await now(drone.telemetry.position_velocity_ned()), await sim_s(drone)
        acc = (pv.velocity.north_m_s - v0) / (t1 - t0)
        assert 0.7 < acc < 1.3, (v0, pv, t0, t1)
        assert abs(pv.velocity.east_m_s) < 0.5 and abs(pv.velocity.down_m_s) < 1.0, pv
        # Back to a position: it brakes and holds there.
        await hold_for(6.0, lambda: drone.offboard.set_position_ned(PositionNedYaw(pv.position.north_m, 0.0, -5.0, 0.0)))
        pv = await now(drone.telemetry.position_velocity_ned())
        assert abs(pv.velocity.north_m_s) < 0.5, pv
        await drone.offboard.stop()
        await drone.action.land()
        await wait_for(drone.telemetry.in_air(), lambda a: not a)
    run(main())


def test_offboard_attitude_from_the_ground_as_mavsdk_s_example_flies_it(sitl):
    """offboard_attitude.py's flow: arm on the ground, a zero setpoint, start, go up, roll
    right, roll left, hover, stop; thrusts scaled to this vehicle's hover thrust."""
    async def main():
        drone = await connect(sitl(62, speedup=2))
        hover = await hover_fraction(drone)
        assert 0.3 < hover < 0.5, hover
        await drone.action.arm()
        await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.0))
        await drone.offboard.start()
        # Zero thrust: it stays on the ground, armed.
        await hold_for(1.0, lambda: drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.0)))
        assert (await now(drone.telemetry.position())).relative_altitude_m < 0.3
        # "Go up": 1.3 x hover thrust; then (not in the example, which climbs on) 0.7 x to
        # stop the climb, so the landing below is short.
        await hold_for(1.0, lambda: drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 1.3 * hover)))
        up = await now(drone.telemetry.position_velocity_ned())
        assert up.velocity.down_m_s < -2.0, up
        await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.7 * hover))
        await wait_for(drone.telemetry.position_velocity_ned(), lambda p: p.velocity.down_m_s > -0.5, timeout=30)
        # "Roll 30": the vehicle rolls right by about 30 deg.
        tilt = 1.0 / 0.866
        # The bank it reaches: held on, the vehicle slides sideways ever faster (g tan 30 deg),
        # and the wing in sideslip rolls it back towards level (its dihedral effect), so the
        # roll read at one wall-clock instant depends on the machine's timing.
        def roll(a):
            return a.roll_deg
        right = await hold_and_watch(1.5, lambda: drone.offboard.set_attitude(Attitude(30.0, 0.0, 0.0, tilt * hover)), drone.telemetry.attitude_euler(), roll)
        assert right and 24.0 < max(right) < 36.0, right
        left = await hold_and_watch(1.5, lambda: drone.offboard.set_attitude(Attitude(-30.0, 0.0, 0.0, tilt * hover)), drone.telemetry.attitude_euler(), roll)
        assert left and -36.0 < min(left) < -24.0, left
        await hold_for(1.5, lambda: drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, hover)))
        level = await now(drone.telemetry.attitude_euler())
        assert abs(level.roll_deg) < 5.0 and abs(level.pitch_deg) < 5.0, level
        # Body rates: 20 deg/s of yaw at the hover thrust.
        await drone.telemetry.set_rate_imu(20.0)
        await hold_for(0.5, lambda: drone.offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 20.0, hover)))
        before, t0 = (await now(drone.telemetry.attitude_euler())).yaw_deg, await sim_s(drone)
        await hold_for(1.0, lambda: drone.offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 20.0, hover)))
        after, t1 = (await now(drone.telemetry.attitude_euler())).yaw_deg, await sim_s(drone)
        rate = heading_change_deg(before, after) / (t1 - t0)
        assert 15.0 < rate < 25.0, (before, after, t0, t1)
        # Stop: PX4 falls back to holding position (here, HOLD).
        await drone.offboard.stop()
        pv = await wait_for(drone.telemetry.position_velocity_ned(), lambda p: abs(p.velocity.down_m_s) < 0.3 and abs(p.velocity.north_m_s) < 0.3 and abs(p.velocity.east_m_s) < 0.3, timeout=40)
        assert (await now(drone.telemetry.position())).relative_altitude_m > 3.0, pv
        await drone.action.land()
        await wait_for(drone.telemetry.in_air(), lambda a: not a, timeout=100)
    run(main())
