//! The ground protocols: commands, missions (mission, fence and rally stores), parameters,
//! offboard setpoints, an empty log list, and a quick NAK to MAVFTP. A message is checked once for its target
//! ([`target_of`]), then dispatched to its protocol, which turns it into
//! [`VehicleCommand`](crate::vehicle::VehicleCommand)s for the vehicle and a list of [`Out`]s
//! for the task to send. The link's own timers (mission upload retries, the duplicate-command
//! window) run on the wall clock passed in as `now`; the vehicle's run on sim time.

// Legacy messages (MISSION_ITEM, MISSION_REQUEST, SET_MODE, MISSION_SET_CURRENT) are
// deprecated in the spec but still sent by MAVProxy, Mission Planner and older clients: we
// answer them on purpose.
#![allow(deprecated)]

pub mod command;
pub mod ftp;
pub mod logs;
pub mod mission;
pub mod offboard;
pub mod param;

use std::net::SocketAddr;
use std::time::Instant;

use mavlink::dialects::common::{MavMessage, MavSeverity};

use super::{COMPID, SYSID};
use crate::vehicle::manual::Sticks;
use crate::vehicle::{Vehicle, VehicleCommand};

/// Something to send after handling a message.
#[derive(Clone, Debug, PartialEq)]
pub enum Out {
    /// To the sender.
    Reply(MavMessage),
    /// To every peer of every endpoint.
    Broadcast(MavMessage),
    /// SET_MESSAGE_INTERVAL on the endpoint it came in on.
    Interval(u32, i64),
    /// MESSAGE_INTERVAL for message `id` to the sender: the interval it is sent at on that
    /// endpoint (GET_MESSAGE_INTERVAL, or REQUEST_MESSAGE of MESSAGE_INTERVAL).
    ReportInterval(u32),
    /// Send message `id` now, to the sender (REQUEST_MESSAGE and friends).
    Send(u32),
    /// A status text for every peer, in chunks if it is longer than one STATUSTEXT.
    Text(MavSeverity, String),
}

/// Where a message came from.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Sender {
    pub endpoint: usize,
    pub addr: SocketAddr,
    pub sysid: u8,
    pub compid: u8,
}

/// A STATUSTEXT for every peer.
pub(crate) fn text(severity: MavSeverity, t: &str) -> Out {
    Out::Text(severity, t.to_string())
}

/// The (system, component) a message is addressed to; `None` for messages that address no
/// one in particular (or that this vehicle does not handle). SET_MODE names a system only.
#[must_use]
pub fn target_of(msg: &MavMessage) -> Option<(u8, u8)> {
    use MavMessage as M;
    Some(match msg {
        M::COMMAND_LONG(m) => (m.target_system, m.target_component),
        M::COMMAND_INT(m) => (m.target_system, m.target_component),
        M::SET_MODE(m) => (m.target_system, 0),
        M::MISSION_COUNT(m) => (m.target_system, m.target_component),
        M::MISSION_ITEM_INT(m) => (m.target_system, m.target_component),
        M::MISSION_ITEM(m) => (m.target_system, m.target_component),
        M::MISSION_REQUEST_LIST(m) => (m.target_system, m.target_component),
        M::MISSION_REQUEST_INT(m) => (m.target_system, m.target_component),
        M::MISSION_REQUEST(m) => (m.target_system, m.target_component),
        M::MISSION_CLEAR_ALL(m) => (m.target_system, m.target_component),
        M::MISSION_SET_CURRENT(m) => (m.target_system, m.target_component),
        M::PARAM_REQUEST_LIST(m) => (m.target_system, m.target_component),
        M::PARAM_REQUEST_READ(m) => (m.target_system, m.target_component),
        M::PARAM_SET(m) => (m.target_system, m.target_component),
        M::SET_POSITION_TARGET_LOCAL_NED(m) => (m.target_system, m.target_component),
        M::SET_POSITION_TARGET_GLOBAL_INT(m) => (m.target_system, m.target_component),
        M::SET_ATTITUDE_TARGET(m) => (m.target_system, m.target_component),
        M::MANUAL_CONTROL(m) => (m.target, 0),
        M::RC_CHANNELS_OVERRIDE(m) => (m.target_system, m.target_component),
        M::FILE_TRANSFER_PROTOCOL(m) => (m.target_system, m.target_component),
        M::LOG_REQUEST_LIST(m) => (m.target_system, m.target_component),
        _ => return None,
    })
}

