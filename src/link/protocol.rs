//! The ground protocols: commands, missions (mission, fence and rally stores), parameters,
//! offboard setpoints, and a quick NAK to MAVFTP. Each incoming message becomes calls on the
//! core and a list of [`Out`]s for the task to send. Timeouts here are the link's (wall clock,
//! passed in as `now`), never the vehicle's.

// Legacy messages (MISSION_ITEM, MISSION_REQUEST, SET_MODE, MISSION_SET_CURRENT, the *_INT
// frames) are deprecated in the spec but still sent by MAVProxy, Mission Planner and older
// clients: we answer them on purpose.
#![allow(deprecated)]

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use mavlink::MavHeader;
use mavlink::dialects::common::*;
use mission::items::{ItemError, RawItem, validate};
use nalgebra::Vector3;
use num_traits::FromPrimitive;
use sitl::geo::Geo;

use crate::autopilot::{Autopilot, Mode, Refusal};
use crate::control::Setpoint;
use crate::params::{PARAMS, ParamError, ParamKind};

/// Something to send after handling a message.
#[derive(Clone, Debug, PartialEq)]
pub enum Out {
    /// To the sender.
    Reply(MavMessage),
    /// To every peer of every endpoint.
    Broadcast(MavMessage),
    /// SET_MESSAGE_INTERVAL on the endpoint it came in on.
    Interval(u32, i64),
    /// Send message `id` now, to the sender (REQUEST_MESSAGE and friends).
    Send(u32),
}

/// Where a message came from.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Sender {
    pub endpoint: usize,
    pub addr: SocketAddr,
    pub sysid: u8,
    pub compid: u8,
}

struct Upload {
    from: Sender,
    mission_type: MavMissionType,
    items: Vec<Option<RawItem>>,
    next: u16,
    last_activity: Instant,
    retries: u8,
}

/// State of the protocols.
pub struct Protocols {
    upload: Option<Upload>,
    fence: Vec<RawItem>,
    rally: Vec<RawItem>,
    /// The raw form of the current mission, for download.
    mission_raw: Vec<RawItem>,
    recent: Vec<(Sender, u16, [u32; 7], MavResult, Instant)>,
    pub last_offboard: Option<Instant>,
    retry_after: Duration,
}

/// Largest mission (and fence, rally) store.
pub const MAX_ITEMS: u16 = 1000;

fn text(severity: MavSeverity, t: &str) -> Out {
    Out::Broadcast(sitl::hil::statustext(severity, t))
}

fn ack(cmd: u16, result: MavResult, to: &Sender) -> Out {
    Out::Reply(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: MavCmd::from_u16(cmd).unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT),
        result,
        progress: 0,
        result_param2: 0,
        target_system: to.sysid,
        target_component: to.compid,
    }))
}

fn mission_ack(to: &Sender, t: MavMissionType, r: MavMissionResult) -> Out {
    Out::Reply(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
        target_system: to.sysid,
        target_component: to.compid,
        mavtype: r,
        mission_type: t,
        opaque_id: 0,
    }))
}

fn item_error(e: ItemError) -> MavMissionResult {
    use MavMissionResult::*;
    match e {
        ItemError::Unsupported(_) => MAV_MISSION_UNSUPPORTED,
        ItemError::UnsupportedFrame(_) => MAV_MISSION_UNSUPPORTED_FRAME,
        ItemError::InvalidSequence(_) => MAV_MISSION_INVALID_SEQUENCE,
        ItemError::InvalidParam(n) => match n {
            1 => MAV_MISSION_INVALID_PARAM1,
            2 => MAV_MISSION_INVALID_PARAM2,
            3 => MAV_MISSION_INVALID_PARAM3,
            4 => MAV_MISSION_INVALID_PARAM4,
            5 => MAV_MISSION_INVALID_PARAM5_X,
            6 => MAV_MISSION_INVALID_PARAM6_Y,
            _ => MAV_MISSION_INVALID_PARAM7,
        },
    }
}

/// A COMMAND_LONG or COMMAND_INT, normalised.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Command {
    pub command: u16,
    pub params: [f32; 7],
    /// COMMAND_INT's x, y (degE7) and frame.
    pub int_xy: Option<(i32, i32, u8)>,
    pub target_system: u8,
    pub target_component: u8,
}

