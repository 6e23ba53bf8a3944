//! COMMAND_LONG / COMMAND_INT: normalised into one [`Command`], answered once per distinct
//! command (a resend within a second gets the same answer, not a second execution), decoded
//! once into a [`VehicleCommand`] or a request the link answers itself, and acknowledged with
//! the MAV_RESULT the vehicle's answer maps to. DO_ commands go through
//! [`DoCommand::decode`], the same validation a mission's DO_ items go through.

use std::time::{Duration, Instant};

use mavlink::MessageData;
use mavlink::dialects::common::{
    COMMAND_ACK_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, MavResult,
    MavSeverity, PARAM_VALUE_DATA,
};
use mission::items::{AltRef, DoCommand};

use super::{Out, Sender, param, text};
use crate::link::frame::frame;
use crate::link::{COMPID, telemetry};
use crate::vehicle::failure::Injection;
use crate::vehicle::{Mode, Refusal, Vehicle, VehicleCommand};

mod points;
use points::{decode_at_point, decode_orbit, decode_reposition};

/// COMPONENT_ARM_DISARM's param2 values that force an arm or disarm (PX4, ArduPilot).
const FORCE_MAGIC: [f64; 2] = [21196.0, 2989.0];
/// A resend within this long of the same command gets the first answer.
const DUPLICATE_WINDOW: Duration = Duration::from_secs(1);

/// A COMMAND_LONG or COMMAND_INT, normalised.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Command {
    pub command: MavCmd,
    pub params: [f32; 7],
    /// COMMAND_INT's x, y (degE7) and frame.
    pub int_xy: Option<(i32, i32, MavFrame)>,
}

impl Command {
    #[must_use]
    pub fn from_long(c: &COMMAND_LONG_DATA) -> Command {
        Command {
            command: c.command,
            params: [
                c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
            ],
            int_xy: None,
        }
    }

    #[must_use]
    pub fn from_int(c: &COMMAND_INT_DATA) -> Command {
        Command {
            command: c.command,
            params: [
                c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
            ],
            int_xy: Some((c.x, c.y, c.frame)),
        }
    }

    fn p(&self, n: usize) -> Option<f64> {
        let v = f64::from(self.params[n - 1]);
        v.is_finite().then_some(v)
    }
}

/// What a command asks for.
#[derive(Clone, Debug, PartialEq)]
pub enum Decoded {
    /// Something for the vehicle.
    Vehicle(VehicleCommand),
    /// A request the link answers (message streams and one-off messages).
    Link(Vec<Out>),
    /// Refused before it reaches the vehicle, with a text for the ground if there is one.
    Refused(MavResult, Option<String>),
    /// For the vehicle, but answered with this result and text whatever it makes of it (PX4's
    /// DO_REPOSITION without the change-mode flag: its commander answers UNSUPPORTED while its
    /// navigator moves a hold point).
    Besides(VehicleCommand, MavResult, Option<String>),
}

fn refused(why: impl Into<String>) -> Decoded {
    Decoded::Refused(MavResult::MAV_RESULT_DENIED, Some(why.into()))
}

/// A whole number in `range`.
fn whole(v: Option<f64>, range: std::ops::RangeInclusive<f64>) -> Option<f64> {
    v.filter(|x| range.contains(x) && x.fract() == 0.0)
}

