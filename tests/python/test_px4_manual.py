"""Manual flight (issue 11) as MAVSDK's manual_control example and a pymavlink joystick fly it:
MANUAL_CONTROL in POSCTL and ALTCTL, RC_CHANNELS_OVERRIDE in STABILIZED, PX4's mapping
(x pitch, y roll, z throttle with 500 centred, r yaw)."""
import asyncio
import time

from pymavlink import mavutil

from test_mavsdk import collect_texts, connect, run, take_off, wait_for


async def now(agen):
    return await wait_for(agen, lambda _: True)


class Joystick:
    """What a joystick app does: MANUAL_CONTROL every 0.1 s with the sticks where they are
    (MAVSDK sends one only when asked), in the background while the test waits."""

    def __init__(self, drone):
        self.drone = drone
        self.sticks = (0.0, 0.0, 0.5, 0.0)
        self.task = asyncio.ensure_future(self._send())

    async def _send(self):
        while True:
            await self.drone.manual_control.set_manual_control_input(*self.sticks)
            await asyncio.sleep(0.1)

    async def hold(self, seconds, x=0.0, y=0.0, z=0.5, r=0.0):
        self.sticks = (x, y, z, r)
        await asyncio.sleep(seconds)

    def stop(self):
        self.task.cancel()


def test_posctl_sticks_move_the_vehicle_and_centred_sticks_hold(sitl):
    async def main():
        drone = await connect(sitl(63, speedup=2))
        await take_off(drone, 6.0)
        # As the example: centred sticks first, then POSCTL.
        stick = Joystick(drone)
        await stick.hold(0.3)
        await drone.manual_control.start_position_control()
        await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "POSCTL", timeout=10)
        start = (await now(drone.telemetry.position_velocity_ned())).position
        # Half forward stick, heading north: it flies north, nowhere else.
        await stick.hold(3.0, x=0.5)
        pv = await now(drone.telemetry.position_velocity_ned())
        north = pv.position.north_m - start.north_m
        att = await now(drone.telemetry.attitude_euler())
        assert north > 3.0 and abs(pv.position.east_m - start.east_m) < 0.3 * north, (str(start), str(pv), str(att))
        assert pv.velocity.north_m_s > 0.5, pv
        # Centred: it brakes and then holds where it stopped.
        await stick.hold(3.0)
        held = await now(drone.telemetry.position_velocity_ned())
        await stick.hold(2.0)
        still = await now(drone.telemetry.position_velocity_ned())
        moved = ((still.position.north_m - held.position.north_m) ** 2 + (still.position.east_m - held.position.east_m) ** 2) ** 0.5
        assert moved < 0.3 and abs(still.velocity.north_m_s) < 0.2, (held, still)
        alt = (await now(drone.telemetry.position())).relative_altitude_m
        assert abs(alt - 6.0) < 0.7, alt
        # Full throttle: it climbs; right yaw stick: it turns clockwise.
        yaw0 = (await now(drone.telemetry.attitude_euler())).yaw_deg
        await stick.hold(1.5, z=1.0, r=0.5)
        climb = await now(drone.telemetry.position_velocity_ned())
        assert climb.velocity.down_m_s < -1.0, climb
        yaw1 = (await now(drone.telemetry.attitude_euler())).yaw_deg
        assert (yaw1 - yaw0) % 360.0 > 10.0, (yaw0, yaw1)
        # ALTCTL: right roll stick accelerates it (turned by the heading), the height held.
        await stick.hold(1.0)
        await drone.manual_control.start_altitude_control()
        await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "ALTCTL", timeout=10)
        await stick.hold(2.0, y=0.5)
        pv = await now(drone.telemetry.position_velocity_ned())
        assert (pv.velocity.north_m_s ** 2 + pv.velocity.east_m_s ** 2) ** 0.5 > 1.0, pv
        await stick.hold(0.5)
        await drone.action.land()
        stick.stop()
        # Sticks stop while it lands: lost, but landing goes on (PX4 does not return from a land).
        await wait_for(drone.telemetry.in_air(), lambda a: not a, timeout=90)
        assert (await now(drone.telemetry.flight_mode())).name == "LAND"
    run(main())


