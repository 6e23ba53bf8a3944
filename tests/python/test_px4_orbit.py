"""DO_ORBIT as MAVSDK's do_orbit example flies it (issue 11): its own centre (PX4's default
site, about 55 m from home), 10 m radius, 2 m/s, front to the centre, 10 m above the
take-off point; ORBIT_EXECUTION_STATUS while orbiting."""
import asyncio
import math
import struct

from mavsdk_grpc.action import OrbitYawBehavior
from pymavlink import mavutil

from test_mavsdk import connect, run, take_off, wait_for

CENTRE = (47.398036222362471, 8.5450146439425509)


def metres(a_lat, a_lon, b_lat, b_lon):
    """(north, east) from a to b, flat earth."""
    n = math.radians(b_lat - a_lat) * 6371000.0
    e = math.radians(b_lon - a_lon) * 6371000.0 * math.cos(math.radians(a_lat))
    return n, e


def test_do_orbit_rounds_the_example_s_circle_facing_its_centre(sitl):
    s = sitl(66, speedup=5)
    status = []

    async def main():
        drone = await connect(s)
        position = await wait_for(drone.telemetry.position(), lambda _: True)
        height = position.absolute_altitude_m + 10
        await take_off(drone, 3.0)
        await drone.action.do_orbit(radius_m=10, velocity_ms=2, yaw_behavior=OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                                    latitude_deg=CENTRE[0], longitude_deg=CENTRE[1], absolute_altitude_m=height)
        # On the circle: 10 m from the centre, at its height, 2 m/s, nose to the centre.
        def on_circle(p):
            n, e = metres(CENTRE[0], CENTRE[1], p.latitude_deg, p.longitude_deg)
            return abs(math.hypot(n, e) - 10.0) < 0.7 and abs(p.absolute_altitude_m - height) < 0.7
        last = []
        async def watch():
            async for p in drone.telemetry.position():
                n, e = metres(CENTRE[0], CENTRE[1], p.latitude_deg, p.longitude_deg)
                last[:] = [math.hypot(n, e), p.absolute_altitude_m - height, (await wait_for(drone.telemetry.flight_mode(), lambda _: True)).name]
        w = asyncio.ensure_future(watch())
        try:
            await wait_for(drone.telemetry.position(), on_circle, timeout=40)
        except asyncio.TimeoutError:
            raise AssertionError(last)
        w.cancel()
        await asyncio.sleep(3)
        p = await wait_for(drone.telemetry.position(), lambda _: True)
        assert on_circle(p), p
        v = (await wait_for(drone.telemetry.position_velocity_ned(), lambda _: True)).velocity
        assert abs(math.hypot(v.north_m_s, v.east_m_s) - 2.0) < 0.4, v
        n, e = metres(p.latitude_deg, p.longitude_deg, CENTRE[0], CENTRE[1])
        yaw = (await wait_for(drone.telemetry.attitude_euler(), lambda _: True)).yaw_deg
        off = (math.degrees(math.atan2(e, n)) - yaw + 180.0) % 360.0 - 180.0
        assert abs(off) < 15.0, (n, e, yaw)
        # Clockwise (positive radius): seen from above, the velocity turns right of "to the
        # centre", i.e. east of it when the centre is north.
        cross = n * v.east_m_s - e * v.north_m_s
        assert cross < 0.0, (n, e, v)
        m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{s.gcs_port}", source_system=250)
        # pymavlink's dialects predate ORBIT_EXECUTION_STATUS (360): decode its payload
        # (time_usec u64, radius f32, x i32, y i32, z f32, frame u8; MAVLink 2 trims zeros)
        # from the frame's bytes.
        for _ in range(400):
            x = m.recv_match(blocking=True, timeout=1)
            if x is not None and x.get_type() == "UNKNOWN_360":
                raw = bytes(x.get_msgbuf())
                # The frame: 0xFD, length, flags, seq, ids (10 bytes of header), the payload.
                payload = raw[10:10 + raw[1]].ljust(25, b"\0")
                status.append(struct.unpack("<QfiifB", payload[:25]))
                break
        m.close()
        await drone.action.return_to_launch()
    run(main())
    assert status, "no ORBIT_EXECUTION_STATUS"
    _, radius, x, y, z, _frame = status[0]
    assert abs(radius - 10.0) < 1e-3, status
    assert abs(x * 1e-7 - CENTRE[0]) < 1e-6 and abs(y * 1e-7 - CENTRE[1]) < 1e-6, status