/// A FOLLOW_TARGET report, if it says where (a position in range; `est_capabilities` bit 0);
/// its velocity if bit 1 says it has one.
fn follow_target(t: &mavlink::dialects::common::FOLLOW_TARGET_DATA) -> Option<VehicleCommand> {
    let lat_deg = f64::from(t.lat) * 1e-7;
    let lon_deg = f64::from(t.lon) * 1e-7;
    let alt_amsl_m = f64::from(t.alt);
    let placed = (-90.0..=90.0).contains(&lat_deg)
        && (-180.0..=180.0).contains(&lon_deg)
        && (t.lat, t.lon) != (0, 0)
        && alt_amsl_m.is_finite()
        && alt_amsl_m.abs() < 1e5;
    let vel = t.vel.map(f64::from);
    let vel_ned_mps = (t.est_capabilities & 2 != 0
        && vel.iter().all(|x| x.is_finite() && x.abs() < 1e3))
    .then_some(vel);
    (placed && t.est_capabilities & 1 != 0).then_some(VehicleCommand::FollowTarget {
        lat_deg,
        lon_deg,
        alt_amsl_m,
        vel_ned_mps,
    })
}

/// Whether (system, component) is this vehicle (0 = any).
#[must_use]
pub fn is_for_us(sysid: u8, target_system: u8, target_component: u8) -> bool {
    (target_system == 0 || target_system == sysid)
        && (target_component == 0 || target_component == COMPID)
}

/// State of the protocols.
pub struct Protocols {
    pub(crate) mission: mission::MissionProtocol,
    commands: command::CommandLog,
    /// This vehicle's system id (MAV_SYS_ID): what is addressed to another is not ours.
    pub sysid: u8,
}

impl Default for Protocols {
    fn default() -> Protocols {
        Protocols::for_system(SYSID)
    }
}

impl Protocols {
    /// The protocols of system `sysid`.
    #[must_use]
    pub fn for_system(sysid: u8) -> Protocols {
        Protocols {
            mission: mission::MissionProtocol::default(),
            commands: command::CommandLog::default(),
            sysid,
        }
    }
}

impl Protocols {
    /// Periodic work (wall clock): re-request a stalled upload item, give up after a few.
    pub fn tick(&mut self, now: Instant) -> Vec<(Sender, Out)> {
        self.mission.tick(now)
    }

    /// Handles one message from `from`: nothing for a message addressed to someone else.
    pub fn handle(
        &mut self,
        v: &mut Vehicle,
        from: Sender,
        msg: &MavMessage,
        now: Instant,
    ) -> Vec<Out> {
        // A ground station's heartbeat is the data link (PX4 counts MAV_TYPE_GCS only).
        if let MavMessage::HEARTBEAT(h) = msg
            && h.mavtype == mavlink::dialects::common::MavType::MAV_TYPE_GCS
        {
            let _ = v.apply(crate::vehicle::VehicleCommand::GroundHeartbeat);
        }
        // FOLLOW_TARGET names no target: any sender's report is the target (PX4 takes them so).
        if let MavMessage::FOLLOW_TARGET(t) = msg {
            if let Some(cmd) = follow_target(t) {
                let _ = v.apply(cmd);
            }
            return Vec::new();
        }
        let Some((sys, comp)) = target_of(msg) else {
            return Vec::new();
        };
        if !is_for_us(self.sysid, sys, comp) {
            return Vec::new();
        }
        use MavMessage as M;
        match msg {
            M::COMMAND_LONG(c) => {
                let cmd = command::Command::from_long(c);
                self.commands.handle(v, from, &cmd, now)
            }
            M::COMMAND_INT(c) => {
                let cmd = command::Command::from_int(c);
                self.commands.handle(v, from, &cmd, now)
            }
            M::SET_MODE(m) => command::set_mode(v, m.custom_mode, &from),
            M::PARAM_REQUEST_LIST(_) | M::PARAM_REQUEST_READ(_) | M::PARAM_SET(_) => {
                param::handle(v, msg)
            }
            M::SET_POSITION_TARGET_LOCAL_NED(m) => offboard::local(v, m),
            M::SET_POSITION_TARGET_GLOBAL_INT(m) => offboard::global(v, m),
            M::SET_ATTITUDE_TARGET(m) => offboard::attitude(v, m),
            M::MANUAL_CONTROL(m) => {
                let s = Sticks::from_manual_control(m.x, m.y, m.z, m.r);
                let _ = v.apply(VehicleCommand::ManualInput(s));
                Vec::new()
            }
            M::RC_CHANNELS_OVERRIDE(m) => {
                let ch = [m.chan1_raw, m.chan2_raw, m.chan3_raw, m.chan4_raw];
                if let Some(s) = Sticks::from_rc_channels(ch) {
                    let _ = v.apply(VehicleCommand::ManualInput(s));
                }
                Vec::new()
            }
            M::FILE_TRANSFER_PROTOCOL(f) => ftp::nak(&from, f),
            M::LOG_REQUEST_LIST(_) => logs::list(),
            _ => self.mission.handle(v, from, msg, now),
        }
    }
}

#[cfg(test)]
mod tests;
