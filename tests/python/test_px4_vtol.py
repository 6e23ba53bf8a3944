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