/// Decodes a command (NaN parameters mean "default"; an infinite one is never valid).
#[must_use]
pub fn decode(c: &Command, v: &Vehicle) -> Decoded {
    use MavCmd as C;
    if c.params.iter().any(|x| x.is_infinite()) {
        return refused("infinite parameter");
    }
    let vc = |cmd| Decoded::Vehicle(cmd);
    match c.command {
        C::MAV_CMD_COMPONENT_ARM_DISARM => {
            let force = c.p(2).is_some_and(|x| FORCE_MAGIC.contains(&x));
            let arm = c.p(1);
            if arm == Some(1.0) {
                vc(VehicleCommand::Arm { force })
            } else if arm == Some(0.0) {
                vc(VehicleCommand::Disarm { force })
            } else {
                Decoded::Refused(MavResult::MAV_RESULT_DENIED, None)
            }
        }
        // param7 is AMSL (PX4); NaN = MIS_TAKEOFF_ALT.
        C::MAV_CMD_NAV_TAKEOFF => vc(VehicleCommand::Takeoff { alt_amsl_m: c.p(7) }),
        C::MAV_CMD_NAV_LAND => vc(VehicleCommand::Land),
        C::MAV_CMD_DO_LAND_START => vc(VehicleCommand::LandStart),
        // Param 1: 1 reboots the autopilot (MAVProxy's `reboot`); the other values (shutdown,
        // bootloader) mean nothing in a simulation.
        C::MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN => match c.p(1) {
            Some(1.0) => vc(VehicleCommand::Reboot),
            _ => Decoded::Refused(MavResult::MAV_RESULT_UNSUPPORTED, None),
        },
        C::MAV_CMD_NAV_RETURN_TO_LAUNCH => vc(VehicleCommand::ReturnToLaunch),
        C::MAV_CMD_DO_SET_MODE => decode_set_mode(c),
        C::MAV_CMD_DO_SET_MISSION_CURRENT => match whole(c.p(1), 0.0..=65535.0) {
            Some(seq) => vc(VehicleCommand::SetCurrentItem(seq as usize)),
            None => refused("no such item"),
        },
        C::MAV_CMD_MISSION_START => vc(VehicleCommand::StartMission {
            first: c.p(1).filter(|x| *x >= 0.0).map(|x| x as usize),
        }),
        C::MAV_CMD_DO_REPOSITION => decode_reposition(c),
        C::MAV_CMD_DO_ORBIT => decode_orbit(c),
        C::MAV_CMD_DO_FIGURE_EIGHT | C::MAV_CMD_DO_SET_HOME => decode_at_point(c),
        // Actuators 5 and 6 of a set: nothing is wired to them here. NaN leaves them as they
        // are; 0 too, since pymavlink and MAVProxy users send 0 for parameters they do not use.
        C::MAV_CMD_DO_SET_ACTUATOR
            if [c.p(5), c.p(6)].iter().any(|v| v.is_some_and(|x| x != 0.0)) =>
        {
            refused("actuators 5 and 6 are not driven on this vehicle")
        }
        C::MAV_CMD_DO_CHANGE_SPEED
        | C::MAV_CMD_DO_SET_SERVO
        | C::MAV_CMD_DO_SET_ACTUATOR
        | C::MAV_CMD_DO_GRIPPER
        | C::MAV_CMD_DO_VTOL_TRANSITION => {
            let id = c.command as u16;
            match DoCommand::decode(id, [c.p(1), c.p(2), c.p(3), c.p(4)]) {
                Ok(Some(d)) => vc(VehicleCommand::Do(d)),
                Ok(None) => Decoded::Refused(MavResult::MAV_RESULT_UNSUPPORTED, None),
                Err(e) => refused(format!("{e}")),
            }
        }
        C::MAV_CMD_INJECT_FAILURE => decode_failure(c, v),
        C::MAV_CMD_SET_MESSAGE_INTERVAL => match (whole(c.p(1), 0.0..=1e7), c.p(2)) {
            // Only a message the vehicle can send is ACCEPTED (PX4 answers the others
            // UNSUPPORTED too): an accepted request always gets its stream.
            (Some(id), _) if !telemetry::can_build(id as u32) => {
                Decoded::Refused(MavResult::MAV_RESULT_UNSUPPORTED, None)
            }
            (Some(id), Some(us)) if us == -1.0 || us >= 0.0 => {
                Decoded::Link(vec![Out::Interval(id as u32, us as i64)])
            }
            _ => Decoded::Refused(MavResult::MAV_RESULT_DENIED, None),
        },
        // Answered for any id: MESSAGE_INTERVAL says 0 for a message never sent (the spec's
        // "not available").
        C::MAV_CMD_GET_MESSAGE_INTERVAL => match whole(c.p(1), 0.0..=1e7) {
            Some(id) => Decoded::Link(vec![Out::ReportInterval(id as u32)]),
            None => Decoded::Refused(MavResult::MAV_RESULT_DENIED, None),
        },
        C::MAV_CMD_REQUEST_MESSAGE => decode_request_message(c, v),
        C::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => Decoded::Link(vec![Out::Send(
            mavlink::dialects::common::AUTOPILOT_VERSION_DATA::ID,
        )]),
        C::MAV_CMD_GET_HOME_POSITION => Decoded::Link(vec![Out::Send(
            mavlink::dialects::common::HOME_POSITION_DATA::ID,
        )]),
        _ => Decoded::Refused(MavResult::MAV_RESULT_UNSUPPORTED, None),
    }
}

