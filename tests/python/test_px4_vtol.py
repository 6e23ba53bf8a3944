"""Forward flight through MAVSDK (issue 14): the heartbeat says VTOL, `transition_to_fixedwing`
and `transition_to_multicopter` are accepted and done (telemetry's vtol_state follows), the
wing flies at its cruise airspeed, and a transition on the ground is refused."""
import asyncio

from mavsdk_grpc.action import ActionError
from mavsdk_grpc.telemetry import VtolState

from test_mavsdk import connect, run, take_off, wait_for


def test_transitions_both_ways(sitl):
    async def main():
        drone = await connect(sitl(71, speedup=20))
        # On the ground a transition is refused (DENIED), as PX4 refuses it.
        try:
            await drone.action.transition_to_fixedwing()
            raise AssertionError("a transition on the ground was accepted")
        except ActionError:
            pass
        await take_off(drone, 40.0)
        await drone.action.transition_to_fixedwing()
        await wait_for(drone.telemetry.vtol_state(), lambda s: s == VtolState.FW, timeout=60)
        # Cruise: the airspeed VFR_HUD reports is the wing's, about FW_AIRSPD_TRIM (24 m/s).
        hud = await wait_for(
            drone.telemetry.fixedwing_metrics(), lambda m: m.airspeed_m_s > 20.0, timeout=60
        )
        assert hud.airspeed_m_s < 28.0, hud
        await asyncio.sleep(1.0)
        await drone.action.transition_to_multicopter()
        await wait_for(drone.telemetry.vtol_state(), lambda s: s == VtolState.MC, timeout=90)
        pos = await wait_for(drone.telemetry.position(), lambda p: p.relative_altitude_m > 30.0)
        assert pos.relative_altitude_m < 50.0, pos
        await drone.action.land()
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=120)
    run(main())


def test_a_wrong_pitot_in_forward_flight_is_dropped_and_the_return_lands_home(sitl):
    """PX4's `vtol_airspeed_fail` flow, then a VTOL return (issue 29): 10 s into forward
    flight the airspeed sensor goes WRONG; within 10 s the validator drops it (fixedwing
    metrics' airspeed NaN, its text said; how soon is the in-process test's); RTL then flies
    home on the wing, transitions back and lands within 5 m of home. Wall waits with wide
    margins."""
    import math

    from mavsdk_grpc.failure import FailureType, FailureUnit

    from test_mavsdk import collect_texts

    async def main():
        drone = await connect(sitl(77, speedup=20))
        texts = []
        collector = asyncio.ensure_future(collect_texts(drone, texts))
        home = await wait_for(drone.telemetry.home(), lambda h: h.latitude_deg != 0.0)
        await take_off(drone, 40.0)
        await drone.action.transition_to_fixedwing()
        await wait_for(drone.telemetry.vtol_state(), lambda s: s == VtolState.FW, timeout=60)
        # About 10 s of forward flight first (half a wall second at 20x; the margin is wide:
        # the validator learns the wind for the first 10 s and checks nothing then).
        await asyncio.sleep(2.0)
        await drone.failure.inject(FailureUnit.SENSOR_AIRSPEED, FailureType.WRONG, instance=0)
        await wait_for(
            drone.telemetry.fixedwing_metrics(), lambda m: math.isnan(m.airspeed_m_s), timeout=60
        )
        assert any("Airspeed sensor failure" in t for t in texts), texts
        await drone.action.return_to_launch()
        await wait_for(drone.telemetry.armed(), lambda a: not a, timeout=120)
        p = await wait_for(drone.telemetry.position(), lambda _: True)
        north = (p.latitude_deg - home.latitude_deg) * 111_195.0
        east = (p.longitude_deg - home.longitude_deg) * 111_195.0 * math.cos(
            math.radians(home.latitude_deg)
        )
        assert math.hypot(north, east) < 5.0, (north, east)
        collector.cancel()
    run(main())