def test_posctl_sticks_that_stop_return_the_vehicle(sitl):
    async def main():
        drone = await connect(sitl(64, speedup=2))
        await take_off(drone, 5.0)
        stick = Joystick(drone)
        await stick.hold(0.3)
        await drone.manual_control.start_position_control()
        await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "POSCTL", timeout=10)
        await stick.hold(1.0)
        stick.stop()
        # No more sticks: after COM_RC_LOSS_T, a hold for COM_FAIL_ACT_T (5 s), then NAV_RCL_ACT
        # (2, PX4's default): return.
        await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "HOLD", timeout=20)
        await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "RETURN_TO_LAUNCH", timeout=20)
    run(main())


def test_manual_control_example_flow_takes_over_during_the_failsafe_delay(sitl):
    """MAVSDK's manual_control example: one MANUAL_CONTROL before arming, none during the
    take-off, then sticks and POSCTL. The sticks are lost 0.5 s after the one input; PX4 holds
    COM_FAIL_ACT_T (5 s) before its return, and the example's POSCTL inside that delay takes
    over: no return. (Its own timing races the delay, on PX4 too: here the switch comes when the
    hold is said, whatever the machine's load.)"""
    async def main():
        drone = await connect(sitl(78, speedup=2))
        texts = []
        collector = asyncio.ensure_future(collect_texts(drone, texts))
        await drone.manual_control.set_manual_control_input(0.0, 0.0, 0.5, 0.0)
        await drone.action.arm()
        await drone.action.takeoff()
        held = await wait_for(drone.telemetry.status_text(), lambda t: "Manual control lost" in t.text, timeout=30)
        assert held.text == "Manual control lost: returning to launch in 5 s", held.text
        stick = Joystick(drone)
        await stick.hold(0.3)
        await drone.manual_control.start_position_control()
        await wait_for(drone.telemetry.flight_mode(), lambda m: m.name == "POSCTL", timeout=10)
        # 10 s of the vehicle's time (5 wall s at 2x) past the delay's end: still POSCTL, flying.
        await stick.hold(5.0)
        assert (await now(drone.telemetry.flight_mode())).name == "POSCTL"
        assert (await now(drone.telemetry.in_air()))
        collector.cancel()
        assert not [t for t in texts if t == "Manual control lost: returning to launch"], texts
        stick.stop()
    run(main())


def test_rc_override_flies_stabilized(sitl):
    s = sitl(65, speedup=2)
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{s.gcs_port}", source_system=255)
    m.wait_heartbeat(timeout=10)

    def rc(roll=1500, pitch=1500, throttle=1500, yaw=1500):
        m.mav.rc_channels_override_send(1, 1, roll, pitch, throttle, yaw, 0, 0, 0, 0)

    def pump(seconds, want=None, **kw):
        """Sends the channels every 0.05 s for `seconds`; returns the last `want` message."""
        got = None
        end = time.time() + seconds
        while time.time() < end:
            rc(**kw)
            msg = m.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() == want:
                got = msg
        return got

    # Take off in POSCTL on the throttle stick, then STABILIZED (custom main mode 7).
    pump(1.0)
    m.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3 << 16)
    m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    pump(4.0, throttle=2000)
    pos = pump(0.5, "GLOBAL_POSITION_INT", throttle=2000)
    assert pos.relative_alt > 3000, pos
    m.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 7 << 16)
    hb = pump(1.5, "HEARTBEAT")
    assert (hb.custom_mode >> 16) & 0xFF == 7, hb
    # Half right roll stick: about half MPC_MAN_TILT_MAX (35 deg) of roll.
    a = pump(1.5, "ATTITUDE", roll=1750)
    assert 12.0 < a.roll * 57.2958 < 23.0, a
    a = pump(1.5, "ATTITUDE")
    assert abs(a.roll * 57.2958) < 4.0, a
    m.mav.command_long_send(1, 1, mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)
    m.close()