fn finite(v: f32) -> Option<f64> {
    let v = f64::from(v);
    v.is_finite().then_some(v)
}

impl Default for Protocols {
    fn default() -> Self {
        Protocols {
            upload: None,
            fence: Vec::new(),
            rally: Vec::new(),
            mission_raw: Vec::new(),
            recent: Vec::new(),
            last_offboard: None,
            retry_after: Duration::from_millis(400),
        }
    }
}

fn raw_of_int(m: &MISSION_ITEM_INT_DATA) -> RawItem {
    RawItem {
        seq: m.seq,
        frame: m.frame as u8,
        command: m.command as u16,
        current: m.current,
        autocontinue: m.autocontinue,
        params: [m.param1, m.param2, m.param3, m.param4],
        x: m.x,
        y: m.y,
        z: m.z,
    }
}

fn raw_of_float(m: &MISSION_ITEM_DATA) -> RawItem {
    let global = matches!(m.frame as u8, 0 | 3 | 5 | 6);
    let e7 = |v: f32| {
        if global {
            (f64::from(v) * 1e7).round() as i32
        } else {
            v as i32
        }
    };
    RawItem {
        seq: m.seq,
        frame: m.frame as u8,
        command: m.command as u16,
        current: m.current,
        autocontinue: m.autocontinue,
        params: [m.param1, m.param2, m.param3, m.param4],
        x: e7(m.x),
        y: e7(m.y),
        z: m.z,
    }
}

/// PARAM_VALUE for parameter `index` (integers byte-wise in the float field).
#[must_use]
pub fn param_value(ap: &Autopilot, index: usize) -> Option<MavMessage> {
    let def = PARAMS.get(index)?;
    let v = ap.params.get(def.name).ok()?;
    let (value, ty) = match def.kind {
        ParamKind::Float => (v as f32, MavParamType::MAV_PARAM_TYPE_REAL32),
        ParamKind::Int => (
            f32::from_bits((v as i32) as u32),
            MavParamType::MAV_PARAM_TYPE_INT32,
        ),
    };
    Some(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: value,
        param_count: PARAMS.len() as u16,
        param_index: index as u16,
        param_id: def.name.into(),
        param_type: ty,
    }))
}

impl Protocols {
    /// Periodic work (wall clock): re-request a stalled upload item, give up after a few.
    pub fn tick(&mut self, now: Instant) -> Vec<(Sender, Out)> {
        let mut out = Vec::new();
        let mut drop = false;
        if let Some(u) = &mut self.upload
            && now.duration_since(u.last_activity) > self.retry_after
        {
            if u.retries >= 5 {
                out.push((
                    u.from,
                    mission_ack(
                        &u.from,
                        u.mission_type,
                        MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    ),
                ));
                drop = true;
            } else {
                u.retries += 1;
                u.last_activity = now;
                out.push((u.from, Self::request(u)));
            }
        }
        if drop {
            self.upload = None;
        }
        out
    }

