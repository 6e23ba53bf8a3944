"""MAVLink 2 signing with pymavlink's own signing (`setup_signing`), against
`vtol-sitl run --signing-key`: the vehicle signs what it sends; an unsigned or wrongly signed
ARM does nothing; a signed one arms; a replayed signed frame is refused; a signed SETUP_SIGNING
with an all-zero key switches signing off, and an unsigned one cannot switch it on again."""
import time

from pymavlink import mavutil

KEY = bytes(range(1, 33))
ARM = mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def heartbeat(m):
    hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
    assert hb is not None, "no heartbeat"
    return hb


def armed(m):
    return bool(heartbeat(m).base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def ack(m, command, timeout=2.0):
    end = time.time() + timeout
    while time.time() < end:
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if a is not None and a.command == command:
            return a.result
    return None


def arm_frame(m, arm):
    """A COMMAND_LONG ARM/DISARM packed (and signed, if signing is on) for sending raw."""
    msg = m.mav.command_long_encode(1, 1, ARM, 0, 1 if arm else 0, 0, 0, 0, 0, 0, 0)
    return msg.pack(m.mav)


def text(m, part, timeout=3.0):
    end = time.time() + timeout
    while time.time() < end:
        t = m.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
        if t is not None and part in t.text:
            return t.text
    return None


def test_signed_commands_only_replays_refused_and_signing_switched_off(sitl):
    # Real time: COM_DISARM_PRFLT (10 s of sim) must not disarm the vehicle mid-test.
    s = sitl(46, speedup=1, args=["--signing-key", KEY.hex()])
    m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{s.gcs_port}", source_system=255)
    # mavutil switches to its MAVLink 2 parser at the first MAVLink 2 frame, losing any
    # signing set up before: hear the vehicle first.
    assert m.wait_heartbeat(timeout=10)
    m.setup_signing(KEY, sign_outgoing=False)
    hb = heartbeat(m)
    assert hb.get_signed(), "the vehicle signs its frames"
    time.sleep(1.0)  # the first HIL states (arming needs an estimate)

    # Unsigned: nothing happens, no answer.
    m.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert ack(m, ARM) is None
    assert not armed(m)

    # Signed with another key: the same.
    m.setup_signing(bytes(32 * [7]), sign_outgoing=True)
    m.write(arm_frame(m, True))
    time.sleep(0.5)
    m.setup_signing(KEY, sign_outgoing=True)
    assert not armed(m)

    # Signed with the key: it arms.
    m.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert ack(m, ARM) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert armed(m)

    # A signed DISARM works once; the same bytes again (a replay) do nothing.
    disarm = arm_frame(m, False)
    m.write(disarm)
    assert ack(m, ARM) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    assert not armed(m)
    m.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert ack(m, ARM) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    m.write(disarm)
    assert ack(m, ARM) is None, "a replayed frame is refused"
    assert armed(m)

    # Signing off by a signed SETUP_SIGNING with an all-zero key; then unsigned commands work.
    m.mav.setup_signing_send(1, 1, [0] * 32, 0)
    assert text(m, "Signing off") is not None
    m.disable_signing()
    m.mav.command_long_send(1, 1, ARM, 0, 0, 0, 0, 0, 0, 0, 0)
    assert ack(m, ARM) == mavutil.mavlink.MAV_RESULT_ACCEPTED
    # An unsigned SETUP_SIGNING cannot switch it on again (nobody takes the vehicle over).
    m.mav.setup_signing_send(1, 1, list(bytes(32 * [9])), 0)
    assert text(m, "SETUP_SIGNING refused") is not None
    m.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert ack(m, ARM) == mavutil.mavlink.MAV_RESULT_ACCEPTED