/// MAV_CMD_INJECT_FAILURE, as PX4: DENIED while SYS_FAILURE_EN is 0, UNSUPPORTED for what
/// nothing here applies.
fn decode_failure(c: &Command, v: &Vehicle) -> Decoded {
    if !v.failure_injection_enabled() {
        return refused(crate::vehicle::failure::DISABLED);
    }
    match Injection::decode(c.p(1), c.p(2), c.p(3), c.p(4)) {
        Some(inj) => Decoded::Vehicle(VehicleCommand::InjectFailure(inj)),
        None => Decoded::Refused(
            MavResult::MAV_RESULT_UNSUPPORTED,
            Some("no such failure on this vehicle".into()),
        ),
    }
}

/// DO_SET_MODE: param1 must have the custom-mode bit; param2, param3 = PX4 main, sub mode.
fn decode_set_mode(c: &Command) -> Decoded {
    let base = c.p(1).unwrap_or(0.0) as u32;
    if base & 1 == 0 {
        return refused("custom mode flag not set");
    }
    let main = c.p(2).unwrap_or(0.0) as u8;
    let sub = c.p(3).unwrap_or(0.0) as u8;
    match Mode::from_px4(main, sub) {
        Some(m) => Decoded::Vehicle(VehicleCommand::SetMode(m)),
        None => refused(format!("mode {main}/{sub} not supported")),
    }
}

/// REQUEST_MESSAGE: param1 the message id; PARAM_VALUE's param2 is the index.
fn decode_request_message(c: &Command, v: &Vehicle) -> Decoded {
    let Some(id) = whole(c.p(1), 0.0..=1e7) else {
        return Decoded::Refused(MavResult::MAV_RESULT_DENIED, None);
    };
    let id = id as u32;
    if id == mavlink::dialects::common::MESSAGE_INTERVAL_DATA::ID {
        return match whole(c.p(2), 0.0..=1e7) {
            Some(of) => Decoded::Link(vec![Out::ReportInterval(of as u32)]),
            None => Decoded::Refused(MavResult::MAV_RESULT_DENIED, None),
        };
    }
    if id == PARAM_VALUE_DATA::ID {
        return match c.p(2).and_then(|i| param::value(v, i as usize)) {
            Some(m) => Decoded::Link(vec![Out::Reply(m)]),
            None => Decoded::Refused(MavResult::MAV_RESULT_DENIED, None),
        };
    }
    if telemetry::can_build(id) {
        Decoded::Link(vec![Out::Send(id)])
    } else {
        Decoded::Refused(MavResult::MAV_RESULT_UNSUPPORTED, None)
    }
}

/// Requests for messages change nothing: never answered as duplicates.
fn is_request(c: MavCmd) -> bool {
    matches!(
        c,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
            | MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL
            | MavCmd::MAV_CMD_REQUEST_MESSAGE
            | MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES
            | MavCmd::MAV_CMD_GET_HOME_POSITION
            | MavCmd::MAV_CMD_REQUEST_PROTOCOL_VERSION
    )
}

fn ack(command: MavCmd, result: MavResult, to: &Sender) -> Out {
    Out::Reply(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: to.sysid,
        target_component: to.compid,
    }))
}

/// A command already answered.
#[derive(Copy, Clone, Debug, PartialEq)]
struct Answered {
    sysid: u8,
    compid: u8,
    command: MavCmd,
    param_bits: [u32; 7],
    result: MavResult,
    at: Instant,
}

