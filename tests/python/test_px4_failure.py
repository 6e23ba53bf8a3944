"""Failure injection as MAVSDK's failure_injection example uses it (issue 11): SYS_FAILURE_EN,
take off, go 20 m up, GPS off (the vehicle loses its position and descends level, as PX4's
DESCEND), SYS_FAILURE_EN 0 (then injections are denied); then on the same vehicle a stuck
payload servo (the release does not happen, the vehicle says so; freed, the payload goes), the
link off for a while, and a motor off (reported, and the vehicle falls)."""
import asyncio

from mavsdk_grpc.failure import FailureError, FailureType, FailureUnit
from mavsdk_grpc.telemetry import FixType

from test_mavsdk import collect_texts, connect, run, take_off, wait_for


async def said(texts, text, timeout=20):
    for _ in range(int(timeout / 0.05)):
        if any(text in t for t in texts):
            return
        await asyncio.sleep(0.05)
    raise AssertionError(f"{text!r} not in {texts}")


def test_the_failure_injection_example_then_a_stuck_payload_and_a_motor_off(sitl):
    s = sitl(68, speedup=10)

    async def main():
        drone = await connect(s)
        texts = []
        collector = asyncio.ensure_future(collect_texts(drone, texts))
        # The example's flow.
        await drone.param.set_param_int("SYS_FAILURE_EN", 1)
        await drone.action.arm()
        await drone.action.takeoff()
        await wait_for(drone.telemetry.in_air(), lambda a: a)
        p = await wait_for(drone.telemetry.position(), lambda p: p.latitude_deg != 0.0)
        await drone.action.goto_location(p.latitude_deg, p.longitude_deg, p.absolute_altitude_m + 20.0, 0)
        await wait_for(drone.telemetry.position(), lambda q: q.absolute_altitude_m > p.absolute_altitude_m + 19.0)
        await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, instance=0)
        await said(texts, "No position estimate: descending")
        assert str(await wait_for(drone.telemetry.flight_mode(), lambda _: True)) == "LAND"
        gps = await wait_for(drone.telemetry.gps_info(), lambda g: g.fix_type == FixType.NO_GPS, timeout=10)
        assert gps.num_satellites == 0
        await wait_for(drone.telemetry.health(), lambda h: not h.is_global_position_ok, timeout=10)
        # Position modes are refused without a position.
        try:
            await drone.action.hold()
            raise AssertionError("HOLD without a position")
        except Exception as e:  # ActionError
            assert "DENIED" in str(e) or "COMMAND_DENIED" in str(e), e
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=60)
        # The blind descent touched down within the crash limits (the plant says a crash).
        assert not any("crash" in t.lower() for t in texts), texts
        await drone.param.set_param_int("SYS_FAILURE_EN", 0)
        # Disabled: DENIED, as PX4.
        try:
            await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, instance=0)
            raise AssertionError("injected with SYS_FAILURE_EN 0")
        except FailureError as e:
            assert "DENIED" in str(e), e
        await drone.param.set_param_int("SYS_FAILURE_EN", 1)
        await drone.failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, instance=0)
        await wait_for(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_armable, timeout=10)
        # What nothing here applies: UNSUPPORTED.
        try:
            await drone.failure.inject(FailureUnit.SENSOR_GYRO, FailureType.OFF, instance=0)
            raise AssertionError("gyro failure accepted")
        except FailureError as e:
            assert "UNSUPPORTED" in str(e), e
        # Both answers said why, in texts over 50 characters: MAVSDK joins their chunks.
        await said(texts, "Command 420 denied: Failure injection disabled (SYS_FAILURE_EN)")
        await said(texts, "Command 420 unsupported: no such failure on this vehicle")

        # A stuck payload servo: the release is asked for and does not happen.
        await take_off(drone, 10.0)
        await drone.failure.inject(FailureUnit.SYSTEM_SERVO, FailureType.STUCK, instance=9)
        await drone.gripper.release(1)
        await said(texts, "Servo 9 stuck: payload not released")
        await asyncio.sleep(1.0)
        assert not any("payload right released" in t for t in texts), texts
        # Freed, the output goes where it was asked to: the payload leaves.
        await drone.failure.inject(FailureUnit.SYSTEM_SERVO, FailureType.OK, instance=0)
        await said(texts, "payload right released")

        # The link off (15 s of sim time, 1.5 s here): nothing arrives, then it comes back.
        stamps = []

        async def watch():
            async for _ in drone.telemetry.attitude_euler():
                stamps.append(asyncio.get_running_loop().time())
        w = asyncio.ensure_future(watch())
        await drone.telemetry.set_rate_attitude_euler(20.0)
        await asyncio.sleep(0.5)
        await drone.failure.inject(FailureUnit.SYSTEM_MAVLINK_SIGNAL, FailureType.OFF, instance=0)
        await asyncio.sleep(3.0)
        w.cancel()
        gaps = [b - a for a, b in zip(stamps, stamps[1:])]
        assert max(gaps) > 1.0, max(gaps)
        assert stamps[-1] > stamps[0] + max(gaps) + 0.5, "telemetry came back"

        # A motor off: reported; with one rotor of four the vehicle cannot stay up.
        high = (await wait_for(drone.telemetry.position(), lambda _: True)).relative_altitude_m
        await drone.failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, instance=1)
        await said(texts, "Motor failure: motor 1")
        await wait_for(drone.telemetry.position(), lambda q: q.relative_altitude_m < high - 3.0, timeout=20)
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=60)
        collector.cancel()
    run(main())