    fn request(u: &Upload) -> Out {
        Out::Reply(MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq: u.next,
            target_system: u.from.sysid,
            target_component: u.from.compid,
            mission_type: u.mission_type,
        }))
    }

    fn store(&self, t: MavMissionType) -> &Vec<RawItem> {
        match t {
            MavMissionType::MAV_MISSION_TYPE_FENCE => &self.fence,
            MavMissionType::MAV_MISSION_TYPE_RALLY => &self.rally,
            _ => &self.mission_raw,
        }
    }

    /// Handles one message from `from`; `offboard_fresh` tells whether setpoints are arriving.
    pub fn handle(
        &mut self,
        ap: &mut Autopilot,
        from: Sender,
        header: &MavHeader,
        msg: &MavMessage,
        now: Instant,
    ) -> Vec<Out> {
        let _ = header;
        let for_us = |sys: u8, comp: u8| {
            (sys == 0 || sys == super::SYSID) && (comp == 0 || comp == super::COMPID)
        };
        match msg {
            MavMessage::COMMAND_LONG(c) => {
                if !for_us(c.target_system, c.target_component) {
                    return vec![];
                }
                let cmd = Command {
                    command: c.command as u16,
                    params: [
                        c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
                    ],
                    int_xy: None,
                    target_system: c.target_system,
                    target_component: c.target_component,
                };
                self.command(ap, from, cmd, now)
            }
            MavMessage::COMMAND_INT(c) => {
                if !for_us(c.target_system, c.target_component) {
                    return vec![];
                }
                let cmd = Command {
                    command: c.command as u16,
                    params: [
                        c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
                    ],
                    int_xy: Some((c.x, c.y, c.frame as u8)),
                    target_system: c.target_system,
                    target_component: c.target_component,
                };
                self.command(ap, from, cmd, now)
            }
            MavMessage::SET_MODE(m) => {
                let cm = m.custom_mode;
                let main = ((cm >> 16) & 0xFF) as u8;
                let sub = ((cm >> 24) & 0xFF) as u8;
                match Mode::from_px4(main, sub) {
                    Some(mode) => {
                        let fresh = self.offboard_fresh(now);
                        match ap.set_mode(mode, fresh) {
                            Ok(()) => vec![],
                            Err(e) => vec![text(
                                MavSeverity::MAV_SEVERITY_WARNING,
                                &format!("Mode change denied: {e}"),
                            )],
                        }
                    }
                    None => vec![text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Mode change denied: unsupported mode",
                    )],
                }
            }
            MavMessage::MISSION_COUNT(m) if for_us(m.target_system, m.target_component) => {
                self.mission_count(ap, from, m.count, m.mission_type, now)
            }
            MavMessage::MISSION_ITEM_INT(m) if for_us(m.target_system, m.target_component) => {
                self.mission_item(ap, from, raw_of_int(m), m.mission_type, now)
            }
            MavMessage::MISSION_ITEM(m) if for_us(m.target_system, m.target_component) => {
                self.mission_item(ap, from, raw_of_float(m), m.mission_type, now)
            }
            MavMessage::MISSION_REQUEST_LIST(m) if for_us(m.target_system, m.target_component) => {
                let n = self.store(m.mission_type).len() as u16;
                vec![Out::Reply(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: n,
                    target_system: from.sysid,
                    target_component: from.compid,
                    mission_type: m.mission_type,
                    opaque_id: 0,
                }))]
            }
            MavMessage::MISSION_REQUEST_INT(m) if for_us(m.target_system, m.target_component) => {
                self.send_item(ap, from, m.seq, m.mission_type)
            }
            MavMessage::MISSION_REQUEST(m) if for_us(m.target_system, m.target_component) => {
                self.send_item(ap, from, m.seq, m.mission_type)
            }
            MavMessage::MISSION_CLEAR_ALL(m) if for_us(m.target_system, m.target_component) => {
                match m.mission_type {
                    MavMissionType::MAV_MISSION_TYPE_FENCE => self.fence.clear(),
                    MavMissionType::MAV_MISSION_TYPE_RALLY => self.rally.clear(),
                    MavMissionType::MAV_MISSION_TYPE_ALL => {
                        self.fence.clear();
                        self.rally.clear();
                        self.mission_raw.clear();
                        ap.set_mission(Vec::new());
                    }
                    _ => {
                        self.mission_raw.clear();
                        ap.set_mission(Vec::new());
                    }
                }
                vec![
                    mission_ack(
                        &from,
                        m.mission_type,
                        MavMissionResult::MAV_MISSION_ACCEPTED,
                    ),
                    Out::Send(42),
                ]
            }
            MavMessage::MISSION_SET_CURRENT(m) if for_us(m.target_system, m.target_component) => {
                if !ap.set_current(usize::from(m.seq)) {
                    return vec![
                        text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Mission item {} does not exist", m.seq),
                        ),
                        Out::Broadcast(super::convert::mission_current(ap)),
                    ];
                }
                vec![Out::Broadcast(super::convert::mission_current(ap))]
            }
            MavMessage::PARAM_REQUEST_LIST(m) if for_us(m.target_system, m.target_component) => (0
                ..PARAMS.len())
                .filter_map(|i| param_value(ap, i))
                .map(Out::Reply)
                .collect(),
            MavMessage::PARAM_REQUEST_READ(m) if for_us(m.target_system, m.target_component) => {
                let idx = if m.param_index >= 0 {
                    Some(m.param_index as usize)
                } else {
                    let n = sitl::hil::text_of(&m.param_id);
                    PARAMS.iter().position(|p| p.name == n)
                };
                match idx.and_then(|i| param_value(ap, i)) {
                    Some(v) => vec![Out::Reply(v)],
                    None => vec![],
                }
            }
            MavMessage::PARAM_SET(m) if for_us(m.target_system, m.target_component) => {
                self.param_set(ap, m)
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)
                if for_us(m.target_system, m.target_component) =>
            {
                self.offboard_local(ap, m, now);
                vec![]
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m)
                if for_us(m.target_system, m.target_component) =>
            {
                self.offboard_global(ap, m, now);
                vec![]
            }
            MavMessage::FILE_TRANSFER_PROTOCOL(f)
                if for_us(f.target_system, f.target_component) =>
            {
                // No MAVFTP: NAK at once so MAVProxy falls back to the parameter protocol.
                let p = &f.payload;
                let mut out = [0u8; 251];
                let seq = u16::from_le_bytes([p[0], p[1]]).wrapping_add(1);
                out[0..2].copy_from_slice(&seq.to_le_bytes());
                out[2] = p[2];
                out[3] = 129; // NAK
                out[4] = 1;
                out[5] = p[3];
                out[12] = if p[3] == 4 { 10 } else { 1 }; // OpenFileRO: FileNotFound; else Fail
                vec![Out::Reply(MavMessage::FILE_TRANSFER_PROTOCOL(
                    FILE_TRANSFER_PROTOCOL_DATA {
                        target_network: 0,
                        target_system: from.sysid,
                        target_component: from.compid,
                        payload: out,
                    },
                ))]
            }
            _ => vec![],
        }
    }

    /// Setpoints arrived within the last half second (wall clock).
    #[must_use]
    pub fn offboard_fresh(&self, now: Instant) -> bool {
        self.last_offboard
            .is_some_and(|t| now.duration_since(t) < Duration::from_millis(500))
    }

    fn offboard_local(
        &mut self,
        ap: &mut Autopilot,
        m: &SET_POSITION_TARGET_LOCAL_NED_DATA,
        now: Instant,
    ) {
        if !matches!(m.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED) {
            return;
        }
        let mask = m.type_mask.bits();
        let here = ap.state.map_or(Vector3::zeros(), |s| s.pos_ned_m);
        let v3 = |a: f32, b: f32, c: f32| Vector3::new(f64::from(a), f64::from(b), f64::from(c));
        let ok = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        let pos = v3(m.x, m.y, m.z);
        let vel = v3(m.vx, m.vy, m.vz);
        let acc = v3(m.afx, m.afy, m.afz);
        let sp = Setpoint {
            pos_ned_m: if mask & 0b111 == 0 && ok(&pos) {
                pos
            } else {
                here
            },
            vel_ned_mps: if mask & 0b111000 == 0 && ok(&vel) {
                vel
            } else {
                Vector3::zeros()
            },
            acc_ned_mps2: if mask & 0b111000000 == 0 && ok(&acc) {
                acc
            } else {
                Vector3::zeros()
            },
            yaw_rad: if mask & 1024 == 0 && m.yaw.is_finite() {
                f64::from(m.yaw)
            } else {
                ap.attitude().euler_angles().2
            },
        };
        self.last_offboard = Some(now);
        ap.offboard_setpoint(sp);
    }

    fn offboard_global(
        &mut self,
        ap: &mut Autopilot,
        m: &SET_POSITION_TARGET_GLOBAL_INT_DATA,
        now: Instant,
    ) {
        let origin = ap.origin.unwrap_or(sitl::geo::DEFAULT_HOME);
        let alt = f64::from(m.alt);
        let alt_amsl = match m.coordinate_frame {
            MavFrame::MAV_FRAME_GLOBAL_INT | MavFrame::MAV_FRAME_GLOBAL => alt,
            MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT => origin.alt_m + alt,
            _ => return,
        };
        if !alt_amsl.is_finite() {
            return;
        }
        let pos = origin.ned_to(&Geo {
            lat_deg: f64::from(m.lat_int) * 1e-7,
            lon_deg: f64::from(m.lon_int) * 1e-7,
            alt_m: alt_amsl,
        });
        let yaw = if m.yaw.is_finite() {
            f64::from(m.yaw)
        } else {
            ap.attitude().euler_angles().2
        };
        self.last_offboard = Some(now);
        ap.offboard_setpoint(Setpoint::hold(pos, yaw));
    }

    fn param_set(&mut self, ap: &mut Autopilot, m: &PARAM_SET_DATA) -> Vec<Out> {
        let name = sitl::hil::text_of(&m.param_id);
        let Some(index) = PARAMS.iter().position(|p| p.name == name) else {
            return vec![text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Parameter {name} not found"),
            )];
        };
        let def = &PARAMS[index];
        let value = match (def.kind, m.param_type) {
            (ParamKind::Float, MavParamType::MAV_PARAM_TYPE_REAL32) => {
                Some(f64::from(m.param_value))
            }
            (
                ParamKind::Int,
                MavParamType::MAV_PARAM_TYPE_INT32
                | MavParamType::MAV_PARAM_TYPE_UINT8
                | MavParamType::MAV_PARAM_TYPE_INT8
                | MavParamType::MAV_PARAM_TYPE_INT16
                | MavParamType::MAV_PARAM_TYPE_UINT16
                | MavParamType::MAV_PARAM_TYPE_UINT32,
            ) => Some(f64::from(m.param_value.to_bits() as i32)),
            _ => None,
        };
        let mut out = Vec::new();
        match value {
            None => out.push(text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Parameter {name}: wrong type {:?}", m.param_type),
            )),
            Some(v) => {
                if let Err(e) = ap.set_param(&name, v) {
                    let t = match e {
                        ParamError::OutOfRange { .. } | ParamError::NotInteger { .. } => {
                            format!("Parameter {e}")
                        }
                        ParamError::Unknown(_) => format!("Parameter {name} not found"),
                    };
                    out.push(text(MavSeverity::MAV_SEVERITY_WARNING, &t));
                }
            }
        }
        // Echo the (possibly unchanged) value, to everyone, as PX4 does.
        if let Some(v) = param_value(ap, index) {
            out.push(Out::Broadcast(v));
        }
        out
    }

    fn send_item(&mut self, ap: &Autopilot, from: Sender, seq: u16, t: MavMissionType) -> Vec<Out> {
        let store = self.store(t);
        match store.get(usize::from(seq)) {
            Some(r) => vec![Out::Reply(super::convert::mission_item_int(
                r,
                t,
                (from.sysid, from.compid),
                t == MavMissionType::MAV_MISSION_TYPE_MISSION && usize::from(seq) == ap.nav.current,
            ))],
            None => vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
            )],
        }
    }

    fn mission_count(
        &mut self,
        ap: &mut Autopilot,
        from: Sender,
        count: u16,
        t: MavMissionType,
        now: Instant,
    ) -> Vec<Out> {
        if !matches!(
            t,
            MavMissionType::MAV_MISSION_TYPE_MISSION
                | MavMissionType::MAV_MISSION_TYPE_FENCE
                | MavMissionType::MAV_MISSION_TYPE_RALLY
        ) {
            return vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_UNSUPPORTED,
            )];
        }
        if let Some(u) = &self.upload {
            let stale = now.duration_since(u.last_activity) > Duration::from_secs(5);
            if u.from.addr != from.addr && !stale {
                return vec![mission_ack(&from, t, MavMissionResult::MAV_MISSION_DENIED)];
            }
        }
        if count > MAX_ITEMS {
            return vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_NO_SPACE,
            )];
        }
        if count == 0 {
            self.upload = None;
            return self.commit(ap, &from, t, Vec::new());
        }
        let u = Upload {
            from,
            mission_type: t,
            items: vec![None; usize::from(count)],
            next: 0,
            last_activity: now,
            retries: 0,
        };
        let req = Self::request(&u);
        self.upload = Some(u);
        vec![req]
    }

    fn mission_item(
        &mut self,
        ap: &mut Autopilot,
        from: Sender,
        raw: RawItem,
        t: MavMissionType,
        now: Instant,
    ) -> Vec<Out> {
        let Some(u) = &mut self.upload else {
            // Not uploading: nothing asked for this item.
            return vec![];
        };
        if u.from.addr != from.addr || u.mission_type != t {
            return vec![mission_ack(&from, t, MavMissionResult::MAV_MISSION_DENIED)];
        }
        let seq = usize::from(raw.seq);
        if seq >= u.items.len() {
            return vec![mission_ack(
                &from,
                t,
                MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
            )];
        }
        // Duplicates are ignored (never re-requested); items ahead are kept (pipelining).
        let before = u.next;
        if u.items[seq].is_none() {
            u.items[seq] = Some(raw);
            u.last_activity = now;
            u.retries = 0;
        }
        while usize::from(u.next) < u.items.len() && u.items[usize::from(u.next)].is_some() {
            u.next += 1;
        }
        if usize::from(u.next) < u.items.len() {
            // Ask for the first missing item when this one made progress; otherwise the
            // retry timer does.
            return if u.next > before {
                vec![Self::request(u)]
            } else {
                vec![]
            };
        }
        let items: Vec<RawItem> = u.items.iter().flatten().copied().collect();
        let from = u.from;
        self.upload = None;
        self.commit(ap, &from, t, items)
    }

    fn commit(
        &mut self,
        ap: &mut Autopilot,
        from: &Sender,
        t: MavMissionType,
        items: Vec<RawItem>,
    ) -> Vec<Out> {
        match t {
            MavMissionType::MAV_MISSION_TYPE_MISSION => match validate(&items) {
                Ok(typed) => {
                    ap.set_mission(typed);
                    self.mission_raw = items;
                    vec![
                        mission_ack(from, t, MavMissionResult::MAV_MISSION_ACCEPTED),
                        Out::Send(42),
                    ]
                }
                Err((seq, e)) => vec![
                    text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        &format!("Mission rejected: item {seq}: {e}"),
                    ),
                    mission_ack(from, t, item_error(e)),
                ],
            },
            _ => {
                for (i, r) in items.iter().enumerate() {
                    if usize::from(r.seq) != i {
                        return vec![mission_ack(
                            from,
                            t,
                            MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                        )];
                    }
                }
                if t == MavMissionType::MAV_MISSION_TYPE_FENCE {
                    self.fence = items;
                } else {
                    self.rally = items;
                }
                vec![mission_ack(from, t, MavMissionResult::MAV_MISSION_ACCEPTED)]
            }
        }
    }

    /// A command: duplicate check, execution, ACK.
    pub fn command(
        &mut self,
        ap: &mut Autopilot,
        from: Sender,
        c: Command,
        now: Instant,
    ) -> Vec<Out> {
        let bits = c.params.map(f32::to_bits);
        self.recent
            .retain(|r| now.duration_since(r.4) < Duration::from_secs(1));
        if let Some(r) = self.recent.iter().find(|r| {
            r.0.sysid == from.sysid && r.0.compid == from.compid && r.1 == c.command && r.2 == bits
        }) {
            // A resend of a command already done: the same answer, not done again.
            return vec![ack(c.command, r.3, &from)];
        }
        let mut out = Vec::new();
        let result = self.execute(ap, &from, &c, now, &mut out);
        // Requests for messages are not state changes: never treat them as duplicates.
        if !matches!(c.command, 511 | 512 | 520 | 410 | 519) {
            self.recent.push((from, c.command, bits, result, now));
        }
        let mut all = vec![ack(c.command, result, &from)];
        all.append(&mut out);
        all
    }

    // Float guards read better than float literal patterns here.
    #[allow(clippy::redundant_guards)]
    fn execute(
        &mut self,
        ap: &mut Autopilot,
        from: &Sender,
        c: &Command,
        now: Instant,
        out: &mut Vec<Out>,
    ) -> MavResult {
        use MavResult::*;
        let [p1, p2, p3, p4, p5, p6, p7] = c.params;
        let refused = |e: Refusal, out: &mut Vec<Out>| {
            let (r, t) = match &e {
                Refusal::Denied(t) => (MAV_RESULT_DENIED, t.clone()),
                Refusal::NotNow(t) => (MAV_RESULT_TEMPORARILY_REJECTED, t.clone()),
            };
            out.push(text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Command {} denied: {t}", c.command),
            ));
            r
        };
        let done = |r: Result<(), Refusal>, out: &mut Vec<Out>| match r {
            Ok(()) => MAV_RESULT_ACCEPTED,
            Err(e) => refused(e, out),
        };
        let _ = from;
        // NaN means "default"; an infinite parameter is never valid.
        if c.params.iter().any(|v| v.is_infinite()) {
            out.push(text(
                MavSeverity::MAV_SEVERITY_WARNING,
                &format!("Command {} denied: infinite parameter", c.command),
            ));
            return MAV_RESULT_DENIED;
        }
        match c.command {
            // COMPONENT_ARM_DISARM
            400 => {
                let force = matches!(finite(p2), Some(v) if v == 21196.0 || v == 2989.0);
                match finite(p1) {
                    Some(v) if v == 1.0 => done(ap.arm(force), out),
                    Some(v) if v == 0.0 => done(ap.disarm(force), out),
                    _ => MAV_RESULT_DENIED,
                }
            }
            // NAV_TAKEOFF: param7 is AMSL (PX4); NaN = MIS_TAKEOFF_ALT.
            22 => {
                let origin = ap.origin.unwrap_or(sitl::geo::DEFAULT_HOME);
                let alt = finite(p7).map(|a| a - origin.alt_m);
                if alt.is_some_and(|a| a < 0.5) {
                    out.push(text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Takeoff denied: altitude below home",
                    ));
                    return MAV_RESULT_DENIED;
                }
                done(ap.takeoff(alt), out)
            }
            21 => done(ap.land(), out),
            20 => done(ap.rtl(), out),
            // DO_SET_MODE: custom-mode bit, main, sub.
            176 => {
                let base = finite(p1).unwrap_or(0.0) as u32;
                if base & 1 == 0 {
                    out.push(text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Mode change denied: custom mode flag not set",
                    ));
                    return MAV_RESULT_DENIED;
                }
                let main = finite(p2).unwrap_or(0.0) as u8;
                let sub = finite(p3).unwrap_or(0.0) as u8;
                match Mode::from_px4(main, sub) {
                    Some(m) => {
                        let fresh = self.offboard_fresh(now);
                        done(ap.set_mode(m, fresh), out)
                    }
                    None => {
                        out.push(text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            &format!("Mode change denied: mode {main}/{sub} not supported"),
                        ));
                        MAV_RESULT_DENIED
                    }
                }
            }
            // DO_SET_MISSION_CURRENT (the newer form of MISSION_SET_CURRENT): param1 = item.
            224 => match finite(p1) {
                Some(seq) if seq >= 0.0 && seq.fract() == 0.0 && ap.set_current(seq as usize) => {
                    out.push(Out::Broadcast(super::convert::mission_current(ap)));
                    MAV_RESULT_ACCEPTED
                }
                _ => {
                    out.push(text(
                        MavSeverity::MAV_SEVERITY_WARNING,
                        "Set current item denied: no such item",
                    ));
                    MAV_RESULT_DENIED
                }
            },
            // MISSION_START
            300 => {
                let first = finite(p1).filter(|v| *v >= 0.0).map(|v| v as usize);
                done(ap.start_mission(first), out)
            }
            // DO_REPOSITION (COMMAND_INT: degE7, frame); NaN/0 keeps the coordinate.
            192 => {
                let here = ap.state.map_or(Vector3::zeros(), |s| s.pos_ned_m);
                let origin = ap.origin.unwrap_or(sitl::geo::DEFAULT_HOME);
                let (lat, lon, frame) = match c.int_xy {
                    Some((x, y, f)) => (f64::from(x) * 1e-7, f64::from(y) * 1e-7, f),
                    None => (finite(p5).unwrap_or(0.0), finite(p6).unwrap_or(0.0), 0),
                };
                let mut t = here;
                if lat != 0.0 || lon != 0.0 {
                    if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
                        return MAV_RESULT_DENIED;
                    }
                    let v = origin.ned_to(&Geo {
                        lat_deg: lat,
                        lon_deg: lon,
                        alt_m: origin.alt_m,
                    });
                    t.x = v.x;
                    t.y = v.y;
                }
                if let Some(alt) = finite(p7) {
                    t.z = match frame {
                        3 | 6 => -alt,
                        _ => origin.alt_m - alt,
                    };
                }
                done(ap.reposition(t), out)
            }
            // DO_CHANGE_SPEED: param2 m/s
            178 => match finite(p2) {
                Some(s) if s > 0.0 && s <= 50.0 => {
                    ap.nav.limits.cruise_mps = s;
                    MAV_RESULT_ACCEPTED
                }
                Some(s) if s == -1.0 => MAV_RESULT_ACCEPTED,
                _ => MAV_RESULT_DENIED,
            },
            // DO_SET_SERVO: output, PWM
            183 => {
                let output = finite(p1).filter(|o| (1.0..=16.0).contains(o) && o.fract() == 0.0);
                let pwm = finite(p2).filter(|v| (500.0..=2500.0).contains(v));
                match (output, pwm) {
                    (Some(o), Some(p)) => done(ap.set_servo(o as u8, p.round() as u16), out),
                    _ => {
                        out.push(text(
                            MavSeverity::MAV_SEVERITY_WARNING,
                            "DO_SET_SERVO denied: output 1-16 and PWM 500-2500 us",
                        ));
                        MAV_RESULT_DENIED
                    }
                }
            }
            // DO_SET_ACTUATOR: param N (-1..1) → output 8 + N; NaN = unchanged.
            187 => {
                let mut values = [None; 4];
                for (i, v) in [p1, p2, p3, p4].iter().enumerate() {
                    match finite(*v) {
                        None => {}
                        Some(x) if (-1.0..=1.0).contains(&x) => values[i] = Some(x),
                        Some(_) => return MAV_RESULT_DENIED,
                    }
                }
                let _ = (p5, p6);
                done(ap.set_actuator(values), out)
            }
            // DO_GRIPPER: instance (1 right, 2 left), action (0 release)
            211 => {
                let inst = finite(p1).filter(|i| (1.0..=8.0).contains(i) && i.fract() == 0.0);
                let action = finite(p2).filter(|a| *a == 0.0 || *a == 1.0);
                match (inst, action) {
                    (Some(i), Some(a)) => done(ap.gripper(i as u8, a == 0.0), out),
                    _ => MAV_RESULT_DENIED,
                }
            }
            // DO_VTOL_TRANSITION: no fixed-wing mode yet.
            3000 => {
                out.push(text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    "VTOL transition denied: this vehicle flies in quadrotor mode only",
                ));
                MAV_RESULT_DENIED
            }
            // SET_MESSAGE_INTERVAL
            511 => match (finite(p1), finite(p2)) {
                (Some(id), Some(us))
                    if id >= 0.0 && id.fract() == 0.0 && (us == -1.0 || us >= 0.0) =>
                {
                    out.push(Out::Interval(id as u32, us as i64));
                    MAV_RESULT_ACCEPTED
                }
                _ => MAV_RESULT_DENIED,
            },
            // REQUEST_MESSAGE
            512 => match finite(p1) {
                Some(id) if id >= 0.0 && id.fract() == 0.0 => {
                    let id = id as u32;
                    if id == 22 {
                        // PARAM_VALUE: param2 is the index.
                        if let Some(v) = finite(p2).and_then(|i| param_value(ap, i as usize)) {
                            out.push(Out::Reply(v));
                            return MAV_RESULT_ACCEPTED;
                        }
                        return MAV_RESULT_DENIED;
                    }
                    if super::gcs::build(
                        id,
                        ap,
                        &super::gcs::TelemetryCtx {
                            vtol_type: false,
                            rotors_radps: [0.0; 4],
                            speed_max_radps: 1.0,
                            hover_thrust_n: 1.0,
                        },
                    )
                    .is_some()
                    {
                        out.push(Out::Send(id));
                        MAV_RESULT_ACCEPTED
                    } else {
                        MAV_RESULT_UNSUPPORTED
                    }
                }
                _ => MAV_RESULT_DENIED,
            },
            // REQUEST_AUTOPILOT_CAPABILITIES
            520 => {
                out.push(Out::Send(148));
                MAV_RESULT_ACCEPTED
            }
            // GET_HOME_POSITION
            410 => {
                out.push(Out::Send(242));
                MAV_RESULT_ACCEPTED
            }
            _ => MAV_RESULT_UNSUPPORTED,
        }
    }
}