/// Each sender's last command and its answer. A resend is the same command with the same
/// parameters from the same sender, with no other command from it in between, within
/// [`DUPLICATE_WINDOW`] (the client's retry clock: wall time): it gets the first answer again
/// and is not done twice (a refused one is tried again). Anything else is a new command,
/// however alike (ARM, DISARM, ARM are three commands).
#[derive(Default)]
pub struct CommandLog {
    last: Vec<Answered>,
}

/// At most this many senders remembered (the oldest is forgotten first).
const SENDERS: usize = 64;

impl CommandLog {
    /// A command: duplicate check, execution, ACK (then whatever else it sends).
    pub fn handle(&mut self, v: &mut Vehicle, from: Sender, c: &Command, now: Instant) -> Vec<Out> {
        let param_bits = c.params.map(f32::to_bits);
        let mine = |r: &Answered| r.sysid == from.sysid && r.compid == from.compid;
        let previous = self.last.iter().position(mine);
        if let Some(r) = previous.map(|i| self.last[i])
            && !is_request(c.command)
            && r.command == c.command
            && r.param_bits == param_bits
            && now.duration_since(r.at) < DUPLICATE_WINDOW
            // A refused command did nothing: trying it again is not doing it twice (the
            // fence, the mode or the battery may have changed since).
            && r.result == MavResult::MAV_RESULT_ACCEPTED
        {
            // A resend of the command just done: the same answer, not done again.
            return vec![ack(c.command, r.result, &from)];
        }
        let mut out = Vec::new();
        let result = execute(v, c, &mut out);
        if let Some(i) = previous {
            self.last.remove(i);
        }
        if self.last.len() >= SENDERS {
            self.last.remove(0);
        }
        self.last.push(Answered {
            sysid: from.sysid,
            compid: from.compid,
            command: c.command,
            param_bits,
            result,
            at: now,
        });
        let mut all = vec![ack(c.command, result, &from)];
        all.append(&mut out);
        all
    }
}

fn denied_text(c: &Command, why: &str) -> Out {
    let t = match c.command {
        MavCmd::MAV_CMD_DO_SET_MODE => format!("Mode change denied: {why}"),
        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT => format!("Set current item denied: {why}"),
        MavCmd::MAV_CMD_DO_SET_SERVO => format!("DO_SET_SERVO denied: {why}"),
        MavCmd::MAV_CMD_DO_VTOL_TRANSITION => format!("VTOL transition denied: {why}"),
        other => format!("Command {} denied: {why}", other as u16),
    };
    text(MavSeverity::MAV_SEVERITY_WARNING, &t)
}

/// Runs a command; its result, and what else to send in `out`.
fn execute(v: &mut Vehicle, c: &Command, out: &mut Vec<Out>) -> MavResult {
    match decode(c, v) {
        Decoded::Besides(cmd, r, why) => {
            if let Err(e) = v.apply(cmd) {
                tracing::debug!("{e}");
            }
            execute_refused(c, r, why, out)
        }
        Decoded::Refused(r, why) => execute_refused(c, r, why, out),
        Decoded::Link(mut o) => {
            out.append(&mut o);
            MavResult::MAV_RESULT_ACCEPTED
        }
        Decoded::Vehicle(cmd) => match v.apply(cmd) {
            Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
            Err(e) => {
                let (r, why) = match &e {
                    Refusal::Denied(t) => (MavResult::MAV_RESULT_DENIED, t),
                    Refusal::NotNow(t) => (MavResult::MAV_RESULT_TEMPORARILY_REJECTED, t),
                    Refusal::Unsupported(t) => (MavResult::MAV_RESULT_UNSUPPORTED, t),
                };
                out.push(denied_text(c, why));
                r
            }
        },
    }
}

/// A refusal's answer: the result, and its text for the ground (a warning for UNSUPPORTED).
fn execute_refused(
    c: &Command,
    r: MavResult,
    why: Option<String>,
    out: &mut Vec<Out>,
) -> MavResult {
    if let Some(w) = why {
        out.push(if r == MavResult::MAV_RESULT_UNSUPPORTED {
            let n = c.command as u16;
            text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Command {n} unsupported: {w}"),
            )
        } else {
            denied_text(c, &w)
        });
    }
    r
}

/// SET_MODE (the legacy message): custom_mode carries PX4's main and sub mode. Answered, as
/// PX4 does, with a COMMAND_ACK for MAV_CMD_DO_SET_MODE.
pub fn set_mode(v: &mut Vehicle, custom_mode: u32, from: &Sender) -> Vec<Out> {
    let refused = match Mode::from_custom_mode(custom_mode) {
        Some(mode) => match v.apply(VehicleCommand::SetMode(mode)) {
            Ok(()) => None,
            Err(Refusal::NotNow(t)) => Some((MavResult::MAV_RESULT_TEMPORARILY_REJECTED, t)),
            Err(Refusal::Denied(t)) => Some((MavResult::MAV_RESULT_DENIED, t)),
            Err(Refusal::Unsupported(t)) => Some((MavResult::MAV_RESULT_UNSUPPORTED, t)),
        },
        None => Some((MavResult::MAV_RESULT_DENIED, "unsupported mode".to_string())),
    };
    let result = refused
        .as_ref()
        .map_or(MavResult::MAV_RESULT_ACCEPTED, |r| r.0);
    let mut out = vec![ack(MavCmd::MAV_CMD_DO_SET_MODE, result, from)];
    if let Some((_, why)) = refused {
        out.push(text(
            MavSeverity::MAV_SEVERITY_WARNING,
            &format!("Mode change denied: {why}"),
        ));
    }
    out
}

/// The ACK for a command the dialect does not know (it could not be decoded, so the typed
/// ACK cannot carry its number): MAV_RESULT_UNSUPPORTED with `command` patched into the frame.
#[must_use]
pub fn unsupported_ack_frame(
    sysid: u8,
    command: u16,
    to: &Sender,
    signing: Option<&mavlink::SigningData>,
) -> Vec<u8> {
    let ack = COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        result: MavResult::MAV_RESULT_UNSUPPORTED,
        progress: 0,
        result_param2: 0,
        target_system: to.sysid,
        target_component: to.compid,
    };
    let f = frame(sysid, COMPID, 0, &MavMessage::COMMAND_ACK(ack));
    patch_ack_command(&f, command, signing)
}

/// A serialised MAVLink 2 COMMAND_ACK with its command id replaced and its CRC fixed (and
/// signed, with `signing`).
fn patch_ack_command(
    frame: &[u8],
    command: u16,
    signing: Option<&mavlink::SigningData>,
) -> Vec<u8> {
    // The v2 header is 10 bytes; COMMAND_ACK's payload starts with the u16 command. MAVLink 2
    // may have trimmed trailing zero bytes: rebuild the payload at full length, trim again.
    const HEADER: usize = 10;
    if frame.len() < HEADER + 2 || frame[0] != 0xFD {
        return frame.to_vec();
    }
    let len = usize::from(frame[1]).min(frame.len() - HEADER);
    let mut payload = frame[HEADER..HEADER + len].to_vec();
    payload.resize(COMMAND_ACK_DATA::ENCODED_LEN, 0);
    payload[0..2].copy_from_slice(&command.to_le_bytes());
    while payload.len() > 1 && payload.last() == Some(&0) {
        payload.pop();
    }
    let mut out = frame[..HEADER].to_vec();
    out[1] = payload.len() as u8;
    if signing.is_some() {
        // The signed flag is in the header, under the CRC.
        out[2] |= 0x01;
    }
    out.extend_from_slice(&payload);
    let crc = mavlink::calculate_crc(&out[1..], COMMAND_ACK_DATA::EXTRA_CRC);
    out.extend_from_slice(&crc.to_le_bytes());
    let Some(signing) = signing else {
        return out;
    };
    let mut bytes = [0u8; mavlink::consts::MAX_FRAME_SIZE];
    bytes[..out.len()].copy_from_slice(&out);
    let mut raw = mavlink::MAVLinkV2MessageRaw::from_bytes_unparsed(bytes);
    signing.sign_message(&mut raw);
    raw.raw_bytes().to_vec()
}
